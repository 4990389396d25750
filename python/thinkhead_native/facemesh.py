"""Topology of the MediaPipe Face Mesh (468 points): triangles, named points, marker sets.

The triangles (852) are recovered from MediaPipe's FACEMESH_TESSELATION edge list
(Apache 2.0) as its 3-cliques, less the two that are not faces, and wound
consistently: counter-clockwise on screen for a frontal face in image coordinates
(x right, y down), i.e. clockwise once y points up. They ship as
`data/facemesh_triangles.npy` so that nothing at run time needs mediapipe.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

import numpy as np

N_POINTS = 468

# Named landmarks (indices into the 468 points). "Left"/"right" are the speaker's.
UPPER_LIP_INNER = 13
LOWER_LIP_INNER = 14
UPPER_LIP_OUTER = 0
LOWER_LIP_OUTER = 17
MOUTH_CORNER_RIGHT = 61
MOUTH_CORNER_LEFT = 291
EYE_OUTER_RIGHT = 33
EYE_OUTER_LEFT = 263
EYE_INNER_RIGHT = 133
EYE_INNER_LEFT = 362
NOSE_TIP = 1
NOSE_BRIDGE = 168
FOREHEAD = 10
CHIN = 152

# Inner and outer lip contours (MediaPipe's FACEMESH_LIPS point set).
LIPS = (
    0,
    13,
    14,
    17,
    37,
    39,
    40,
    61,
    78,
    80,
    81,
    82,
    84,
    87,
    88,
    91,
    95,
    146,
    178,
    181,
    185,
    191,
    267,
    269,
    270,
    291,
    308,
    310,
    311,
    312,
    314,
    317,
    318,
    321,
    324,
    375,
    402,
    405,
    409,
    415,
)

# Points that speech does not move (forehead, nose bridge, eye corners, temples): the
# rigid fit that removes head motion uses only these.
STABLE = (10, 151, 9, 8, 168, 6, 197, 195, 109, 338, 67, 297, 33, 263, 133, 362, 127, 356, 21, 251, 54, 284, 103, 332)

# An 18-point set like the original's motion-capture markers: lips, chin, jaw, cheeks.
MARKERS_18 = (
    0,
    17,
    61,
    291,
    40,
    270,
    91,
    321,
    13,
    14,  # lips: outer mid, corners, sides; inner mid
    152,
    199,  # chin
    172,
    397,
    136,
    365,  # jaw line
    205,
    425,
)  # cheeks
MARKER_SETS = {"mesh": tuple(range(N_POINTS)), "18": MARKERS_18}

# Face-size normalisation: the outer eye corners (exocanthion to exocanthion) are set
# to this many millimetres, a typical adult value (biocular width ~ 88-92 mm).
BIOCULAR_WIDTH_MM = 90.0


@lru_cache(maxsize=1)
def triangles() -> np.ndarray:
    """(852, 3) int32 triangles over the 468 points."""
    with resources.files("thinkhead_native").joinpath("data/facemesh_triangles.npy").open("rb") as f:
        return np.load(f).astype(np.int32)
