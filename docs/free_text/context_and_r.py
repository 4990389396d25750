"""Speech R against the coverage report's context match, per held-out GRID sentence.

    .venv/bin/python docs/free_text/context_and_r.py [OUT.json]      # about 40 s

Each of the shipped database's 896 sentences is synthesised from its own recorded phone timing
with its fold (evaluate.folds_of, 10 folds) left out of the index, compared with its own recorded
motion in the database (PC1 and lip aperture over the speech, at the recording's 25 fps), and run
through the coverage report; for monophones only without and with the context cost, diphones,
and the default cascade. A shortcut of `evaluate --folds 10` (which builds fold databases with
their own PCA from the tracked corpus): it reproduces its means to within 0.015 in seconds.
See docs/free_text.md, "What it means for quality".
"""

import json
import sys

import numpy as np

from thinkhead_native import coverage, phones
from thinkhead_native.evaluate.metrics import distances, pearson, speech_span
from thinkhead_native.evaluate.protocol import folds_of
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator

CONFIGS = {
    "mono_w0": dict(max_level=1, w_context=0.0),
    "mono_w4": dict(max_level=1),
    "di_w4": dict(max_level=2),
    "default": {},
}


def recorded_timing(db, s):
    # x (1 + 1e-6): the database's own float32 times would match its entries "exactly" at the
    # default tolerance 0 and starve the context cost (see docs/free_text.md, "Limits").
    return [
        (phones.PHONES[db.phone_id[i]], float(db.phone_start[i]) * (1 + 1e-6), float(db.phone_end[i]) * (1 + 1e-6))
        for i in range(db.phone_offsets[s], db.phone_offsets[s + 1])
    ]


def compare(db, motion, timing, rec, rec_lip, frames=None):
    """Speech PC1 R and lip-aperture R of `motion` against the recording (over `frames` if given)."""
    fps = float(db.source_rate)
    syn = motion.at_fps(fps)
    n = min(len(syn), len(rec))
    span = speech_span(timing, n, fps) if frames is None else slice(frames.start, min(frames.stop, n))
    lip = distances(db.points(syn[:n]), db.point_ids)["lip_aperture"]
    return pearson(syn[span, 0], rec[span, 0]), pearson(lip[span], rec_lip[:n][span])


def main(out="context_and_r.json"):
    db = MotionDatabase.load()
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    rows = []
    for fold in folds_of(list(db.sentence_ids), 10):
        gens = {k: Generator(db, exclude=fold, **kw) for k, kw in CONFIGS.items()}
        for sid in fold:
            s = where[sid]
            timing = recorded_timing(db, s)
            rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
            rec_lip = distances(db.points(rec), db.point_ids)["lip_aperture"]
            row = {"id": sid}
            for k, g in gens.items():
                m = g.generate(timing)
                r_pc1, r_lip = compare(db, m, timing, rec, rec_lip)
                t = coverage.totals(coverage.phone_reports(m, db))
                row[k] = {
                    "pc1_r_speech": r_pc1,
                    "lip_r_speech": r_lip,
                    "sides": t["edge_match"],
                    "distance": t["neighbour_distance"],
                }
            rows.append(row)
    with open(out, "w") as f:
        json.dump(rows, f)
    print("| synthesis | speech PC1 R | lip-aperture R | sides matched | distance |\n|---|---:|---:|---:|---:|")
    for k in CONFIGS:
        v = {m: np.nanmean([r[k][m] for r in rows]) for m in ("pc1_r_speech", "lip_r_speech", "sides", "distance")}
        print(f"| {k} | {v['pc1_r_speech']:.3f} | {v['lip_r_speech']:.3f} | {v['sides']:.3f} | {v['distance']:.3f} |")
    print("\n| context cost | sides matched | sentences | speech PC1 R | lip-aperture R |\n|---:|---|---:|---:|---:|")
    for k, w in (("mono_w0", 0), ("mono_w4", 4)):
        R, L, S = (np.array([r[k][m] for r in rows], float) for m in ("pc1_r_speech", "lip_r_speech", "sides"))
        for lo, hi in ((0, 0.45), (0.45, 0.55), (0.55, 0.65), (0.65, 0.9), (0.9, 0.95), (0.95, 1.01)):
            sel = (S >= lo) & (S < hi) & np.isfinite(R) & np.isfinite(L)
            if sel.any():
                print(f"| {w} | {lo:g} - {hi:g} | {sel.sum()} | {R[sel].mean():.3f} | {L[sel].mean():.3f} |")
    R = np.array([r[k]["pc1_r_speech"] for k in ("mono_w0", "mono_w4") for r in rows], float)
    S = np.array([r[k]["sides"] for k in ("mono_w0", "mono_w4") for r in rows], float)
    ok = np.isfinite(R)
    slope, icpt = np.polyfit(S[ok], R[ok], 1)
    print(
        f"\nboth runs: speech PC1 R = {icpt:.3f} + {slope:.3f} x sides "
        f"(correlation {np.corrcoef(S[ok], R[ok])[0, 1]:.3f})"
    )


if __name__ == "__main__":
    main(*sys.argv[1:])
