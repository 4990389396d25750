"""ARKit blendshape weights: the 52 shapes an ARKit rig takes as they are, fitted to the motion.

The basis is the head asset's own 52 Face Units (named after ARKit's shapes): each unit's
displacement at the head's 468 registered points. A frame's motion (the points' displacement
from the rest face, carried into the head's frame by the registration's similarity) is fitted by
the retargeter's bounded regularised least squares (`face.head.retarget.Retargeter.weights`):

    w = argmin_{0 <= w <= 1} sum_i c_i |B_i w - delta_i|^2 + l2 |w|^2 + l1 sum(w)

(c_i: `LIP_WEIGHT` at the lip points, 1 elsewhere; l1 = `ARKIT_L1`) with opposed pairs
(mouthLeft/mouthRight, smile/frown, ...) never both active. Every weight is in [0, 1]; the L1
term keeps them sparse and exactly 0 at rest. The eyeLook* units are left out of
the fit (the 468 points have no iris); with a life track they come from its gaze, eyeBlink* from
its blinks (the larger of the fitted and the life track's closure), and the head's rotation is
given as headYaw, headPitch, headRoll columns (radians, as Live Link Face writes them).

A motion whose points cannot tell the units apart (a marker set) is refused with one line:
`check_identifiable` compares each unit's motion at the motion's points with the rest.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, replace

import numpy as np

from ... import facemesh as fm
from ...errors import InputError
from ...files import atomic_output
from ..head.asset import ARKIT_NAMES, HeadAsset, load_head_asset
from ..head.retarget import L2, OPPOSED_PAIRS, Retargeter
from .blendshapes import shape_matrix, solve_blendshape_weights

#: Units the 468 points cannot see: the eyeballs' rotations (no iris among the points).
GAZE_UNITS = tuple(n for n in ARKIT_NAMES if n.startswith("eyeLook"))
#: The head's rotation columns written after the 52 weights when the motion has a life track.
HEAD_COLUMNS = ("headYaw", "headPitch", "headRoll")
#: A unit must keep this share of its displacement (norm at all 468 points) at the motion's points,
#: and the basis there must stay this well conditioned (smallest/largest singular value of the
#: unit-normalised columns), or the fit is refused.
MIN_SEEN = 0.25
MIN_CONDITION = 1e-3
#: Weight of the lip points (`facemesh.LIPS`) in the fit's data term, against 1 for the other
#: points: the lips are 40 of the 468 points but carry what a viewer reads in speech. With it the
#: L1 weight: 20 instead of the head renderer's 50 (`retarget.L1`), so that the other points lose
#: nothing. Chosen on the seed-1 sentences (docs/exports.md), reported on the seed-0 ones.
LIP_WEIGHT = 3.0
ARKIT_L1 = 20.0
METHOD = (
    "bounded regularised least squares on the head's 52 ARKit Face Units at the 468 registered points: "
    f"min sum_i c_i |B_i w - d_i|^2 + {L2:g} |w|^2 + {ARKIT_L1:g} sum(w), 0 <= w <= 1, opposed pairs "
    f"one-sided, c_i = {LIP_WEIGHT:g} at the lips, 1 elsewhere"
)


def arkit_retargeter(head: HeadAsset | None = None) -> Retargeter:
    """The retargeter the ARKit export fits with: the head's Face Units, the eyeLook* units pinned,
    L1 weight `ARKIT_L1`."""
    return Retargeter(load_head_asset() if head is None else head, l1=ARKIT_L1, l2=L2, pinned=GAZE_UNITS)


def point_weights(lip_weight: float = LIP_WEIGHT) -> np.ndarray:
    """(468,) weight of each point's squared error in the fit."""
    c = np.ones(fm.N_POINTS)
    c[list(fm.LIPS)] = lip_weight
    return c


@dataclass
class ArkitWeights:
    """Per-frame ARKit weights and how well they explain the motion.

    weights:  (F, 52) in [0, 1], ARKit order (`names`)
    residual_mm: (F,) RMS distance (mm, head frame) between the fitted and the actual motion of the points
    motion_mm:   (F,) RMS displacement of the points from the rest face (the residual of all-zero weights)
    head:     (F, 3) [yaw, pitch, roll] radians from the life track, or None
    """

    weights: np.ndarray
    residual_mm: np.ndarray
    motion_mm: np.ndarray
    names: tuple = ARKIT_NAMES
    head: np.ndarray | None = None

    @property
    def relative_residual(self) -> np.ndarray:
        """Residual over motion per frame (NaN where the face is at rest)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(self.motion_mm > 1e-6, self.residual_mm / self.motion_mm, np.nan)

    def summary(self) -> dict:
        rel = self.relative_residual
        moving = rel[np.isfinite(rel)]
        return {
            "median_relative_residual": round(float(np.median(moving)), 4) if moving.size else None,
            "mean_residual_mm": round(float(self.residual_mm.mean()), 4),
            "mean_motion_mm": round(float(self.motion_mm.mean()), 4),
            "active_weights_mean": round(float((self.weights > 1e-3).sum(axis=1).mean()), 2),
            "weight_max": round(float(self.weights.max(initial=0.0)), 4),
        }

    @property
    def columns(self) -> list:
        return list(self.names) + (list(HEAD_COLUMNS) if self.head is not None else [])

    @property
    def table(self) -> np.ndarray:
        """(F, 52 [+ 3]) the weights, then the head's rotation if there is one."""
        return self.weights if self.head is None else np.concatenate([self.weights, self.head], axis=1)


def _point_mask(motion) -> np.ndarray:
    ids = np.asarray(motion.point_ids)
    if ids.min(initial=0) < 0 or ids.max(initial=0) >= fm.N_POINTS:
        raise InputError(
            f"the ARKit fit needs points of the {fm.N_POINTS}-point face mesh; the motion's point ids "
            f"run {ids.min()}..{ids.max()}"
        )
    mask = np.zeros(fm.N_POINTS, bool)
    mask[ids] = True
    return mask


def check_identifiable(rt: Retargeter, mask: np.ndarray, fitted: np.ndarray) -> None:
    """Refuse (one line) a point set on which the fitted units cannot be told apart."""
    rows = np.repeat(mask, 3)
    full = np.linalg.norm(rt.basis[:, fitted], axis=0)
    seen = rt.basis[rows][:, fitted]
    share = np.linalg.norm(seen, axis=0) / full
    names = [n for n, f in zip(rt.names, fitted) if f]
    blind = [n for n, s in zip(names, share) if s < MIN_SEEN]
    sv = np.linalg.svd(seen / np.maximum(np.linalg.norm(seen, axis=0), 1e-12), compute_uv=False)
    cond = float(sv[-1] / sv[0]) if sv.size and sv[0] > 0 and seen.shape[0] >= seen.shape[1] else 0.0
    if blind or cond < MIN_CONDITION:
        why = (
            f"{len(blind)} of the {len(names)} fitted ARKit shapes barely move them (e.g. {', '.join(blind[:3])})"
            if blind
            else f"the shapes are indistinguishable there (condition {cond:.3g} < {MIN_CONDITION:g})"
        )
        raise InputError(
            f"the motion's {int(mask.sum())} points cannot carry the ARKit fit: {why}; "
            f"use a database of the {fm.N_POINTS} face points"
        )


def fit_arkit(
    motion, head: HeadAsset | None = None, retargeter: Retargeter | None = None, lip_weight: float = LIP_WEIGHT
) -> ArkitWeights:
    """ARKit weights (F, 52) of `motion` (an export.FaceMotion over face-mesh points), with its life
    track. `lip_weight`: the lip points' weight in the data term (`point_weights`); the residual
    reported is the unweighted one."""
    mask = _point_mask(motion)
    if retargeter is None:
        retargeter = arkit_retargeter(head)
    rt = retargeter
    fitted = np.linalg.norm(rt.basis, axis=0) > 1e-6
    fitted &= ~np.isin(np.array(rt.names), GAZE_UNITS)
    check_identifiable(rt, mask, fitted)
    full_mask = None if mask.all() else mask
    rest = motion.mesh_points(motion.rest)
    points = motion.mesh_points(motion.points.astype(np.float64), fill=rest)
    deltas = rt.displacements(points, rest)
    c = point_weights(lip_weight)
    solver = rt.with_point_weights(c)
    scaled = Retargeter.scale_displacements(deltas, c)
    rows = np.repeat(mask, 3)
    weights = np.zeros((len(deltas), len(rt.names)))
    residual = np.zeros(len(deltas))
    moved = np.zeros(len(deltas))
    n = max(int(mask.sum()), 1)
    for k, d in enumerate(deltas):
        w = solver.weights(scaled[k], full_mask)
        w[~fitted] = 0.0
        weights[k] = np.clip(w, 0.0, 1.0)
        b = d.reshape(-1)[rows]
        residual[k] = np.sqrt(np.sum((rt.basis[rows] @ weights[k] - b) ** 2) / n)
        moved[k] = np.sqrt(np.sum(b**2) / n)
    out = ArkitWeights(weights, residual, moved, tuple(rt.names))
    if motion.life is not None:
        apply_life(out, motion.life.fitted(motion.n_frames), rt.head)
    return out


@dataclass
class Correctives:
    """What the 52 weights leave of the motion, as a few extra morph targets (off by default).

    The residual at the 468 correspondences, d - B w (head frame, mm), is a vector of 1404 a frame;
    its first `n` principal directions (uncentred: no correction at rest) are carried onto the
    skin by the retargeter's direct deformation (`Retargeter.direct`). Each direction becomes two
    targets, `correctiveNN_pos` and `correctiveNN_neg` (the direction scaled to its largest
    coefficient, and its opposite), so that every weight is in [0, 1] as Blender and ARKit-style
    rigs want them.

    names:   (2n,) target names
    targets: (2n, N, 3) head-vertex displacements, mm
    weights: (F, 2n) in [0, 1]
    explained: share of the residual's squares (all frames) that the n directions carry
    """

    names: tuple
    targets: np.ndarray
    weights: np.ndarray
    explained: float


def residual_correctives(motion, fit: ArkitWeights, rt: Retargeter, n: int = 4) -> Correctives:
    """The `n` corrective morph-target pairs of `motion` given its ARKit `fit` (fitted with `rt`)."""
    if not (isinstance(n, (int, np.integer)) and 1 <= n <= 16):
        raise InputError(f"correctives: expected 1 to 16 directions, got {n!r}")
    mask = _point_mask(motion)
    rest = motion.mesh_points(motion.rest)
    deltas = rt.displacements(motion.mesh_points(motion.points.astype(np.float64), fill=rest), rest)
    res = deltas.reshape(len(deltas), -1) - fit.weights @ rt.basis.T
    res[:, ~np.repeat(mask, 3)] = 0.0  # points the motion lacks: nothing to correct there
    _, sv, vt = np.linalg.svd(res, full_matrices=False)
    n = min(int(n), len(sv))
    coef = res @ vt[:n].T  # (F, n)
    total = float((sv**2).sum())
    explained = float((sv[:n] ** 2).sum() / total) if total > 0 else 0.0
    names, targets, weights = [], [], []
    for c in range(n):
        top = float(np.abs(coef[:, c]).max(initial=0.0))
        disp = rt.direct(vt[c].reshape(-1, 3) * top) if top > 0 else np.zeros((rt.head.n_vertices, 3))
        share = coef[:, c] / top if top > 0 else np.zeros(len(coef))
        for sign, tag in ((1.0, "pos"), (-1.0, "neg")):
            names.append(f"corrective{c + 1:02d}_{tag}")
            targets.append(sign * disp)
            weights.append(np.clip(sign * share, 0.0, 1.0))
    return Correctives(tuple(names), np.stack(targets), np.stack(weights, axis=1), explained)


def gaze_range(head: HeadAsset) -> dict:
    """{eyeLook unit: the eye's rotation (rad) at weight 1}, measured on the asset's eyeballs."""
    eyes = np.zeros(head.n_vertices, bool)
    for part in head.parts.values():
        if part.material == "eye":
            eyes[part.vertex_slice] = True
    out = {}
    for name in GAZE_UNITS:
        idx, d = head.face_unit(name)
        keep = eyes[idx]  # the eyeballs only: the unit also moves the lids around them
        idx, d = idx[keep], d[keep]
        if len(idx) < 3:
            out[name] = 0.0
            continue
        p = head.vertices[idx].astype(np.float64)
        centre = p.mean(axis=0)
        r0, r1 = p - centre, p + d - (p + d).mean(axis=0)
        # The rotation angle of the best rigid fit (Kabsch) of the unit's moved eye vertices.
        u, _, vt = np.linalg.svd(r0.T @ r1)
        rot = (u @ vt).T
        out[name] = float(np.arccos(np.clip((np.trace(rot) - 1) / 2, -1.0, 1.0)))
    return out


def apply_life(fit: ArkitWeights, life, head: HeadAsset) -> None:
    """Blinks, gaze and head rotation of a LifeTrack into the weights (in place)."""
    col = {n: i for i, n in enumerate(fit.names)}
    w = fit.weights
    for side, j in (("Left", 0), ("Right", 1)):
        k = col[f"eyeBlink{side}"]
        w[:, k] = np.maximum(w[:, k], np.clip(life.blink[:, j], 0.0, 1.0))
    full = gaze_range(head)
    yaw, pitch = life.gaze[:, 0].astype(np.float64), life.gaze[:, 1].astype(np.float64)

    def put(name, angle):
        w[:, col[name]] = np.clip(angle / full[name], 0.0, 1.0) if full[name] > 0 else 0.0

    # Gaze yaw > 0 turns the eyes to the face's left: the left eye looks out, the right eye in.
    put("eyeLookOutLeft", yaw)
    put("eyeLookInRight", yaw)
    put("eyeLookInLeft", -yaw)
    put("eyeLookOutRight", -yaw)
    for side in ("Left", "Right"):
        put(f"eyeLookUp{side}", pitch)
        put(f"eyeLookDown{side}", -pitch)
    for a, b in OPPOSED_PAIRS:  # a life blink against a fitted eyeWide: the weaker gives way
        i, j = col[a], col[b]
        both = (w[:, i] > 0) & (w[:, j] > 0)
        weaker = np.where(w[:, i] >= w[:, j], j, i)
        w[np.flatnonzero(both), weaker[both]] = 0.0
    fit.head = life.head_rotation.astype(np.float64)


def compare_fits(
    motion,
    description,
    retargeter: Retargeter | None = None,
    lip_weight: float = LIP_WEIGHT,
    correctives: int = 4,
    segments=None,
) -> dict:
    """Relative residual |fit - motion| / |motion| of the description's shapes by non-negative least
    squares (the earlier export), of the 52 ARKit weights, and of the weights with `correctives`
    corrective pairs (`residual_correctives`, measured through their skin targets at the 468
    correspondences; 0: left out), over all points, the lips and the other points. `segments`:
    frame counts of the utterances the motion joins (each gets its own correctives, as each
    export does); None: one.

    Per frame: the RMS over the points of the fit's error over the RMS of the motion; the table
    gives the median over frames that move, the overall ratio (all frames' squares summed), the
    weights' maximum and the active weights a frame."""
    lips = np.isin(np.asarray(motion.point_ids), fm.LIPS)
    w_old = solve_blendshape_weights(motion, description)
    fields, rest = shape_matrix(motion, description)
    d_old = motion.points.astype(np.float64) - rest
    e_old = np.tensordot(w_old, fields, axes=1) - d_old
    rt = retargeter or arkit_retargeter()
    new = fit_arkit(motion, retargeter=rt, lip_weight=lip_weight)
    rest468 = motion.mesh_points(motion.rest)
    d_new = rt.displacements(motion.mesh_points(motion.points.astype(np.float64), fill=rest468), rest468)
    d_new = d_new[:, motion.point_ids]
    e_new = (new.weights @ rt.basis.T).reshape(len(d_new), -1, 3)[:, motion.point_ids] - d_new

    def stats(err, d, w, sel):
        r = np.sqrt((err[:, sel] ** 2).sum(-1).mean(-1))
        m = np.sqrt((d[:, sel] ** 2).sum(-1).mean(-1))
        moving = m > 0.05 * max(float(m.max(initial=0.0)), 1e-12)
        return {
            "median_relative": round(float(np.median(r[moving] / m[moving])), 3),
            "overall_relative": round(float(np.sqrt((r**2).sum() / max((m**2).sum(), 1e-300))), 3),
        }

    fits = [
        ("nnls_description", e_old, d_old, w_old, description.shape_names),
        ("arkit_bounded", e_new, d_new, new.weights, ARKIT_NAMES),
    ]
    if correctives:
        still = rt.correspondence_motion(rt.head.vertices)
        ends = np.cumsum([0, *(segments or [motion.n_frames])])
        if ends[-1] != motion.n_frames:
            raise InputError(f"segments cover {ends[-1]} frames, the motion has {motion.n_frames}")
        fix, extra = np.zeros_like(e_new), np.zeros((motion.n_frames, 2 * correctives))
        for a, b in zip(ends[:-1], ends[1:]):
            part = ArkitWeights(new.weights[a:b], new.residual_mm[a:b], new.motion_mm[a:b], new.names)
            piece = replace(motion, pcs=motion.pcs[a:b], points=motion.points[a:b], life=None)
            cor = residual_correctives(piece, part, rt, correctives)
            at_points = np.stack([rt.correspondence_motion(rt.head.vertices + t) - still for t in cor.targets])
            fix[a:b] = np.tensordot(cor.weights, at_points, axes=1)[:, motion.point_ids]  # (f, P, 3)
            extra[a:b, : cor.weights.shape[1]] = cor.weights
        both = np.concatenate([new.weights, extra], axis=1)
        fits.append(("arkit_plus_correctives", e_new + fix, d_new, both, ARKIT_NAMES + cor.names))
    out: dict = {"frames": int(motion.n_frames)}
    for key, err, d, w, names in fits:
        out[key] = {
            "shapes": len(names),
            "all_points": stats(err, d, w, slice(None)),
            "lips": stats(err, d, w, lips),
            "other_points": stats(err, d, w, ~lips),
            "weight_max": round(float(w.max(initial=0.0)), 3),
            "active_weights_mean": round(float((w > 1e-3).sum(axis=1).mean()), 2),
        }
    return out


def _meta(motion, fit: ArkitWeights) -> dict:
    return {
        "fps": motion.fps,
        "frames": motion.n_frames,
        "units": "weight in [0, 1] (ARKit blendshape coefficients); headYaw/headPitch/headRoll in radians",
        "method": METHOD,
        "residual": fit.summary(),
    }


def write_arkit_csv(path, motion, fit: ArkitWeights):
    """CSV: two '#' lines (fps, method, residual), then frame,time_s,<52 ARKit names>[,headYaw,headPitch,headRoll]."""
    meta = _meta(motion, fit)
    table = fit.table
    with atomic_output(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        f.write(f"# thinkhead-native ARKit blendshape weights; fps {motion.fps:g}; units: {meta['units']}\n")
        r = meta["residual"]
        f.write(
            f"# {METHOD}; median relative residual {r['median_relative_residual']}, "
            f"mean {r['mean_residual_mm']} mm of {r['mean_motion_mm']} mm motion\n"
        )
        wr = csv.writer(f, lineterminator="\n")
        wr.writerow(["frame", "time_s", *fit.columns])
        for k in range(len(table)):
            wr.writerow([k, f"{k / motion.fps:.6f}", *(f"{v:.6f}" for v in table[k])])
    return path


def write_arkit_json(path, motion, fit: ArkitWeights):
    """JSON: {"format": "thinkhead-arkit-weights", "fps", "shapes": [52 names (+ head)], "weights": [[...]], ...}."""
    doc = {
        "format": "thinkhead-arkit-weights",
        "version": 1,
        **_meta(motion, fit),
        "shapes": fit.columns,
        "weights": np.round(fit.table.astype(np.float64), 6).tolist(),
    }
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(doc) + "\n", encoding="utf-8")
    return path
