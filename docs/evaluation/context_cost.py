"""The graded context cost against the viseme one, paired, on the held-out protocols.

    .venv/bin/python docs/evaluation/context_cost.py --by sentence|letter|digit|... \\
        [--max-level 1|2|3] [--w-model W] [--every N] [--json OUT] VARIANT ...
    .venv/bin/python docs/evaluation/context_cost.py --time [--max-level 1|2|3] VARIANT ...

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
each fold (a subset for tuning; the folds stay whole in the index and the model), --fold-every
N every Nth fold.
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
from thinkhead_native.evaluate.heldout import (
    GRID_SLOTS,
    grid_words,
    heldout_folds,
    lip_aperture,
    measure_motion,
    recorded_timing,
)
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


def time_variants(db, variants, max_level: int, repeats: int = 200) -> None:
    """C++ unit selection alone (SegmentIndex.generate), ms per 10 s of speech: ten recorded
    GRID sentences back to back (about 30 s), every variant timed in turn, `repeats` rounds;
    the median and the best of each. CPU time of the calling thread (time.thread_time: on a
    loaded machine wall time measures the others' load more than the call)."""
    gen = G.Generator(db, max_level=max_level)
    timing, t = [], 0.0
    for s in range(0, 100, 10):
        rec = recorded_timing(db, s)
        t0 = rec[0][1]
        timing += [(p, a - t0 + t, b - t0 + t) for p, a, b in rec]
        t = timing[-1][2]
    ids, b = G.parse_timing(timing)
    runs = {label: [] for label, _, _ in variants}
    for _ in range(repeats):
        for label, fields, table in variants:
            o = gen.options.replace(**fields)
            t0 = time.thread_time()
            gen.index.generate(ids, b, gen.substitute, o, viseme=G.VISEME_TABLE, distance=table)
            runs[label].append(time.thread_time() - t0)
    print(f"C++ unit selection, max_level {max_level}, {t:.1f} s utterance, {repeats} rounds: CPU ms per 10 s")
    print("| variant | median | best |")
    print("|---|---:|---:|")
    for label, v in runs.items():
        print(f"| {label} | {1e4 * np.median(v) / t:.3f} | {1e4 * np.min(v) / t:.3f} |")


def report(args, variants, rows, secs, speech_s, done, slot) -> None:
    """The table (stdout) and the JSON of the folds done so far."""
    n = len(next(iter(rows.values())))
    print(
        f"\nheld out by {args.by}, max_level {args.max_level}, w_model {args.w_model:g}: {n} sentences "
        f"(every {args.every}), {done} folds, {speech_s:.0f} s of speech"
    )
    keys = [k for k in ("pc1", "lip", "word_pc1", "word_lip") if slot is not None or not k.startswith("word")]
    print(
        "| variant | " + " | ".join(f"{m} {k}" for m in ("unit", "blend") for k in keys) + " | generate ms per 10 s |"
    )
    print("|---|" + "---:|" * (2 * len(keys) + 1))
    first = variants[0][0]
    summary = {}
    for vlabel, fields, _ in variants:
        r = rows[vlabel]
        vals = {
            f"{m}_{k}": float(np.nanmean([x[m].get(k, np.nan) for x in r])) for m in ("unit", "blend") for k in keys
        }
        d = np.array([x["unit"]["pc1"] - y["unit"]["pc1"] for x, y in zip(r, rows[first])])
        vals["unit_pc1_gain_share"] = float(np.mean(d[np.isfinite(d)] > 0))
        vals["ms_per_10s"] = 1e4 * secs[vlabel] / speech_s
        summary[vlabel] = {"fields": fields, **vals}
        cells = " | ".join(f"{vals[f'{m}_{k}']:.3f}" for m in ("unit", "blend") for k in keys)
        print(f"| {vlabel} | {cells} | {vals['ms_per_10s']:.2f} |", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"args": vars(args), "summary": summary, "rows": rows}, f, indent=1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("variants", nargs="+")
    ap.add_argument("--by", default="sentence")
    ap.add_argument("--max-level", type=int, default=3)
    ap.add_argument("--w-model", type=float, default=0.0)
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--fold-every", type=int, default=1, help="run every Nth fold only (a subset)")
    ap.add_argument("--json")
    ap.add_argument("--time", action="store_true", help="only time the variants' C++ unit selection")
    args = ap.parse_args(argv)
    db = MotionDatabase.load(None)
    variants = [parse_variant(v) for v in args.variants]
    if args.time:
        return time_variants(db, variants, args.max_level)
    words = grid_words(CORPUS, db.sentence_ids) if args.by != "sentence" else None
    folds = heldout_folds(db, args.by, words)[:: args.fold_every]
    slot = GRID_SLOTS.index(args.by) if args.by in GRID_SLOTS else None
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
                row: dict = {"id": sid, "fold": label}
                for name, motion in (("unit", unit), ("blend", m)):
                    row[name] = measure_motion(db, motion, rec, rec_lip, span)
                    if slot is not None and sid in words:  # the held-out word's own frames
                        a, b, _ = words[sid][slot]
                        frames = slice(int(np.ceil(a * fps - 1e-6)), int(np.floor(b * fps + 1e-6)) + 1)
                        w = measure_motion(db, motion, rec, rec_lip, frames)
                        row[name].update(word_pc1=w["pc1"], word_lip=w["lip"])
                rows[vlabel].append(row)
        print(f"fold {fi + 1}/{len(folds)} {label}: {time.perf_counter() - t_start:.0f} s", file=sys.stderr, flush=True)
        report(args, variants, rows, secs, speech_s, fi + 1, slot)


if __name__ == "__main__":
    main()
