"""Run the benchmarks: the C++ time, the numpy reference's and their ratio; latencies, memory,
fps; and a check line per target.

    python bench/run.py [--only NAME ...] [--json OUT.json] [--cpu N] [--quick]

One core: before numpy is imported this sets OMP_NUM_THREADS, OPENBLAS_NUM_THREADS,
MKL_NUM_THREADS and NUMEXPR_NUM_THREADS to 1 and pins the process (and so every child it
starts: the PyOpenGL baseline, Festival, ffmpeg, the memory probes) to one CPU with
os.sched_setaffinity (--cpu, default the first CPU this process may use). The kernels are
single-threaded anyway; the pinning keeps BLAS and the children from borrowing a second core.

The ratios are measured in one run, so they hold on a noisy machine where absolute times do
not. --quick runs every measurement once (a smoke test, not a benchmark). --json writes the
rows, the target checks and the machine set-up.

The speed targets, all on one core: the C++ generator >= 10x its vectorised numpy/scipy
baseline on every generator row; unit selection for 10 s of speech < 2 ms; face motion for a
10 s utterance (with the learned model where the database has one) < 5 ms, GRID-like and free
text (bench/free_text.json, 11.2 s); the default database loaded in < 50 ms; text to first
frame < 150 ms for a short sentence with Festival warm, of which the face motion < 10 ms.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import sys
import time
from pathlib import Path

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS")

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import _util  # noqa: E402

BENCHMARKS = ["bench_spline", "bench_database", "bench_render", "bench_generator", "bench_pipeline"]


def pin(cpu: int | None) -> int | None:
    """Pin this process (and its future children) to one CPU; returns it (None where unsupported)."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    cpu = allowed[0] if cpu is None else cpu
    if cpu not in allowed:
        raise SystemExit(f"--cpu {cpu}: this process may only use CPUs {allowed}")
    os.sched_setaffinity(0, {cpu})
    return cpu


def _find(rows, *, id=None, prefix=None):
    for r in rows:
        if (id and r.get("id") == id) or (prefix and r["name"].startswith(prefix)):
            return r
    return None


def _ratio(r):
    return r["numpy_s"] / r["cpp_s"] if r and r.get("cpp_s") and r.get("numpy_s") else None


def targets(rows) -> list[dict]:
    out = []

    def add(target, met, measured):
        out.append({"target": target, "met": met, "measured": measured})

    gens = [r for r in rows if r["name"].startswith("generator ") and "[oracle]" not in r["name"] and _ratio(r)]
    if gens:
        worst = min(gens, key=_ratio)
        add(
            "C++ generator >= 10x its vectorised baseline",
            _ratio(worst) >= 10,
            f"lowest {_ratio(worst):.1f}x ({worst['name']}); {len(gens)} generator rows",
        )
    else:
        add("C++ generator >= 10x its vectorised baseline", None, "not measured")
    us = _find(rows, id="generator_10s")
    add(
        "unit selection for 10 s of speech < 2 ms",
        None if us is None else us["cpp_s"] < 0.002,
        "not measured" if us is None else f"{us['cpp_s'] * 1e3:.2f} ms ({us['name']})",
    )
    ten = _find(rows, id="motion_10s_shipped") or _find(rows, prefix="generator dp, 10 s, shipped db")
    add(
        "motion for a 10 s utterance < 5 ms",
        None if ten is None else ten["cpp_s"] < 0.005,
        "not measured" if ten is None else f"{ten['cpp_s'] * 1e3:.2f} ms ({ten['name']})",
    )
    free = _find(rows, id="motion_free_text_shipped")
    add(
        "motion for 10 s of free text < 5 ms",
        None if free is None else free["cpp_s"] < 0.005,
        "not measured" if free is None else f"{free['cpp_s'] * 1e3:.2f} ms ({free['name']})",
    )
    load = _find(rows, prefix="load default database")
    add(
        "default database loaded < 50 ms",
        None if load is None else load["cpp_s"] < 0.050,
        "not measured (no default database)" if load is None else f"{load['cpp_s'] * 1e3:.1f} ms",
    )
    ff = _find(rows, id="first_frame")
    add(
        "text to first frame < 150 ms (Festival warm)",
        None if ff is None or ff["value"] is None else ff["value"] < 0.150,
        "not measured" if ff is None or ff["value"] is None else f"{ff['value'] * 1e3:.1f} ms",
    )
    fm = _find(rows, id="first_frame_motion")
    add(
        "  of which face motion < 10 ms",
        None if fm is None or fm["value"] is None else fm["value"] < 0.010,
        "not measured" if fm is None or fm["value"] is None else f"{fm['value'] * 1e3:.2f} ms",
    )
    for rid, target, limit in [
        ("db_fresh", "database load in a fresh process < 25 ms", 0.025),
        ("cold_head", "cold path, one sentence to MP4 (head) < 0.6 s", 0.6),
        ("warm_head", "warm path, one sentence to MP4 (head) < 0.35 s", 0.35),
    ]:
        r = _find(rows, id=rid)
        v = None if r is None else r.get("value")
        add(target, None if v is None else v < limit, "not measured" if v is None else f"{v * 1e3:.0f} ms")
    r = _find(rows, id="head_fps")
    v = None if r is None else r.get("value")
    add(
        "head renderer >= 300 fps (640x480, one core)",
        None if v is None else v >= 300,
        "not measured" if v is None else f"{v:.0f} fps",
    )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", help="benchmark modules to run, e.g. spline pipeline (default: all)")
    ap.add_argument("--json", help="write the rows, the target checks and the set-up as JSON here")
    ap.add_argument("--cpu", type=int, help="the CPU to run on (default: the first allowed)")
    ap.add_argument("--quick", action="store_true", help="every measurement once (smoke test)")
    args = ap.parse_args()
    # One thread for BLAS & co: set before numpy is first imported (by the benchmark modules
    # below; nothing above imports it), and inherited by every child process.
    if "numpy" in sys.modules:
        print("warning: numpy was imported before the thread limits were set", file=sys.stderr)
    for var in THREAD_VARS:
        os.environ[var] = "1"
    cpu = pin(args.cpu)
    _util.QUICK = args.quick
    names = [n if n.startswith("bench_") else f"bench_{n}" for n in (args.only or BENCHMARKS)]
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        raise SystemExit(f"unknown benchmark {', '.join(unknown)}; choose from {', '.join(BENCHMARKS)}")
    rows, seconds = [], {}
    for name in names:
        t0 = time.perf_counter()
        mod = importlib.import_module(name)
        part = mod.run()
        for r in part:
            r.setdefault("bench", name)
        rows += part
        seconds[name] = round(time.perf_counter() - t0, 2)
    meta = {
        "cpu": cpu,
        "threads_env": {v: os.environ.get(v) for v in THREAD_VARS},
        "python": platform.python_version(),
        "machine": platform.machine(),
        "processor": platform.processor(),
        "quick": args.quick,
        "bench_seconds": seconds,
        "command": " ".join(["python", "bench/run.py"] + sys.argv[1:]),
    }
    _util.report(rows, args.json, targets(rows), meta)


if __name__ == "__main__":
    main()
