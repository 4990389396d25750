"""The face's life beside the speech: blinks, gaze and head pose, per output frame.

One `LifeTrack` carries them from whatever makes them (the life generator, a recording's
tracked pose) to whatever shows them (the head renderer, the glTF node animation, the ARKit
eye and head columns of the blendshape export, the streaming server). Conventions:

- head_rotation: (F, 3) radians, [yaw, pitch, roll] of the head about its own centre; yaw > 0
  turns the face to its left (the viewer's right), pitch > 0 tilts it up, roll > 0 tips it to
  its left shoulder (right-handed, x to the face's left, y up, z out of the face).
- head_translation: (F, 3) mm, the head's centre from its rest position, same axes.
- blink: (F, 2) eyelid closure of the [left, right] eye, 0 open (rest) .. 1 shut.
- gaze: (F, 2) radians, [yaw, pitch] of both eyes from looking straight ahead (at the camera).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

_SHAPES = {"head_rotation": 3, "head_translation": 3, "blink": 2, "gaze": 2}


@dataclass
class LifeTrack:
    fps: float
    head_rotation: np.ndarray
    head_translation: np.ndarray
    blink: np.ndarray
    gaze: np.ndarray

    def __post_init__(self):
        if not (np.isfinite(self.fps) and self.fps > 0):
            raise InputError(f"life track fps must be a positive number, got {self.fps!r}")
        n = None
        for name, width in _SHAPES.items():
            a = np.ascontiguousarray(getattr(self, name), dtype=np.float32)
            if a.ndim != 2 or a.shape[1] != width:
                raise InputError(f"life track {name} must be (frames, {width}), got {a.shape}")
            if not np.isfinite(a).all():
                raise InputError(f"life track {name} has non-finite values")
            if n is not None and a.shape[0] != n:
                raise InputError(f"life track {name} has {a.shape[0]} frames, the others {n}")
            n = a.shape[0]
            setattr(self, name, a)
        if ((self.blink < 0) | (self.blink > 1)).any():
            raise InputError("life track blink must be in [0, 1]")

    @property
    def n_frames(self) -> int:
        return int(self.blink.shape[0])

    @classmethod
    def still(cls, n_frames: int, fps: float) -> LifeTrack:
        """No blinks, eyes on the camera, the head at rest: what the face did before life."""
        n = int(n_frames)
        z3, z2 = np.zeros((n, 3), np.float32), np.zeros((n, 2), np.float32)
        return cls(float(fps), z3, z3.copy(), z2, z2.copy())

    @classmethod
    def concat(cls, tracks) -> LifeTrack:
        """The tracks (one fps) one after the other."""
        t0 = tracks[0]
        if len(tracks) == 1:
            return t0
        return cls(t0.fps, *(np.concatenate([getattr(t, k) for t in tracks]) for k in _SHAPES))

    def cut(self, start: int, stop: int) -> LifeTrack:
        """Frames start .. stop - 1."""
        s = slice(int(start), int(stop))
        return LifeTrack(self.fps, self.head_rotation[s], self.head_translation[s], self.blink[s], self.gaze[s])

    def fitted(self, n_frames: int) -> LifeTrack:
        """The track cut or held (its last frame repeated) to exactly `n_frames` frames."""
        n = int(n_frames)
        if n == self.n_frames:
            return self
        idx = np.minimum(np.arange(n), max(self.n_frames - 1, 0))
        if self.n_frames == 0:
            return LifeTrack.still(n, self.fps)
        return LifeTrack(self.fps, self.head_rotation[idx], self.head_translation[idx], self.blink[idx], self.gaze[idx])

    def resampled(self, fps: float, n_frames: int | None = None) -> LifeTrack:
        """The track at another frame rate (linear interpolation in time), `n_frames` long
        (default: the same duration), the last frame held beyond the end."""
        if not (np.isfinite(fps) and fps > 0):
            raise InputError(f"life track fps must be a positive number, got {fps!r}")
        if fps == self.fps and (n_frames is None or n_frames == self.n_frames):
            return self
        n = int(round(self.n_frames * fps / self.fps)) if n_frames is None else int(n_frames)
        if self.n_frames == 0:
            return LifeTrack.still(n, fps)
        src = np.arange(self.n_frames) / self.fps
        dst = np.arange(n) / fps

        def at(a: np.ndarray) -> np.ndarray:
            return np.stack([np.interp(dst, src, a[:, j]) for j in range(a.shape[1])], axis=1)

        return LifeTrack(fps, at(self.head_rotation), at(self.head_translation), at(self.blink), at(self.gaze))


def rotation_matrix(angles) -> np.ndarray:
    """(..., 3, 3) rotation matrices of [yaw, pitch, roll] angles (..., 3) in radians, in the
    conventions above: R = Ry(yaw) @ Rx(-pitch) @ Rz(-roll) with the standard right-handed
    axis rotations, applied to column vectors about the head's centre (R @ (0, 0, 1) is where
    the face looks)."""
    a = np.asarray(angles, np.float64)
    yaw, pitch, roll = a[..., 0], -a[..., 1], -a[..., 2]
    cy, sy, cx, sx, cz, sz = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    out = np.empty(a.shape[:-1] + (3, 3))
    # Ry(yaw) @ Rx(pitch') @ Rz(roll'), written out
    out[..., 0, 0] = cy * cz + sy * sx * sz
    out[..., 0, 1] = -cy * sz + sy * sx * cz
    out[..., 0, 2] = sy * cx
    out[..., 1, 0] = cx * sz
    out[..., 1, 1] = cx * cz
    out[..., 1, 2] = -sx
    out[..., 2, 0] = -sy * cz + cy * sx * sz
    out[..., 2, 1] = sy * sz + cy * sx * cz
    out[..., 2, 2] = cy * cx
    return out


def angles_from_matrix(rot) -> np.ndarray:
    """[yaw, pitch, roll] (..., 3) radians of rotation matrices (..., 3, 3): the inverse of
    `rotation_matrix` (pitch within +-90 degrees)."""
    r = np.asarray(rot, np.float64)
    yaw = np.arctan2(r[..., 0, 2], r[..., 2, 2])
    pitch = np.arcsin(np.clip(r[..., 1, 2], -1.0, 1.0))  # -sin(-pitch)
    roll = -np.arctan2(r[..., 1, 0], r[..., 1, 1])
    return np.stack([yaw, pitch, roll], axis=-1)
