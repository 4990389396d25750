"""What the sliding-window model costs: weights (float32) and numpy prediction time for 10 s of
speech, beside the C++ generator's time in the same run.

    .venv/bin/python docs/learned/cost.py
"""

import sys
import time
from pathlib import Path

import numpy as np

from thinkhead_native import phones
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator

sys.path.insert(0, str(Path(__file__).resolve().parent))
from evaluate_learned import CONFIG, LAMBDA, MLP, MLP_EVERY, recommended_blend


def ten_seconds(db):
    """The database's first sentences' phones back to back until 10 s (inner silences kept)."""
    timing, t = [], 0.0
    for s in range(db.n_sentences):
        for i in range(db.phone_offsets[s], db.phone_offsets[s + 1]):
            d = float(db.phone_end[i] - db.phone_start[i])
            timing.append((phones.PHONES[db.phone_id[i]], t, t + d))
            t += d
            if t >= 10.0:
                return timing


def best_of(f, n=20):
    times = []
    for _ in range(n):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return min(times), float(np.median(times))


def main():
    db = MotionDatabase.load()
    model = sw.accumulate(db, None, CONFIG).fit(lam=LAMBDA)
    X, Y, _ = sw.all_samples(db, CONFIG, every=MLP_EVERY)
    t = time.perf_counter()
    mlp = sw.train_mlp(X, Y, CONFIG, db.n_pcs, **MLP)
    print(f"MLP {MLP} trained on {len(X)} frames in {time.perf_counter() - t:.0f} s")
    timing = ten_seconds(db)
    gen = Generator(db)
    motion = gen.generate(timing)
    print(f"config {CONFIG}, lambda {LAMBDA}")
    for name, m in (("ridge", model), ("MLP", mlp)):
        print(
            f"{name}: features {CONFIG.n_features}, outputs {len(CONFIG.output_offsets) * db.n_pcs}, "
            f"parameters {m.n_parameters}, float32 {m.nbytes_float32 / 1e6:.2f} MB "
            f"(database file {db.path.stat().st_size / 1e6:.2f} MB)"
        )
    print(f"speech {timing[-1][2]:.2f} s, {len(timing)} phones, {len(motion.pcs300)} frames at 300 Hz")
    ml = mlp.predict(timing)
    print("| step | best of 20 | median |\n|---|---:|---:|")
    for name, f in (
        ("unit selection (C++ generator)", lambda: gen.generate(timing)),
        (
            "model: features (numpy)",
            lambda: sw.features(*_arrays(timing), sw.model_times(0.0, timing[-1][2], CONFIG.frame_rate), CONFIG),
        ),
        ("ridge: predict (numpy, all)", lambda: model.predict(timing)),
        ("MLP: predict (numpy, all)", lambda: mlp.predict(timing)),
        ("blend given both (numpy)", lambda: recommended_blend(motion, motion.pcs300, ml, db)),
    ):
        lo, med = best_of(f)
        print(f"| {name} | {1000 * lo:.1f} ms | {1000 * med:.1f} ms |")


def _arrays(timing):
    from thinkhead_native.motion.generator import parse_timing

    return parse_timing(timing)


if __name__ == "__main__":
    main()
