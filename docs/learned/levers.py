"""Blend levers that need no retraining, and where the unseen-word folds lose, scored offline on
gate.py's per-sentence caches (docs/evaluation.md, "Levers for the unseen-word targets").

    G=/tmp/gate
    for by in digit letter sentence; do .venv/bin/python docs/learned/gate.py collect --by $by --out $G/$by.pkl; done
    .venv/bin/python docs/learned/gate.py collect --by digit \
        --coverage-matched python/thinkhead_native/data/free_text.txt --out $G/cm_digit.pkl
    CH="--choose $G/digit.pkl:0,4,8 $G/sentence.pkl:0,1"
    CK="--check $G/digit.pkl $G/letter.pkl $G/sentence.pkl $G/cm_digit.pkl"
    .venv/bin/python docs/learned/levers.py $CH $CK --what shift,smooth,pcw,band,gate,viseme
    .venv/bin/python docs/learned/levers.py $CH --check $G/digit.pkl $G/letter.pkl $G/sentence.pkl --what slots
    # a second unit selection mixed in (collect --options '{"max_level": 2}' into B_d.pkl, B_s.pkl):
    .venv/bin/python docs/learned/levers.py --choose $G/digit.pkl:0,4,8 $G/sentence.pkl:0,1 \
        --what mix --alt $G/B_d.pkl $G/B_s.pkl
    # models of other trainings averaged with the shipped one's (collect --training '{"seed": 1}'):
    .venv/bin/python docs/learned/levers.py --choose $G/digit.pkl:0,4,8 --what ensemble --alt $G/digit048_s1.pkl
    # another training's blend and model alone, paired against the shipped training's:
    .venv/bin/python docs/learned/levers.py --choose $G/digit.pkl:0,4,8 --what variant --alt $G/h512_d048.pkl

Each cached sentence has unit selection's output `unit` and the model's `full` (weight 1, the
silence ramp applied) on the 300 Hz grid; the default output is unit + w(t) (full - unit) with
w(t) the coverage gate's curve (w_model 0.6, model_gate 0.5). A lever changes that
composition: a time shift (lead) of the model's prediction or of unit selection's, per-PC
weight factors, a moving average of the blend, a split into a low band and a high band with
their own weights, the gate's two weights, a factor per viseme class. Scored as `evaluate`
scores (measure_motion: speech-only PC1 R and lip-aperture R at 25 fps; the defaults equal
`evaluate --folds-by`'s means to 4 decimals). The objective, as in gate.py, is the mean over
the --choose sets of (PC1 R + lip R) / 2; searched parameters are chosen on it alone, the
--check sets are only printed.
"""

import argparse
import dataclasses
import pickle
from pathlib import Path

import numpy as np

from thinkhead_native import phones
from thinkhead_native.evaluate.heldout import GRID_SLOTS, grid_words, lip_aperture, measure_motion
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase

VISEME = np.array(phones.VISEME_CLASS_IDS)


def shift(x, d):
    """x(t + d frames) (a lead for d > 0), the edges held."""
    if d == 0:
        return x
    return x[np.clip(np.arange(len(x)) + d, 0, len(x) - 1)]


def gate_weight(r, w_model=0.6, gate=0.5, factor=None):
    """(F,) the coverage gate's weight curve of a cached sentence (the generator's), its
    per-phone weights times factor[viseme class] when given."""
    pw = sw.gate_phone_weights(r["level_code"], r["stand_in"], w_model, gate)
    if factor is not None:
        pw = np.clip(pw * factor[VISEME[r["ids"]]], 0, 1)
    return sw.phone_gate_curve(r["bounds"], pw, sw.output_grid(r["bounds"]))


def name_of(spec):
    path, _, which = spec.partition(":")
    return Path(path).stem + (":" + which if which else "")


def load(db, spec):
    """PATH[:I,J,...]: a gate.py cache, or only its folds I, J, ... (in their order)."""
    path, _, which = spec.partition(":")
    with open(path, "rb") as f:
        rows = pickle.load(f)
    if which:
        labels = list(dict.fromkeys(r["fold"] for r in rows))
        keep = {labels[int(i)] for i in which.split(",")}
        rows = [r for r in rows if r["fold"] in keep]
    for r in rows:
        r["rec_lip"] = lip_aperture(db, r["rec"])
        r["motion"]._points_fn = db.points
        r["w"] = gate_weight(r)
    return name_of(spec), rows


def score(db, rows, compose, word=False):
    """(S, 2) speech PC1 R and lip R per sentence (or over the held-out word's own frames);
    compose(r) -> (F, 12) PCs at 300 Hz."""
    out = []
    for r in rows:
        span = r["word"] if word else r["speech"]
        if span is None:
            continue
        m = dataclasses.replace(r["motion"], pcs300=np.asarray(compose(r), np.float32))
        x = measure_motion(db, m, r["rec"], r["rec_lip"], slice(*span))
        out.append((x["pc1"], x["lip"]))
    return np.array(out)


def lever(d_model=0, d_unit=0, pc_w=None, smooth=0):
    """Shifts in 300 Hz frames, per-PC factors (12,) on the gate's weight (clipped to 0..1), a
    centred moving average of `smooth` frames of the blend."""

    def compose(r):
        unit, full = shift(r["unit"], d_unit), shift(r["full"], d_model)
        w = r["w"][:, None] * (np.ones(unit.shape[1]) if pc_w is None else np.asarray(pc_w))[None, :]
        out = unit + np.clip(w, 0, 1) * (full - unit)
        if smooth > 1:
            k = np.ones(smooth) / smooth
            pad = np.pad(out, ((smooth // 2, smooth // 2), (0, 0)), mode="edge")
            out = np.stack([np.convolve(pad[:, j], k, mode="valid") for j in range(out.shape[1])], 1)
        return out

    return compose


def band(sigma, f_low, f_high):
    """The blend's low band (a Gaussian of sigma 300 Hz frames) at the gate's weight times f_low,
    the rest at times f_high."""
    from scipy.ndimage import gaussian_filter1d

    def compose(r):
        w = r["w"][:, None]
        a = r["unit"] + np.clip(w * f_low, 0, 1) * (r["full"] - r["unit"])
        b = r["unit"] + np.clip(w * f_high, 0, 1) * (r["full"] - r["unit"])
        low = lambda x: gaussian_filter1d(x, sigma, axis=0, mode="nearest")  # noqa: E731
        return low(a) + b - low(b)

    return compose


def gate(w_model, model_gate, factor=None):
    def compose(r):
        w = gate_weight(r, w_model, model_gate, factor)[:, None]
        return r["unit"] + w * (r["full"] - r["unit"])

    return compose


def paired(db, rows, a, b, word=False):
    x = score(db, rows, b, word) - score(db, rows, a, word)
    x = x[np.isfinite(x).all(1)]
    se = x.std(0, ddof=1) / np.sqrt(len(x))
    return (
        f"{x[:, 0].mean():+.4f} +- {se[0]:.4f} ({100 * np.mean(x[:, 0] > 0):.0f}%) / "
        f"{x[:, 1].mean():+.4f} +- {se[1]:.4f} ({100 * np.mean(x[:, 1] > 0):.0f}%)"
    )


def slots(db, name, rows, corpus):
    """Where (1 - R) is lost: per frame (z_syn - z_rec)^2 / 2 over the speech (its mean over a
    sentence is 1 - R), summed per GRID word slot and per serving level, over all the speech
    frames of the protocol (pooled)."""
    words = grid_words(corpus, db.sentence_ids)
    names = {1: "triphone", 3: "diphone", 5: "monophone"}
    total = sum(r["speech"][1] - r["speech"][0] for r in rows)
    for lab, comp in (("unit", lambda r: r["unit"]), ("model", lambda r: r["full"]), ("blend", lever())):
        by_slot, by_level, n_slot, n_level = {}, {}, {}, {}
        for r in rows:
            n = len(r["rec"])
            idx = np.clip(np.round(np.arange(n) * 300.0 / float(db.source_rate)).astype(int), 0, len(r["unit"]) - 1)
            a, b = r["speech"]
            x, y = comp(r)[idx, 0], r["rec"][:, 0]

            def z(v, a=a, b=b):
                return (v - v[a:b].mean()) / (v[a:b].std() + 1e-12)

            e = (z(x) - z(y)) ** 2 / 2
            t = np.arange(n) / float(db.source_rate)
            level = r["level_code"][np.clip(np.searchsorted(r["bounds"], t, side="right") - 1, 0, len(r["ids"]) - 1)]
            inside = np.zeros(n, bool)
            inside[a:b] = True
            for code, lv in names.items():
                sel = inside & (level == code)
                by_level[lv] = by_level.get(lv, 0.0) + e[sel].sum()
                n_level[lv] = n_level.get(lv, 0) + sel.sum()
            for si, slot in enumerate(GRID_SLOTS):
                wa, wb, _ = words[r["id"]][si]
                fr = np.arange(int(np.ceil(wa * db.source_rate)), int(np.floor(wb * db.source_rate)) + 1)
                fr = fr[(fr >= a) & (fr < b)]
                by_slot[slot] = by_slot.get(slot, 0.0) + e[fr].sum()
                n_slot[slot] = n_slot.get(slot, 0) + len(fr)
        cells = [f"{s} {by_slot[s] / total:.4f} ({n_slot[s] / total:.2f})" for s in GRID_SLOTS]
        cells += [f"{lv} {by_level[lv] / total:.4f} ({n_level[lv] / total:.2f})" for lv in names.values()]
        print(f"{name} {lab}: 1 - R {sum(by_slot.values()) / total:.4f} = " + ", ".join(cells), flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--choose", nargs="+", required=True)
    ap.add_argument("--check", nargs="*", default=[])
    ap.add_argument(
        "--what",
        default="shift,smooth,pcw,band,gate,viseme",
        help="also: default (alone), slots, mix, ensemble, variant",
    )
    ap.add_argument("--alt", nargs="*", default=[], help="mix/ensemble: caches of the same sentences, one per --choose")
    ap.add_argument("--corpus", default="/work/shared/corpus/grid-s1")
    args = ap.parse_args()
    db = MotionDatabase.load()
    sets = dict(load(db, s) for s in dict.fromkeys(args.choose + args.check))
    choose = [name_of(s) for s in args.choose]
    what = args.what.split(",")

    def means(comp, names):
        return [np.nanmean(score(db, sets[k], comp), 0) for k in names]

    def objective(comp):
        return float(np.mean(means(comp, choose)))

    def show(label, comp, against=None):
        cells = []
        for k, m in zip(sets, means(comp, list(sets))):
            cells.append(f"{k} {m[0]:.4f}/{m[1]:.4f}")
            if against is not None:
                cells.append(f"[paired {paired(db, sets[k], against, comp)}]")
        print(f"{label:30s} obj {objective(comp):.5f}  " + "  ".join(cells), flush=True)

    if any(w in what for w in ("default", "shift", "smooth", "pcw", "band", "gate", "viseme")):
        show("default", lever())
    if "shift" in what:
        for d in (-9, -6, -3, 3, 6, 9):
            show(f"model lead {d * 10 / 3:+.0f} ms", lever(d_model=d))
        for d in (-9, -6, -3, 3, 6, 9):
            show(f"unit lead {d * 10 / 3:+.0f} ms", lever(d_unit=d))
    if "smooth" in what:
        for n in (5, 9, 15, 21, 31):
            show(f"moving average {n / 0.3:.0f} ms", lever(smooth=n))
    if "pcw" in what:  # coordinate search over factors of PC1..PC6 and PC7-12 together
        f, best = np.ones(12), objective(lever())
        for _sweep in range(2):
            for g in ([0], [1], [2], [3], [4], [5], list(range(6, 12))):
                for v in (0.5, 0.7, 0.85, 1.15, 1.3, 1.6):
                    t = f.copy()
                    t[g] = v
                    o = objective(lever(pc_w=t))
                    if o > best + 1e-5:
                        best, f = o, t
        show(f"per-PC factors {np.round(f, 2).tolist()}", lever(pc_w=f), against=lever())
    if "band" in what:
        for sigma in (6, 12, 24):
            for fl, fh in ((1.2, 0.8), (0.8, 1.2), (1.0, 0.5), (1.0, 1.5)):
                show(f"band {sigma / 0.3:.0f} ms low x{fl} high x{fh}", band(sigma, fl, fh))
    if "gate" in what:
        for wm in (0.5, 0.6, 0.7):
            for g in (0.0, 0.25, 0.5):
                show(f"w_model {wm} model_gate {g}", gate(wm, g), against=None if (wm, g) == (0.6, 0.5) else lever())
    if "viseme" in what:  # a factor per viseme class on the gate's per-phone weights
        f, best = np.ones(VISEME.max() + 1), objective(lever())
        for _sweep in range(2):
            for c in range(1, len(f)):
                for v in (0.5, 0.75, 1.25, 1.5):
                    t = f.copy()
                    t[c] = v
                    o = objective(gate(0.6, 0.5, t))
                    if o > best + 1e-5:
                        best, f = o, t
        show(f"viseme factors {f[1:].tolist()}", gate(0.6, 0.5, f), against=lever())
    if "slots" in what:
        for k, rows in sets.items():
            slots(db, k, rows, args.corpus)
    if "variant" in what:  # another training's cache of the same sentences, paired against this one
        for k, alt in zip(choose, args.alt):
            rows = sets[k]
            other = {r["id"]: r for r in load(db, alt)[1]}
            for lab, comp in (("blend", lever()), ("model alone", lambda r: r["full"])):
                a, b = score(db, rows, comp), score(db, [other[r["id"]] for r in rows], comp)
                x = b - a
                se = np.nanstd(x, 0, ddof=1) / np.sqrt(len(x))
                print(
                    f"{k} -> {name_of(alt)}, {lab}: {np.nanmean(a, 0).round(4)} -> {np.nanmean(b, 0).round(4)}, "
                    f"paired {np.nanmean(x[:, 0]):+.4f} +- {se[0]:.4f} / {np.nanmean(x[:, 1]):+.4f} +- {se[1]:.4f}",
                    flush=True,
                )
    if "mix" in what or "ensemble" in what:
        for k, alt in zip(choose, args.alt):
            rows = sets[k]
            other = {r["id"]: r for r in load(db, alt)[1]}
            for r in rows:
                r["alt_unit"], r["alt_full"] = other[r["id"]]["unit"], other[r["id"]]["full"]
            if "mix" in what:  # a second unit selection averaged into the first before the blend
                print(f"{k}: other unit selection alone {np.nanmean(score(db, rows, lambda r: r['alt_unit']), 0)}")
                for a in (0.25, 0.5):

                    def mixed(r, a=a):
                        u = (1 - a) * r["unit"] + a * r["alt_unit"]
                        return u + r["w"][:, None] * (r["full"] - u)

                    print(f"  share {a}: {np.nanmean(score(db, rows, mixed), 0)}", flush=True)
            else:  # the two models' mean (an ensemble) in the blend

                def ens(r):
                    m = (r["full"] + r["alt_full"]) / 2
                    return r["unit"] + r["w"][:, None] * (m - r["unit"])

                def ens_alone(r):
                    return (r["full"] + r["alt_full"]) / 2

                print(
                    f"{k}: blend {np.nanmean(score(db, rows, lever()), 0)} -> ensemble "
                    f"{np.nanmean(score(db, rows, ens), 0)}, paired {paired(db, rows, lever(), ens)}; model alone "
                    f"{np.nanmean(score(db, rows, lambda r: r['full']), 0)} -> "
                    f"{np.nanmean(score(db, rows, ens_alone), 0)}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
