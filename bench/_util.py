"""Shared timing helpers for the benchmarks: best-of-N wall time, ratio printing, JSON."""

from __future__ import annotations

import json
import time


def best_time(fn, repeat: int = 7, min_time: float = 0.05) -> float:
    """Best per-call time (s) of `fn` over `repeat` rounds of enough calls to last `min_time`."""
    fn()
    n = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        dt = time.perf_counter() - t0
        if dt >= min_time or n >= 1 << 20:
            break
        n *= 2
    best = dt / n
    for _ in range(repeat - 1):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def report(rows: list[dict], json_path: str | None = None) -> None:
    """Print rows {name, cpp_s, numpy_s} with their ratio; optionally write them as JSON."""
    print(f"{'benchmark':<44} {'C++':>12} {'numpy':>12} {'ratio':>9}")
    for r in rows:
        cpp, ref = r.get("cpp_s"), r.get("numpy_s")
        ratio = (ref / cpp) if (cpp and ref) else None
        r["ratio"] = ratio
        fmt = lambda v: f"{v * 1e3:9.3f} ms" if v is not None else "         -"
        print(f"{r['name']:<44} {fmt(cpp):>12} {fmt(ref):>12} {(f'{ratio:8.1f}x' if ratio else '-'):>9}")
    if json_path:
        with open(json_path, "w") as f:
            json.dump(rows, f, indent=2)
