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

    def fitted(self, n_frames: int) -> LifeTrack:
        """The track cut or held (its last frame repeated) to exactly `n_frames` frames."""
        n = int(n_frames)
        if n == self.n_frames:
            return self
        idx = np.minimum(np.arange(n), max(self.n_frames - 1, 0))
        if self.n_frames == 0:
            return LifeTrack.still(n, self.fps)
        return LifeTrack(self.fps, self.head_rotation[idx], self.head_translation[idx], self.blink[idx], self.gaze[idx])
