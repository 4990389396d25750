"""Run the benchmarks: each prints the C++ time, the numpy reference's, and their ratio.

    python bench/run.py [--only NAME ...] [--json OUT.json]

The ratios are measured in one run, so they hold on a noisy machine where absolute
times do not. Benchmarks run on one core (the kernels are single-threaded).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _util import report  # noqa: E402

BENCHMARKS = ["bench_spline", "bench_database", "bench_render", "bench_generator"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", nargs="*", help="benchmark modules to run (default: all)")
    ap.add_argument("--json", help="write the rows as JSON here")
    args = ap.parse_args()
    rows = []
    for name in args.only or BENCHMARKS:
        mod = importlib.import_module(name if name.startswith("bench_") else f"bench_{name}")
        rows += mod.run()
    report(rows, args.json)


if __name__ == "__main__":
    main()
