"""Model-guided k-best selection, tried offline (not shipped): each piece's capped candidates
re-ranked by their cost + lam x their mean squared distance (PCs over their standard deviations,
every 20 ms of the piece) to the learned model's prediction, then the k best averaged as before.
A prototype on the numpy twin (reference/generator.py, its query stage wrapped), scored on
gate.py's caches (docs/evaluation.md, "Levers for the unseen-word targets").

    .venv/bin/python docs/learned/guided.py 1,4,16 /tmp/gate/digit.pkl:0,4,8
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from levers import load, score

from thinkhead_native.evaluate.heldout import grid_words, heldout_folds
from thinkhead_native.motion import generator as G
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.reference import generator as R

STATE = {}
_pieces = R._pieces


def guided(ix, qids, bounds, options, *a, **kw):
    pieces = _pieces(ix, qids, bounds, options, *a, **kw)
    lam, full, inv_sd = STATE["lam"], STATE["full"], STATE["inv_sd"]
    if lam == 0:
        return pieces
    lo = R.frame_ranges(bounds, ix.rate)
    t_all = bounds[0] + np.arange(int(lo[-1])) / ix.rate
    for p in pieces:
        fr = np.arange(lo[p.first], lo[p.first + p.len])[::6]
        if len(fr) == 0 or len(p.cands) <= 1:
            continue
        m = full[np.minimum(fr, len(full) - 1)].astype(np.float64)
        d = np.array(
            [
                (((R.sample(ix, R.make_map(ix, bounds, p, e, 1), t_all[fr], 1) - m) * inv_sd) ** 2).mean()
                for e in p.cands
            ]
        )
        order = np.argsort(p.costs * R.COST_QUANTUM + lam * d, kind="stable")
        p.cands, p.costs = p.cands[order], p.costs[order]
    return pieces


def main():
    R._pieces = guided
    db = MotionDatabase.load()
    lams = [float(x) for x in sys.argv[1].split(",")]
    for spec in sys.argv[2:]:
        name, rows = load(db, spec)
        by = name.split(":")[0]
        words = grid_words("/work/shared/corpus/grid-s1", db.sentence_ids) if by != "sentence" else None
        folds = dict(heldout_folds(db, by, words))
        cur, t0, out = None, time.time(), {lam: [] for lam in lams}
        for r in rows:
            if r["fold"] != cur:
                cur = r["fold"]
                held = folds[cur]
                ix = R.Index(db, exclude=np.isin(db.sentence_ids, list(held)))
                gen = G.Generator(db, exclude=held, model=None)
                STATE["inv_sd"] = 1.0 / np.sqrt(np.maximum(1e-12, ix.variance.astype(np.float64)))
            STATE["full"] = r["full"]
            for lam in lams:
                STATE["lam"] = lam
                o = R.generate(
                    ix,
                    r["ids"],
                    r["bounds"],
                    gen.substitute,
                    gen.options,
                    viseme=G.VISEME_TABLE,
                    distance=G.CONTEXT_DISTANCE,
                )
                if lam == 0:  # the twin reproduces the cached (C++) unit selection
                    assert np.allclose(o["pcs"], r["unit"], atol=1e-4)
                out[lam].append({**r, "unit": o["pcs"]})
        print(f"{name}: {time.time() - t0:.0f} s", flush=True)
        for lam in lams:
            u = np.nanmean(score(db, out[lam], lambda r: r["unit"]), 0)
            b = np.nanmean(score(db, out[lam], lambda r: r["unit"] + r["w"][:, None] * (r["full"] - r["unit"])), 0)
            print(f"  lam {lam}: unit selection {u[0]:.4f}/{u[1]:.4f}, blend {b[0]:.4f}/{b[1]:.4f}", flush=True)


if __name__ == "__main__":
    main()
