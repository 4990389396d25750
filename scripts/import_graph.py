"""Print the import graph of thinkhead_native between its top-level modules and subpackages.

    .venv/bin/python scripts/import_graph.py            # one line per module: what it imports
    .venv/bin/python scripts/import_graph.py --depth 3  # one level deeper (face.render, build.capture ...)

Every import counts, also one inside a function. The units are the package's modules and
subpackages down to --depth name parts (thinkhead_native.motion.generator has 3). Imports of
the package root are left out: grimp reads `from .. import _core` (a C++ extension, not a
Python file) as one, and tests/test_layout.py checks that nothing else is imported from there.
The graph of docs/architecture.md is this script's output.
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import grimp

PACKAGE = "thinkhead_native"


def unit(module: str, depth: int) -> str:
    return ".".join(module.split(".")[:depth])


def edges(depth: int) -> dict[str, set[str]]:
    graph = grimp.build_graph(PACKAGE, cache_dir=None)
    out: dict[str, set[str]] = defaultdict(set)
    for m in graph.modules:
        if m == PACKAGE:
            continue  # __init__ only re-exports
        a = unit(m, depth)
        out.setdefault(a, set())
        for imported in graph.find_modules_directly_imported_by(m):
            b = unit(imported, depth)
            if b != a and b != PACKAGE:
                out[a].add(b)
    return out


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one unit (Tarjan)."""
    index, low, stack, on, groups = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return groups


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--depth", type=int, default=2, help="name parts per unit (default 2)")
    args = ap.parse_args()
    g = edges(args.depth)
    strip = len(PACKAGE) + 1
    for a in sorted(g):
        targets = " ".join(sorted(b[strip:] for b in g[a]))
        print(f"{a[strip:]:<22} -> {targets or '-'}")
    found = cycles(g)
    print(
        f"{sum(map(len, g.values()))} edges; "
        + ("cycles: " + "; ".join(" <-> ".join(x[strip:] for x in c) for c in found) if found else "no cycles")
    )


if __name__ == "__main__":
    main()
