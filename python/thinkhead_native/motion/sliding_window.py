"""Sliding-window regression from timed phones to PC trajectories (a numpy prototype).

    stats = accumulate(db, groups)                 # Gram sums per group of sentences, one pass
    model = stats.fit(exclude_groups=[g], lam=...) # ridge without the group's sentences
    pcs300 = model.predict(timing)                 # (F, K) on Generator.generate(timing)'s grid

After Taylor et al., "A deep learning approach for generalized speech animation" (SIGGRAPH
2017): every frame (100 Hz) sees a window of phone features around it, the articulatory
features (articulation.feature_vector) and the identity (one-hot) of the phone at each offset,
plus where the frame lies inside its own phone; it predicts a window of PC values around itself;
a frame's output is the mean of the predictions the overlapping windows make for it (Taylor's
output-window averaging). The regression is ridge (closed form) on centred features and targets.

Phones the training data lacks (GRID never has ER HH NG OY SH UH ZH) have an all-zero identity
column in training, so ridge gives it zero weight: their motion comes from their articulatory
features alone, shared with the phones that are present, not from a stand-in phone.

Training is done on sufficient statistics (n, sums, X'X, X'Y, Y'Y per group of sentences), so
that the model of a held-out fold is the total minus the fold's statistics: one pass over the
database serves every fold of a protocol, and a fold's model provably never saw its sentences.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import _core, phones
from ..articulation import DIMENSIONS, feature_vector
from ..errors import InputError
from .dbfile import ContainerFormat, read_container, write_container
from .phone_input import parse_timing

_SIL = phones.PHONE_ID[phones.SIL]
N_PHONES = len(phones.PHONES)


@dataclass(frozen=True)
class WindowConfig:
    """Window sizes: input offsets -input_half_s..+input_half_s every input_step_s (seconds);
    output offsets -output_half..+output_half frames of the model rate (100 Hz)."""

    input_half_s: float = 0.2
    input_step_s: float = 0.02
    output_half: int = 5
    frame_rate: float = 100.0
    identity: bool = True  # one-hot phone identity at every input offset
    # Each offset's features averaged over its input_step_s-wide bin (the share of each phone in
    # it) rather than sampled at one instant: the window then changes continuously with time.
    soft: bool = False

    def __post_init__(self):
        if not (self.input_half_s >= 0 and self.input_step_s > 0 and self.output_half >= 0 and self.frame_rate > 0):
            raise InputError(f"bad sliding-window configuration {self}")

    @property
    def input_offsets(self) -> np.ndarray:
        n = int(round(self.input_half_s / self.input_step_s))
        return np.arange(-n, n + 1) * self.input_step_s

    @property
    def output_offsets(self) -> np.ndarray:
        return np.arange(-self.output_half, self.output_half + 1)

    @property
    def per_phone(self) -> int:
        return len(DIMENSIONS) + (N_PHONES if self.identity else 0)

    @property
    def n_features(self) -> int:
        # The window, plus position in the own phone (and its square) and the own phone's duration.
        return len(self.input_offsets) * self.per_phone + 3


_TABLES: dict = {}


def phone_table(identity: bool = True) -> np.ndarray:
    """(40, F) float64: each phone id's input features (articulatory, then one-hot identity)."""
    if identity not in _TABLES:
        art = np.stack([feature_vector(p) for p in phones.PHONES])
        table = np.concatenate([art, np.eye(N_PHONES)], 1) if identity else art
        table.setflags(write=False)
        _TABLES[identity] = table
    return _TABLES[identity]


def features(ids, bounds, times, config: WindowConfig = WindowConfig(), table=None) -> np.ndarray:
    """(T, config.n_features) float64: the input window of every time in `times` (seconds).

    ids (N,) phone ids and bounds (N+1,) boundaries (as parse_timing returns them); times
    before the first phone or after the last read as SIL.
    """
    ids = np.asarray(ids, np.int64)
    bounds = np.asarray(bounds, np.float64)
    times = np.asarray(times, np.float64)
    table = phone_table(config.identity) if table is None else table
    at = times[:, None] + config.input_offsets[None, :]  # (T, W)
    if config.soft:
        h = config.input_step_s / 2
        window = ((_integral(ids, bounds, table, at + h) - _integral(ids, bounds, table, at - h)) / (2 * h)).reshape(
            len(times), -1
        )
    else:
        idx = np.searchsorted(bounds, at, side="right") - 1
        inside = (idx >= 0) & (idx < len(ids))
        pid = np.where(inside, ids[np.clip(idx, 0, len(ids) - 1)], _SIL)
        window = table[pid].reshape(len(times), -1)
    own = np.clip(np.searchsorted(bounds, times, side="right") - 1, 0, len(ids) - 1)
    dur = bounds[own + 1] - bounds[own]
    pos = np.clip((times - bounds[own]) / dur, 0.0, 1.0)
    return np.concatenate([window, pos[:, None], pos[:, None] ** 2, np.minimum(dur, 0.5)[:, None]], 1)


def _integral(ids, bounds, table, at) -> np.ndarray:
    """(*at.shape, F): the integral of the phone features from bounds[0] to each time in `at`
    (SIL before the first phone and after the last)."""
    rows = table[ids]  # (N, F)
    cum = np.concatenate([np.zeros((1, table.shape[1])), np.cumsum(rows * np.diff(bounds)[:, None], 0)])
    idx = np.clip(np.searchsorted(bounds, at, side="right") - 1, 0, len(ids) - 1)
    t = np.clip(at, bounds[0], bounds[-1])
    out = cum[idx] + rows[idx] * (t - bounds[idx])[..., None]
    sil = table[_SIL]
    out += sil * (np.minimum(at - bounds[0], 0) + np.maximum(at - bounds[-1], 0))[..., None]
    return out


def model_times(t0: float, end: float, rate: float) -> np.ndarray:
    """The model's frame times t0 + k / rate, k = 0.. up to one frame past `end`."""
    n = int(math.floor((end - t0) * rate + 1e-9)) + 2
    return t0 + np.arange(n) / rate


def output_grid(bounds, rate: float = 300.0) -> np.ndarray:
    """The generator's output frame times: t0 + f / rate, F = floor((end - t0) rate + 1e-9) + 1."""
    b = np.asarray(bounds, np.float64)
    n = int(math.floor((b[-1] - b[0]) * rate + 1e-9)) + 1
    return b[0] + np.arange(n) / rate


def average_windows(pred: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Output-window averaging: pred (T, J, K), pred[t, j] the prediction for frame t + offsets[j];
    -> (T, K), each frame the mean of the predictions made for it."""
    T, J, K = pred.shape
    total = np.zeros((T, K))
    count = np.zeros(T)
    for j, o in enumerate(offsets):
        lo, hi = max(0, -o), min(T, T - o)  # source frames t with 0 <= t + o < T
        if hi > lo:
            total[lo + o : hi + o] += pred[lo:hi, j]
            count[lo + o : hi + o] += 1
    return total / np.maximum(count, 1)[:, None]


# -- training --------------------------------------------------------------------------------


def sentence_samples(db, s: int, config: WindowConfig, table=None) -> tuple[np.ndarray, np.ndarray]:
    """(X (T, D), Y (T, J*K)) of sentence s: its frames at config.frame_rate, targets the
    300 Hz PCs (db.pcs) at the output offsets (clamped to the sentence)."""
    a, b = int(db.phone_offsets[s]), int(db.phone_offsets[s + 1])
    ids = db.phone_id[a:b]
    bounds = np.append(db.phone_start[a:b].astype(np.float64), float(db.phone_end[b - 1]))
    rows = db.pcs[db.offsets[s] : db.offsets[s + 1]]
    n = int(math.floor((len(rows) - 1) / db.rate * config.frame_rate + 1e-9)) + 1
    times = np.arange(n) / config.frame_rate
    X = features(ids, bounds, times, config, table)
    k = np.arange(n)[:, None] + config.output_offsets[None, :]  # (T, J) model frames
    r = np.clip(np.rint(np.clip(k, 0, n - 1) / config.frame_rate * db.rate).astype(np.int64), 0, len(rows) - 1)
    Y = rows[r].reshape(n, -1).astype(np.float64)
    return X, Y


@dataclass
class GroupStats:
    n: float
    sx: np.ndarray
    sy: np.ndarray
    xx: np.ndarray
    xy: np.ndarray
    yy: np.ndarray  # diagonal of Y'Y (per output)

    @classmethod
    def zeros(cls, d: int, o: int) -> GroupStats:
        return cls(0.0, np.zeros(d), np.zeros(o), np.zeros((d, d)), np.zeros((d, o)), np.zeros(o))

    def add(self, X, Y) -> None:
        self.n += len(X)
        self.sx += X.sum(0)
        self.sy += Y.sum(0)
        self.xx += X.T @ X
        self.xy += X.T @ Y
        self.yy += (Y * Y).sum(0)

    def __add__(self, o):
        return GroupStats(self.n + o.n, self.sx + o.sx, self.sy + o.sy, self.xx + o.xx, self.xy + o.xy, self.yy + o.yy)

    def __sub__(self, o):
        return GroupStats(self.n - o.n, self.sx - o.sx, self.sy - o.sy, self.xx - o.xx, self.xy - o.xy, self.yy - o.yy)


@dataclass
class TrainingStats:
    """Sufficient statistics per group of sentences (group -1: sentences in no group)."""

    config: WindowConfig
    n_pcs: int
    groups: dict  # group key -> GroupStats
    sentences: dict  # group key -> list of sentence ids in it
    phones_seen: dict  # group key -> (40,) bool, phones present in the group

    def total(self, exclude_groups=()) -> tuple[GroupStats, np.ndarray, list]:
        excl = set(exclude_groups)
        missing = excl - set(self.groups)
        if missing:
            raise InputError(f"no training group {sorted(missing)!r}")
        keep = [k for k in self.groups if k not in excl]
        if not keep:
            raise InputError("every training group is excluded")
        tot = self.groups[keep[0]]
        for k in keep[1:]:
            tot = tot + self.groups[k]
        seen = np.any([self.phones_seen[k] for k in keep], 0)
        return tot, seen, sorted(s for k in keep for s in self.sentences[k])

    def fit(self, exclude_groups=(), lam: float = 1e-2) -> SlidingWindowModel:
        tot, seen, ids = self.total(exclude_groups)
        return fit_ridge(tot, self.config, self.n_pcs, lam, seen, ids)


def accumulate(db, groups=None, config: WindowConfig = WindowConfig(), progress=None) -> TrainingStats:
    """One pass over `db`: the training statistics of each group. groups: list of lists of
    sentence ids (or indices); sentences in none go to group -1. A sentence in two groups is refused."""
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    owner = np.full(db.n_sentences, -1, np.int64)
    for g, members in enumerate(groups or []):
        for sid in members:
            s = where[sid] if isinstance(sid, str) else int(sid)
            if owner[s] != -1:
                raise InputError(f"sentence {db.sentence_ids[s]} is in two training groups")
            owner[s] = g
    if db.pcs is None:
        raise InputError("the database has no 300 Hz motion: call db.upsample() first")
    table = phone_table(config.identity)
    d, o = config.n_features, len(config.output_offsets) * db.n_pcs
    stats, members, seen = {}, {}, {}
    for s in range(db.n_sentences):
        g = int(owner[s])
        if g not in stats:
            stats[g], members[g], seen[g] = GroupStats.zeros(d, o), [], np.zeros(N_PHONES, bool)
        X, Y = sentence_samples(db, s, config, table)
        stats[g].add(X, Y)
        members[g].append(db.sentence_ids[s])
        seen[g][db.phone_id[db.phone_offsets[s] : db.phone_offsets[s + 1]]] = True
        if progress:
            progress(s + 1, db.n_sentences)
    return TrainingStats(config, db.n_pcs, stats, members, seen)


def centred(st: GroupStats):
    mx, my = st.sx / st.n, st.sy / st.n
    xx = st.xx - st.n * np.outer(mx, mx)
    xy = st.xy - st.n * np.outer(mx, my)
    return mx, my, xx, xy


def fit_ridge(st: GroupStats, config, n_pcs, lam, phones_seen=None, sentence_ids=()) -> SlidingWindowModel:
    """Ridge on centred data: (X'X + lam n I) W = X'Y, lam per sample (comparable across sizes)."""
    if st.n < 2:
        raise InputError("too few training frames")
    mx, my, xx, xy = centred(st)
    a = xx + lam * st.n * np.eye(len(xx))
    w = np.linalg.solve(a, xy)
    seen = np.ones(N_PHONES, bool) if phones_seen is None else np.asarray(phones_seen, bool)
    return SlidingWindowModel(
        config,
        n_pcs,
        w.astype(np.float32),
        mx.astype(np.float32),
        my.astype(np.float32),
        float(lam),
        seen,
        frozenset(sentence_ids),
    )


def validation_mse(model: SlidingWindowModel, st: GroupStats) -> float:
    """Mean squared error per output value of `model` on the samples summarised by `st` (without
    output averaging), from the statistics alone."""
    w = model.weights.astype(np.float64)
    c = model.y_mean - model.x_mean @ w  # intercept
    # sum over samples of ||y - (x w + c)||^2, expanded in the sums.
    sq = (
        st.yy.sum()
        - 2 * np.sum(st.xy * w)
        - 2 * c @ st.sy
        + np.sum(w * (st.xx @ w))
        + 2 * (st.sx @ w) @ c
        + st.n * c @ c
    )
    return float(sq / (st.n * len(c)))


# -- the model ----------------------------------------------------------------------------------


@dataclass
class SlidingWindowModel:
    config: WindowConfig
    n_pcs: int
    weights: np.ndarray  # (D, J*K) float32
    x_mean: np.ndarray  # (D,)
    y_mean: np.ndarray  # (J*K,)
    lam: float
    phones_seen: np.ndarray  # (40,) bool: phones present in the training data
    trained_on: frozenset = field(default_factory=frozenset, repr=False)  # sentence ids

    @property
    def n_parameters(self) -> int:
        return int(self.weights.size + self.x_mean.size + self.y_mean.size)

    @property
    def nbytes_float32(self) -> int:
        return 4 * self.n_parameters

    def predict_frames(self, ids, bounds) -> tuple[np.ndarray, np.ndarray]:
        """(times (T,), pcs (T, K)) at the model rate, output windows averaged."""
        bounds = np.asarray(bounds, np.float64)
        times = model_times(float(bounds[0]), float(bounds[-1]), self.config.frame_rate)
        X = features(ids, bounds, times, self.config).astype(np.float32)
        pred = (X - self.x_mean) @ self.weights + self.y_mean
        pred = pred.reshape(len(times), len(self.config.output_offsets), self.n_pcs)
        return times, average_windows(pred, self.config.output_offsets)

    def predict_arrays(self, ids, bounds, rate: float = 300.0) -> np.ndarray:
        """(F, K) float32 PCs on the generator's output grid (t0 + f / rate), linear between
        the model's frames."""
        times, pcs = self.predict_frames(ids, bounds)
        grid = output_grid(bounds, rate)
        out = np.empty((len(grid), self.n_pcs), np.float32)
        for k in range(self.n_pcs):
            out[:, k] = np.interp(grid, times, pcs[:, k])
        return out

    def predict(self, timing, rate: float = 300.0) -> np.ndarray:
        """(F, K) float32 PCs at `rate` for [(phone, start_s, end_s), ...], the frame grid of
        Generator.generate(timing).pcs300."""
        ids, bounds = parse_timing(timing)
        return self.predict_arrays(ids, bounds, rate)


# -- blending with unit selection -------------------------------------------------------------

#: Coverage levels in Motion.coverage's order of quality (collapsed), for per-phone blend weights.
BLEND_LEVELS = ("triphone", "diphone", "monophone", "viseme")


def phone_weight_curve(bounds, phone_weights, rate: float = 300.0, smooth_s: float = 0.06) -> np.ndarray:
    """(F,) per-frame weight on the output grid: each phone's weight over its frames, smoothed by
    a moving average of `smooth_s` so that the mix changes without a step."""
    grid = output_grid(bounds, rate)
    b = np.asarray(bounds, np.float64)
    idx = np.clip(np.searchsorted(b, grid, side="right") - 1, 0, len(phone_weights) - 1)
    w = np.asarray(phone_weights, np.float64)[idx]
    n = max(1, int(round(smooth_s * rate)) | 1)
    if n > 1 and len(w) > 1:
        pad = np.pad(w, n // 2, mode="edge")
        w = np.convolve(pad, np.ones(n) / n, mode="valid")
    return w


#: Seconds over which the model's weight falls to 0 inside a silence (raised cosine from the
#: speech's edge): in silences the model holds the lips more open than the recordings
#: (docs/silence.md); the ramp keeps the blend free of a step and stays inside the look-ahead.
SILENCE_RAMP_S = 0.1


def silence_weight_curve(ids, bounds, times, ramp_s: float = SILENCE_RAMP_S) -> np.ndarray:
    """(F,) the model's relative weight at `times`: 1 in speech (any phone but SIL), inside a
    silence 0.5 (1 + cos(pi d / ramp_s)) with d the distance to the nearest speech, 0 from
    d >= ramp_s; no speech at all: 0. ramp_s 0 turns it off (1 everywhere). The numpy twin of
    the weight in SlidingWindowModel::BlendRange."""
    times = np.asarray(times, np.float64)
    if ramp_s <= 0:
        return np.ones(len(times))
    ids = np.asarray(ids)
    bounds = np.asarray(bounds, np.float64)
    d = np.full(len(times), np.inf)
    for i in np.flatnonzero(ids != _SIL):
        a, b = bounds[i], bounds[i + 1]
        d = np.minimum(d, np.maximum(0.0, np.maximum(a - times, times - b)))
    x = np.minimum(d / ramp_s, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * x))


#: Seconds either side of a time over which the coverage gate's per-phone weights are averaged
#: (a 60 ms crossfade at every phone boundary: the weight changes without a step). In a stream a
#: frame at t needs the levels of the phones up to t + GATE_CROSSFADE_S.
GATE_CROSSFADE_S = 0.03
#: The generator's level codes (generator.LEVELS: 4 "monophone-exact", 5 "monophone") from which
#: a phone counts as served without a neighbour's context.
GATE_LEVEL = 4


def gate_phone_weights(levels, stand_in, w_model: float, model_gate: float) -> np.ndarray:
    """(N,) the model's weight per phone under the coverage gate (GeneratorOptions.model_gate):
    w_model, or w_model + model_gate (1 - w_model) for a phone served by a monophone (level code
    >= GATE_LEVEL; the generator's raw["phone_level"]) or a viseme stand-in (`stand_in` True).
    A level < 0 (not known yet, in a stream) counts as served with context."""
    levels = np.asarray(levels)
    gated = (levels >= GATE_LEVEL) | np.asarray(stand_in, bool)
    return np.where(gated, w_model + model_gate * (1.0 - w_model), w_model).astype(np.float64)


def phone_gate_curve(bounds, phone_weights, times, crossfade_s: float = GATE_CROSSFADE_S) -> np.ndarray:
    """(F,) the per-phone weights at `times`: their mean over [t - crossfade_s, t + crossfade_s]
    (the first and last phone's weight beyond the timing), continuous and piecewise linear;
    crossfade_s 0: the weight of the phone holding t (the later one at a boundary). The numpy
    twin of SlidingWindowModel::PhoneWeight."""
    b = np.asarray(bounds, np.float64)
    w = np.asarray(phone_weights, np.float64)
    t = np.asarray(times, np.float64)
    if crossfade_s <= 0:
        return w[np.clip(np.searchsorted(b, t, side="right") - 1, 0, len(w) - 1)]
    cum = np.concatenate([[0.0], np.cumsum(w * np.diff(b))])  # the integral from b[0] to each bound

    def integral(x):
        i = np.clip(np.searchsorted(b, x, side="right") - 1, 0, len(w) - 1)
        return cum[i] + (x - b[i]) * w[i]

    return (integral(t + crossfade_s) - integral(t - crossfade_s)) / (2 * crossfade_s)


def blend(unit_pcs, model_pcs, weight) -> np.ndarray:
    """(1 - weight) unit selection + weight model; weight a number or (F,) per frame."""
    w = np.asarray(weight, np.float64)
    if w.ndim == 1:
        w = w[:, None]
    return ((1 - w) * unit_pcs + w * model_pcs).astype(np.float32)


def level_weights(motion, by_level: dict) -> np.ndarray:
    """(N,) the model's weight for every phone of a generated Motion from its coverage level
    (by_level: {"triphone": w3, "diphone": w2, "monophone": w1, "viseme": w0})."""
    return np.array([by_level[c.level.split("-")[0]] for c in motion.coverage], np.float64)


# -- a small MLP on the same windows (the comparison the ridge model has to win) ---------------


def all_samples(db, config: WindowConfig, every: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X float32, Y float32, sentence index (T,)) of every sentence, every `every`-th frame."""
    table = phone_table(config.identity)
    xs, ys, owner = [], [], []
    for s in range(db.n_sentences):
        X, Y = sentence_samples(db, s, config, table)
        xs.append(X[::every].astype(np.float32))
        ys.append(Y[::every].astype(np.float32))
        owner.append(np.full(len(xs[-1]), s, np.int32))
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(owner)


@dataclass
class MLPModel:
    """One hidden layer (ReLU) from the standardised window to the PC window."""

    config: WindowConfig
    n_pcs: int
    x_mean: np.ndarray
    x_scale: np.ndarray
    w1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: np.ndarray
    y_mean: np.ndarray
    y_scale: float
    trained_on: frozenset = field(default_factory=frozenset, repr=False)
    # (40, per phone) the phone features it was trained with (None: phone_table(config.identity)).
    table: np.ndarray | None = field(default=None, repr=False)
    _native: object = field(default=None, init=False, repr=False, compare=False)

    @property
    def n_parameters(self) -> int:
        return int(sum(a.size for a in (self.x_mean, self.x_scale, self.w1, self.b1, self.w2, self.b2, self.y_mean)))

    @property
    def phone_features(self) -> np.ndarray:
        return phone_table(self.config.identity) if self.table is None else self.table

    def native(self) -> _core.SlidingWindowModel:
        """The C++ inference of this model (cpp/sliding_window.h), built once: soft bins only."""
        if self._native is None:
            if not self.config.soft:
                raise InputError("the C++ sliding-window model computes soft bins only (WindowConfig.soft=True)")
            c = self.config
            self._native = _core.SlidingWindowModel(
                n_offsets=len(c.input_offsets),
                input_step=c.input_step_s,
                output_half=c.output_half,
                frame_rate=c.frame_rate,
                phone_table=np.asarray(self.phone_features, np.float32),
                x_mean=self.x_mean,
                x_scale=self.x_scale,
                w1=self.w1,
                b1=self.b1,
                w2=self.w2,
                b2=self.b2,
                y_mean=self.y_mean,
                y_scale=float(self.y_scale),
            )
        return self._native  # type: ignore[return-value]

    @property
    def lookahead_s(self) -> float:
        """Seconds of phone timing a 300 Hz frame waits for beyond its own time (input window,
        half a bin, the output window and one model frame for the interpolation)."""
        c = self.config
        return (c.output_half + 1) / c.frame_rate + len(c.input_offsets) // 2 * c.input_step_s + c.input_step_s / 2

    @property
    def nbytes_float32(self) -> int:
        return 4 * self.n_parameters

    def apply(self, X) -> np.ndarray:
        h = np.maximum(((X - self.x_mean) / self.x_scale) @ self.w1 + self.b1, 0)
        return (h @ self.w2 + self.b2) * self.y_scale + self.y_mean

    def predict_frames(self, ids, bounds):
        bounds = np.asarray(bounds, np.float64)
        times = model_times(float(bounds[0]), float(bounds[-1]), self.config.frame_rate)
        X = features(ids, bounds, times, self.config, self.phone_features).astype(np.float32)
        pred = self.apply(X).reshape(len(times), len(self.config.output_offsets), self.n_pcs)
        return times, average_windows(pred, self.config.output_offsets)

    predict_arrays = SlidingWindowModel.predict_arrays
    predict = SlidingWindowModel.predict


def train_mlp(
    X,
    Y,
    config: WindowConfig,
    n_pcs: int,
    hidden: int = 256,
    epochs: int = 12,
    batch: int = 256,
    lr: float = 1e-3,
    weight_decay: float = 1e-5,
    seed: int = 0,
    identity_dropout: float = 0.0,
    identity_half_s: float | None = None,
    feature_half_s: float | None = None,
    zero_constant: bool = True,
    sentence_ids=(),
    log=None,
) -> MLPModel:
    """Adam on the mean squared error of the centred PC window (raw units over one global scale,
    so that PC1 weighs as much as in ridge), the learning rate halved over the last third.

    identity_dropout: the share of (frame, input offset) pairs whose phone identity is hidden in
    training (its one-hot part set to 0, the articulatory features kept), so that the model also
    learns to predict from the articulatory features alone: what it must do for a phone the
    training data lacks. Inputs that are constant in training (the identity of such a phone) get
    zero first-layer weights, so that at run time they add nothing rather than their random
    initial weights.

    identity_half_s: the phone identity is an input only at the offsets within +-identity_half_s
    of the frame (None: at every offset); further out the window holds the articulatory features
    alone. Its columns are 0 in training, so their first-layer weights are 0 (zero_constant) and
    the file and the C++ inference are unchanged. GRID's words are 51: with the identity across
    the whole +-300 ms window the model can recognise a word by its phones and replay it; near
    offsets only make it learn the far context from features, as a new word needs.

    feature_half_s: every input of a phone (its features and identity) only within
    +-feature_half_s of the frame (None: the whole window); the far offsets' columns are 0 in
    training and weigh 0, as for identity_half_s (tried for unseen words, not shipped:
    docs/learned.md, "Levers for unseen words")."""
    rng = np.random.default_rng(seed)
    X = X_in = np.asarray(X, np.float32)
    if identity_half_s is not None and config.identity:
        far = np.flatnonzero(np.abs(config.input_offsets) > identity_half_s + 1e-9)
        if len(far):
            n_art, per = config.per_phone - N_PHONES, config.per_phone
            cols = (far[:, None] * per + n_art + np.arange(N_PHONES)[None, :]).ravel()
            X = X.copy()
            X[:, cols] = 0.0
            if not zero_constant:
                raise InputError("identity_half_s needs zero_constant (the hidden identities must weigh 0)")
    if feature_half_s is not None:
        far = np.flatnonzero(np.abs(config.input_offsets) > feature_half_s + 1e-9)
        if len(far):
            if not zero_constant:
                raise InputError("feature_half_s needs zero_constant (the hidden offsets must weigh 0)")
            per = config.per_phone
            X = X.copy() if X is X_in else X
            X[:, (far[:, None] * per + np.arange(per)[None, :]).ravel()] = 0.0
    Y = np.asarray(Y, np.float32)
    x_mean = X.mean(0)
    x_scale = X.std(0)
    constant = x_scale < 1e-6
    x_scale[constant] = 1.0
    y_mean = Y.mean(0)
    y_scale = float(np.sqrt(((Y - y_mean) ** 2).mean()))
    d, o = X.shape[1], Y.shape[1]
    params = [
        rng.normal(scale=np.sqrt(2.0 / d), size=(d, hidden)).astype(np.float32),
        np.zeros(hidden, np.float32),
        rng.normal(scale=np.sqrt(1.0 / hidden), size=(hidden, o)).astype(np.float32),
        np.zeros(o, np.float32),
    ]
    m = [np.zeros_like(p) for p in params]
    v = [np.zeros_like(p) for p in params]
    b1, b2, eps, step = 0.9, 0.999, 1e-8, 0
    n_off, per = len(config.input_offsets), config.per_phone
    id_cols = None
    if identity_dropout > 0 and config.identity:
        n_art = per - N_PHONES
        id_cols = (np.arange(n_off)[:, None] * per + n_art + np.arange(N_PHONES)[None, :]).astype(np.int64)
        id_zero = ((0.0 - x_mean) / x_scale)[id_cols]  # (n_off, 40): standardised "no identity"
    for epoch in range(epochs):
        rate = lr * (0.5 if epoch >= 2 * epochs // 3 else 1.0)
        order = rng.permutation(len(X))
        total = 0.0
        for k in range(0, len(X), batch):
            idx = order[k : k + batch]
            xb = (X[idx] - x_mean) / x_scale
            if id_cols is not None:
                hide = rng.random((len(idx), n_off)) < identity_dropout
                rows, offs = np.nonzero(hide)
                xb[rows[:, None], id_cols[offs]] = id_zero[offs]
            yb = (Y[idx] - y_mean) / y_scale
            z = xb @ params[0] + params[1]
            h = np.maximum(z, 0)
            err = h @ params[2] + params[3] - yb
            total += float((err * err).sum())
            g_out = 2 * err / err.size
            grads = [None, None, h.T @ g_out, g_out.sum(0)]
            g_h = (g_out @ params[2].T) * (z > 0)
            grads[0], grads[1] = xb.T @ g_h, g_h.sum(0)
            step += 1
            for i, (p, g) in enumerate(zip(params, grads)):
                if i in (0, 2):
                    g = g + weight_decay * p
                m[i] = b1 * m[i] + (1 - b1) * g
                v[i] = b2 * v[i] + (1 - b2) * g * g
                p -= rate * (m[i] / (1 - b1**step)) / (np.sqrt(v[i] / (1 - b2**step)) + eps)
        if log:
            log(f"epoch {epoch + 1}/{epochs}: training MSE {total / (len(X) * o):.4f} (scaled)")
    if zero_constant:
        params[0][constant] = 0.0
    return MLPModel(
        config,
        n_pcs,
        x_mean,
        x_scale,
        w1=params[0],
        b1=params[1],
        w2=params[2],
        b2=params[3],
        y_mean=y_mean,
        y_scale=y_scale,
        trained_on=frozenset(sentence_ids),
        table=phone_table(config.identity),
    )


# -- the shipped model's choices ---------------------------------------------------------------

#: The windows of the shipped model (chosen on a validation split, docs/learned.md): model frames
#: at 50 Hz (20 ms), the output window +-100 ms in 20 ms steps (11 frames): a quarter of the
#: output layer's work of the first shipped model (100 Hz, 21 frames) and half the first layer's.
CHOSEN_CONFIG = WindowConfig(input_half_s=0.3, input_step_s=0.03, output_half=5, frame_rate=50.0, soft=True)
#: Its MLP and training, on every CHOSEN_EVERY-th model frame (50 Hz). Identity dropout 0.2 was
#: tried and measured slightly worse on the folds where it was paired (docs/learned.md): off.
#: The phone identity only within +-90 ms of the frame (identity_half_s; the articulatory
#: features over the whole +-300 ms window): +0.010 / +0.012 on three unseen-digit folds and
#: +0.002 on two sentence folds against the identity everywhere (docs/learned.md, "The third
#: model"); 30 and 150 ms measured lower. Same file size and run time (the far identities' weights are 0).
CHOSEN_TRAINING = {
    "hidden": 256,
    "epochs": 8,
    "batch": 256,
    "lr": 1e-3,
    "weight_decay": 1e-5,
    "seed": 0,
    "identity_dropout": 0.0,
    "identity_half_s": 0.09,
}
CHOSEN_EVERY = 1


def train_model(
    db, exclude=(), config: WindowConfig = CHOSEN_CONFIG, every: int = CHOSEN_EVERY, samples=None, log=None, **training
) -> MLPModel:
    """The MLP of `db` without the sentences `exclude` (ids): CHOSEN_TRAINING with `training`
    applied. samples: all_samples(db, config, every) when already computed (several folds)."""
    X, Y, owner = samples if samples is not None else all_samples(db, config, every=every)
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    unknown = [sid for sid in exclude if sid not in where]
    if unknown:
        raise InputError(f"exclude: no sentence {unknown[0]!r} in the database")
    keep = ~np.isin(owner, [where[sid] for sid in exclude])
    if not keep.any():
        raise InputError("every sentence of the database is excluded")
    used = [db.sentence_ids[i] for i in np.unique(owner[keep])]
    settings = {**CHOSEN_TRAINING, **training}
    members = int(settings.pop("ensemble", 1))
    if members < 1:
        raise InputError(f"ensemble must be >= 1, got {members}")
    seed = int(settings.pop("seed", 0))
    models = [
        train_mlp(X[keep], Y[keep], config, db.n_pcs, **settings, seed=seed + i, sentence_ids=used, log=log)
        for i in range(members)
    ]
    return merge_ensemble(models)


def merge_ensemble(models: list[MLPModel]) -> MLPModel:
    """The mean of MLPs trained on the same data (same standardisation) as one MLP: their hidden
    layers side by side, each output layer divided by the number of members. The C++ inference
    and the file format are unchanged (a wider hidden layer)."""
    first = models[0]
    if len(models) == 1:
        return first
    for m in models[1:]:
        same = (
            m.config == first.config
            and np.array_equal(m.x_mean, first.x_mean)
            and np.array_equal(m.x_scale, first.x_scale)
            and np.array_equal(m.y_mean, first.y_mean)
            and m.y_scale == first.y_scale
        )
        if not same:
            raise InputError("ensemble members differ in their standardisation: train them on the same data")
    n = len(models)
    return MLPModel(
        first.config,
        first.n_pcs,
        first.x_mean,
        first.x_scale,
        w1=np.concatenate([m.w1 for m in models], 1),
        b1=np.concatenate([m.b1 for m in models]),
        w2=(np.concatenate([m.w2 for m in models], 0) / n).astype(np.float32),
        b2=(np.mean([m.b2 for m in models], 0)).astype(np.float32),
        y_mean=first.y_mean,
        y_scale=first.y_scale,
        trained_on=first.trained_on,
        table=first.table,
    )


# -- the model file ----------------------------------------------------------------------------

#: The sliding-window model file (.swm), beside its database (grid-s1.thdb -> grid-s1.swm).
MODEL_FILE = ContainerFormat(
    magic=b"THSW\x00\x01\r\n",
    trailer=b"THSWEND\x00",
    name="thinkhead-sliding-window-model",
    version=1,
    align=64,
    header_space=4096,
    header_growth=4096,
    what="model file",
    title="thinkhead sliding-window model",
    short="model file",
    noun="model",
    rebuild="python -m thinkhead_native.train_model",
)
MODEL_SUFFIX = ".swm"
_MODEL_ARRAYS = ("phone_table", "x_mean", "x_scale", "w1", "b1", "w2", "b2", "y_mean")


def model_path(db_path) -> Path:
    """Where the model of the database file `db_path` lives: beside it, suffix .swm."""
    return Path(db_path).with_suffix(MODEL_SUFFIX)


def database_checksum(db) -> str:
    """CRC-32 (hex) of what a model is trained on and predicts: the PCA (mean, basis), the motion
    (pcs_src, src_offsets), the phone timing and the sentence ids. Other arrays of the file (a
    texture, new channels) do not change it."""
    crc = 0
    for a in (db.mean, db.basis, db.pcs_src, db.src_offsets, db.phone_id, db.phone_start, db.phone_end):
        crc = zlib.crc32(np.ascontiguousarray(a).data.cast("B"), crc)
    crc = zlib.crc32(np.ascontiguousarray(db.phone_offsets, np.int64).data.cast("B"), crc)
    crc = zlib.crc32("\n".join(db.sentence_ids).encode(), crc)
    return f"{crc & 0xFFFFFFFF:08x}"


def save_model(model: MLPModel, path, db, training: dict | None = None) -> None:
    """Write `model` (trained on `db`) to `path` atomically, tied to `db` by database_checksum."""
    arrays = {
        "phone_table": np.asarray(model.phone_features, np.float32),
        **{k: np.asarray(getattr(model, k), np.float32) for k in _MODEL_ARRAYS[1:]},
    }
    meta = {
        "model": "mlp",
        "config": asdict(model.config),
        "n_pcs": int(model.n_pcs),
        "y_scale": float(model.y_scale),
        "database": database_checksum(db),
        "database_sentences": int(db.n_sentences),
        "trained_on": sorted(model.trained_on),
        "training": dict(training or {}),
        "phone_set": list(phones.PHONES),
    }
    write_container(path, arrays, meta, MODEL_FILE)


def load_model(path, db=None) -> MLPModel:
    """Read and check a model file; with `db`, refuse a model trained on another database."""
    arrays, meta = read_container(path, MODEL_FILE)
    try:
        missing = [k for k in _MODEL_ARRAYS if k not in arrays]
        if missing:
            raise ValueError(f"missing {', '.join(missing)}")
        if meta.get("model") != "mlp":
            raise ValueError(f"unknown model kind {meta.get('model')!r}")
        if list(meta["phone_set"]) != list(phones.PHONES):
            raise ValueError("its phone set differs from this version's")
        config = WindowConfig(**meta["config"])
        k = int(meta["n_pcs"])
        a = {name: np.asarray(arrays[name], np.float32) for name in _MODEL_ARRAYS}
        d, o = config.n_features, len(config.output_offsets) * k
        h = a["w1"].shape[1] if a["w1"].ndim == 2 else -1
        want = {
            "phone_table": (N_PHONES, config.per_phone),
            "x_mean": (d,),
            "x_scale": (d,),
            "w1": (d, h),
            "b1": (h,),
            "w2": (h, o),
            "b2": (o,),
            "y_mean": (o,),
        }
        for name, shape in want.items():
            if a[name].shape != shape or h < 1:
                raise ValueError(f"array {name} is {a[name].shape}, expected {shape}")
        model = MLPModel(
            config,
            k,
            a["x_mean"],
            a["x_scale"],
            a["w1"],
            a["b1"],
            a["w2"],
            a["b2"],
            a["y_mean"],
            float(meta["y_scale"]),
            trained_on=frozenset(meta["trained_on"]),
            table=a["phone_table"],
        )
    except InputError as exc:
        raise InputError(f"{path}: inconsistent model ({exc})") from None
    except (ValueError, KeyError, TypeError, IndexError) as exc:
        raise InputError(f"{path}: inconsistent model ({exc})") from None
    if db is not None:
        want_sum = database_checksum(db)
        if meta["database"] != want_sum:
            raise InputError(
                f"{path}: trained on another database (checksum {meta['database']}, this database's "
                f"{want_sum}): retrain it with python -m thinkhead_native.train_model"
            )
        if db.n_pcs != model.n_pcs:
            raise InputError(f"{path}: predicts {model.n_pcs} PCs, the database has {db.n_pcs}")
    return model


def model_for(db) -> MLPModel | None:
    """The model file beside the database file `db.path` (loaded once, kept on the database), or
    None when there is none (a database built without one, or one not read from a file)."""
    path = getattr(db, "path", None)
    if path is None or not model_path(path).exists():
        return None
    cached = getattr(db, "_sliding_window_model", None)
    if cached is not None and cached[0] == model_path(path):
        return cached[1]
    model = load_model(model_path(path), db)
    db._sliding_window_model = (model_path(path), model)
    return model
