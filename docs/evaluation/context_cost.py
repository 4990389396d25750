"""The graded context cost against the viseme one, paired, on the held-out protocols.

    .venv/bin/python docs/evaluation/context_cost.py --by sentence|letter|digit|... \\
        [--max-level 1|2|3] [--w-model W] [--every N] [--json OUT] VARIANT ...

A VARIANT is `label:field=value,...`: GeneratorOptions fields (context_cost, w_context,
w_context2, ...) and `saturation` (articulation.context_distance's, the graded table), e.g.
`viseme:context_cost=viseme,w_context2=0` or `graded:context_cost=graded,saturation=0.3`.

The protocol is evaluate --folds-by's (evaluate/heldout.py): per fold its sentences leave the
segment index and, with --w-model > 0, the learned model is retrained without them; each
sentence is synthesised from its recorded timing and compared with its recorded motion over
the speech (PC1 R, lip-aperture R), unit selection alone and blended with the model. Here one
index and one model serve every variant of a fold, so the variants differ only in their
options (paired by sentence); each variant's generation time (Generator.generate, wall clock,
the blend included) is summed over the same sentences. --every N keeps every Nth sentence of
each fold (a subset for tuning; the folds stay whole in the index and the model).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import sys
import time

import numpy as np

from thinkhead_native import articulation
from thinkhead_native.evaluate.heldout import _measure, grid_words, heldout_folds, lip_aperture, recorded_timing
from thinkhead_native.evaluate.metrics import speech_span
from thinkhead_native.motion import generator as G
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase

CORPUS = "/work/shared/corpus/grid-s1"


def parse_variant(text: str):
    label, _, spec = text.partition(":")
    fields: dict = {}
    for item in filter(None, spec.split(",")):
        k, _, v = item.partition("=")
        fields[k] = v if k == "context_cost" else float(v)
    saturation = fields.pop("saturation", articulation.CONTEXT_SATURATION)
    return label, fields, articulation.context_distance(saturation)


@contextlib.contextmanager
def distance_table(table):
    old = G.CONTEXT_DISTANCE
    G.CONTEXT_DISTANCE = table
    try:
        yield
    finally:
        G.CONTEXT_DISTANCE = old


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("variants", nargs="+")
    ap.add_argument("--by", default="sentence")
    ap.add_argument("--max-level", type=int, default=3)
    ap.add_argument("--w-model", type=float, default=0.0)
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    db = MotionDatabase.load(None)
    words = grid_words(CORPUS, db.sentence_ids) if args.by != "sentence" else None
    folds = heldout_folds(db, args.by, words)
    variants = [parse_variant(v) for v in args.variants]
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    fps = float(db.source_rate)
    samples = sw.all_samples(db, sw.CHOSEN_CONFIG, every=sw.CHOSEN_EVERY) if args.w_model > 0 else None
    rows = {label: [] for label, _, _ in variants}
    secs = {label: 0.0 for label, _, _ in variants}
    speech_s = 0.0
    t_start = time.perf_counter()
    for fi, (label, held) in enumerate(folds):
        model = sw.train_model(db, exclude=held, samples=samples) if samples is not None else None
        gen = G.Generator(db, exclude=held, model=model, max_level=args.max_level, w_model=args.w_model)
        base = gen.options
        for sid in held[:: args.every]:
            s = where[sid]
            timing = recorded_timing(db, s)
            speech_s += timing[-1][2] - timing[0][1]
            rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
            rec_lip = lip_aperture(db, rec)
            span = speech_span(timing, len(rec), fps)
            for vlabel, fields, table in variants:
                gen.options = base.replace(**fields)
                with distance_table(table):
                    t0 = time.perf_counter()
                    m = gen.generate(timing)
                    secs[vlabel] += time.perf_counter() - t0
                unit = dataclasses.replace(m, pcs300=m.raw["unit_pcs"]) if "unit_pcs" in m.raw else m
                rows[vlabel].append(
                    {
                        "id": sid,
                        "fold": label,
                        "unit": _measure(db, unit, rec, rec_lip, span),
                        "blend": _measure(db, m, rec, rec_lip, span),
                    }
                )
        print(f"fold {fi + 1}/{len(folds)} {label}: {time.perf_counter() - t_start:.0f} s", file=sys.stderr, flush=True)
    n = len(next(iter(rows.values())))
    print(
        f"held out by {args.by}, max_level {args.max_level}, w_model {args.w_model:g}: {n} sentences "
        f"(every {args.every}), {len(folds)} folds, {speech_s:.0f} s of speech"
    )
    print("| variant | unit PC1 R | unit lip R | blend PC1 R | blend lip R | generate ms per 10 s |")
    print("|---|---:|---:|---:|---:|---:|")
    first = variants[0][0]
    summary = {}
    for vlabel, fields, _ in variants:
        r = rows[vlabel]
        vals = {f"{m}_{k}": float(np.nanmean([x[m][k] for x in r])) for m in ("unit", "blend") for k in ("pc1", "lip")}
        d = np.array([x["unit"]["pc1"] - y["unit"]["pc1"] for x, y in zip(r, rows[first])])
        vals["unit_pc1_gain_share"] = float(np.mean(d[np.isfinite(d)] > 0))
        vals["ms_per_10s"] = 1e4 * secs[vlabel] / speech_s
        summary[vlabel] = {"fields": fields, **vals}
        print(
            f"| {vlabel} | {vals['unit_pc1']:.3f} | {vals['unit_lip']:.3f} | {vals['blend_pc1']:.3f} | "
            f"{vals['blend_lip']:.3f} | {vals['ms_per_10s']:.2f} |"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"args": vars(args), "summary": summary, "rows": rows}, f, indent=1)


if __name__ == "__main__":
    main()
