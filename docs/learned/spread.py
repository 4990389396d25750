"""The learned model's own uncertainty, tried as a blend weight (docs/evaluation.md, "Levers for
the unseen-word targets"): per frame the spread (standard deviation) of the overlapping output
windows' predictions for it, correlated with the model's and unit selection's |error| in PC1
over the speech at 25 fps, on gate.py's caches (the fold models from the cache).

    .venv/bin/python docs/learned/spread.py /tmp/gate/digit.pkl:0,4,8 /tmp/gate/sentence.pkl:0,1
"""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from levers import load

from thinkhead_native.evaluate.heldout import LazySamples, fold_model, grid_words, heldout_folds
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase


def window_spread(model, ids, bounds):
    """(F, K) on the 300 Hz grid: the standard deviation of the predictions the overlapping
    output windows make for each model frame, linear between model frames."""
    times = sw.model_times(bounds[0], bounds[-1], model.config.frame_rate)
    X = sw.features(ids, bounds, times, model.config, model.phone_features).astype(np.float32)
    pred = model.apply(X).reshape(len(times), len(model.config.output_offsets), model.n_pcs)
    T, _, K = pred.shape
    s1, s2, c = np.zeros((T, K)), np.zeros((T, K)), np.zeros(T)
    for j, o in enumerate(model.config.output_offsets):
        lo, hi = max(0, -o), min(T, T - o)
        s1[lo + o : hi + o] += pred[lo:hi, j]
        s2[lo + o : hi + o] += pred[lo:hi, j] ** 2
        c[lo + o : hi + o] += 1
    sd = np.sqrt(np.maximum(s2 / c[:, None] - (s1 / c[:, None]) ** 2, 0))
    grid = sw.output_grid(bounds)
    return np.stack([np.interp(grid, times, sd[:, k]) for k in range(K)], 1)


def main():
    db = MotionDatabase.load()
    for spec in sys.argv[1:]:
        name, rows = load(db, spec)
        by = name.split(":")[0]
        words = grid_words("/work/shared/corpus/grid-s1", db.sentence_ids) if by != "sentence" else None
        folds = dict(heldout_folds(db, by, words))
        models, e_unit, e_model, spread = {}, [], [], []
        for r in rows:
            if r["fold"] not in models:
                models[r["fold"]] = fold_model(db, folds[r["fold"]], LazySamples(db), None, cache=True)
            sd = window_spread(models[r["fold"]], r["ids"], r["bounds"])
            n = len(r["rec"])
            idx = np.clip(np.round(np.arange(n) * 300.0 / float(db.source_rate)).astype(int), 0, len(r["unit"]) - 1)
            a, b = r["speech"]
            e_unit.append(np.abs(r["unit"][idx, 0] - r["rec"][:, 0])[a:b])
            e_model.append(np.abs(r["full"][idx, 0] - r["rec"][:, 0])[a:b])
            spread.append(sd[idx, 0][a:b])
        eu, em, sp = map(np.concatenate, (e_unit, e_model, spread))
        print(
            f"{name}: corr(spread, |model error|) {np.corrcoef(sp, em)[0, 1]:.3f}, corr(spread, |unit error|) "
            f"{np.corrcoef(sp, eu)[0, 1]:.3f}, corr(spread, |model| - |unit|) {np.corrcoef(sp, em - eu)[0, 1]:.3f}",
            flush=True,
        )


if __name__ == "__main__":
    main()
