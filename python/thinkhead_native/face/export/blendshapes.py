"""Blendshape weights per frame: non-negative least squares over the description's shapes.

For frame k, with d_k = points[k] - neutral (flattened over the points the shapes touch) and
the shapes' displacement fields as the columns of A (3P x S), the weights are

    w_k = argmin_{w >= 0} || A w - d_k ||^2 .

All frames share A, so the problem is solved in its Gram form (G = A^T A, c_k = A^T d_k) by a
Lawson-Hanson active-set method run on all frames at once: every iteration does one batched
solve of the (masked) S x S systems. Weight 1 is the full displacement the shape defines;
weights are not capped at 1 (a weight above 1 means more motion than the shape's extent).
"""

from __future__ import annotations

import csv
import json

import numpy as np

from ... import facemesh as fm
from ...errors import InputError
from ...files import atomic_output


def _solve_passive(G, C, P):
    """Solve G[P,P] z[P] = C[P] for each row's passive set P (F, S); z = 0 outside P."""
    S = G.shape[0]
    both = P[:, :, None] & P[:, None, :]
    M = np.where(both, G[None], 0.0)
    idx = np.arange(S)
    M[:, idx, idx] = np.where(P, M[:, idx, idx], 1.0)
    rhs = np.where(P, C, 0.0)
    try:
        z = np.linalg.solve(M, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        # Singular passive systems (collinear shapes): least-squares solution per frame.
        z = np.stack([np.linalg.lstsq(m, r, rcond=None)[0] for m, r in zip(M, rhs)])
    return np.where(P, z, 0.0)


def nnls_gram(G, C, max_iter: int | None = None, tol: float | None = None) -> np.ndarray:
    """min_{x>=0} x^T G x / 2 - c^T x for every row c of C (F, S); G (S, S) symmetric PSD.

    Lawson-Hanson active set, all rows in lockstep. Returns (F, S) float64.
    """
    G = np.asarray(G, dtype=np.float64)
    C = np.atleast_2d(np.asarray(C, dtype=np.float64))
    F, S = C.shape
    if G.shape != (S, S):
        raise InputError(f"nnls: Gram matrix must be ({S}, {S}), got {G.shape}")
    max_iter = 3 * S + 10 if max_iter is None else max_iter
    if tol is None:  # on the gradient: relative to the problem's scale
        tol = 10 * np.finfo(float).eps * S * max(np.abs(G).max(initial=0.0), np.abs(C).max(initial=0.0), 1e-300)
    x = np.zeros((F, S))
    P = np.zeros((F, S), dtype=bool)
    rows = np.arange(F)
    for _ in range(max_iter):
        w = C - x @ G  # negative gradient
        cand = ~P & (w > tol)
        act = cand.any(axis=1)
        if not act.any():
            break
        j = np.argmax(np.where(cand, w, -np.inf), axis=1)
        P[rows[act], j[act]] = True
        todo = act.copy()
        for _inner in range(3 * S + 10):
            z = np.zeros((F, S))
            z[todo] = _solve_passive(G, C[todo], P[todo])
            bad = todo & (P & (z <= 0)).any(axis=1)
            good = todo & ~bad
            x[good] = z[good]
            if not bad.any():
                break
            xb, zb, Pb = x[bad], z[bad], P[bad]
            neg = Pb & (zb <= 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(neg, xb / (xb - zb), np.inf)
            ratio = np.where(np.isnan(ratio), 0.0, ratio)
            block = np.argmin(ratio, axis=1)
            alpha = np.clip(ratio[np.arange(len(block)), block], 0.0, 1.0)
            xb = xb + alpha[:, None] * (zb - xb)
            xb[np.arange(len(block)), block] = 0.0  # the blocking variable leaves exactly
            Pb &= xb > 0
            xb[~Pb] = 0.0
            x[bad], P[bad] = xb, Pb
            todo = bad
    return x


def nnls(A, B, max_iter: int | None = None) -> np.ndarray:
    """min_{x>=0} ||A x - b|| for b = B (M,), or for every row b of B (F, M).

    A: (M, S). B: (M,) -> returns (S,); B: (F, M) -> returns (F, S).
    """
    A = np.asarray(A, dtype=np.float64)
    B = np.asarray(B, dtype=np.float64)
    single = B.ndim == 1
    Bm = B[None] if single else B
    if A.ndim != 2 or Bm.shape[1] != A.shape[0]:
        raise InputError(f"nnls: A is {A.shape}, right-hand sides {B.shape}: lengths differ")
    x = nnls_gram(A.T @ A, Bm @ A, max_iter=max_iter)
    return x[0] if single else x


def shape_matrix(motion, description):
    """(S, N, 3) shape fields restricted to the motion's points, and the rest face (N, 3)."""
    rest = motion.rest
    if description.n_points != fm.N_POINTS and description.n_points != motion.n_points:
        raise InputError(
            f"{description.path}: n_points {description.n_points} matches neither the "
            f"468-point mesh nor the motion's {motion.n_points} points"
        )
    if description.n_points == fm.N_POINTS:
        base = motion.mesh_points(rest, fill=description.neutral if description.neutral is not None else 0.0)
        fields = description.shape_fields(base)[:, motion.point_ids, :]
    else:
        fields = description.shape_fields(rest)
    return fields, rest


def solve_blendshape_weights(motion, description) -> np.ndarray:
    """(F, S) non-negative weights of the description's shapes that best explain each frame."""
    fields, rest = shape_matrix(motion, description)
    used = np.flatnonzero(np.abs(fields).sum(axis=(0, 2)) > 0)
    if used.size == 0:
        raise InputError(f"{description.path}: no shape moves any of the motion's points")
    A = fields[:, used, :].reshape(len(fields), -1).T  # (3P, S)
    D = (motion.points[:, used, :].astype(np.float64) - rest[used]).reshape(motion.n_frames, -1)
    return nnls(A, D)


def _meta(motion, description):
    return {
        "fps": motion.fps,
        "units": "weight (1 = the shape's full displacement, mm in the description)",
        "frames": motion.n_frames,
        "description": description.path,
        "method": "per-frame non-negative least squares over the shapes' point displacements from the neutral face",
    }


def write_blendshapes_csv(path, motion, description, weights=None):
    """CSV: '#' comment lines (fps, units), then frame,time_s,<shape>... one row a frame."""
    w = solve_blendshape_weights(motion, description) if weights is None else weights
    names = description.shape_names
    with atomic_output(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        meta = _meta(motion, description)
        f.write(f"# thinkhead-native blendshape weights; fps {meta['fps']:g}; units: {meta['units']}\n")
        f.write(f"# {meta['method']}; description {meta['description']}\n")
        wr = csv.writer(f, lineterminator="\n")
        wr.writerow(["frame", "time_s", *names])
        for k in range(len(w)):
            wr.writerow([k, f"{k / motion.fps:.6f}", *(f"{v:.6f}" for v in w[k])])
    return path


def write_blendshapes_json(path, motion, description, weights=None):
    """JSON: {"fps", "units", "shapes": [...], "weights": [[...] per frame], ...}."""
    w = solve_blendshape_weights(motion, description) if weights is None else weights
    doc = {
        "format": "thinkhead-blendshape-weights",
        "version": 1,
        **_meta(motion, description),
        "shapes": description.shape_names,
        "weights": np.round(np.asarray(w, dtype=np.float64), 6).tolist(),
    }
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(doc) + "\n", encoding="utf-8")
    return path
