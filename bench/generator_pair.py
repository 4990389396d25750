"""The generator rows before and after a change, paired, in CPU time: for a shared, loaded machine.

    python bench/generator_pair.py --before OLD/python [--rounds 3] [--json OUT.json]

OLD/python is another tree's `python` directory with its built `_core` module beside the
sources (e.g. `git archive COMMIT python | tar -x -C OLD` and that commit's built
`_core*.so` copied into OLD/python/thinkhead_native/). Each round runs the C++ side of every
row in a child process for the old tree, then one for this tree, in turns; each call is timed
in the thread's CPU time (`time.thread_time`, so that waiting for a core under load is not
counted), best of many. The vectorised numpy/scipy baseline (reference/baselines.generate) and
the loop oracle (reference/generator.generate) are this tree's, measured once in this process
the same way. The rows are bench_generator's (synthetic database, unit selection alone: no
model) and the shipped database's 10 s with default options but no model; then bench_generator's
other ratio rows (KERNELS: the sliding-window model alone and blended into kbest, minimum-jerk
smoothing, the join-cost and Viterbi kernels, the index lookups from Python), each against the
same numpy/scipy side as in bench_generator.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from _util import best_time

HERE = Path(__file__).resolve().parent

ROWS = [  # (label, database, seconds, seed, options)
    ("kbest, one sentence (3 s)", "synth", 3.0, 2, {}),
    ("kbest, 10 s", "synth", 10.0, 3, {}),
    ("dp, 10 s", "synth", 10.0, 3, {"selection": "dp"}),
    ("original c0, 10 s", "synth", 10.0, 3, {"selection": "original", "warp": "c0"}),
    ("kbest, one minute", "synth", 60.0, 1, {}),
    ("original c0, one minute", "synth", 60.0, 1, {"selection": "original", "warp": "c0"}),
    ("kbest + smoothing, one minute", "synth", 60.0, 1, {"smooth_hz": 12.0}),
    ("kbest, 10 s, shipped db", "shipped", 10.0, 3, {}),
    ("dp, 10 s, shipped db", "shipped", 10.0, 3, {"selection": "dp"}),
    # free text: bench/free_text.json (11.2 s, 115 phones, mostly monophones and stand-ins)
    ("kbest, free text 11.2 s, shipped db", "shipped", "free", None, {}),
    ("dp, free text 11.2 s, shipped db", "shipped", "free", None, {"selection": "dp"}),
]


KERNELS = [
    "sliding-window model, 10 s",
    "kbest + model 0.6, 10 s",
    "minimum-jerk smoothing, 1 min, 20 PCs",
    "join costs + Viterbi kernels, 1 min",
    "index lookup + nearest, 1 min, from Python",
    "default options + model, free text 11.2 s, shipped db",
]


def cpu_best(fn, min_time: float = 0.05, repeat: int = 7) -> float:
    """Best per-call thread CPU time (s) of fn (_util.best_time on the thread's CPU clock)."""
    return best_time(fn, repeat=repeat, min_time=min_time, clock=time.thread_time)


def _inputs():
    sys.path.insert(0, str(HERE.parent / "tests"))
    sys.path.insert(0, str(HERE))
    import synth
    from bench_generator import utterance
    from free_text_timing import load as free_text

    from thinkhead_native.motion import generator as G
    from thinkhead_native.motion.database import MotionDatabase

    dbs = {"synth": synth.make_db(synth.grid_sentences(900, seed=9), k=20, points=30, noise=0.01)}
    if any(r[1] == "shipped" for r in ROWS):
        dbs["shipped"] = MotionDatabase.load()
    out = []
    for label, dbname, seconds, seed, options in ROWS:
        g = G.Generator(dbs[dbname], model=None, **options)
        ids, b = G.parse_timing(free_text() if seconds == "free" else utterance(seconds, seed))
        out.append((label, g, ids, b))
    return G, out


def _kernels(G, rows):
    """KERNELS' inputs and their two sides: {label: (C++ call, numpy/scipy call)}, as in bench_generator."""
    import numpy as np
    from bench_generator import _pieces_and_ranks, random_model, utterance

    from thinkhead_native import _core
    from thinkhead_native.reference import baselines as V
    from thinkhead_native.reference import generator as R

    g = next(g for label, g, _, _ in rows if label == "kbest, 10 s")
    db = g.db
    ids, b = G.parse_timing(utterance(10.0, 3))
    model = random_model(db.n_pcs)
    native = model.native()
    gm = G.Generator(db, model=model)
    tables = {"viseme": G.VISEME_TABLE, "distance": G.CONTEXT_DISTANCE}
    ref_ix = R.Index(db)
    minute = utterance(60.0, 1)
    mids, mb, pieces = _pieces_and_ranks(g, ref_ix, minute)
    rng = np.random.default_rng(0)
    K = db.n_pcs
    lo = R.frame_ranges(mb, 300.0)
    x = rng.normal(size=(int(lo[-1]), K))
    lam = _core.min_jerk_lambda(12.0, 300.0)
    samples = [rng.normal(size=(len(p.cands), 3 * K)) for p in pieces]
    unary = [p.costs for p in pieces]
    qids = g.substitute[mids]
    tri = [qids[u : u + 3].copy() for u in range(len(mids) - 2)]
    vecs = [np.array([mb[u + 1] - mb[u], mb[u + 2] - mb[u], mb[u + 3] - mb[u]]) for u in range(len(tri))]
    tau, cap = g.options.tau, g.options.cap

    def cpp_select():
        pairs = [_core.join_costs(samples[j - 1], samples[j], 1.0 / (3 * K)).ravel() for j in range(1, len(pieces))]
        _core.viterbi(np.concatenate(unary), np.array([len(u) for u in unary], np.int32), np.concatenate(pairs))

    def num_select():
        R.viterbi(unary, [R.join_costs(samples[j - 1], samples[j], 1.0 / (3 * K)) for j in range(1, len(pieces))])

    def cpp_lookup():
        for key, v in zip(tri, vecs):
            g.index.nearest(3, key, v, tau, cap)

    def num_lookup():
        for key, v in zip(tri, vecs):
            e = ref_ix.lookup(3, key)
            if len(e):
                ref_ix.nearest(3, e, v, tau, cap)

    def num_model():
        V.generate(ref_ix, ids, b, gm.substitute, gm.options, **tables)
        model.predict_arrays(ids, b)

    # The default generator of the shipped database (its learned model) on the free text.
    from free_text_timing import load as free_text

    shipped = next(g for label, g, _, _ in rows if label == "kbest, 10 s, shipped db").db
    gd = G.Generator(shipped)
    fids, fb = G.parse_timing(free_text())
    shipped_ix = R.Index(shipped)

    def num_default():
        V.generate(shipped_ix, fids, fb, gd.substitute, gd.options, **tables)
        if gd.model is not None:
            gd.model.predict_arrays(fids, fb)

    return dict(
        zip(
            KERNELS,
            [
                (lambda: native.blend(ids, b, 300.0), lambda: model.predict_arrays(ids, b)),
                (lambda: gm.generate_arrays(ids, b), num_model),
                (lambda: _core.min_jerk(x, lam), lambda: V.min_jerk(x, lam)),
                (cpp_select, num_select),
                (cpp_lookup, num_lookup),
                (lambda: gd.generate_arrays(fids, fb), num_default),
            ],
        )
    )


def side() -> None:
    """Child: the C++ time of every row (the tree on sys.path first)."""
    G, rows = _inputs()
    res = {}
    # an older tree may predate the graded context cost (and its distance table)
    tables = {"viseme": G.VISEME_TABLE}
    if hasattr(G, "CONTEXT_DISTANCE"):
        tables["distance"] = G.CONTEXT_DISTANCE
    for label, g, ids, b in rows:
        res[label] = cpu_best(lambda: g.index.generate(ids, b, g.substitute, g.options, **tables))
    for label, (cpp, _num) in _kernels(G, rows).items():
        res[label] = cpu_best(cpp)
    print(json.dumps({"module": G._core.__file__, "rows": res}))


def run_side(tree: str | None) -> dict:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    code = (
        "import sys\n"
        f"tree = {tree!r}\n"
        "if tree:\n"
        "    sys.meta_path = [f for f in sys.meta_path if 'editable' not in type(f).__module__]\n"
        f"    sys.path = [p for p in sys.path if p != {str(HERE.parent / 'python')!r}]\n"
        "    sys.path.insert(0, tree)\n"
        f"sys.path.insert(0, {str(HERE)!r})\n"
        "import generator_pair\n"
        "generator_pair.side()\n"
    )
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--before", required=True, help="the old tree's python directory (with its _core module)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json")
    args = ap.parse_args()
    before, after = {}, {}
    modules = {}
    for _ in range(args.rounds):
        for name, tree, acc in (("before", args.before, before), ("after", None, after)):
            r = run_side(tree)
            modules[name] = r["module"]
            for k, v in r["rows"].items():
                acc[k] = min(acc.get(k, v), v)
    from thinkhead_native.reference import baselines as V
    from thinkhead_native.reference import generator as R

    G, rows = _inputs()
    table = []
    ref_ix = {}
    for label, g, ids, b in rows:
        ix = ref_ix.setdefault(id(g.db), R.Index(g.db))
        args_ = (ix, ids, b, g.substitute, g.options)
        vec = cpu_best(
            lambda: V.generate(*args_, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE), min_time=0.0, repeat=3
        )
        t0 = time.thread_time()
        R.generate(*args_, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE)
        loop = time.thread_time() - t0
        table.append(
            {"row": label, "before_s": before[label], "after_s": after[label], "baseline_s": vec, "loop_s": loop}
        )
    for label, (_cpp, num) in _kernels(G, rows).items():
        table.append(
            {
                "row": label,
                "before_s": before[label],
                "after_s": after[label],
                "baseline_s": cpu_best(num, min_time=0.0, repeat=3),
                "loop_s": None,
            }
        )
    print(f"load average at the end: {os.getloadavg()[0]:.1f}; modules: {modules}")
    print(f"{'row':<42} {'C++ before':>11} {'C++ after':>10} {'baseline':>10} {'before':>7} {'after':>7} {'loop':>10}")
    for t in table:
        vb, va, bs = t["before_s"] * 1e3, t["after_s"] * 1e3, t["baseline_s"] * 1e3
        loop = f"{t['loop_s'] * 1e3:7.0f} ms" if t["loop_s"] is not None else "      -"
        print(f"{t['row']:<42} {vb:8.3f} ms {va:7.3f} ms {bs:7.2f} ms {bs / vb:6.1f}x {bs / va:6.1f}x {loop}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"modules": modules, "rows": table, "load": os.getloadavg()}, f, indent=2)


if __name__ == "__main__":
    main()
