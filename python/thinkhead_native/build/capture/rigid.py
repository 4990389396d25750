"""Head-motion removal: one reference shape for a speaker, a scale per sentence, a rigid fit per frame.

The stable points (`facemesh.STABLE`: forehead, nose bridge, eye corners, temples) do not move
with speech; fitting them onto the speaker's reference removes the head's motion from all
468 points and puts them in face-local millimetres (docs/capture.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ... import facemesh
from ...errors import InputError
from ...files import atomic_output
from ...motion.life import angles_from_matrix
from .tracking import Tracking


def kabsch(src: np.ndarray, dst: np.ndarray):
    """Rotation R and translation t minimising sum |R @ src_i + t - dst_i|^2 (no scale).

    src, dst: (N, 3). Returns (R (3,3), t (3,)). A reflection is never returned.
    """
    src = np.asarray(src, np.float64)
    dst = np.asarray(dst, np.float64)
    cs, cd = src.mean(0), dst.mean(0)
    hmat = (src - cs).T @ (dst - cd)
    u, _, vt = np.linalg.svd(hmat)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rot, cd - rot @ cs


def to_y_up(pix: np.ndarray) -> np.ndarray:
    """Image pixels (x right, y down, z away) -> (x right, y up, z toward the viewer): a proper rotation."""
    out = np.array(pix, np.float64, copy=True)
    out[..., 1] *= -1.0
    out[..., 2] *= -1.0
    return out


@dataclass
class SpeakerReference:
    """One speaker's reference: STABLE points' mean shape (mm, face-local) and the mm-per-pixel scale."""

    stable: np.ndarray  # (len(STABLE), 3) float64, mm, face-local, centroid at the origin
    mm_per_px: float
    n_sentences: int = 0

    def save(self, path) -> None:
        with atomic_output(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, stable=self.stable, mm_per_px=self.mm_per_px, n_sentences=self.n_sentences)

    @classmethod
    def load(cls, path) -> "SpeakerReference":
        with np.load(path) as z:
            return cls(z["stable"].astype(np.float64), float(z["mm_per_px"]), int(z["n_sentences"]))


_STABLE = np.array(facemesh.STABLE)
_S_EYE_R = facemesh.STABLE.index(facemesh.EYE_OUTER_RIGHT)
_S_EYE_L = facemesh.STABLE.index(facemesh.EYE_OUTER_LEFT)


def _orient(shape: np.ndarray) -> np.ndarray:
    """Put a stable-point shape into face-local axes: origin at its centroid, x along the eye corners."""
    s = shape - shape.mean(0)
    x = s[_S_EYE_L] - s[_S_EYE_R]
    x /= np.linalg.norm(x)
    y = np.array([0.0, 1.0, 0.0]) - x[1] * x
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    return s @ np.stack([x, y, z], axis=1)


def _procrustes_mean(shapes: np.ndarray, iterations: int = 5) -> np.ndarray:
    """Generalised Procrustes mean (rotation + translation) of (K, S, 3) shapes."""
    mean = _orient(shapes[0])
    for _ in range(iterations):
        fitted = []
        for sh in shapes:
            rot, t = kabsch(sh, mean)
            fitted.append(sh @ rot.T + t)
        mean = _orient(np.mean(fitted, axis=0))
    return mean


def _sentence_stable_shape(tr: Tracking) -> np.ndarray:
    """A sentence's stable-point shape (y-up pixels): per-frame rigid alignment, then the
    per-point median over the frames with a face (robust to a few bad frames)."""
    sp = to_y_up(tr.points[tr.found][:, _STABLE])
    base = _orient(np.median(sp, axis=0))
    al = []
    for fr in sp:
        rot, t = kabsch(fr, base)
        al.append(fr @ rot.T + t)
    return np.median(np.array(al), axis=0)


def similarity_scale(src: np.ndarray, dst: np.ndarray) -> float:
    """The scale s of the best similarity fit s*R@src+t ~ dst (least squares)."""
    rot, _ = kabsch(src, dst)
    a = (np.asarray(src, np.float64) - np.mean(src, 0)) @ rot.T
    b = np.asarray(dst, np.float64) - np.mean(dst, 0)
    return float(np.sum(a * b) / np.sum(a * a))


def _biocular(shape: np.ndarray) -> float:
    return float(np.linalg.norm(shape[_S_EYE_L] - shape[_S_EYE_R]))


def speaker_reference(trackings, max_sentences: int = 200, min_found: float = 0.9) -> SpeakerReference:
    """ONE reference shape for a speaker from its sentences' trackings (docs/capture.md).

    Each sentence (up to `max_sentences` with a face in at least `min_found` of their frames)
    gives its median stable shape, scaled to the biocular width; the reference is their
    Procrustes mean, scaled so its outer eye corners are BIOCULAR_WIDTH_MM apart.
    `mm_per_px` is the median of the sentences' own scales (for information: each sentence is
    scaled on its own, `sentence_scale`).
    """
    shapes, scales = [], []
    for tr in trackings:
        if tr is None or tr.found.sum() < 2 or tr.found.mean() < min_found:
            continue
        sh = _sentence_stable_shape(tr)
        k = facemesh.BIOCULAR_WIDTH_MM / _biocular(sh)
        shapes.append(sh * k)
        scales.append(k)
        if len(shapes) >= max_sentences:
            break
    if not shapes:
        raise InputError(f"no sentence has a face tracked in at least {min_found:.0%} of its "
                         "frames: cannot build the speaker reference")
    mean = _procrustes_mean(np.array(shapes))
    mean *= facemesh.BIOCULAR_WIDTH_MM / _biocular(mean)
    return SpeakerReference(mean, float(np.median(scales)), len(shapes))


def sentence_scale(tr: Tracking, reference: SpeakerReference) -> float:
    """Millimetres per pixel for one sentence: the scale that best fits its median stable shape
    onto the reference (similarity Procrustes over all STABLE points)."""
    return similarity_scale(_sentence_stable_shape(tr), reference.stable)


def rigid_remove(points_mm: np.ndarray, reference_stable: np.ndarray, present=None):
    """Remove head motion: fit each frame's STABLE points onto `reference_stable` (Kabsch).

    points_mm: (F, 468, 3) in y-up axes, already scaled to mm. Returns (local (F,468,3) float64,
    R (F,3,3), t (F,3), residual (F,) rms mm); frames not `present` are NaN.
    """
    f = points_mm.shape[0]
    present = np.ones(f, bool) if present is None else np.asarray(present, bool)
    out = np.full(points_mm.shape, np.nan)
    rots = np.full((f, 3, 3), np.nan)
    trans = np.full((f, 3), np.nan)
    res = np.full(f, np.nan)
    for i in np.flatnonzero(present):
        rot, t = kabsch(points_mm[i, _STABLE], reference_stable)
        out[i] = points_mm[i] @ rot.T + t
        rots[i], trans[i] = rot, t
        res[i] = np.sqrt(np.mean(np.sum((out[i, _STABLE] - reference_stable) ** 2, axis=1)))
    return out, rots, trans, res


def head_pose(rotations: np.ndarray, translations: np.ndarray, valid=None) -> np.ndarray:
    """The head pose per frame that `rigid_remove` took out: (F, 6) float32, [yaw, pitch, roll]
    radians (motion.life conventions) and the face-local origin's position in the camera's
    y-up axes, mm (the sentence's scale; z from Face Mesh's relative depth).

    rotations (F, 3, 3), translations (F, 3): the fit local = R @ camera + t, so the head's own
    rotation is R^T and its centre -R^T t. Frames not `valid` (or NaN) are linearly interpolated
    from the valid ones (held before the first and after the last).
    """
    rot = np.asarray(rotations, np.float64)
    t = np.asarray(translations, np.float64)
    f = rot.shape[0]
    ok = np.isfinite(rot).all(axis=(1, 2)) & np.isfinite(t).all(axis=1)
    if valid is not None:
        ok &= np.asarray(valid, bool)
    out = np.zeros((f, 6), np.float64)
    if not ok.any():
        return out.astype(np.float32)
    head = np.transpose(rot[ok], (0, 2, 1))
    out[ok, :3] = angles_from_matrix(head)
    out[ok, 3:] = -np.einsum("fij,fj->fi", head, t[ok])
    if not ok.all():
        frames, good = np.arange(f), np.flatnonzero(ok)
        for j in range(6):
            out[:, j] = np.interp(frames, good, out[good, j])
    return out.astype(np.float32)
