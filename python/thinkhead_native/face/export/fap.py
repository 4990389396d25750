"""MPEG-4 facial animation parameters (FAPs) as a classic ASCII .fap file.

File layout (MPEG-4 FBA, FAP file version 2.1):

    # comment lines (FAPU values in mm, the FAPs written, sign conventions)
    2.1 <name> <fps> <nframes>
    <68 mask values 0/1>            one pair of lines per frame
    <frame> <value of each FAP whose mask is 1, in FAP order>

Values are integers in FAPU: the feature point's displacement from the neutral face along the
FAP's axis, times its sign, divided by the FAPU (a distance on the neutral face / 1024). The
description's `faps` table says which feature point, axis, sign and unit each FAP uses, and which
FAPs are relative to the jaw. The standard's direction rules are kept:

- unidirectional FAPs (`UNIDIRECTIONAL`: open_jaw, thrust_jaw, ...) are never negative (a jaw
  above its rest is 0, not a negative opening);
- thrust_jaw is the chin's forward motion beyond what the opening itself brings: opening the
  jaw swings the chin down and back (the description's jawOpen shape says how much per mm, at
  feature point 2.1), so that part is taken out rather than counted twice.

- every value is within its FAP's range and changes from frame to frame by no more than the
  P-frame range (ISO/IEC 14496-2 Annex C, Table C-1: `fap_range`, `fap_max_change`);
- with a life track the head's rotation is sent as FAPs 48-50 (head_pitch, head_yaw, head_roll,
  AU = 1e-5 rad, `HEAD_FAPS` for the signs).

FAP 1 (viseme) is sent when visemes are given (`write_fap(..., visemes=...)`): as XFace's reader
takes it, four integers lead the frame's values: viseme_select1, viseme_select2, viseme_blend
(0..63: the face is select1 * blend/63 + select2 * (1 - blend/63)) and viseme_def (0). The viseme
of the frame's phone is select1; towards its neighbours it blends half way, so the blend is
continuous at every boundary. FAP 2 (expression) follows as six integers, XFace's
ExpressionStruct: expression_select1, expression_intensity1 (0..63), expression_select2,
expression_intensity2, init_face (0), expression_def (0); the face's expression is
expression1 * intensity1/63 + expression2 * intensity2/63. The motion carries no emotion, so
by default it is the neutral face (0 0 0 0 0 0); `expression=` sets one (`expression_fap`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError
from ...files import atomic_output
from .blendshapes import shape_matrix
from .speech import MPEG4_VISEME_NUMBER

N_FAPS = 68
#: FAPs the standard defines in one direction only (values >= 0): open_jaw, thrust_jaw,
#: lift_l_cheek, lift_r_cheek, tongue_roll.
UNIDIRECTIONAL = frozenset({3, 14, 41, 42, 47})
#: How many values FAP 1 (viseme) and FAP 2 (expression) take in a frame line.
HIGH_LEVEL_VALUES = {1: 4, 2: 6}

# ISO/IEC 14496-2 Annex C, Table C-1: each FAP's quantiser step size and the largest quantised
# value of an I frame and of a P frame (the change from the previous frame), as the MPEG-4 FBA
# codec carries them: visage|SDK's FBA decoder (FBADecoder.cpp, CFBADecoder::init: QP/IQP and
# Idefault_min/max, default_min/max, its "-edp" defaults from the reference codec), its encoder
# (FBAEncoder.cpp, fba_cooondef_QP) with the same step sizes. A FAP's value (FAPU) is its
# quantised value times the step (times FAP_QUANT, which the quantised ranges are divided by, so
# the value range does not depend on it): decoder value = symbol * QP * fap_quant with
# |symbol| <= max / fap_quant. The I-frame range bounds the value, the P-frame range its change
# from one frame to the next.
#: Quantiser step size of FAPs 1..68.
FAP_STEP = (
    (1, 1, 4, 2, 2, 2, 2, 2, 2, 2)
    + (2, 2, 2, 1, 1, 1, 1, 1, 1, 1)
    + (1, 1, 128, 128, 128, 128, 1, 1, 1, 1)
    + (2, 2, 2, 2, 2, 2, 1, 1, 2, 2)
    + (2, 2, 1, 1, 1, 1, 512, 170, 170, 170)
    + (2, 2, 2, 2, 2, 2, 2, 2, 2, 2)
    + (1, 1, 1, 1, 1, 1, 1, 1)
)
#: (first FAP, last FAP, I-frame max |quantised value|, P-frame max |quantised change|).
_QUANTISED_RANGES = (
    (3, 3, 1080, 360), (4, 4, 600, 180), (5, 5, 1860, 600), (6, 9, 600, 180),
    (10, 11, 1860, 600), (12, 14, 600, 180), (15, 17, 1080, 360), (18, 18, 420, 180),
    (19, 20, 1080, 600), (21, 22, 600, 240), (23, 24, 1200, 420), (25, 26, 900, 300),
    (27, 28, 600, 180), (29, 30, 420, 120), (31, 36, 900, 360), (37, 40, 900, 300),
    (41, 42, 600, 180), (43, 47, 1080, 420), (48, 50, 1860, 600), (51, 51, 600, 180),
    (52, 52, 1860, 600), (53, 56, 600, 180), (57, 58, 1860, 600), (59, 60, 600, 180),
    (61, 62, 540, 120), (63, 63, 680, 180), (64, 64, 900, 180), (65, 66, 900, 240),
    (67, 68, 900, 300),
)  # fmt: skip
_QUANTISED = {n: (i, p) for a, b, i, p in _QUANTISED_RANGES for n in range(a, b + 1)}


def fap_range(fap: int) -> tuple[int, int]:
    """(lowest, highest) value of FAP `fap` (3..68) in FAPU: the I-frame range of Table C-1 times
    the FAP's step, from 0 for the unidirectional FAPs."""
    top = _QUANTISED[fap][0] * FAP_STEP[fap - 1]
    return (0 if fap in UNIDIRECTIONAL else -top, top)


def fap_max_change(fap: int) -> int:
    """The largest change of FAP `fap` (3..68) from one frame to the next, FAPU (P-frame range)."""
    return _QUANTISED[fap][1] * FAP_STEP[fap - 1]


def _fp_positions(motion, description, arr):
    """{fp: (..., 3)} for the feature points whose points the motion has."""
    where = {int(p): j for j, p in enumerate(motion.point_ids)}
    out = {}
    for key, pts in description.feature_points.items():
        if all(p in where for p in pts):
            out[key] = arr[..., [where[p] for p in pts], :].mean(axis=-2)
    return out


def fapu_mm(motion, description) -> dict:
    """{unit: distance in mm on the motion's neutral face} (FAPU = distance / 1024)."""
    fp = _fp_positions(motion, description, motion.rest)
    out = {}
    for unit, (a, b, axis) in description.fapu.items():
        if a in fp and b in fp:
            d = abs(float(fp[a][axis] - fp[b][axis]))
            if d <= 1e-6:
                raise InputError(
                    f"{description.path}: key 'fapu.{unit}': feature points {a} and {b} "
                    "coincide on the neutral face (zero unit)"
                )
            out[unit] = d
    return out


def jaw_swing(motion, description) -> float:
    """The chin's (feature point 2.1) z motion per mm of its y motion when the jaw opens alone,
    from the description's jawOpen shape (0 if it has none, or the motion lacks the chin)."""
    if "jawOpen" not in description.shape_names or "2.1" not in description.feature_points:
        return 0.0
    where = {int(p): j for j, p in enumerate(motion.point_ids)}
    pts = [where[p] for p in description.feature_points["2.1"] if p in where]
    if not pts:
        return 0.0
    fields, _ = shape_matrix(motion, description)
    chin = fields[description.shape_names.index("jawOpen")][pts].mean(axis=0)
    return float(chin[2] / chin[1]) if abs(chin[1]) > 1e-9 else 0.0


def fap_values(motion, description):
    """(faps: list of FapDef written, values (F, len(faps)) float in FAPU within each FAP's range
    (`fap_range`), fapu_mm dict)."""
    faps, raw, units = _raw_fap_values(motion, description)
    return faps, _clip_to_ranges(faps, raw), units


def _clip_to_ranges(faps, values: np.ndarray) -> np.ndarray:
    lo, hi = np.array([fap_range(f.fap) for f in faps], dtype=np.float64).T
    return np.clip(values, lo, hi)


def _raw_fap_values(motion, description):
    """fap_values before the ranges (and the unidirectional FAPs' floor at 0) are applied."""
    units = fapu_mm(motion, description)
    rest = _fp_positions(motion, description, motion.rest)
    now = _fp_positions(motion, description, motion.points.astype(np.float64))
    faps, cols = [], []
    swing = None
    for f in description.faps:
        need = [f.feature_point] + ([f.relative_to] if f.relative_to else [])
        if f.fapu not in units or any(k not in now for k in need):
            continue  # the motion lacks the points: FAP masked out
        d = now[f.feature_point][:, f.axis] - rest[f.feature_point][f.axis]
        if f.relative_to:
            d = d - (now[f.relative_to][:, f.axis] - rest[f.relative_to][f.axis])
        if f.name == "thrust_jaw" and f.axis == 2:
            swing = jaw_swing(motion, description) if swing is None else swing
            d = d - swing * (now[f.feature_point][:, 1] - rest[f.feature_point][1])
        value = f.sign * d / units[f.fapu] * 1024.0
        faps.append(f)
        cols.append(value)
    if not faps:
        raise InputError(f"{description.path}: none of its FAPs can be computed from the motion's points")
    return faps, np.stack(cols, axis=1), units


#: MPEG-4 FAP 2 expression_select numbers: 0 neutral ... 6 surprise.
MPEG4_EXPRESSIONS = ("neutral", "joy", "sadness", "anger", "fear", "disgust", "surprise")


def expression_fap(expression=None) -> tuple[int, int, int, int, int, int]:
    """FAP 2's six values (expression_select1, expression_intensity1, expression_select2,
    expression_intensity2, init_face, expression_def) for `expression`: None or "neutral" (the
    neutral face: 0 0 0 0 0 0), a name of `MPEG4_EXPRESSIONS` at full intensity, or
    (name, intensity 0..63), or two of those (expression1, expression2) blended as
    expression1 * intensity1/63 + expression2 * intensity2/63."""

    def one(e):
        if isinstance(e, str):
            e = (e, 63)
        if not (isinstance(e, (tuple, list)) and len(e) == 2 and isinstance(e[0], str)):
            raise InputError(f"FAP 2: expected an expression name or (name, intensity), got {e!r}")
        name, level = e
        if name not in MPEG4_EXPRESSIONS:
            raise InputError(f"FAP 2: unknown expression {name!r}; known: {', '.join(MPEG4_EXPRESSIONS)}")
        if not (isinstance(level, (int, np.integer)) and 0 <= level <= 63):
            raise InputError(f"FAP 2: the intensity of {name!r} must be an integer 0..63, got {level!r}")
        number = MPEG4_EXPRESSIONS.index(name)
        return number, int(level) if number else 0

    if expression is None:
        expression = "neutral"
    pair = isinstance(expression, (tuple, list)) and len(expression) == 2
    pair = pair and isinstance(expression[1], (str, tuple, list))
    first, second = (one(expression[0]), one(expression[1])) if pair else (one(expression), (0, 0))
    return (*first, *second, 0, 0)


def limit_changes(faps, ints: np.ndarray) -> tuple[np.ndarray, int]:
    """(ints with each FAP's change from one frame to the next held within its P-frame range,
    how many values that moved). `ints`: (F, len(faps)) integer FAP values within their ranges."""
    out = np.array(ints, dtype=np.int64)
    step = np.array([fap_max_change(f.fap) for f in faps], dtype=np.int64)
    for k in range(1, len(out)):
        out[k] = np.clip(out[k], out[k - 1] - step, out[k - 1] + step)
    return out, int((out != ints).sum())


def viseme_fap(visemes, times) -> np.ndarray:
    """(F, 4) FAP 1 values at `times` (s) of viseme intervals (label, start, end), labels in
    MPEG-4 order (`speech.MPEG4_VISEME_NUMBER`): select1, select2, blend 0..63, def 0."""
    iv = [(MPEG4_VISEME_NUMBER[v.label], float(v.start), float(v.end)) for v in visemes]
    if not iv:
        raise InputError("FAP 1: no visemes to send")
    starts = np.array([a for _, a, _ in iv])
    out = np.zeros((len(times), 4), np.int64)
    for k, t in enumerate(np.asarray(times, np.float64)):
        i = int(np.clip(np.searchsorted(starts, t, side="right") - 1, 0, len(iv) - 1))
        v, a, b = iv[i]
        mid = 0.5 * (a + b)
        if t < mid and i > 0:  # coming from the previous viseme: half way at the boundary
            other, share = iv[i - 1][0], 0.5 + 0.5 * (t - a) / max(mid - a, 1e-9)
        elif t >= mid and i + 1 < len(iv):  # going to the next one
            other, share = iv[i + 1][0], 1.0 - 0.5 * (t - mid) / max(b - mid, 1e-9)
        else:
            other, share = v, 1.0
        out[k] = (v, other, int(round(63 * float(np.clip(share, 0.5, 1.0)))), 0)
    return out


#: The head's rotation FAPs from a life track: (number, name, LifeTrack column, sign). The standard's
#: positive directions are head_pitch down, head_yaw to the face's left, head_roll toward the
#: face's right (Cal3D's table: FD_DOWN, FD_LEFT, FD_RIGHT); the LifeTrack's pitch > 0 lifts the
#: face, yaw > 0 turns it to its left (+x), roll > 0 tips the top of the head to its left.
HEAD_FAPS = ((48, "head_pitch", 1, -1.0), (49, "head_yaw", 0, +1.0), (50, "head_roll", 2, -1.0))
#: Angle unit of the rotation FAPs: AU = 1e-5 rad.
AU_RAD = 1e-5


@dataclass(frozen=True)
class _HeadFap:
    fap: int
    name: str


def head_fap_values(life, n_frames: int) -> np.ndarray:
    """(F, 3) FAPs 48-50 (head_pitch, head_yaw, head_roll) in AU of a LifeTrack."""
    rot = np.asarray(life.fitted(n_frames).head_rotation, np.float64)
    return np.stack([sign * rot[:, col] / AU_RAD for _, _, col, sign in HEAD_FAPS], axis=1)


def write_fap(path, motion, description, name: str | None = None, comments: bool = True, visemes=None, expression=None):
    """Write the .fap file; returns the path. `comments=False` leaves out the '#' lines (for
    readers that expect the header on the first line). `visemes`: viseme intervals (label, start,
    end) with Oculus/MPEG-4 labels, sent as FAP 1. FAP 2 is always sent: `expression` as
    `expression_fap` takes it (None: the neutral face).

    Every value is within its FAP's range (`fap_range`) and changes from one frame to the next by
    no more than its P-frame range (`fap_max_change`), so a predictive FBA encoder with the
    standard's default ranges codes every frame; the '#' lines say how many values were held."""
    faps, raw, units = _raw_fap_values(motion, description)
    if motion.life is not None:  # the head's rotation: FAPs 48-50, in FAP order among the others
        faps = faps + [_HeadFap(n, name) for n, name, _, _ in HEAD_FAPS]
        raw = np.concatenate([raw, head_fap_values(motion.life, motion.n_frames)], axis=1)
        order = np.argsort([f.fap for f in faps], kind="stable")
        faps, raw = [faps[i] for i in order], raw[:, order]
    values = _clip_to_ranges(faps, raw)
    held = int((values != raw).sum())
    ints, slowed = limit_changes(faps, np.rint(values).astype(np.int64))
    mask = np.zeros(N_FAPS, dtype=int)
    mask[[f.fap - 1 for f in faps]] = 1
    vis = None
    if visemes is not None:
        vis = viseme_fap(visemes, motion.times)
        mask[0] = 1
    expr = list(expression_fap(expression))
    mask[1] = 1
    mask_line = " ".join(map(str, mask))
    name = name or motion.name
    with atomic_output(path) as tmp, open(tmp, "w", encoding="ascii", newline="\n") as f:
        if comments:
            _comments(f, motion, faps, units, vis is not None, expr, (held, slowed))
        f.write(f"2.1 {name.replace(' ', '_')} {motion.fps:g} {motion.n_frames}\n")
        for k in range(motion.n_frames):
            f.write(mask_line + "\n")
            lead = ([] if vis is None else list(vis[k])) + expr
            f.write(f"{k} " + " ".join(map(str, lead + list(ints[k]))) + "\n")
    return path


def _comments(f, motion, faps, units, visemes: bool = False, expression=None, limited=(0, 0)):
    """The '#' lines before the header: frame rate, FAPU in mm, the FAPs and their signs."""
    f.write(f"# thinkhead-native MPEG-4 FAP file; fps {motion.fps:g}; frames {motion.n_frames}\n")
    f.write(
        "# units: FAPU = distance on the neutral face / 1024; "
        + ", ".join(f"{u} = {mm:.3f} mm/1024" for u, mm in units.items())
        + "\n"
    )
    f.write(
        "# FAPs (number name feature-point axis sign unit): value = sign * displacement / FAPU"
        + "; 'rel' = minus the jaw's (2.1) displacement\n"
    )
    if visemes:
        f.write("#   1 viseme: select1 select2 blend(0..63) def; visemes 0 none 1 PP 2 FF 3 TH 4 DD 5 kk 6 CH ")
        f.write("7 SS 8 nn 9 RR 10 aa 11 E 12 I 13 O 14 U\n")
    if expression is not None:
        f.write(
            "#   2 expression: select1 intensity1(0..63) select2 intensity2 init_face def; "
            + " ".join(f"{i} {n}" for i, n in enumerate(MPEG4_EXPRESSIONS))
            + f"; sent: {' '.join(map(str, expression))}\n"
        )
    f.write(
        "# ranges: ISO/IEC 14496-2 Table C-1 (value: I-frame range x step; change a frame: P-frame range x step); "
        f"{limited[0]} values held at their range's ends (the unidirectional FAPs' 0 included), "
        f"{limited[1]} changes held\n"
    )
    for fd in faps:
        if isinstance(fd, _HeadFap):
            f.write(f"#   {fd.fap} {fd.name} from the life track, AU = 1e-5 rad\n")
            continue
        rel = f" rel {fd.relative_to}" if fd.relative_to else ""
        f.write(f"#   {fd.fap} {fd.name} {fd.feature_point} {'xyz'[fd.axis]} {fd.sign:+d} {fd.fapu}{rel}\n")


def read_fap(path, visemes: bool = False, expressions: bool = False):
    """(name, fps, mask (F, 68) bool, values (F, 68) int with 0 where masked out) of a .fap file;
    FAP 1's value is its viseme_select1, FAP 2 is left out of mask and values. visemes=True adds
    (F, 4) FAP 1 values (0 where not sent); expressions=True adds those and (F, 6) FAP 2 values."""
    with open(path, encoding="ascii") as f:
        lines = [(n, ln.split()) for n, ln in enumerate(f, 1) if ln.strip() and not ln.startswith("#")]
    if not lines or len(lines[0][1]) != 4 or lines[0][1][0] not in ("2.1", "2.0"):
        raise InputError(f"{path}:1: expected the header '2.1 <name> <fps> <nframes>'")
    _, (ver, name, fps, frames_text) = lines[0]
    nframes = int(frames_text)
    body = lines[1:]
    if len(body) != 2 * nframes:
        raise InputError(f"{path}: header says {nframes} frames, file has {len(body) / 2:g}")
    mask = np.zeros((nframes, N_FAPS), dtype=bool)
    vals = np.zeros((nframes, N_FAPS), dtype=np.int64)
    vis = np.zeros((nframes, 4), dtype=np.int64)
    expr = np.zeros((nframes, 6), dtype=np.int64)
    for k in range(nframes):
        (nm, m), (nv, v) = body[2 * k], body[2 * k + 1]
        if len(m) != N_FAPS or any(x not in ("0", "1") for x in m):
            raise InputError(f"{path}:{nm}: expected {N_FAPS} mask values 0 or 1, got {len(m)}")
        mask[k] = [x == "1" for x in m]
        extra = sum(n - 1 for fap, n in HIGH_LEVEL_VALUES.items() if mask[k, fap - 1])
        if int(v[0]) != k or len(v) - 1 != mask[k].sum() + extra:
            raise InputError(f"{path}:{nv}: expected frame {k} and {mask[k].sum() + extra} values")
        nums = [int(x) for x in v[1:]]
        if mask[k, 0]:
            vis[k], nums = nums[:4], nums[4:]
            nums.insert(0, int(vis[k, 0]))
        if mask[k, 1]:
            at = 1 if mask[k, 0] else 0
            expr[k], nums = nums[at : at + 6], nums[:at] + nums[at + 6 :]
            mask[k, 1] = False  # FAP 2's six values are in `expressions`, not `values`
        vals[k, mask[k]] = nums
    if expressions:
        return name, float(fps), mask, vals, vis, expr
    return (name, float(fps), mask, vals, vis) if visemes else (name, float(fps), mask, vals)
