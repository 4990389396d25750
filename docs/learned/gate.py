"""The coverage gate of the learned model's blend weight, searched offline.

    # 1. per held-out sentence, once: unit selection's output, the model's, the per-phone
    #    coverage (level, context match) and the recording (fold models from the cache)
    .venv/bin/python docs/learned/gate.py collect --by digit --out /tmp/gate/digit.pkl
    .venv/bin/python docs/learned/gate.py collect --by digit --coverage-matched \
        python/thinkhead_native/data/free_text.txt --out /tmp/gate/cm_digit.pkl
    # 2. blends from the cache (no synthesis): constant weights, and gate tables
    .venv/bin/python docs/learned/gate.py search --choose /tmp/gate/sentence.pkl ... \
        --check /tmp/gate/letter.pkl ...
    # 3. two `evaluate --json` runs of one protocol, paired per sentence (B minus A)
    .venv/bin/python docs/learned/gate.py paired digit_const.json digit.json

Within the speech the generator's output is (1 - w(t)) unit + w(t) model, outside it the weight
ramps to 0 (sliding_window.SILENCE_RAMP_S); with the model's output `full` (weight 1, the
ramp applied) the blend at any per-frame weight curve w(t) is unit + w(t) (full - unit), so
every table is measured without synthesising again. w(t): the per-phone weights of the table
(sliding_window.gate_phone_weights) crossfaded over phone boundaries
(sliding_window.phone_weight_curve, the numpy twin of the C++ blend's weight).
"""

import argparse
import dataclasses
import json
import pickle
import sys
import time
from pathlib import Path

import numpy as np

from thinkhead_native import phones
from thinkhead_native.coverage import phone_reports
from thinkhead_native.evaluate.covmatch import draw, stand_ins, text_records
from thinkhead_native.evaluate.heldout import (
    GRID_SLOTS,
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
from thinkhead_native.motion.generator import Generator, GeneratorOptions

MATCH_CODE = {"both": 0, "one": 1, "none": 2}
LEVEL_CODE = {"triphone": 0, "diphone": 1, "monophone": 2, "viseme": 3}


def collect(args):
    db = MotionDatabase.load()
    words = grid_words(args.corpus, db.sentence_ids) if args.by != "sentence" else None
    folds = heldout_folds(db, args.by, words)
    if args.folds:
        folds = [folds[int(i)] for i in args.folds.split(",")]
    slot = GRID_SLOTS.index(args.by) if args.by in GRID_SLOTS else None
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    fps = float(db.source_rate)
    samples = LazySamples(db)
    text = text_records(args.coverage_matched, db) if args.coverage_matched else None
    rng = np.random.default_rng(args.seed)
    rows = []
    for label, held in folds:
        t0 = time.time()
        training = json.loads(args.training) if args.training else None
        model = fold_model(db, held, samples, training, cache=True, log=lambda x: print(x, file=sys.stderr))
        options = GeneratorOptions().replace(**json.loads(args.options)) if args.options else None
        gen = Generator(db, options, exclude=held, model=None)
        candidates = stand_ins(gen.present) if text else None
        for sid in held:
            s = where[sid]
            timing = recorded_timing(db, s)
            ids = np.array([phones.PHONE_ID[p] for p, _, _ in timing], np.uint8)
            bounds = np.array([timing[0][1]] + [e for _, _, e in timing], np.float64)
            kw = {}
            if text:  # run_covmatch's draws, in its order
                d = draw(ids, text["records"], rng, candidates)
                kw = {"restriction": d.restriction, "query_ids": d.query_ids}
            m = gen.generate_arrays(ids, bounds, **kw)
            unit = m.pcs300
            full = unit.copy()
            model.native().blend(ids, bounds, float(db.rate), 1.0, out=full, silence_ramp=sw.SILENCE_RAMP_S)
            reps = phone_reports(m, db)
            rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
            word = None
            if slot is not None and words and sid in words:
                a, b, _ = words[sid][slot]
                word = (int(np.ceil(a * fps - 1e-6)), int(np.floor(b * fps + 1e-6)) + 1)
            sp = speech_span(timing, len(rec), fps)
            rows.append(
                {
                    "id": sid,
                    "fold": label,
                    "ids": ids,
                    "bounds": bounds,
                    "unit": unit,
                    "full": full,
                    "motion": dataclasses.replace(m, raw={}, _points_fn=None, _coverage=None),
                    "level_code": np.asarray(m.raw["phone_level"], np.uint8),
                    "stand_in": np.array([q != p for q, p in zip(m.query_phones, m.phones)]),
                    "level": np.array([LEVEL_CODE[r.level] for r in reps], np.uint8),
                    "match": np.array([MATCH_CODE[r.match] for r in reps], np.uint8),
                    "left": np.array([r.left for r in reps]),
                    "right": np.array([r.right for r in reps]),
                    "candidates": np.array([r.candidates for r in reps]),
                    "speech": (sp.start, sp.stop),
                    "word": word,
                    "rec": rec,
                    "s": s,
                }
            )
        print(f"fold {label}: {len(held)} sentences, {time.time() - t0:.0f} s", file=sys.stderr)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "wb") as f:
        pickle.dump(rows, f)


# -- search --------------------------------------------------------------------------------------


class Scorer:
    """The metrics of blends of one cached protocol (measure_motion, as `evaluate` computes them)."""

    def __init__(self, db, rows):
        self.db, self.rows = db, rows
        for r in rows:
            r["rec_lip"] = lip_aperture(db, r["rec"])
            r["motion"]._points_fn = db.points

    def score(self, weight_of, word: bool = False) -> np.ndarray:
        """(S, 2) speech PC1 R and lip R (or the word's own frames) per sentence; weight_of(row) ->
        a number or an (F,) curve."""
        out = []
        for r in self.rows:
            w = weight_of(r)
            w = np.asarray(w, np.float32)
            pcs = r["unit"] + (w[:, None] if w.ndim else w) * (r["full"] - r["unit"])
            m = dataclasses.replace(r["motion"], pcs300=pcs.astype(np.float32))
            span = r["word"] if word else r["speech"]
            if span is None:
                continue
            x = measure_motion(self.db, m, r["rec"], r["rec_lip"], slice(*span))
            out.append((x["pc1"], x["lip"]))
        return np.array(out)


def table_weight(table, crossfade):
    """weight_of for a (4 levels x 3 matches) table."""

    def weight_of(r):
        pw = table[r["level"], r["match"]]
        return sw.phone_gate_curve(r["bounds"], pw, sw.output_grid(r["bounds"]), crossfade)

    return weight_of


def mean2(x):
    return np.nanmean(x, 0)


def load_set(db, spec):
    """PATH[:I,J,...]: a cached protocol, or only its folds I, J, ... (in their order); the name is
    the file's stem (and the folds)."""
    path, _, which = spec.partition(":")
    with open(path, "rb") as f:
        rows = pickle.load(f)
    name = Path(path).stem
    if which:
        labels = list(dict.fromkeys(r["fold"] for r in rows))
        keep = {labels[int(i)] for i in which.split(",")}
        rows = [r for r in rows if r["fold"] in keep]
        name += ":" + which
    return name, Scorer(db, rows)


def search(args):
    db = MotionDatabase.load()
    choose = dict(load_set(db, s) for s in args.choose)
    check = dict(load_set(db, s) for s in args.check)
    allsets = {**choose, **check}
    cf = args.crossfade

    def objective(table):
        # the mean over the choice sets of (PC1 + lip) / 2, each set counted once
        return float(np.mean([mean2(sc.score(table_weight(table, cf))).mean() for sc in choose.values()]))

    def show(name, weight_of):
        cells = []
        for k, sc in allsets.items():
            m = mean2(sc.score(weight_of))
            cells.append(f"{k} {m[0]:.4f}/{m[1]:.4f}")
            if args.word and sc.rows[0]["word"] is not None:
                m = mean2(sc.score(weight_of, word=True))
                cells.append(f"(word {m[0]:.3f}/{m[1]:.3f})")
        print(f"{name:24s} " + "  ".join(cells), flush=True)

    for w in (0.5, 0.6, 0.7):
        show(f"constant {w}", lambda r, w=w: w)
    for t in args.table or []:
        tab = np.array([float(x) for x in t.split(",")]).reshape(4, -1) * np.ones((1, 3))
        show(f"table {t}", table_weight(tab, cf))
    if args.sweeps == 0:
        return
    # The cells searched: level only (one weight per level, every match) or level x match.
    if args.by_match:
        cells = [(lv, (mt,)) for lv in range(4) for mt in range(3)]
    else:
        cells = [(lv, (0, 1, 2)) for lv in range(4)]
    table = np.full((4, 3), 0.6)
    best = objective(table)
    print(f"start {best:.5f}", flush=True)
    grid = np.round(np.arange(0.0, 1.001, 0.1), 2)
    for sweep in range(args.sweeps):
        changed = False
        for lv, mts in cells:
            for v in grid:
                t = table.copy()
                t[lv, list(mts)] = v
                o = objective(t)
                if o > best + 1e-5:
                    best, table, changed = o, t, True
            print(f"sweep {sweep} cell {lv},{mts}: {table[lv, mts[0]]:.1f} -> {best:.5f}", flush=True)
        if not changed:
            break
    print("table (rows triphone diphone monophone viseme; columns both one none):")
    print(np.array2string(table, precision=2))
    show("gate (chosen)", table_weight(table, cf))


def paired(args):
    """Mean difference +- standard error and share better, B minus A, of two `evaluate --json`
    files of one protocol (the blend's metrics; coverage-matched: the restricted run's)."""
    import json

    a, b = (json.load(open(p)) for p in (args.a, args.b))

    def metrics(d):
        out = {}
        for r in d["sentences"]:
            m = r["restricted"]["blend"] if "restricted" in r else r["blend"]
            out[r["id"]] = m
        return out

    ma, mb = metrics(a), metrics(b)
    ids = sorted(set(ma) & set(mb))
    for k in ("pc1", "lip", "word_pc1", "word_lip"):
        x = np.array([mb[i].get(k, np.nan) - ma[i].get(k, np.nan) for i in ids], np.float64)
        x = x[np.isfinite(x)]
        if len(x):
            print(
                f"{k}: {np.mean([ma[i][k] for i in ids if np.isfinite(ma[i].get(k, np.nan))]):.4f} -> "
                f"{np.mean([mb[i][k] for i in ids if np.isfinite(mb[i].get(k, np.nan))]):.4f}, "
                f"paired {x.mean():+.4f} +- {x.std(ddof=1) / np.sqrt(len(x)):.4f} ({100 * np.mean(x > 0):.0f}% better, "
                f"{len(x)} sentences)"
            )


def main():
    ap = argparse.ArgumentParser()
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect")
    c.add_argument("--by", default="digit")
    c.add_argument("--folds", default="")
    c.add_argument("--corpus", default="/work/shared/corpus/grid-s1")
    c.add_argument("--coverage-matched")
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--options", help="JSON changes to the generator's default options (unit selection's)")
    c.add_argument("--training", help="JSON changes to sliding_window.CHOSEN_TRAINING (the fold models')")
    c.add_argument("--out", required=True)
    s = sub.add_parser("search")
    s.add_argument("--choose", nargs="+", required=True)
    s.add_argument("--check", nargs="*", default=[])
    s.add_argument("--crossfade", type=float, default=sw.GATE_CROSSFADE_S, help="s either side")
    s.add_argument("--sweeps", type=int, default=3)
    s.add_argument("--word", action="store_true", help="also the held-out word's own frames")
    s.add_argument("--by-match", action="store_true", help="a weight per level and match (else per level)")
    s.add_argument("--table", action="append", help="also show a table: 4 or 12 weights, row-major")
    p = sub.add_parser("paired")
    p.add_argument("a")
    p.add_argument("b")
    args = ap.parse_args()
    {"collect": collect, "search": search, "paired": paired}[args.cmd](args)


if __name__ == "__main__":
    main()
