"""The cold path before and after a change, in turns: `python -m thinkhead_native.run` of the
current checkout against the Python of an older commit (with this checkout's C++ modules).

    git archive OLD python/thinkhead_native | tar -x -C /tmp/old
    cp .venv/lib/python3.11/site-packages/thinkhead_native/*.so /tmp/old/python/thinkhead_native/
    .venv/bin/python bench/cold_pair.py /tmp/old/python [--rounds 4]

Each round runs the old and the new command once per face; the best wall time of each is
printed with its summary line. Not part of bench/run.py (it needs the old tree).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

TEXT = "Bin blue at f two now."
# Run the old tree's thinkhead_native.run as __main__, the editable install's finder removed.
OLD = (
    "import sys, runpy; "
    "sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in repr(f).lower()]; "
    "sys.path.insert(0, sys.argv.pop(1)); sys.argv[0] = 'run'; "
    "runpy.run_module('thinkhead_native.run', run_name='__main__')"
)


def wall(cmd) -> tuple[float, str]:
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if res.returncode != 0:
        raise SystemExit(res.stderr)
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("time:")]
    return seconds, lines[-1] if lines else ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("old", help="the old tree's python/ directory")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("-o", default="/tmp/cold_pair.mp4")
    args = ap.parse_args()
    best: dict = {}
    for _ in range(args.rounds):
        for face in ("head", "mask"):
            for which, head in (
                ("before", [sys.executable, "-c", OLD, args.old]),
                ("after", [sys.executable, "-m", "thinkhead_native.run"]),
            ):
                s, line = wall(head + [TEXT, "-o", args.o, "--face", face])
                if (face, which) not in best or s < best[face, which][0]:
                    best[face, which] = (s, line)
    for (face, which), (s, line) in sorted(best.items()):
        print(f"{face:5s} {which:6s} wall {s:.3f} s   {line}")


if __name__ == "__main__":
    main()
