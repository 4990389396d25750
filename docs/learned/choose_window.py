"""Choose the sliding-window model's window sizes and ridge lambda on a validation split.

    .venv/bin/python docs/learned/choose_window.py            # a few minutes

Validation split: the first of the standard 10 folds (evaluate.folds_of) held out, the model
trained on the other nine; the model alone, speech-only PC1 R and lip-aperture R at 25 fps
against the recording (as docs/free_text/context_and_r.py measures), and the mean squared error
per output value (before output averaging).
"""

import sys
import time
from pathlib import Path

import numpy as np

from thinkhead_native.evaluate import distances, folds_of
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "free_text"))
from context_and_r import compare, recorded_timing

W = sw.WindowConfig
CONFIGS = [
    W(0.1, 0.02, 5),
    W(0.2, 0.02, 5),
    W(0.3, 0.02, 5),
    W(0.2, 0.02, 0),
    W(0.2, 0.02, 2),
    W(0.2, 0.02, 10),
    W(0.2, 0.02, 0, soft=True),
    W(0.2, 0.02, 5, soft=True),
    W(0.2, 0.02, 10, soft=True),
    W(0.2, 0.02, 15, soft=True),
    W(0.3, 0.03, 10, soft=True),
    W(0.3, 0.03, 15, soft=True),
    W(0.3, 0.03, 20, soft=True),
    W(0.3, 0.03, 5, frame_rate=50.0, soft=True),
    W(0.2, 0.02, 10, identity=False, soft=True),
]
LAMS = (1e-5, 1e-4, 1e-3, 1e-2)


def main():
    db = MotionDatabase.load()
    fold = folds_of(list(db.sentence_ids), 10)[0]
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    gen = Generator(db, exclude=fold)  # only for its Motion container (the frame grid)
    cases = []
    for sid in fold:
        s = where[sid]
        timing = recorded_timing(db, s)
        rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
        cases.append((timing, rec, distances(db.points(rec), db.point_ids)["lip_aperture"], gen.generate(timing)))
    print(
        "| input window | step | bins | model rate | output window | identity | features | lambda | val. MSE "
        "| speech PC1 R | lip R |"
    )
    print("|---|---:|---|---:|---:|---|---:|---:|---:|---:|---:|")
    for config in CONFIGS:
        t = time.time()
        stats = sw.accumulate(db, [fold], config)
        for lam in LAMS:
            model = stats.fit([0], lam)
            mse = sw.validation_mse(model, stats.groups[0])
            r = [
                compare(db, type(m)(**{**m.__dict__, "pcs300": model.predict(timing)}), timing, rec, lip)
                for timing, rec, lip, m in cases
            ]
            pc1, lip = np.nanmean(r, 0)
            print(
                f"| +-{1000 * config.input_half_s:.0f} ms | {1000 * config.input_step_s:.0f} ms "
                f"| {'soft' if config.soft else 'sampled'} | {config.frame_rate:.0f} Hz "
                f"| +-{1000 * config.output_half / config.frame_rate:.0f} ms "
                f"| {'yes' if config.identity else 'no'} | {config.n_features} "
                f"| {lam:g} | {mse:.2f} | {pc1:.3f} | {lip:.3f} |",
                flush=True,
            )
        print(f"  ({time.time() - t:.0f} s)", file=sys.stderr, flush=True)


if __name__ == "__main__":
    main()
