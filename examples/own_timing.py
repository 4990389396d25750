"""Your own phone timing (any engine that gives it) drives the face.

    .venv/bin/python examples/own_timing.py [OUT_DIR]

Reads a Festival .seg file (HTK/MOCHA .lab, Praat TextGrid, MBROLA .pho and JSON read the same
way), makes the motion, and writes the face points and PC trajectories as CSV. With the sound
that goes with the timing, `head.from_timing(seg, wav)` and `head.write_video(...)` give a video.
"""

from __future__ import annotations

import sys
from pathlib import Path

from thinkhead_native import Generator, MotionDatabase, read_timing

HERE = Path(__file__).resolve().parent


def main(out_dir: str = ".") -> None:
    timing = read_timing(HERE / "data" / "hello.seg")  # canonical phones with start and end times
    db = MotionDatabase.load()  # the shipped database
    motion = Generator(db).generate(timing)
    pcs = motion.at_fps(50.0)  # (frames, K) PC trajectories at 50 fps
    out = Path(out_dir) / "own_timing_pcs.csv"
    header = ",".join(["time_s"] + [f"pc{k + 1}" for k in range(pcs.shape[1])])
    rows = [",".join([f"{t:.4f}"] + [f"{v:.5f}" for v in row]) for t, row in zip(motion.frame_times(50.0), pcs)]
    out.write_text(header + "\n" + "\n".join(rows) + "\n")
    print(f"{len(timing)} phones, {motion.duration:.2f} s -> {len(pcs)} frames at 50 fps in {out}")


if __name__ == "__main__":
    main(*sys.argv[1:])
