"""The generator's cost with two model files, paired in one process: unit selection alone, the
generator with each model (w_model default, silences skipped) and each model alone, on
bench/bench_generator.py's 10 s utterance; best thread CPU time of interleaved runs.

    nice -n 10 .venv/bin/python docs/learned/cost_models.py OLD.swm [NEW.swm] [--repeat 40]

NEW defaults to the shipped model (beside the shipped database). OLD is any model file of the
same database, e.g. the previous shipped one: git show HEAD~1:python/thinkhead_native/data/grid-s1.swm > old.swm
"""

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "bench"))
sys.path.insert(0, str(ROOT / "tests"))

from _util import interleaved_best  # noqa: E402
from bench_generator import utterance  # noqa: E402

from thinkhead_native.motion import sliding_window as sw  # noqa: E402
from thinkhead_native.motion.database import MotionDatabase  # noqa: E402
from thinkhead_native.motion.generator import Generator, parse_timing  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("old")
    ap.add_argument("new", nargs="?")
    ap.add_argument("--repeat", type=int, default=40)
    args = ap.parse_args()
    db = MotionDatabase.load()
    timing = utterance(10.0, 3)
    ids, bounds = parse_timing(timing)
    old = sw.load_model(args.old, db)
    new = sw.load_model(args.new, db) if args.new else sw.model_for(db)
    assert new is not None
    gens = {"old": Generator(db, model=old), "new": Generator(db, model=new)}
    unit_only = Generator(db, model=None)
    unit = unit_only.generate_arrays(ids, bounds).pcs300
    print(f"{bounds[-1] - bounds[0]:.1f} s, {len(ids)} phones")
    for name, m in (("old", old), ("new", new)):
        c = m.config
        print(
            f"{name}: {c.frame_rate:g} Hz, output +-{c.output_half} frames, hidden {m.w1.shape[1]}, "
            f"{m.n_parameters} parameters, look-ahead {m.lookahead_s:.3f} s"
        )

    def alone(m):
        native = m.native()

        def run():
            out = unit.copy()
            native.blend(ids, bounds, 300.0, 1.0, out=out, silence_ramp=sw.SILENCE_RAMP_S)

        return run

    runs = {
        "unit selection alone": lambda: unit_only.generate_arrays(ids, bounds),
        "generator + old model": lambda: gens["old"].generate_arrays(ids, bounds),
        "generator + new model": lambda: gens["new"].generate_arrays(ids, bounds),
        "old model alone, silences skipped": alone(old),
        "new model alone, silences skipped": alone(new),
    }
    for name, s in interleaved_best(runs, args.repeat).items():
        print(f"| {name} | {1000 * s:.2f} ms |")


if __name__ == "__main__":
    main()
