"""The face animation description file: how the motion maps onto an animation target.

A description (JSON, ``"format": "thinkhead-face-description"``, ``"version": 1``) says

- which mesh points are which MPEG-4 feature points (``feature_points``), how the face
  animation parameter units are measured on the neutral face (``fapu``) and which FAPs are
  written with which sign (``faps``);
- which named shapes a blendshape target has (``shapes``), each either an explicit
  displacement field (``points`` + ``displacements_mm``) or a ``rule`` that derives one from the
  face's own neutral when the export runs;
- the frame rate of the exports (``fps``, ``null`` = the motion's own) and the units (``"mm"``).

See docs/face_description.md for the format. `load_description` validates a file and raises
`InputError` naming the file and the key at fault; `generate_description` builds the default
(shipped as data/face_description.json) from a neutral face with the documented rules below.

Run ``python -m thinkhead_native.export --neutral MEAN.npy -o FILE.json`` to derive
the default shapes on another neutral face (e.g. a database's mean), or ``--check FILE.json`` to
validate a file.
"""

from __future__ import annotations

import copy
import json
import math
import re
from dataclasses import dataclass, field
from importlib import resources
from typing import NoReturn

import numpy as np

from ... import facemesh as fm
from ...errors import InputError
from ...files import read_text_input

FORMAT = "thinkhead-face-description"
VERSION = 1
AXES = {"x": 0, "y": 1, "z": 2}

# ---------------------------------------------------------------------------------------------
# MPEG-4 feature points on the MediaPipe mesh ("left"/"right" are the speaker's; the speaker's
# left is +x). A feature point is the mean of its listed points (one point for most).
# ---------------------------------------------------------------------------------------------
_LEFT_EYE = (263, 249, 390, 373, 374, 380, 381, 382, 362, 398, 384, 385, 386, 387, 388, 466)
_RIGHT_EYE = (33, 7, 163, 144, 145, 153, 154, 155, 133, 173, 157, 158, 159, 160, 161, 246)
_JAW_LINE = (172, 136, 150, 149, 176, 148, 152, 377, 400, 378, 379, 365, 397)

FEATURE_POINTS = {
    "2.1": ("bottom of the chin", (fm.CHIN,)),
    "2.2": ("middle of the inner upper lip contour", (fm.UPPER_LIP_INNER,)),
    "2.3": ("middle of the inner lower lip contour", (fm.LOWER_LIP_INNER,)),
    "2.4": ("left corner of the inner lip contour", (308,)),
    "2.5": ("right corner of the inner lip contour", (78,)),
    "2.6": ("inner upper lip, midway between 2.2 and 2.4", (311,)),
    "2.7": ("inner upper lip, midway between 2.2 and 2.5", (81,)),
    "2.8": ("inner lower lip, midway between 2.3 and 2.4", (402,)),
    "2.9": ("inner lower lip, midway between 2.3 and 2.5", (178,)),
    "2.10": ("chin boss", (175,)),
    "2.13": ("left corner of the jaw bone", (397,)),
    "2.14": ("right corner of the jaw bone", (172,)),
    "3.1": ("left upper eyelid, middle", (386,)),
    "3.2": ("right upper eyelid, middle", (159,)),
    "3.3": ("left lower eyelid, middle", (374,)),
    "3.4": ("right lower eyelid, middle", (145,)),
    "3.5": ("left iris centre (mean of the left eye contour: the 468-point mesh has no iris)", _LEFT_EYE),
    "3.6": ("right iris centre (mean of the right eye contour)", _RIGHT_EYE),
    "3.7": ("left eye, outer corner", (fm.EYE_OUTER_LEFT,)),
    "3.8": ("right eye, outer corner", (fm.EYE_OUTER_RIGHT,)),
    "3.11": ("left eye, inner corner", (fm.EYE_INNER_LEFT,)),
    "3.12": ("right eye, inner corner", (fm.EYE_INNER_RIGHT,)),
    "4.1": ("left eyebrow, inner end", (336,)),
    "4.2": ("right eyebrow, inner end", (107,)),
    "4.3": ("left eyebrow, middle", (334,)),
    "4.4": ("right eyebrow, middle", (105,)),
    "4.5": ("left eyebrow, outer end", (300,)),
    "4.6": ("right eyebrow, outer end", (70,)),
    "8.1": ("middle of the outer upper lip contour", (fm.UPPER_LIP_OUTER,)),
    "8.2": ("middle of the outer lower lip contour", (fm.LOWER_LIP_OUTER,)),
    "8.3": ("left corner of the outer lip contour", (fm.MOUTH_CORNER_LEFT,)),
    "8.4": ("right corner of the outer lip contour", (fm.MOUTH_CORNER_RIGHT,)),
    "8.5": ("outer upper lip, midway between 8.1 and 8.3", (269,)),
    "8.6": ("outer upper lip, midway between 8.1 and 8.4", (39,)),
    "8.7": ("outer lower lip, midway between 8.2 and 8.3", (405,)),
    "8.8": ("outer lower lip, midway between 8.2 and 8.4", (181,)),
    "8.9": ("left peak of the upper lip (Cupid's bow)", (267,)),
    "8.10": ("right peak of the upper lip (Cupid's bow)", (37,)),
    "9.3": ("nose tip", (fm.NOSE_TIP,)),
    "9.15": ("bottom middle of the nose (subnasale)", (2,)),
}

# FAPU (MPEG-4 face animation parameter units): the distance between two feature points along
# one axis on the neutral face, divided by 1024.
FAPU = {
    "MNS": ("mouth-nose separation", "9.15", "2.2", "y"),
    "MW": ("mouth width", "8.3", "8.4", "x"),
    "ENS": ("eye-nose separation", "3.5", "9.15", "y"),
    "ES": ("eye separation", "3.5", "3.6", "x"),
    "IRISD": ("iris diameter (upper to lower eyelid of the neutral face)", "3.1", "3.3", "y"),
}

# The FAPs written: (number, name, feature point, axis, sign, unit, relative_to).
# value = sign * (p - p_neutral)[axis] / FAPU * 1024, minus the same for `relative_to` if given
# (the lower lip's FAPs are measured relative to the jaw, so that a decoder applying open_jaw
# to the lower lip does not apply the jaw twice).
FAPS = (
    (3, "open_jaw", "2.1", "y", -1, "MNS", None),
    (4, "lower_t_midlip", "2.2", "y", -1, "MNS", None),
    (5, "raise_b_midlip", "2.3", "y", +1, "MNS", "2.1"),
    (6, "stretch_l_cornerlip", "2.4", "x", +1, "MW", None),
    (7, "stretch_r_cornerlip", "2.5", "x", -1, "MW", None),
    (8, "lower_t_lip_lm", "2.6", "y", -1, "MNS", None),
    (9, "lower_t_lip_rm", "2.7", "y", -1, "MNS", None),
    (10, "raise_b_lip_lm", "2.8", "y", +1, "MNS", "2.1"),
    (11, "raise_b_lip_rm", "2.9", "y", +1, "MNS", "2.1"),
    (12, "raise_l_cornerlip", "2.4", "y", +1, "MNS", None),
    (13, "raise_r_cornerlip", "2.5", "y", +1, "MNS", None),
    (14, "thrust_jaw", "2.1", "z", +1, "MNS", None),
    (15, "shift_jaw", "2.1", "x", -1, "MW", None),
    (16, "push_b_lip", "2.3", "z", +1, "MNS", None),
    (17, "push_t_lip", "2.2", "z", +1, "MNS", None),
    (18, "depress_chin", "2.10", "y", +1, "MNS", None),
    (19, "close_t_l_eyelid", "3.1", "y", -1, "IRISD", None),
    (20, "close_t_r_eyelid", "3.2", "y", -1, "IRISD", None),
    (21, "close_b_l_eyelid", "3.3", "y", +1, "IRISD", None),
    (22, "close_b_r_eyelid", "3.4", "y", +1, "IRISD", None),
    (31, "raise_l_i_eyebrow", "4.1", "y", +1, "ENS", None),
    (32, "raise_r_i_eyebrow", "4.2", "y", +1, "ENS", None),
    (33, "raise_l_m_eyebrow", "4.3", "y", +1, "ENS", None),
    (34, "raise_r_m_eyebrow", "4.4", "y", +1, "ENS", None),
    (35, "raise_l_o_eyebrow", "4.5", "y", +1, "ENS", None),
    (36, "raise_r_o_eyebrow", "4.6", "y", +1, "ENS", None),
    (51, "lower_t_midlip_o", "8.1", "y", -1, "MNS", None),
    (52, "raise_b_midlip_o", "8.2", "y", +1, "MNS", "2.1"),
    (53, "stretch_l_cornerlip_o", "8.3", "x", +1, "MW", None),
    (54, "stretch_r_cornerlip_o", "8.4", "x", -1, "MW", None),
    (55, "lower_t_lip_lm_o", "8.5", "y", -1, "MNS", None),
    (56, "lower_t_lip_rm_o", "8.6", "y", -1, "MNS", None),
    (57, "raise_b_lip_lm_o", "8.7", "y", +1, "MNS", "2.1"),
    (58, "raise_b_lip_rm_o", "8.8", "y", +1, "MNS", "2.1"),
    (59, "raise_l_cornerlip_o", "8.3", "y", +1, "MNS", None),
    (60, "raise_r_cornerlip_o", "8.4", "y", +1, "MNS", None),
)

# ---------------------------------------------------------------------------------------------
# Shape rules. A shape is a sum of parts; a part moves the points near its anchors:
#   weight w_i = smoothstep((radius - d_i) / (radius - core))   d_i: distance (on the neutral)
#                                                                from point i to its nearest anchor
#              * gate factors (soft half-spaces, see _gate)
#   displacement_i = w_i * (fixed_mm + radial_mm * u_i)
# where u_i is the unit vector in the x-y plane from the mouth centre to point i (so a negative
# radial x pulls the corners toward the centre, a positive radial y opens the lips vertically).
# ---------------------------------------------------------------------------------------------
REFERENCE = {
    "mouth_center": [fm.UPPER_LIP_INNER, fm.LOWER_LIP_INNER, fm.MOUTH_CORNER_RIGHT, fm.MOUTH_CORNER_LEFT],
    # the line between the lips: least-squares y = a + b x through these points (corners + mids)
    "lip_seam": [fm.MOUTH_CORNER_RIGHT, fm.MOUTH_CORNER_LEFT, fm.UPPER_LIP_INNER, fm.LOWER_LIP_INNER],
    "midline": [fm.UPPER_LIP_OUTER, fm.UPPER_LIP_INNER, fm.LOWER_LIP_INNER, fm.LOWER_LIP_OUTER],
}
_LIPS = list(fm.LIPS)
_L, _R = fm.MOUTH_CORNER_LEFT, fm.MOUTH_CORNER_RIGHT


def _part(
    anchors,
    fixed=(0, 0, 0),
    radial=(0, 0, 0),
    core=3.0,
    radius=12.0,
    lips=None,
    side=None,
    lip_width=6.0,
    side_width=20.0,
):
    part = {
        "anchors": [int(a) for a in anchors],
        "core_mm": core,
        "radius_mm": radius,
        "fixed_mm": [float(v) for v in fixed],
        "radial_mm": [float(v) for v in radial],
    }
    gate = {}
    if lips:
        gate["lips"] = lips
        gate["lips_width_mm"] = lip_width
    if side:
        gate["side"] = side
        gate["side_width_mm"] = side_width
    if gate:
        part["gate"] = gate
    return part


# ARKit-style mouth shapes: name -> rule. Magnitudes are the full (weight 1) displacement in mm.
DEFAULT_RULES = {
    "jawOpen": {
        "parts": [
            _part(_LIPS + list(_JAW_LINE) + [199, 200, 18], fixed=(0, -10, -2.5), core=15, radius=35, lips="lower")
        ]
    },
    "mouthClose": {
        "parts": [_part(_LIPS, fixed=(0, -1.5, 0), lips="upper"), _part(_LIPS, fixed=(0, 3.5, 0.5), lips="lower")]
    },
    "mouthFunnel": {"parts": [_part(_LIPS, fixed=(0, 0, 4), radial=(-2, 2.5, 0))]},
    "mouthPucker": {"parts": [_part(_LIPS, fixed=(0, 0, 6), radial=(-6, -1, 0))]},
    "mouthLeft": {"parts": [_part(_LIPS, fixed=(4, 0, 0), core=4, radius=18)]},
    "mouthRight": {"parts": [_part(_LIPS, fixed=(-4, 0, 0), core=4, radius=18)]},
    "mouthSmileLeft": {"parts": [_part([_L], fixed=(4, 5, -2), core=4, radius=22)]},
    "mouthSmileRight": {"parts": [_part([_R], fixed=(-4, 5, -2), core=4, radius=22)]},
    "mouthStretchLeft": {"parts": [_part([_L], fixed=(5, -2, -1), core=4, radius=22)]},
    "mouthStretchRight": {"parts": [_part([_R], fixed=(-5, -2, -1), core=4, radius=22)]},
    "mouthRollLower": {"parts": [_part(_LIPS, fixed=(0, 1.5, -3), core=2, radius=8, lips="lower")]},
    "mouthRollUpper": {"parts": [_part(_LIPS, fixed=(0, -1.5, -3), core=2, radius=8, lips="upper")]},
    "mouthShrugLower": {"parts": [_part(_LIPS + [18, 200, 199], fixed=(0, 2, 1.5), core=3, radius=15, lips="lower")]},
    "mouthShrugUpper": {"parts": [_part(_LIPS, fixed=(0, 1.5, 0.5), core=2, radius=10, lips="upper")]},
    "mouthPressLeft": {
        "parts": [
            _part([_L, 308], fixed=(0, -1, 0), core=6, radius=20, lips="upper"),
            _part([_L, 308], fixed=(0, 1.5, 0), core=6, radius=20, lips="lower"),
        ]
    },
    "mouthPressRight": {
        "parts": [
            _part([_R, 78], fixed=(0, -1, 0), core=6, radius=20, lips="upper"),
            _part([_R, 78], fixed=(0, 1.5, 0), core=6, radius=20, lips="lower"),
        ]
    },
    "mouthLowerDownLeft": {"parts": [_part(_LIPS, fixed=(0, -4, 0), lips="lower", side="left")]},
    "mouthLowerDownRight": {"parts": [_part(_LIPS, fixed=(0, -4, 0), lips="lower", side="right")]},
    "mouthUpperUpLeft": {"parts": [_part(_LIPS, fixed=(0, 4, 0.5), lips="upper", side="left")]},
    "mouthUpperUpRight": {"parts": [_part(_LIPS, fixed=(0, 4, 0.5), lips="upper", side="right")]},
}

_DEFAULT_NAME = "face_description.json"
_MIN_DISPLACEMENT_MM = 0.005  # smaller displacements are left out of explicit shapes


def smoothstep(t):
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _gate(gate: dict, neutral: np.ndarray, reference: dict) -> np.ndarray:
    w = np.ones(len(neutral))
    if "lips" in gate:
        xs, ys = neutral[reference["lip_seam"], 0], neutral[reference["lip_seam"], 1]
        b, a = np.polyfit(xs, ys, 1) if np.ptp(xs) > 1e-6 else (0.0, ys.mean())
        seam = a + b * neutral[:, 0]
        above = (neutral[:, 1] - seam) / float(gate.get("lips_width_mm", 6.0))
        w *= smoothstep(0.5 + (above if gate["lips"] == "upper" else -above))
    if "side" in gate:
        mid = neutral[reference["midline"], 0].mean()
        right = (neutral[:, 0] - mid) / float(gate.get("side_width_mm", 20.0))
        w *= smoothstep(0.5 + (right if gate["side"] == "left" else -right))
    return w


def derive_shape(rule: dict, neutral, reference: dict | None = None) -> np.ndarray:
    """The dense (N, 3) displacement field (mm) of a shape `rule` on the `neutral` face (N, 3)."""
    neutral = np.asarray(neutral, dtype=np.float64)
    reference = reference or REFERENCE
    center = neutral[reference["mouth_center"]].mean(axis=0)
    u = neutral - center
    u[:, 2] = 0.0
    u /= np.maximum(np.linalg.norm(u, axis=1, keepdims=True), 1e-9)
    out = np.zeros_like(neutral)
    for part in rule["parts"]:
        anchors = neutral[part["anchors"]]
        d = np.linalg.norm(neutral[:, None, :] - anchors[None, :, :], axis=2).min(axis=1)
        core, radius = float(part.get("core_mm", 0.0)), float(part["radius_mm"])
        w = smoothstep((radius - d) / max(radius - core, 1e-9))
        if "gate" in part:
            w = w * _gate(part["gate"], neutral, reference)
        disp = (
            np.asarray(part.get("fixed_mm", (0, 0, 0)), float) + np.asarray(part.get("radial_mm", (0, 0, 0)), float) * u
        )
        out += w[:, None] * disp
    return out


def generate_description(neutral, *, source: str = "", rules: dict | None = None, include_neutral: bool = True) -> dict:
    """A complete version-1 description (as a dict) whose shapes are `rules` derived on `neutral`.

    The shapes are stored explicitly (points + displacements_mm, rounded to 1 µm, displacements
    below 5 µm left out) with the rule that made them, so a user can edit or replace them.
    """
    neutral = np.asarray(neutral, dtype=np.float64)
    if neutral.shape != (fm.N_POINTS, 3):
        raise InputError(f"neutral face must be ({fm.N_POINTS}, 3) points, got {neutral.shape}")
    neutral = np.round(neutral, 2)  # as stored: the shapes are reproducible from the file
    shapes = []
    for name, rule in (rules or DEFAULT_RULES).items():
        disp = derive_shape(rule, neutral)
        keep = np.flatnonzero(np.linalg.norm(disp, axis=1) >= _MIN_DISPLACEMENT_MM)
        shapes.append(
            {
                "name": name,
                "points": keep.tolist(),
                "displacements_mm": np.round(disp[keep], 3).tolist(),
                "rule": copy.deepcopy(rule),
            }
        )
    desc = {
        "format": FORMAT,
        "version": VERSION,
        "units": "mm",
        "coordinates": "face-local: x to the viewer's right (the speaker's left), y up, z toward the viewer",
        "topology": "mediapipe-face-mesh-468",
        "n_points": fm.N_POINTS,
        "fps": None,
        "source": source,
        "feature_points": {k: {"name": n, "points": list(p)} for k, (n, p) in FEATURE_POINTS.items()},
        "fapu": {k: {"name": n, "from": a, "to": b, "axis": ax} for k, (n, a, b, ax) in FAPU.items()},
        "faps": [
            {
                "fap": n,
                "name": name,
                "feature_point": fp,
                "axis": ax,
                "sign": s,
                "fapu": u,
                **({"relative_to": rel} if rel else {}),
            }
            for n, name, fp, ax, s, u, rel in FAPS
        ],
        "reference_points": REFERENCE,
        "shapes": shapes,
    }
    if include_neutral:
        desc["neutral_mm"] = neutral.tolist()
    return desc


# ---------------------------------------------------------------------------------------------
# Loading and validation
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Shape:
    """A named shape: an explicit displacement field, or a rule derived on the face's neutral."""

    name: str
    points: np.ndarray | None  # (P,) int point indices (explicit shapes)
    displacements: np.ndarray | None  # (P, 3) mm
    rule: dict | None = None

    def field(self, neutral: np.ndarray, reference: dict) -> np.ndarray:
        """Dense (N, 3) displacement field in mm."""
        if self.points is not None:
            out = np.zeros((len(neutral), 3))
            out[self.points] = self.displacements
            return out
        assert self.rule is not None  # a shape without explicit points is derived from its rule
        return derive_shape(self.rule, neutral, reference)


@dataclass(frozen=True)
class FapDef:
    fap: int
    name: str
    feature_point: str
    axis: int
    sign: int
    fapu: str
    relative_to: str | None = None


@dataclass(frozen=True)
class FaceDescription:
    path: str
    n_points: int
    fps: float | None
    units: str
    feature_points: dict  # "2.1" -> tuple of point indices
    fapu: dict  # "MNS" -> (from_fp, to_fp, axis index)
    faps: tuple  # FapDef, ...
    shapes: tuple  # Shape, ...
    reference_points: dict
    neutral: np.ndarray | None = None
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def shape_names(self) -> list[str]:
        return [s.name for s in self.shapes]

    def shape_fields(self, neutral) -> np.ndarray:
        """(S, N, 3) displacement fields (mm) of all shapes, derived ones evaluated on `neutral`."""
        neutral = np.asarray(neutral, dtype=np.float64)
        return np.stack([s.field(neutral, self.reference_points) for s in self.shapes])

    def feature_point(self, key: str, points: np.ndarray) -> np.ndarray:
        """Position(s) of feature point `key` in `points` (..., N, 3): the mean of its points."""
        return points[..., list(self.feature_points[key]), :].mean(axis=-2)


class _Checker:
    def __init__(self, path):
        self.path = str(path)

    def fail(self, key: str, msg: str) -> NoReturn:
        raise InputError(f"{self.path}: key '{key}': {msg}")

    def get(self, obj: dict, name: str, key: str, types, required=True, default=None):
        if name not in obj:
            if required:
                self.fail(key, "missing")
            return default
        v = obj[name]
        if not isinstance(v, types) or isinstance(v, bool) and bool not in _tuple(types):
            self.fail(key, f"expected {_type_names(types)}, got {type(v).__name__}")
        return v

    def index(self, v, key, n):
        if not isinstance(v, int) or isinstance(v, bool):
            self.fail(key, f"expected a point index (integer), got {v!r}")
        if not 0 <= v < n:
            self.fail(key, f"point index {v} out of range 0..{n - 1}")
        return v

    def number(self, v, key):
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            self.fail(key, f"expected a finite number, got {v!r}")
        return float(v)

    def vec3(self, v, key):
        if not isinstance(v, list) or len(v) != 3:
            self.fail(key, f"expected a list of 3 numbers [x, y, z], got {v!r}")
        return [self.number(c, f"{key}[{i}]") for i, c in enumerate(v)]

    def indices(self, v, key, n, nonempty=True):
        if not isinstance(v, list) or (nonempty and not v):
            self.fail(key, "expected a non-empty list of point indices")
        return [self.index(p, f"{key}[{i}]", n) for i, p in enumerate(v)]


def _tuple(t):
    return t if isinstance(t, tuple) else (t,)


def _type_names(types):
    names = {
        dict: "an object",
        list: "a list",
        str: "a string",
        int: "an integer",
        float: "a number",
        type(None): "null",
    }
    return " or ".join(names.get(t, t.__name__) for t in _tuple(types))


def _check_rule(c: _Checker, rule, key: str, n: int, reference: dict):
    if not isinstance(rule, dict):
        c.fail(key, "expected an object with 'parts'")
    parts = c.get(rule, "parts", f"{key}.parts", list)
    if not parts:
        c.fail(f"{key}.parts", "expected at least one part")
    for j, part in enumerate(parts):
        pk = f"{key}.parts[{j}]"
        if not isinstance(part, dict):
            c.fail(pk, "expected an object")
        c.indices(c.get(part, "anchors", f"{pk}.anchors", list), f"{pk}.anchors", n)
        radius = c.number(c.get(part, "radius_mm", f"{pk}.radius_mm", (int, float)), f"{pk}.radius_mm")
        core = c.number(part.get("core_mm", 0.0), f"{pk}.core_mm")
        if not 0 <= core < radius:
            c.fail(f"{pk}.radius_mm", f"needs 0 <= core_mm < radius_mm, got core {core}, radius {radius}")
        for name in ("fixed_mm", "radial_mm"):
            if name in part:
                c.vec3(part[name], f"{pk}.{name}")
        if "fixed_mm" not in part and "radial_mm" not in part:
            c.fail(pk, "needs 'fixed_mm' and/or 'radial_mm'")
        gate = part.get("gate", {})
        if not isinstance(gate, dict):
            c.fail(f"{pk}.gate", "expected an object")
        if "lips" in gate and gate["lips"] not in ("upper", "lower"):
            c.fail(f"{pk}.gate.lips", f"expected 'upper' or 'lower', got {gate['lips']!r}")
        if "side" in gate and gate["side"] not in ("left", "right"):
            c.fail(f"{pk}.gate.side", f"expected 'left' or 'right', got {gate['side']!r}")
        for name in ("lips_width_mm", "side_width_mm"):
            if name in gate and c.number(gate[name], f"{pk}.gate.{name}") <= 0:
                c.fail(f"{pk}.gate.{name}", "must be positive")


def parse_description(data, path="<description>") -> FaceDescription:
    """Validate a description already parsed from JSON; `path` names it in error messages."""
    c = _Checker(path)
    if not isinstance(data, dict):
        c.fail("(top level)", "expected a JSON object")
    fmt = c.get(data, "format", "format", str)
    if fmt != FORMAT:
        c.fail("format", f"expected {FORMAT!r}, got {fmt!r}")
    version = c.get(data, "version", "version", int)
    if version != VERSION:
        c.fail("version", f"unsupported version {version} (this reader knows version {VERSION})")
    units = c.get(data, "units", "units", str)
    if units != "mm":
        c.fail("units", f"expected 'mm' (the motion's units), got {units!r}")
    n = c.get(data, "n_points", "n_points", int)
    if n <= 0:
        c.fail("n_points", f"must be positive, got {n}")
    fps = c.get(data, "fps", "fps", (int, float, type(None)), required=False)
    if fps is not None and (c.number(fps, "fps") <= 0):
        c.fail("fps", f"must be positive or null (the motion's own rate), got {fps}")

    reference = dict(REFERENCE)
    ref_in = c.get(data, "reference_points", "reference_points", dict, required=False, default={})
    for name in REFERENCE:
        if name in ref_in:
            reference[name] = c.indices(ref_in[name], f"reference_points.{name}", n)

    fps_in = c.get(data, "feature_points", "feature_points", dict, required=False, default={})
    feature_points = {}
    for k, v in fps_in.items():
        if not isinstance(v, dict):
            c.fail(f"feature_points.{k}", "expected an object with 'points'")
        feature_points[k] = tuple(
            c.indices(c.get(v, "points", f"feature_points.{k}.points", list), f"feature_points.{k}.points", n)
        )

    def fp_ref(v, key):
        if v not in feature_points:
            c.fail(key, f"unknown feature point {v!r} (not in feature_points)")
        return v

    def axis(v, key):
        if v not in AXES:
            c.fail(key, f"expected 'x', 'y' or 'z', got {v!r}")
        return AXES[v]

    fapu = {}
    for k, v in c.get(data, "fapu", "fapu", dict, required=False, default={}).items():
        key = f"fapu.{k}"
        if not isinstance(v, dict):
            c.fail(key, "expected an object with 'from', 'to', 'axis'")
        fapu[k] = (
            fp_ref(c.get(v, "from", f"{key}.from", str), f"{key}.from"),
            fp_ref(c.get(v, "to", f"{key}.to", str), f"{key}.to"),
            axis(c.get(v, "axis", f"{key}.axis", str), f"{key}.axis"),
        )

    faps, seen = [], set()
    for i, v in enumerate(c.get(data, "faps", "faps", list, required=False, default=[])):
        key = f"faps[{i}]"
        if not isinstance(v, dict):
            c.fail(key, "expected an object")
        num = c.get(v, "fap", f"{key}.fap", int)
        if not 3 <= num <= 68:
            c.fail(f"{key}.fap", f"expected a low-level FAP number 3..68, got {num}")
        if num in seen:
            c.fail(f"{key}.fap", f"FAP {num} listed twice")
        seen.add(num)
        sign = c.get(v, "sign", f"{key}.sign", int)
        if sign not in (-1, 1):
            c.fail(f"{key}.sign", f"expected 1 or -1, got {sign}")
        unit = c.get(v, "fapu", f"{key}.fapu", str)
        if unit not in fapu:
            c.fail(f"{key}.fapu", f"unknown FAPU {unit!r} (not in fapu)")
        rel = v.get("relative_to")
        faps.append(
            FapDef(
                num,
                c.get(v, "name", f"{key}.name", str),
                fp_ref(c.get(v, "feature_point", f"{key}.feature_point", str), f"{key}.feature_point"),
                axis(c.get(v, "axis", f"{key}.axis", str), f"{key}.axis"),
                sign,
                unit,
                None if rel is None else fp_ref(rel, f"{key}.relative_to"),
            )
        )
    faps.sort(key=lambda f: f.fap)

    shapes_in = c.get(data, "shapes", "shapes", list)
    if not shapes_in:
        c.fail("shapes", "expected at least one shape")
    shapes, names = [], set()
    for i, s in enumerate(shapes_in):
        key = f"shapes[{i}]"
        if not isinstance(s, dict):
            c.fail(key, "expected an object")
        name = c.get(s, "name", f"{key}.name", str)
        if not name.strip() or "," in name:
            c.fail(f"{key}.name", f"expected a non-empty name without commas, got {name!r}")
        if name in names:
            c.fail(f"{key}.name", f"shape {name!r} defined twice")
        names.add(name)
        key = f"shapes[{i}] ({name})"
        rule = s.get("rule")
        if rule is not None:
            _check_rule(c, rule, f"{key}.rule", n, reference)
        if "points" in s or "displacements_mm" in s:
            pts = c.indices(c.get(s, "points", f"{key}.points", list), f"{key}.points", n)
            disp = c.get(s, "displacements_mm", f"{key}.displacements_mm", list)
            if len(disp) != len(pts):
                c.fail(f"{key}.displacements_mm", f"has {len(disp)} entries for {len(pts)} points")
            if len(set(pts)) != len(pts):
                c.fail(f"{key}.points", "lists a point twice")
            d = np.array([c.vec3(v, f"{key}.displacements_mm[{j}]") for j, v in enumerate(disp)])
            if not np.any(d):
                c.fail(f"{key}.displacements_mm", "all displacements are zero: the shape is empty")
            shapes.append(Shape(name, np.array(pts, dtype=np.int64), d, rule))
        elif rule is not None:
            shapes.append(Shape(name, None, None, rule))
        else:
            c.fail(key, "needs 'points' + 'displacements_mm', or a 'rule' to derive them")

    neutral = None
    if "neutral_mm" in data:
        try:
            neutral = np.array(data["neutral_mm"], dtype=np.float64)
        except (TypeError, ValueError):
            c.fail("neutral_mm", f"expected {n} x 3 numbers")
        if neutral.shape != (n, 3) or not np.isfinite(neutral).all():
            c.fail("neutral_mm", f"expected {n} x 3 finite numbers, got shape {neutral.shape}")
    return FaceDescription(
        str(path),
        n,
        None if fps is None else float(fps),
        units,
        feature_points,
        fapu,
        tuple(faps),
        tuple(shapes),
        reference,
        neutral,
        data,
    )


def load_description(path=None) -> FaceDescription:
    """Load and validate a description file (None: the shipped default)."""
    if path is None:
        ref = resources.files("thinkhead_native").joinpath("data/" + _DEFAULT_NAME)
        with ref.open("r", encoding="utf-8") as f:
            text = f.read()
        path = f"<default {_DEFAULT_NAME}>"
    else:
        text = read_text_input(path, "face description")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}:{exc.lineno}: not valid JSON ({exc.msg})") from None
    return parse_description(data, path)


def as_description(description) -> FaceDescription:
    """Accept None (the default), a path, a parsed dict or a FaceDescription."""
    if isinstance(description, FaceDescription):
        return description
    if isinstance(description, dict):
        return parse_description(description)
    return load_description(description)


def dump_description(desc: dict) -> str:
    """JSON text of a description: one shape point / displacement / neutral point per line."""
    text = json.dumps(desc, indent=1)
    # Collapse the innermost number lists ([x, y, z] and index lists) onto one line each.
    return (
        re.sub(
            r"\[\s*([-0-9.e, \n]+?)\s*\]",
            lambda m: "[" + ", ".join(v.strip() for v in m.group(1).split(",")) + "]",
            text,
        )
        + "\n"
    )
