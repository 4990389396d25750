"""What is measured per held-out sentence: the recorded motion in a database's basis, and the
synthesised motion's correlations, errors and smoothness against it (docs/evaluation.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import facemesh, phones
from ..build.builder import tidy_phones
from ..motion.database import MotionDatabase
from ..motion.generator import parse_timing

N_PC_METRICS = 5
#: "Exact" triphone for the coverage report: every vector component within 10 ms (the original's).
EXACT_TRIPHONE_TOL_S = 0.010
DISTANCES = {
    "lip_aperture": (facemesh.UPPER_LIP_INNER, facemesh.LOWER_LIP_INNER),
    "mouth_width": (facemesh.MOUTH_CORNER_RIGHT, facemesh.MOUTH_CORNER_LEFT),
}


def pearson(a, b) -> float:
    """Pearson correlation of two 1-D signals; NaN when either is constant."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    a = a - a.mean()
    b = b - b.mean()
    den = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / den) if den > 1e-12 else float("nan")


def jerk_rms(x, fps: float) -> float:
    """RMS over frames of the norm of the third derivative (finite differences) of x (F, C)."""
    x = np.asarray(x, np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if len(x) < 4:
        return float("nan")
    d3 = np.diff(x, 3, axis=0) * fps**3
    return float(np.sqrt(np.mean(np.sum(d3 * d3, axis=1))))


def speech_span(timing, n_frames: int, fps: float) -> slice:
    """The frames k (at k / fps) from the first non-silence phone's start to the last one's end."""
    speech = [(a, b) for p, a, b in timing if p != phones.SIL]
    if not speech:
        return slice(0, n_frames)
    a = int(np.ceil(speech[0][0] * fps - 1e-6))
    b = int(np.floor(speech[-1][1] * fps + 1e-6)) + 1
    return slice(min(max(a, 0), n_frames), min(b, n_frames))


def distances(points: np.ndarray, point_ids) -> dict[str, np.ndarray]:
    """Lip aperture and mouth width (mm, per frame) of points (F, P, 3) with MediaPipe ids."""
    where = {int(p): i for i, p in enumerate(point_ids)}
    out = {}
    for name, (i, j) in DISTANCES.items():
        if i in where and j in where:
            out[name] = np.linalg.norm(points[:, where[i]] - points[:, where[j]], axis=1)
    return out


@dataclass
class Recording:
    """The recorded side of one held-out sentence in one database's coordinates and basis."""

    id: str
    fps: float
    timing: list  # tidy phones [(phone, start, end)] over [0, (F - 1) / fps]
    points: np.ndarray  # (F, P, 3) tracked points of the database's marker set
    pcs: np.ndarray  # (F, K) projected onto the database's basis
    valid: np.ndarray  # (F,) frames the tracker saw
    speech: slice
    dist: dict  # name -> (F,)
    jerk: float

    @property
    def n_frames(self) -> int:
        return len(self.points)


def recording(db: MotionDatabase, sentence) -> Recording:
    """`sentence` (build_db.SentenceInput) against database `db`.

    Its points are either all the tracked points (the database's are picked by their ids,
    e.g. the 18 markers of a marker-set database) or already the database's points."""
    n = len(sentence.points)
    timing = tidy_phones(sentence.phones, (n - 1) / sentence.fps)
    pts = np.asarray(sentence.points, np.float32)
    if pts.shape[1] != db.n_points:
        pts = pts[:, np.asarray(db.point_ids)]
    pcs = db.project(pts)
    return Recording(
        sentence.id,
        float(sentence.fps),
        timing,
        pts,
        pcs,
        np.asarray(sentence.valid, bool),
        speech_span(timing, n, sentence.fps),
        distances(pts, db.point_ids),
        jerk_rms(pcs, sentence.fps),
    )


def compare(db: MotionDatabase, synth_pcs: np.ndarray, rec: Recording) -> dict:
    """Metrics of a synthesised PC trajectory (F, K) at the recording's frames against it."""
    synth_pcs = np.asarray(synth_pcs, np.float32)
    if synth_pcs.shape != rec.pcs.shape:
        raise ValueError(f"synthesised {synth_pcs.shape} and recorded {rec.pcs.shape} differ in shape")
    v = rec.valid
    sp = np.zeros(rec.n_frames, bool)
    sp[rec.speech] = True
    sp &= v
    out = {}
    for k in range(min(N_PC_METRICS, db.n_pcs)):
        out[f"pc{k + 1}_r"] = pearson(synth_pcs[v, k], rec.pcs[v, k])
        out[f"pc{k + 1}_r_speech"] = pearson(synth_pcs[sp, k], rec.pcs[sp, k])
    pts = db.points(synth_pcs)
    for name, d in distances(pts, db.point_ids).items():
        out[f"{name}_r"] = pearson(d[v], rec.dist[name][v])
        out[f"{name}_r_speech"] = pearson(d[sp], rec.dist[name][sp])
    err2 = np.sum((pts[v] - rec.points[v]) ** 2, axis=2)
    lips = [i for i, p in enumerate(db.point_ids) if int(p) in facemesh.LIPS]
    if lips:
        out["lip_rmse_mm"] = float(np.sqrt(err2[:, lips].mean()))
    out["all_rmse_mm"] = float(np.sqrt(err2.mean()))
    jerk = jerk_rms(synth_pcs, rec.fps)
    out["jerk_ratio"] = jerk / rec.jerk if rec.jerk > 0 else float("nan")
    return out


def served_shares(motion) -> dict:
    """Shares of the phones served (by their own unit) at the triphone, diphone and monophone
    levels (exact or not; a viseme substitute counts at the level that served it)."""
    lev = np.asarray(motion.raw["phone_level"]) // 2  # LEVELS codes: 0-1 tri, 2-3 di, 4-5 mono
    return {f"served_{name}": float(np.mean(lev == i)) for i, name in enumerate(("triphone", "diphone", "monophone"))}


def triphone_coverage(gen, timing, tol: float = EXACT_TRIPHONE_TOL_S) -> tuple[float, float]:
    """Shares of the sentence's triphones that `gen`'s database holds with an onset-duration
    vector within `tol` in every component ("exact", the original's 10 ms), and with any vector.

    A property of the database and the timing, not of the options (a generator with
    exact_tol = 0 still finds these triphones; it just does not prefer the close ones)."""
    ids, b = parse_timing(timing)
    q = gen.substitute[ids]
    n_units = len(ids) - 2
    if n_units < 1:
        return float("nan"), float("nan")
    exact = anyv = 0
    for u in range(n_units):
        key = np.ascontiguousarray(q[u : u + 3])
        if len(gen.index.lookup(3, key)):
            anyv += 1
            vec = np.array([b[u + 1] - b[u], b[u + 2] - b[u], b[u + 3] - b[u]])
            exact += len(gen.index.within(3, key, vec, tol)) > 0
    return exact / n_units, anyv / n_units
