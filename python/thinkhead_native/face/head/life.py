"""A LifeTrack on the whole head: eyelids, eyeballs and the head's pose.

- blink: the asset's eyeBlinkLeft / eyeBlinkRight Face Units at the track's closure (weight 1
  shuts the lid), added to the retargeted vertices;
- gaze: each eyeball's vertices turned about its centre (the renderer's iris follows them);
- head pose: a rigid model matrix (rotation about the asset's face-local origin, the centroid of
  the registered stable points where the capture measured it, then the translation) that the
  head renderer puts between the head and its camera, so the teeth, tongue, mouth cavity and
  hair turn with the skin and the lights stay with the camera.
"""

from __future__ import annotations

import numpy as np

from ... import facemesh
from ...motion.life import LifeTrack, rotation_matrix
from .asset import HeadAsset


class HeadLife:
    """What a LifeTrack does to one head asset (see the module docstring)."""

    def __init__(self, head: HeadAsset):
        self.head = head
        self._blink = [head.face_unit(f"eyeBlink{side}") for side in ("Left", "Right")]
        self._eyes = []
        for side in ("left", "right"):
            self._eyes.append(
                (head.part(f"eye_{side}").vertex_slice, np.asarray(head.joints[f"eye_{side}"], np.float64))
            )
        self.pivot = head.registered_points()[list(facemesh.STABLE)].mean(0).astype(np.float64)

    def eyes(self, vertices: np.ndarray, blink, gaze) -> np.ndarray:
        """The vertices (N, 3) with the lids closed by `blink` [left, right] (0..1) and the eyes
        turned by `gaze` [yaw, pitch] (rad); a new array."""
        v = np.array(vertices, np.float32, copy=True)
        for (rows, delta), w in zip(self._blink, np.asarray(blink, np.float64)):
            if w > 0:
                v[rows] += np.float32(w) * delta
        g = np.asarray(gaze, np.float64)
        if np.any(g):
            rot = rotation_matrix([g[0], g[1], 0.0])
            for eye, centre in self._eyes:
                v[eye] = ((v[eye] - centre) @ rot.T + centre).astype(np.float32)
        return v

    def model_matrix(self, rotation, translation) -> np.ndarray:
        """4x4 head-to-world matrix of one frame's [yaw, pitch, roll] (rad) and translation (mm)."""
        m = np.eye(4)
        rot = rotation_matrix(np.asarray(rotation, np.float64))
        m[:3, :3] = rot
        m[:3, 3] = self.pivot - rot @ self.pivot + np.asarray(translation, np.float64)
        return m

    def frame(self, life: LifeTrack, k: int, vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(vertices, model matrix) of frame `k` of `life` on one frame's head vertices (a track
        shorter than the frames holds its last frame)."""
        j = min(k, life.n_frames - 1)
        return (
            self.eyes(vertices, life.blink[j], life.gaze[j]),
            self.model_matrix(life.head_rotation[j], life.head_translation[j]),
        )
