"""What skipping the model inside silences saves: the shipped generator on about 10 s of
GRID-style speech (bench/bench_generator.py's utterance: 0.3 s edges, 0.25 s pauses), with
the model's weight ramped to 0 in silences (the default), without the ramp (the old blend),
and unit selection alone; best thread CPU time of interleaved runs, in one process.

    nice -n 10 .venv/bin/python docs/silence/cost.py [--repeat 40]
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

import numpy as np  # noqa: E402
from _util import interleaved_best  # noqa: E402
from bench_generator import utterance  # noqa: E402

from thinkhead_native.motion import sliding_window as sw  # noqa: E402
from thinkhead_native.motion.database import MotionDatabase  # noqa: E402
from thinkhead_native.motion.generator import Generator, parse_timing  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=40)
    args = ap.parse_args()
    db = MotionDatabase.load()
    timing = utterance(10.0, 3)
    ids, bounds = parse_timing(timing)
    gen = Generator(db)
    unit_only = Generator(db, model=None)
    native = gen.model.native()
    t = sw.output_grid(bounds)
    w = sw.silence_weight_curve(ids, bounds, t)
    print(f"{bounds[-1] - bounds[0]:.1f} s, {len(ids)} phones; frames of weight 0: {np.mean(w == 0):.0%}")
    runs = {
        "generator + model, silences skipped (default)": lambda: gen.generate_arrays(ids, bounds),
        "generator + model, no ramp (before)": None,
        "unit selection alone": lambda: unit_only.generate_arrays(ids, bounds),
        "model alone, silences skipped": None,
        "model alone, no ramp": lambda: native.blend(ids, bounds, 300.0),
    }
    unit = unit_only.generate_arrays(ids, bounds).pcs300

    def old():
        out = unit_only.generate_arrays(ids, bounds).pcs300
        native.blend(ids, bounds, 300.0, gen.model_weight, out=out)

    def model_skip():
        out = unit.copy()
        native.blend(ids, bounds, 300.0, 1.0, out=out, silence_ramp=sw.SILENCE_RAMP_S)

    runs["generator + model, no ramp (before)"] = old
    runs["model alone, silences skipped"] = model_skip
    for name, s in interleaved_best(runs, args.repeat).items():
        print(f"| {name} | {1000 * s:.2f} ms |")


if __name__ == "__main__":
    main()
