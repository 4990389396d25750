"""A stacked (residual) model on top of the default blend, scored offline on gate.py's caches
(docs/evaluation.md, "Levers for the unseen-word targets", "A stacked model": no signal).

    G=/tmp/stacked   # gate.py collect --by digit|letter|sentence (and --coverage-matched) into $G
    OPENBLAS_NUM_THREADS=1 nice -n 15 .venv/bin/python docs/learned/stacked.py --pool $G/digit.pkl \
        --choose $G/digit.pkl:0,4,8 $G/sentence.pkl:0,1 \
        --check $G/digit.pkl $G/letter.pkl $G/sentence.pkl $G/cm_digit.pkl \
        --what ridge,insample --lams 0.1,1,10,100 --configs '{};{"diagonal": true, "half": 2}'

Per held-out sentence the caches hold unit selection's output (made without the sentence's
fold: for digit.pkl without its digit, so every one of the 896 sentences has an unseen-word
output) and the fold model's (weight 1). At 25 fps (the metric's rate) the stacker reads, per
frame, a window of the default blend B (w_model 0.6, the coverage gate) and of the model's
disagreement with unit selection D = model - unit, the gate weight, the serving level and
context match of the phone at the frame (and their products with D), and the phone features
over a window; it predicts the correction rec - B of the 12 PCs. Output: B + correction,
scored as `evaluate` scores (speech-only PC1 R and lip-aperture R at 25 fps; the default
blend's means equal levers.py's, and so `evaluate`'s, to 4 decimals).

Training and scoring: the stacker of a test fold (any protocol) is trained on the --pool
caches' sentences outside that fold (their unseen-word outputs), so a held-out sentence is never
in its own stacker's training set (but for --what insample, the upper bound with the test folds
in the training). Leakage of this estimate (see the docs): the pool's outputs for the training
sentences were made by databases and fold models that contained the test fold's sentences.
"""

import argparse
import dataclasses
import pickle
import sys
import time
from pathlib import Path

import numpy as np

from thinkhead_native.evaluate.heldout import lip_aperture
from thinkhead_native.evaluate.metrics import pearson
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase

FPS = 25.0
#: Inputs and targets centred per sentence before the fit: R ignores a sentence's constant, and an
#: uncentred fit spends itself on per-sentence offsets (measured worse). At run time the model is
#: applied to the raw inputs: that differs from the centred prediction by a constant per sentence.
CENTRE = True
N_LEVELS = 6  # generator.LEVELS; the stand-in is its own flag


def name_of(spec):
    path, _, which = spec.partition(":")
    return Path(path).stem + (":" + which if which else "")


@dataclasses.dataclass
class Sentence:
    id: str
    fold: str
    U: np.ndarray  # (T, 12) unit selection at 25 fps
    M: np.ndarray  # the model (weight 1)
    B: np.ndarray  # the default blend
    w: np.ndarray  # (T,) the gate's weight
    lev: np.ndarray  # (T, 8) level one-hot (6), stand-in, context-match none
    art: np.ndarray  # (T, A) phone features window
    rec: np.ndarray  # (T, 12)
    rec_lip: np.ndarray
    speech: tuple


_CACHE: dict = {}


def load(db, spec):
    """PATH[:I,J,...]: a gate.py cache, or only its folds I, J, ... (in their order)."""
    path, _, which = spec.partition(":")
    if path not in _CACHE:
        with open(path, "rb") as f:
            rows = pickle.load(f)
        _CACHE[path] = [prepare(db, r) for r in rows]
    out = _CACHE[path]
    if which:
        labels = list(dict.fromkeys(s.fold for s in out))
        keep = {labels[int(i)] for i in which.split(",")}
        out = [s for s in out if s.fold in keep]
    return name_of(spec), out


ART = sw.WindowConfig(input_half_s=0.12, input_step_s=0.04, output_half=0, soft=True, identity=False)


def prepare(db, r) -> Sentence:
    m = r["motion"]
    m._points_fn = db.points
    grid = sw.output_grid(r["bounds"])
    pw = sw.gate_phone_weights(r["level_code"], r["stand_in"], 0.6, 0.5)
    w300 = sw.phone_gate_curve(r["bounds"], pw, grid)
    blend300 = r["unit"] + w300[:, None] * (r["full"] - r["unit"])
    n = len(r["rec"])

    def at(x):
        y = dataclasses.replace(m, pcs300=np.asarray(x, np.float32)).at_fps(FPS)
        if len(y) < n:
            y = np.concatenate([y, np.repeat(y[-1:], n - len(y), 0)])
        return y[:n].astype(np.float64)

    times = np.arange(n) / FPS
    own = np.clip(np.searchsorted(r["bounds"], times, side="right") - 1, 0, len(r["ids"]) - 1)
    lev = np.zeros((n, N_LEVELS + 2))
    lev[np.arange(n), np.asarray(r["level_code"], int)[own]] = 1
    lev[:, N_LEVELS] = np.asarray(r["stand_in"], float)[own]
    lev[:, N_LEVELS + 1] = (np.asarray(r["match"]) == 2)[own]
    art = sw.features(r["ids"], r["bounds"], times, ART)
    wq = np.interp(times, grid, w300)
    return Sentence(
        r["id"],
        r["fold"],
        at(r["unit"]),
        at(r["full"]),
        at(blend300),
        wq,
        lev,
        art,
        np.asarray(r["rec"], np.float64),
        lip_aperture(db, r["rec"]),
        r["speech"],
    )


def shifted(x, offsets):
    """(T, len(offsets) * K): x at t + o (edges held)."""
    n = len(x)
    return np.concatenate([x[np.clip(np.arange(n) + o, 0, n - 1)] for o in offsets], 1)


@dataclasses.dataclass(frozen=True)
class Config:
    half: int = 3  # window +-half frames at 25 fps
    pcs: int = 12  # the PCs of B and D in the windows
    interactions: bool = True
    art: bool = True
    blend: bool = True  # the window of B (else only D = model - unit and the flags)
    diagonal: bool = False  # each PC's correction from its own PC's windows only (a ridge per PC)


def design(s: Sentence, c: Config) -> np.ndarray:
    """(T, d) the inputs; diagonal: (12, T, d) one design per PC."""
    if c.diagonal:
        return np.stack([design_pc(s, c, j) for j in range(s.B.shape[1])])
    off = np.arange(-c.half, c.half + 1)
    D = s.M - s.U
    parts = [shifted(D[:, : c.pcs], off), s.w[:, None], s.lev]
    if c.blend:
        parts.append(shifted(s.B[:, : c.pcs], off))
    if c.interactions:
        mono = s.lev[:, 4:6].sum(1) + s.lev[:, N_LEVELS]
        di = s.lev[:, 2:4].sum(1)
        parts += [D * mono[:, None], D * di[:, None], D * s.w[:, None]]
    if c.art:
        parts.append(s.art)
    return np.concatenate(parts, 1)


def design_pc(s: Sentence, c: Config, j: int) -> np.ndarray:
    """PC j's inputs: its D window, D_j x the flags and the gate weight, its B window."""
    off = np.arange(-c.half, c.half + 1)
    d = (s.M - s.U)[:, j : j + 1]
    flags = np.concatenate([s.lev, s.w[:, None]], 1)
    parts = [shifted(d, off), d * flags]
    if c.blend:
        parts.append(shifted(s.B[:, j : j + 1], off))
    return np.concatenate(parts, 1)


def centre(x):
    return x - x.mean(0) if CENTRE else x


def speech_rows(s: Sentence, margin: int = 2):
    a, b = s.speech
    return slice(max(0, a - margin), min(len(s.rec), b + margin))


def score(db, sents, outs) -> np.ndarray:
    """(S, 2) speech PC1 R and lip R (measure_motion's, at 25 fps)."""
    res = []
    for s, y in zip(sents, outs):
        a, b = s.speech
        sp = slice(a, min(b, len(y)))
        lip = lip_aperture(db, y.astype(np.float32))
        res.append((pearson(y[sp, 0], s.rec[sp, 0]), pearson(lip[sp], s.rec_lip[sp])))
    return np.array(res)


# -- ridge ---------------------------------------------------------------------------------------


class RidgeStats:
    """Per-sentence X'X, X'y of the pool, so that the stats of the pool outside a fold are a sum."""

    def __init__(self, pool, c: Config):
        self.c = c
        xs = [design(s, c)[..., speech_rows(s), :] for s in pool]
        allx = np.concatenate(xs, -2)
        self.mu, self.sd = allx.mean(-2, keepdims=True), allx.std(-2, keepdims=True) + 1e-9
        self.xtx, self.xty, self.sx, self.sy, self.n = ({} for _ in range(5))
        for k, (s, x) in enumerate(zip(pool, xs)):
            z = (x - self.mu) / self.sd
            y = (s.rec - s.B)[speech_rows(s)]
            if CENTRE:  # within-sentence variation only (R ignores a sentence's constant)
                z, y = z - z.mean(-2, keepdims=True), y - y.mean(0)
            key = (s.id, k)
            if c.diagonal:  # (12, d, d), (12, d, 1): PC j's own regression
                yj = y.T[:, :, None]
                self.xtx[key], self.xty[key] = np.einsum("jtd,jte->jde", z, z), np.einsum("jtd,jte->jde", z, yj)
                self.sx[key], self.sy[key] = z.sum(1), y.sum(0)[:, None]
            else:
                self.xtx[key], self.xty[key] = z.T @ z, z.T @ y
                self.sx[key], self.sy[key] = z.sum(0), y.sum(0)
            self.n[key] = z.shape[-2]
        self.keys = {}
        for key in self.xtx:
            self.keys.setdefault(key[0], []).append(key)
        self.tot = [sum(d.values()) for d in (self.xtx, self.xty, self.sx, self.sy, self.n)]

    def fit(self, exclude, lam):
        ex = [key for i in set(exclude) for key in self.keys.get(i, [])]
        xtx, xty, sx, sy, n = (
            t - sum((d[i] for i in ex), 0 * t) for t, d in zip(self.tot, (self.xtx, self.xty, self.sx, self.sy, self.n))
        )
        mx, my = sx / n, sy / n
        a = xtx - n * mx[..., :, None] * mx[..., None, :]
        b = xty - n * mx[..., :, None] * my[..., None, :]
        wgt = np.linalg.solve(a + lam * n * np.eye(a.shape[-1]), b)
        return wgt, my - (mx[..., None, :] @ wgt)[..., 0, :]

    def predict(self, s, model):
        wgt, b0 = model
        z = (design(s, self.c) - self.mu) / self.sd
        if self.c.diagonal:  # (12, T, d) @ (12, d, 1) -> (T, 12)
            return s.B + (z @ wgt)[..., 0].T + b0[:, 0]
        return s.B + z @ wgt + b0


# -- MLP -----------------------------------------------------------------------------------------


def train_mlp(X, Y, hidden=64, epochs=10, batch=256, lr=1e-3, wd=1e-4, seed=0):
    rng = np.random.default_rng(seed)
    X = X.astype(np.float32)
    Y = Y.astype(np.float32)
    mu, sd = X.mean(0), X.std(0) + 1e-6
    ysd = float(Y.std()) + 1e-9
    d, o = X.shape[1], Y.shape[1]
    P = [
        rng.normal(scale=np.sqrt(2.0 / d), size=(d, hidden)).astype(np.float32),
        np.zeros(hidden, np.float32),
        np.zeros((hidden, o), np.float32),  # starts as the identity (no correction)
        np.zeros(o, np.float32),
    ]
    m = [np.zeros_like(p) for p in P]
    v = [np.zeros_like(p) for p in P]
    step = 0
    Z = (X - mu) / sd
    Yz = Y / ysd
    for ep in range(epochs):
        rate = lr * (0.3 if ep >= 2 * epochs // 3 else 1.0)
        order = rng.permutation(len(Z))
        for k in range(0, len(Z), batch):
            idx = order[k : k + batch]
            xb, yb = Z[idx], Yz[idx]
            zz = xb @ P[0] + P[1]
            h = np.maximum(zz, 0)
            err = h @ P[2] + P[3] - yb
            g = 2 * err / err.size
            gh = (g @ P[2].T) * (zz > 0)
            grads = [xb.T @ gh, gh.sum(0), h.T @ g, g.sum(0)]
            step += 1
            for i in range(4):
                gi = grads[i] + (wd * P[i] if i in (0, 2) else 0)
                m[i] = 0.9 * m[i] + 0.1 * gi
                v[i] = 0.999 * v[i] + 0.001 * gi * gi
                P[i] -= rate * (m[i] / (1 - 0.9**step)) / (np.sqrt(v[i] / (1 - 0.999**step)) + 1e-8)
    return mu, sd, ysd, P


def mlp_predict(model, X):
    mu, sd, ysd, P = model
    z = (X.astype(np.float32) - mu) / sd
    return (np.maximum(z @ P[0] + P[1], 0) @ P[2] + P[3]) * ysd


# -- the runs ------------------------------------------------------------------------------------


def paired(a, b):
    x = b - a
    x = x[np.isfinite(x).all(1)]
    se = x.std(0, ddof=1) / np.sqrt(len(x))
    return (
        f"{x[:, 0].mean():+.4f} +- {se[0]:.4f} ({100 * np.mean(x[:, 0] > 0):.0f}%) / "
        f"{x[:, 1].mean():+.4f} +- {se[1]:.4f} ({100 * np.mean(x[:, 1] > 0):.0f}%)"
    )


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pool", nargs="+", required=True, help="the training caches (unseen-word outputs)")
    ap.add_argument("--choose", nargs="+", required=True)
    ap.add_argument("--check", nargs="*", default=[])
    ap.add_argument("--what", default="ridge", help="ridge, mlp, insample (ridge trained on the test folds too)")
    ap.add_argument("--lams", default="0.001,0.01,0.1,1")
    ap.add_argument("--configs", default="{}", help="';'-separated JSON Config changes")
    ap.add_argument("--hidden", type=int, default=64)
    ap.add_argument("--epochs", type=int, default=8)
    args = ap.parse_args()
    import json

    db = MotionDatabase.load()
    t0 = time.time()
    pool = [s for p in args.pool for s in load(db, p)[1]]
    specs = list(dict.fromkeys(args.choose + args.check))
    sets = dict(load(db, s) for s in specs)
    choose = [name_of(s) for s in args.choose]
    print(f"loaded in {time.time() - t0:.0f} s", file=sys.stderr, flush=True)
    base = {k: score(db, v, [s.B for s in v]) for k, v in sets.items()}

    def show(label, outs):
        sc = {k: score(db, sets[k], outs[k]) for k in sets}
        obj = float(np.mean([np.nanmean(sc[k], 0).mean() for k in choose]))
        base_obj = float(np.mean([np.nanmean(base[k], 0).mean() for k in choose]))
        cells = [
            f"{k} {np.nanmean(base[k], 0)[0]:.4f}/{np.nanmean(base[k], 0)[1]:.4f} -> "
            f"{np.nanmean(sc[k], 0)[0]:.4f}/{np.nanmean(sc[k], 0)[1]:.4f} [{paired(base[k], sc[k])}]"
            for k in sets
        ]
        print(f"{label}: obj {base_obj:.5f} -> {obj:.5f}\n  " + "\n  ".join(cells), flush=True)
        return obj

    for cj in args.configs.split(";"):
        c = Config(**json.loads(cj))
        if "ridge" in args.what:
            st = RidgeStats(pool, c)
            for lam in (float(x) for x in args.lams.split(",")):
                outs = {}
                for k, v in sets.items():
                    folds = {}
                    for s in v:
                        folds.setdefault(s.fold, []).append(s)
                    res = {}
                    for ss in folds.values():
                        model = st.fit([s.id for s in ss], lam)
                        for s in ss:
                            res[s.id] = st.predict(s, model)
                    outs[k] = [res[s.id] for s in v]
                show(f"ridge {c} lam {lam}", outs)
                if "insample" in args.what:  # the same, trained on every pool sentence (the test folds too)
                    model = st.fit([], lam)
                    show(
                        f"  in-sample: ridge {c} lam {lam}",
                        {k: [st.predict(s, model) for s in v] for k, v in sets.items()},
                    )
        if "mlp" in args.what:
            xs = [design(s, c) for s in pool]
            outs = {}
            models = {}
            for k, v in sets.items():
                folds = {}
                for s in v:
                    folds.setdefault(s.fold, []).append(s)
                res = {}
                for lab, ss in folds.items():
                    ex = frozenset(s.id for s in ss)
                    if ex not in models:
                        tr = [i for i, p in enumerate(pool) if p.id not in ex]
                        X = np.concatenate([centre(xs[i][speech_rows(pool[i])]) for i in tr])
                        Y = np.concatenate([centre((pool[i].rec - pool[i].B)[speech_rows(pool[i])]) for i in tr])
                        t1 = time.time()
                        models[ex] = train_mlp(X, Y, hidden=args.hidden, epochs=args.epochs)
                        print(
                            f"  mlp {k} {lab}: {len(X)} frames, {time.time() - t1:.0f} s", file=sys.stderr, flush=True
                        )
                    for s in ss:
                        res[s.id] = s.B + mlp_predict(models[ex], design(s, c))
                outs[k] = [res[s.id] for s in v]
            show(f"mlp {c} hidden {args.hidden} epochs {args.epochs}", outs)


if __name__ == "__main__":
    main()
