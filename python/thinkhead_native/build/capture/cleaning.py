"""Cleaning of one tracked sentence: head motion removed, garbage frames found, gaps filled.

A frame is a gap when Face Mesh found no face or the frame is judged garbage (its stable-point
fit residual far above the sentence's usual value, or its mouth jumping away from both
neighbours); short gaps are filled, long ones leave the sentence out with a reason
(docs/capture.md gives the rules and the values measured on GRID s1).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ... import facemesh
from ...errors import InputError
from .rigid import SpeakerReference, rigid_remove, sentence_scale, speaker_reference, to_y_up
from .tracking import Tracking

#: Interior gaps up to this many frames are linearly interpolated.
MAX_INTERIOR_GAP = 6
#: Garbage detection (values from GRID s1, docs/capture.md): a frame is garbage when
#: its stable-point rms residual exceeds the sentence's median by more than max(K * robust std,
#: RESIDUAL_JUMP_MM), or its mouth points jump away from both neighbours by more than
#: max(median + K * robust std, MOUTH_SPIKE_MM) on average; a sentence whose median residual
#: exceeds RESIDUAL_SENTENCE_MM is left out (a damaged video: smeared frames still give a "face").
OUTLIER_K = 6.0
RESIDUAL_JUMP_MM = 1.5
MOUTH_SPIKE_MM = 5.0
RESIDUAL_SENTENCE_MM = 2.0


@dataclass
class SentenceMotion:
    """Face motion of one sentence, ready for the database builder.

    points: (F, 468, 3) float32, mm, face-local (x right, y up, z toward the viewer, origin at the
    reference's stable-point centroid), gaps filled; valid: (F,) bool, True where the frame was
    tracked and accepted (False = interpolated or held); n_interpolated = number of filled frames;
    left_out_reason: None when usable, else one line why the builder must skip it (its points may
    then hold NaN). Frame i is at time i / fps (GRID: 25 fps; a few videos have 74 frames, so
    use n_frames, not the audio length).
    """

    id: str
    fps: float
    points: np.ndarray
    valid: np.ndarray
    n_interpolated: int
    left_out_reason: str | None = None
    residual_mm: np.ndarray | None = field(default=None, repr=False)  # (F,) rms stable-point fit residual
    rotation: np.ndarray | None = field(default=None, repr=False)  # (F,3,3) head rotation removed
    translation: np.ndarray | None = field(default=None, repr=False)  # (F,3) mm
    video: str | None = None
    mm_per_px: float = float("nan")  # the sentence's scale (see `sentence_scale`)

    @property
    def n_frames(self) -> int:
        return int(self.valid.shape[0])

    @property
    def times(self) -> np.ndarray:
        """Frame times in seconds (frame i at i / fps)."""
        return np.arange(self.n_frames) / self.fps

    @property
    def ok(self) -> bool:
        return self.left_out_reason is None


def _robust_outliers(x: np.ndarray, floor: float, k: float = OUTLIER_K, relative: bool = False):
    """x > max(median + k*robust std, floor); with `relative`, x > median + max(k*std, floor)."""
    ok = np.isfinite(x)
    if ok.sum() < 5:
        return np.zeros(x.shape, bool)
    med = np.median(x[ok])
    sigma = 1.4826 * np.median(np.abs(x[ok] - med))
    thr = med + max(k * sigma, floor) if relative else max(med + k * sigma, floor)
    return ok & (x > thr)


def garbage_frames(local: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Frames judged smeared/garbage: fit residual outliers and mouth spikes (docs/capture.md)."""
    bad = _robust_outliers(residual, RESIDUAL_JUMP_MM, relative=True)
    lips = local[:, list(facemesh.LIPS)]
    f = local.shape[0]
    # spike: the mouth jumps away from BOTH neighbours (an isolated wrong frame)
    jump = np.full(f, np.nan)
    for i in range(1, f - 1):
        a, b, c = lips[i - 1], lips[i], lips[i + 1]
        if np.isfinite(a).all() and np.isfinite(b).all() and np.isfinite(c).all():
            mid = 0.5 * (a + c)
            jump[i] = float(np.mean(np.linalg.norm(b - mid, axis=1)))
    spike = _robust_outliers(jump, MOUTH_SPIKE_MM)
    # a spike also makes its neighbours look half as bad: keep only the local maxima
    j = np.nan_to_num(jump, nan=0.0)
    left = np.concatenate([[0.0], j[:-1]])
    right = np.concatenate([j[1:], [0.0]])
    return bad | (spike & (j >= left) & (j >= right))


def _runs(mask: np.ndarray):
    """(start, stop) of the runs of True in a bool array."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def fill_gaps(points: np.ndarray, valid: np.ndarray, fps: float, speech=None,
              max_gap: int = MAX_INTERIOR_GAP):
    """Fill the frames where `valid` is False; returns (filled points, n_filled, reason or None).

    Interior gaps <= `max_gap` frames: linear interpolation. Leading/trailing gaps: hold the nearest
    valid frame if `speech` = (first word start s, last word end s) shows they lie in silence
    (a frame i covers [i/fps, (i+1)/fps)); without `speech`, they are held only up to `max_gap`.
    """
    out = np.array(points, copy=True)
    valid = np.asarray(valid, bool)
    f = valid.shape[0]
    idx = np.flatnonzero(valid)
    if idx.size < 2:
        return out, 0, f"face tracked in only {idx.size} of {f} frames"
    n = 0
    for a, b in _runs(~valid):
        if a == 0:  # leading gap: frames [0, b)
            if speech is not None:
                fits = b / fps <= speech[0] + 1e-9
            else:
                fits = b <= max_gap
            if not fits:
                where = f"first word starts at {speech[0]:.2f} s" if speech is not None else \
                    f"more than {max_gap} frames"
                return out, n, f"no face in the first {b} frames ({b / fps:.2f} s; {where})"
            out[:b] = out[b]
        elif b == f:  # trailing gap: frames [a, f)
            if speech is not None:
                fits = a / fps >= speech[1] - 1e-9
            else:
                fits = f - a <= max_gap
            if not fits:
                where = f"last word ends at {speech[1]:.2f} s" if speech is not None else \
                    f"more than {max_gap} frames"
                return out, n, f"no face in the last {f - a} frames (from {a / fps:.2f} s; {where})"
            out[a:] = out[a - 1]
        else:
            if b - a > max_gap:
                return out, n, (f"gap of {b - a} frames without a usable face at frames {a}-{b - 1} "
                                f"({a / fps:.2f}-{b / fps:.2f} s; at most {max_gap} are interpolated)")
            w = (np.arange(a, b) - (a - 1)) / (b - (a - 1))
            out[a:b] = (1 - w)[:, None, None] * out[a - 1] + w[:, None, None] * out[b]
        n += b - a
    return out, n, None


def motion_from_tracking(tr: Tracking, reference: SpeakerReference | None = None, speech=None,
                         sentence_id: str | None = None) -> SentenceMotion:
    """Head-motion removal, mm scale, garbage detection and gap filling for one tracked sentence.

    `reference`: the speaker's (`speaker_reference`); None builds one from this sentence alone.
    `speech`: (first word start, last word end) in seconds, to decide whether leading/trailing
    gaps lie in silence (see `fill_gaps`).
    """
    sid = sentence_id or Path(tr.path).stem
    f = tr.n_frames
    empty = SentenceMotion(sid, tr.fps, np.full((f, facemesh.N_POINTS, 3), np.nan, np.float32),
                           np.zeros(f, bool), 0, None, np.full(f, np.nan), None, None, tr.path)
    if tr.found.sum() < 2:
        empty.left_out_reason = f"no face found in {f - int(tr.found.sum())} of {f} frames"
        return empty
    if reference is None:
        reference = speaker_reference([tr], min_found=0.0)
    scale = sentence_scale(tr, reference)
    pts = to_y_up(tr.points) * scale
    local, rots, trans, res = rigid_remove(pts, reference.stable, tr.found)
    bad = garbage_frames(local, res)
    valid = tr.found & ~bad
    filled, n, reason = fill_gaps(local, valid, tr.fps, speech)
    med = float(np.nanmedian(res))
    if reason is None and med > RESIDUAL_SENTENCE_MM:
        reason = (f"the stable points fit badly (median rms residual {med:.1f} mm > "
                  f"{RESIDUAL_SENTENCE_MM} mm): smeared or damaged video")
    return SentenceMotion(sid, tr.fps, filled.astype(np.float32), valid, n, reason,
                          res.astype(np.float32), rots.astype(np.float32), trans.astype(np.float32),
                          tr.path, scale)


def pick_texture_frame(motion: SentenceMotion, max_angle_deg: float = 5.0) -> int:
    """The frame to texture with: tracked, near frontal (head rotation small), mouth most closed.

    The mouth opening is the inner-lip gap (13-14) plus a little of the lip width to prefer a
    neutral (unspread) mouth. Raises InputError when no frame qualifies.
    """
    ok = motion.valid.copy()
    if motion.rotation is not None:
        cosang = np.clip((np.trace(motion.rotation, axis1=1, axis2=2) - 1) / 2, -1, 1)
        ang = np.degrees(np.arccos(np.nan_to_num(cosang, nan=-1.0)))
        frontal = ok & (ang <= max_angle_deg)
        if frontal.any():
            ok = frontal
    if not ok.any():
        raise InputError(f"{motion.id}: no tracked frame to take the texture from")
    p = motion.points
    gap = np.linalg.norm(p[:, facemesh.UPPER_LIP_INNER] - p[:, facemesh.LOWER_LIP_INNER], axis=1)
    score = np.where(ok, gap, np.inf)
    return int(np.argmin(score))
