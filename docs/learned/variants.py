"""Training variants of the learned model and blend weights on held-out folds (the search for
motion that generalises to words the database never saw).

    .venv/bin/python docs/learned/variants.py --by digit --folds 0,3,6 \
        --variant shipped:{} --variant ens2:'{"ensemble": 2}' --out v.json

A variant is NAME:JSON, changes to sliding_window.CHOSEN_TRAINING ({} the shipped training;
'{"identity_half_s": null}' the second model's, the identity at every offset).

Each fold (evaluate.heldout: the fold's sentences out of the index and of the model's training,
fold models cached in <cache>/folds/ under a key that includes the training settings) is
synthesised once per variant with unit selection and the model; the blend at each weight of
--weights is computed from the same synthesis (within the speech the output is (1 - w) unit +
w model; silences over 0.1 s from speech, where the weight ramps down, are outside the metrics).
Also per-level weights (--levels): the model's weight per phone by the level that served it
(triphone, diphone, monophone, viseme stand-in), smoothed over 60 ms. Prints means per variant
and weight; --out keeps every sentence's numbers for paired comparisons.
"""

import argparse
import dataclasses
import json
import sys
import time

import numpy as np

from thinkhead_native.evaluate.heldout import (
    LazySamples,
    fold_model,
    grid_words,
    heldout_folds,
    lip_aperture,
    measure_motion,
    recorded_timing,
)
from thinkhead_native.evaluate.metrics import speech_span
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator, GeneratorOptions, parse_timing

LEVELS = {
    "lv_50_60_70_80": (0.5, 0.6, 0.7, 0.8),
    "lv_40_60_70_80": (0.4, 0.6, 0.7, 0.8),
    "lv_60_60_70_80": (0.6, 0.6, 0.7, 0.8),
    "lv_50_60_80_90": (0.5, 0.6, 0.8, 0.9),
    "lv_60_70_80_90": (0.6, 0.7, 0.8, 0.9),
}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--by", default="digit")
    ap.add_argument("--folds", default="", help="fold indices, comma-separated (default all)")
    ap.add_argument("--corpus", default="/work/shared/corpus/grid-s1")
    ap.add_argument("--variant", action="append", required=True, help="NAME:JSON training changes")
    ap.add_argument("--options", action="append", default=[], help="NAME:JSON generator option changes")
    ap.add_argument("--weights", default="0.5,0.6,0.7,0.8")
    ap.add_argument("--out")
    args = ap.parse_args()
    db = MotionDatabase.load()
    words = grid_words(args.corpus, db.sentence_ids) if args.by != "sentence" else None
    folds = heldout_folds(db, args.by, words)
    if args.folds:
        folds = [folds[int(i)] for i in args.folds.split(",")]
    variants = [(v.split(":", 1)[0], json.loads(v.split(":", 1)[1])) for v in args.variant]
    weights = [float(w) for w in args.weights.split(",")]
    optsets = [(o.split(":", 1)[0], json.loads(o.split(":", 1)[1])) for o in args.options] or [("default", {})]
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    fps = float(db.source_rate)
    samples = LazySamples(db)
    rows = []
    for label, held in folds:
        cache = {}
        for oname, changes in optsets:
            gen0 = Generator(db, GeneratorOptions().replace(**changes), exclude=held, model=None)
            for sid in held:
                cache[oname, sid] = (recorded_timing(db, where[sid]), gen0.generate(recorded_timing(db, where[sid])))
        for name, training in variants:
            t0 = time.time()
            model = fold_model(db, held, samples, training, cache=True, log=lambda x: print(x, file=sys.stderr))
            t1 = time.time()
            for (oname, sid), (timing, m) in cache.items():
                s = where[sid]
                ids, bounds = parse_timing(timing)
                rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
                rec_lip = lip_aperture(db, rec)
                speech = speech_span(timing, len(rec), fps)
                unit = m.pcs300
                full = unit.copy()
                model.native().blend(ids, bounds, float(db.rate), 1.0, out=full, silence_ramp=sw.SILENCE_RAMP_S)
                row = {"id": sid, "fold": label, "variant": name if len(optsets) == 1 else f"{name}+{oname}"}
                outs = {"unit": unit, "model": full}
                for w in weights:
                    outs[f"w{int(round(100 * w))}"] = ((1 - w) * unit + w * full).astype(np.float32)
                for lv, ws in LEVELS.items():
                    pw = sw.level_weights(m, dict(zip(sw.BLEND_LEVELS, ws)))
                    curve = sw.phone_weight_curve(bounds, pw)
                    outs[lv] = sw.blend(unit, full, curve)
                for k, pcs in outs.items():
                    row[k] = measure_motion(db, dataclasses.replace(m, pcs300=pcs), rec, rec_lip, speech)
                rows.append(row)
            print(f"fold {label} {name}: model {t1 - t0:.0f} s, eval {time.time() - t1:.0f} s", file=sys.stderr)
        if args.out:
            json.dump(rows, open(args.out, "w"))
        report(rows)
    report(rows)


def report(rows):
    names = sorted({r["variant"] for r in rows}, key=[r["variant"] for r in rows].index)
    keys = [k for k in rows[0] if k not in ("id", "fold", "variant")]
    print(f"{len(rows) // max(1, len(names))} sentences")
    print("| method | " + " | ".join(names) + " |")
    for k in keys:
        cells = []
        for n in names:
            rs = [r[k] for r in rows if r["variant"] == n]
            cells.append(f"{np.nanmean([x['pc1'] for x in rs]):.4f} / {np.nanmean([x['lip'] for x in rs]):.4f}")
        print(f"| {k} | " + " | ".join(cells) + " |")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
