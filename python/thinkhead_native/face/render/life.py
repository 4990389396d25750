"""A LifeTrack on the mask (the database's 468-point face mesh): eyelids and the head's pose.

- blink: each upper-lid contour point moves toward its lower-lid partner by the eye's closure
  (1 meets the lower lid; the lid line between the corners, Face Mesh indices below);
- head pose: the points turned about the face-local origin, the centroid of the stable points
  (`facemesh.STABLE`, the same pivot convention as the whole head's `face.head.life.HeadLife`),
  by R = Ry(yaw) Rx(-pitch) Rz(-roll) (`motion.life.rotation_matrix`), then translated;
- gaze: the mask has no eyeballs (the eye holes are flat caps), so it is not shown.
"""

from __future__ import annotations

import numpy as np

from ... import facemesh
from ...motion.life import LifeTrack, rotation_matrix

#: (upper-lid point, lower-lid point) pairs along each eye's opening, corner to corner, for the
#: [left, right] eye of a LifeTrack's blink (the subject's own left: Face Mesh 263..362).
LID_PAIRS = (
    ((466, 249), (388, 390), (387, 373), (386, 374), (385, 380), (384, 381), (398, 382)),
    ((246, 7), (161, 163), (160, 144), (159, 145), (158, 153), (157, 154), (173, 155)),
)
N_POINTS = 468


class MaskLife:
    """What a LifeTrack does to the mask's points (see the module docstring)."""

    def applies(self, points) -> bool:
        return np.shape(points)[-2:] == (N_POINTS, 3)

    def frame(self, points, blink, rotation, translation) -> np.ndarray:
        """One frame's points (468, 3) with the lids closed by `blink` [left, right] (0..1) and
        the head turned by `rotation` [yaw, pitch, roll] (rad) about the stable points' centroid
        and moved by `translation` (mm); a new float32 array."""
        p = np.array(points, np.float64, copy=True)
        for pairs, w in zip(LID_PAIRS, np.asarray(blink, np.float64)):
            if w > 0:
                up, low = (list(x) for x in zip(*pairs))
                p[up] += w * (p[low] - p[up])
        rot = np.asarray(rotation, np.float64)
        move = np.asarray(translation, np.float64)
        if np.any(rot) or np.any(move):
            pivot = p[list(facemesh.STABLE)].mean(0)
            p = (p - pivot) @ rotation_matrix(rot).T + pivot + move
        return p.astype(np.float32)

    def frames(self, life: LifeTrack, points):
        """The points of each frame over an iterable of (468, 3) frames (the last life frame
        held beyond the track's end)."""
        for i, pts in enumerate(points):
            j = min(i, life.n_frames - 1)
            yield self.frame(pts, life.blink[j], life.head_rotation[j], life.head_translation[j])
