"""Unit selection, the sliding-window model and their blends on held-out GRID sentences.

    .venv/bin/python docs/learned/evaluate_learned.py [--protocols standard,letter,digit]
        [--input-half 0.2] [--lam 1e-3] [--out OUT.json]

Protocols (the shortcut of docs/free_text/: the shipped database, each fold's sentences left out
of the unit-selection index, `Generator(db, exclude=fold)`, and of the model's training, its
statistics subtracted): "standard", the 10 folds of evaluate.folds_of; "letter" and "digit",
one fold per GRID letter (25) or digit (10) holding out every sentence with that word. Every
held-out sentence is synthesised from its recorded phone timing and compared with its recorded
motion at 25 fps: speech-only PC1 R and lip-aperture R, and over the held-out word's frames.
The PCA of the database saw every sentence (the motion of the held-out ones did not).
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from thinkhead_native import coverage
from thinkhead_native.evaluate import distances, folds_of
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator, parse_timing

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "free_text"))
from context_and_r import compare, recorded_timing  # noqa: E402
from unseen_words import SLOTS, grid_words  # noqa: E402

#: The model's windows, the shipped model's (sw.CHOSEN_CONFIG: 50 Hz, output +-5 frames), and the
#: ridge lambda, chosen on the validation split (choose_window.py). The first shipped model and the
#: ridge table of docs/learned.md: --frame-rate 100 --output-half 10.
CONFIG = sw.CHOSEN_CONFIG
LAMBDA = 1e-4
#: The MLP's size and training, the shipped model's (sw.CHOSEN_TRAINING), on every MLP_EVERY-th
#: model frame; the first shipped model: --every 2 --mlp '{"identity_dropout": 0, "zero_constant":
#: false}' with the 100 Hz windows above.
MLP = {k: sw.CHOSEN_TRAINING[k] for k in ("hidden", "epochs", "identity_dropout")}
MLP_EVERY = sw.CHOSEN_EVERY
#: Fixed mixes: the model's weight everywhere.
FIXED = (0.25, 0.4, 0.5, 0.6, 0.75)
#: Per-level blends: the model's weight for a phone served by a triphone, diphone, monophone or
#: viseme stand-in (Motion.coverage), smoothed over 60 ms.
LEVEL_BLENDS = {
    f"lv_{int(100 * t)}_{int(100 * d)}_{int(100 * m)}_{int(100 * v)}": (t, d, m, v)
    for t in (0.0, 0.25, 0.5)
    for d in (0.25, 0.5, 0.75)
    for m in (0.5, 0.75, 1.0)
    for v in (0.75, 1.0)
    if t <= d <= m <= v
}
#: Context blends: triphone and diphone phones at fixed weights; a monophone or stand-in's weight
#: base + slope x (1 - its share of matched sides, coverage.phone_reports), at most 1.
CONTEXT_BLENDS = {
    f"ctx_{int(100 * t)}_{int(100 * d)}_{int(100 * b)}_{int(100 * s)}": (t, d, b, s)
    for t in (0.25,)
    for d in (0.25, 0.5)
    for b in (0.4, 0.5)
    for s in (0.3, 0.6)
}
#: The blend recommended as the default, with the MLP (chosen on the letter folds: the simplest within
#: 0.002 of the best mean of speech PC1 R and lip R; checked on the others; docs/learned.md).
RECOMMENDED = "mix_60"


def protocol_groups(db, name, words):
    if name == "standard":
        return folds_of(list(db.sentence_ids), 10), None
    j = SLOTS.index(name)
    vocab = sorted({ws[j][2] for ws in words.values()})
    return [[sid for sid, ws in words.items() if ws[j][2] == w] for w in vocab], j


def blend_by_name(name, m, us, ml, levels, sides):
    """The blend `name` ("mix_50" for FIXED, a key of LEVEL_BLENDS or CONTEXT_BLENDS) of one sentence."""
    if name.startswith("mix_"):
        return sw.blend(us, ml, int(name[4:]) / 100)
    if name in LEVEL_BLENDS:
        ws = LEVEL_BLENDS[name]
        per = np.array([ws[sw.BLEND_LEVELS.index(lv)] for lv in levels])
    else:
        wt, wd, base, slope = CONTEXT_BLENDS[name]
        per = np.array(
            [
                wt if lv == "triphone" else wd if lv == "diphone" else min(1.0, base + slope * (1 - s))
                for lv, s in zip(levels, sides)
            ]
        )
    return sw.blend(us, ml, sw.phone_weight_curve(m.bounds, per))


def recommended_blend(m, us, ml, db, name=RECOMMENDED):
    levels = [c.level.split("-")[0] for c in m.coverage]
    sides = [(r.left + r.right) / 2 for r in coverage.phone_reports(m, db)] if name in CONTEXT_BLENDS else None
    return blend_by_name(name, m, us, ml, levels, sides)


def variants(m, us, ml, db, quick=False):
    """name -> blended (F, K) PCs for one sentence (quick: the fixed mixes only)."""
    out = {"unit": us, "model": ml}
    for w in FIXED:
        out[f"mix_{int(100 * w)}"] = sw.blend(us, ml, w)
    if quick:
        return out
    levels = [c.level.split("-")[0] for c in m.coverage]
    sides = [(r.left + r.right) / 2 for r in coverage.phone_reports(m, db)]
    for name in (*LEVEL_BLENDS, *CONTEXT_BLENDS):
        out[name] = blend_by_name(name, m, us, ml, levels, sides)
    return out


def run_protocol(
    db,
    name,
    words,
    config,
    lam,
    progress=True,
    kind="ridge",
    samples=None,
    mlp=None,
    folds=None,
    quick=False,
    on_fold=None,
):
    """Every fold of protocol `name` (or those of index in `folds`): its model (kind "ridge", or
    "mlp" trained on `samples`, sw.all_samples' output, with the settings `mlp`, default MLP)
    trained without the fold, the fold's sentences synthesised. on_fold(rows so far) after each fold."""
    groups, slot = protocol_groups(db, name, words)
    mlp = MLP if mlp is None else mlp
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    t = time.time()
    if kind == "ridge":
        stats = sw.accumulate(db, groups, config)
        print(f"[{name}] statistics of {len(groups)} groups in {time.time() - t:.0f} s", file=sys.stderr, flush=True)
    else:
        X, Y, owner = samples if samples is not None else sw.all_samples(db, config, every=MLP_EVERY)
    fps = float(db.source_rate)
    rows = []
    for g, held in enumerate(groups):
        if folds is not None and g not in folds:
            continue
        if kind == "ridge":
            model = stats.fit([g], lam)
        else:
            keep = ~np.isin(owner, [where[sid] for sid in held])
            model = sw.train_mlp(
                X[keep],
                Y[keep],
                config,
                db.n_pcs,
                **mlp,
                sentence_ids=[db.sentence_ids[i] for i in np.unique(owner[keep])],
            )
        assert not (model.trained_on & set(held)), "a fold's model saw its held-out sentences"
        gen = Generator(db, exclude=held)
        for sid in held:
            s = where[sid]
            timing = recorded_timing(db, s)
            rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
            rec_lip = distances(db.points(rec), db.point_ids)["lip_aperture"]
            m = gen.generate(timing)
            # The C++ inference (the numpy twin's result to 1e-4, 30 times faster) where it applies.
            ml = (
                model.native().blend(*parse_timing(timing), 300.0)
                if kind == "mlp" and config.soft
                else model.predict(timing)
            )
            row = {"id": sid, "fold": g}
            frames = None
            if slot is not None:
                a, b, w = words[sid][slot]
                row["word"] = w
                frames = slice(int(np.ceil(a * fps)), int(np.floor(b * fps)) + 1)
            for k, pcs in variants(m, m.pcs300, ml, db, quick).items():
                mk = type(m)(**{**m.__dict__, "pcs300": pcs})
                r = {}
                r["pc1"], r["lip"] = compare(db, mk, timing, rec, rec_lip)
                if frames is not None:
                    r["pc1_w"], r["lip_w"] = compare(db, mk, timing, rec, rec_lip, frames)
                row[k] = r
            rows.append(row)
        if progress:
            print(f"[{name}] fold {g + 1}/{len(groups)}", file=sys.stderr, flush=True)
        if on_fold:
            on_fold(rows)
    return rows


def table(results, names=None):
    names = names or [k for k in results[next(iter(results))][0] if k not in ("id", "fold", "word")]
    heads = []
    for p in results:
        heads += [f"{p} PC1", f"{p} lip"] + ([f"{p} word PC1", f"{p} word lip"] if p != "standard" else [])
    lines = ["| synthesis | " + " | ".join(heads) + " |", "|---|" + "---:|" * len(heads)]
    for n in names:
        cells = []
        for p, rows in results.items():
            keys = ("pc1", "lip") + (("pc1_w", "lip_w") if p != "standard" else ())
            cells += [f"{np.nanmean([r[n][k] for r in rows]):.3f}" for k in keys]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def paired(results, name, base="unit"):
    out = []
    for p, rows in results.items():
        for k in ("pc1", "lip") + (("pc1_w", "lip_w") if p != "standard" else ()):
            d = np.array([r[name][k] - r[base][k] for r in rows], float)
            d = d[np.isfinite(d)]
            out.append(f"{p} {k} {d.mean():+.3f} +- {d.std() / np.sqrt(len(d)):.3f} ({np.mean(d > 0):.0%})")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--protocols", default="standard,letter,digit")
    ap.add_argument("--input-half", type=float, default=CONFIG.input_half_s)
    ap.add_argument("--input-step", type=float, default=CONFIG.input_step_s)
    ap.add_argument("--output-half", type=int, default=CONFIG.output_half)
    ap.add_argument("--sampled", action="store_true", help="sampled, not bin-averaged, input features")
    ap.add_argument("--lam", type=float, default=LAMBDA)
    ap.add_argument("--frame-rate", type=float, default=CONFIG.frame_rate, help="model frames per second")
    ap.add_argument("--every", type=int, default=MLP_EVERY, help="MLP: train on every N-th model frame")
    ap.add_argument("--mlp", default="{}", help="MLP: training settings over MLP, as JSON")
    ap.add_argument("--folds", default=None, help="comma-separated fold indices only (exploration)")
    ap.add_argument("--quick", action="store_true", help="the fixed mixes only, no level or context blends")
    ap.add_argument("--model", choices=("ridge", "mlp"), default="ridge")
    ap.add_argument("--out", default=None)
    ap.add_argument("--tables", nargs="+", metavar="JSON", help="print the table of earlier --out files (merged)")
    ap.add_argument("--rows", default=None, help="with --tables: comma-separated synthesis names to print")
    a = ap.parse_args(argv)
    if a.tables:
        results = {}
        for f in a.tables:
            # Files of the same protocol (a run split by --folds) add their rows.
            for p, rows in json.loads(Path(f).read_text()).items():
                results.setdefault(p, []).extend(rows)
        print(table(results, a.rows.split(",") if a.rows else None))
        if a.rows:
            print("\npaired over sentences, against unit selection: mean difference +- standard error (share better)")
            for name in a.rows.split(","):
                print(f"{name}: " + "; ".join(paired(results, name)))
        return
    db = MotionDatabase.load()
    words = grid_words(db)
    config = sw.WindowConfig(a.input_half, a.input_step, a.output_half, a.frame_rate, soft=not a.sampled)
    samples = sw.all_samples(db, config, every=a.every) if a.model == "mlp" else None
    mlp = {**MLP, **json.loads(a.mlp)}
    folds = {int(f) for f in a.folds.split(",")} if a.folds else None
    results: dict = {}

    def save(p, rows):
        # After every fold, so that a run stopped early keeps the folds it finished.
        results[p] = rows
        if a.out:
            tmp = Path(a.out + ".tmp")
            tmp.write_text(json.dumps(results))
            tmp.replace(a.out)

    for p in a.protocols.split(","):
        rows = run_protocol(
            db,
            p,
            words,
            config,
            a.lam,
            kind=a.model,
            samples=samples,
            mlp=mlp,
            folds=folds,
            quick=a.quick,
            on_fold=lambda rows, p=p: save(p, rows),
        )
        save(p, rows)
    print(
        f"model {a.model}"
        + (f" {mlp} every {a.every}" if a.model == "mlp" else "")
        + f", config {config}, lam {a.lam}\n"
    )
    print(table(results))


if __name__ == "__main__":
    main()
