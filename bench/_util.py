"""Shared helpers for the benchmarks: best-of-N wall time, the table, the target checks, JSON.

Rows are dicts: {"name", "cpp_s", "numpy_s"[, "loop_s"]} for a C++-against-numpy ratio (numpy_s:
the vectorised numpy/scipy baseline, or the loop oracle where the name says "[oracle]"; loop_s:
the loop oracle beside a vectorised baseline), or {"name",
"value", "unit"} for a plain measurement (latency, memory, fps). A row may carry an "id"
by which the target checks (bench/run.py) find it.
"""

from __future__ import annotations

import json
import time

#: Set by `run.py --quick` (a smoke run for tests): one round of one call each.
QUICK = False


def best_time(fn, repeat: int = 7, min_time: float = 0.05, clock=time.perf_counter) -> float:
    """Best per-call time (s) of `fn` over `repeat` rounds of enough calls to last `min_time`
    (`clock`: wall time, or e.g. time.thread_time for CPU time on a busy machine)."""
    if QUICK:
        repeat, min_time = 1, 0.0
    fn()
    n = 1
    while True:
        t0 = clock()
        for _ in range(n):
            fn()
        dt = clock() - t0
        if dt >= min_time or n >= 1 << 20:
            break
        n *= 2
    best = dt / n
    for _ in range(repeat - 1):
        t0 = clock()
        for _ in range(n):
            fn()
        best = min(best, (clock() - t0) / n)
    return best


def interleaved_best(runs: dict, repeat: int = 40, clock=time.thread_time) -> dict:
    """Best time (s) of single calls of each of `runs` ({name: fn}), the calls interleaved
    round by round so that a slow spell of the machine hits every variant alike (`clock`: the
    thread's CPU time by default, so that waiting for a core under load is not counted)."""
    if QUICK:
        repeat = 1
    best = dict.fromkeys(runs, float("inf"))
    for _ in range(repeat):
        for name, fn in runs.items():
            t0 = clock()
            fn()
            best[name] = min(best[name], clock() - t0)
    return best


def best_of(fn, repeat: int = 5) -> tuple[float, object]:
    """Best wall time (s) of single calls of `fn` (for slow, stateful steps) and the last result."""
    if QUICK:
        repeat = 1
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def _ms(v) -> str:
    return f"{v * 1e3:9.3f} ms" if v is not None else "         -"


def _value(r) -> str:
    v, unit = r["value"], r.get("unit", "")
    if v is None:
        return "-"
    if unit == "s":
        return f"{v * 1e3:.2f} ms"
    if isinstance(v, float):
        return f"{v:.4g} {unit}".strip()
    return f"{v} {unit}".strip()


def report(
    rows: list[dict], json_path: str | None = None, targets: list[dict] | None = None, meta: dict | None = None
) -> None:
    """Print the ratio rows and the measurement rows (and the target checks); optionally JSON."""
    ratio_rows = [r for r in rows if "value" not in r]
    value_rows = [r for r in rows if "value" in r]
    if ratio_rows:
        # "numpy": the vectorised numpy/scipy baseline where the row has one (reference/baselines),
        # else the loop oracle (the row's name says "[oracle]"); "loop oracle": the oracle's time
        # beside a vectorised baseline.
        print(f"{'benchmark':<60} {'C++':>12} {'numpy':>12} {'ratio':>9} {'loop oracle':>12}")
        for r in ratio_rows:
            cpp, ref = r.get("cpp_s"), r.get("numpy_s")
            ratio = (ref / cpp) if (cpp and ref) else None
            r["ratio"] = ratio
            loop = _ms(r["loop_s"]) if r.get("loop_s") else ""
            print(f"{r['name']:<60} {_ms(cpp):>12} {_ms(ref):>12} {(f'{ratio:8.1f}x' if ratio else '-'):>9} {loop:>12}")
    if value_rows:
        print()
        print(f"{'measurement':<60} {'value':>24}")
        for r in value_rows:
            print(f"{r['name']:<60} {_value(r):>24}")
    if targets:
        print()
        print("targets (one core):")
        for t in targets:
            mark = {True: "MET   ", False: "MISSED", None: "n/a   "}[t["met"]]
            print(f"  [{mark}] {t['target']:<44} {t['measured']}")
    if json_path:
        with open(json_path, "w") as f:
            json.dump({"meta": meta or {}, "rows": rows, "targets": targets or []}, f, indent=2, default=float)
