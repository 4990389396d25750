"""Retargeting the 468-point face motion onto the head, per frame, three ways.

The motion enters as displacements of the 468 points from the database's rest face, carried into
the head's frame by the registration's similarity (`delta = scale * R @ (p - p_rest)`); the head
must move its skin so that its 468 correspondences (fixed barycentric points on the skin) move
by the same amounts.

(a) `weights`: ARKit weights w in [0, 1] by bounded least squares on the Face Units' displacements
    at the correspondences, min |B w - delta|^2 + l2 |w|^2 + l1 sum(w) (the L1 term is exact
    for w >= 0: it is a linear term, folded into the reduced 52-row problem, see `_bounded_fit`).
    Opposed pairs (mouthLeft and mouthRight, ...) are never both active: the weaker is pinned to 0
    and the fit redone. At rest (delta = 0) every weight is exactly 0.
(b) `direct`: displacements of the skin's face region, least squares on the correspondences'
    barycentric rows plus a Laplacian smoothness term, the region's rim held still.
(c) `combined`: (a) first, then (b) on what (a) leaves.

`evaluate` measures all three on held-out recorded motion of the database (see ASSET.md).
"""

from __future__ import annotations

import contextlib
import copy
import ctypes  # imported by numpy already
import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ... import _core, phones
from ...cache import cache_dir, cached_arrays
from ...cli import ArgumentParser, Progress, main_guard
from ...errors import InputError
from ...motion.database import MotionDatabase
from .asset import HeadAsset, load_head_asset
from .registration import head_mouth_landmarks, jaw_ratio_of_head

# Pairs that pull the same features opposite ways: at most one of each is active.
OPPOSED_PAIRS = (
    ("mouthLeft", "mouthRight"),
    ("jawLeft", "jawRight"),
    ("mouthSmileLeft", "mouthFrownLeft"),
    ("mouthSmileRight", "mouthFrownRight"),
    ("browDownLeft", "browOuterUpLeft"),
    ("browDownRight", "browOuterUpRight"),
    ("eyeBlinkLeft", "eyeWideLeft"),
    ("eyeBlinkRight", "eyeWideRight"),
    ("eyeLookUpLeft", "eyeLookDownLeft"),
    ("eyeLookUpRight", "eyeLookDownRight"),
    ("eyeLookInLeft", "eyeLookOutLeft"),
    ("eyeLookInRight", "eyeLookOutRight"),
    ("mouthRollUpper", "mouthShrugUpper"),
    ("mouthRollLower", "mouthShrugLower"),
    ("mouthPucker", "mouthStretchLeft"),
    ("mouthPucker", "mouthStretchRight"),
)
# Chosen on sentences of another seed than the evaluation's (ASSET.md): L1 50 halves the active
# weights (21 -> 11 a frame) for 4 % more residual.
L2 = 1.0  # per unit weight^2, against the data term in mm^2
L1 = 50.0  # per unit weight, mm^2
# Chosen on seed-1 sentences: 0.5 beats 0.05 and 5 at the points left out of the fit (0.12 mm
# mean against 0.14 and 0.16) and folds the inner lips less.
SMOOTHNESS = 0.5  # bi-Laplacian weight of the direct deformation, against the data term
REGION_MM = 12.0  # skin within this distance of a correspondence belongs to the face region
METHODS = ("weights", "direct", "combined")
LINEAR_MAPS_VERSION = "1"  # of the cached direct map's layout and making

#: (get, set) of each OpenBLAS thread count in the process; None until first needed.
_BLAS_THREADS: list | None = None


def _blas_thread_controls() -> list:
    """openblas_get/set_num_threads of every OpenBLAS loaded in this process (numpy's, scipy's),
    found in /proc/self/maps as threadpoolctl finds them; [] elsewhere or without OpenBLAS."""
    global _BLAS_THREADS
    if _BLAS_THREADS is None:
        found: list = []
        try:
            with open("/proc/self/maps") as f:
                paths = dict.fromkeys(
                    ln.split(None, 5)[5].strip() for ln in f if "openblas" in ln.lower() and len(ln.split(None, 5)) == 6
                )
        except OSError:
            paths = {}
        for path in paths:
            try:
                lib = ctypes.CDLL(path)  # already loaded: only its handle
            except OSError:
                continue
            for name in ("openblas", "scipy_openblas"):
                for suffix in ("", "64_", "_64"):
                    get = getattr(lib, f"{name}_get_num_threads{suffix}", None)
                    put = getattr(lib, f"{name}_set_num_threads{suffix}", None)
                    if get is not None and put is not None:
                        get.restype, get.argtypes = ctypes.c_int, []
                        put.restype, put.argtypes = None, [ctypes.c_int]
                        found.append((get, put))
                        break
                else:
                    continue
                break
        _BLAS_THREADS = found
    return _BLAS_THREADS


@contextlib.contextmanager
def _one_blas_thread():
    """OpenBLAS on the calling thread alone for the duration: the retargeting's products are
    small, and OpenBLAS's own threads would spin (sched_yield) after each of them for longer than
    the product takes, on the CPU the drawing and ffmpeg need (50-90 ms of CPU a video when
    OPENBLAS_NUM_THREADS is not set). The caller's thread count is restored afterwards."""
    controls = _blas_thread_controls()
    old = [get() for get, _ in controls]
    for (_, put), n in zip(controls, old):
        if n > 1:
            put(1)
    try:
        yield
    finally:
        for (_, put), n in zip(controls, old):
            if n > 1:
                put(n)


@dataclass
class Frame:
    """One retargeted frame: the weights (52,) and the head's vertices (N, 3) mm."""

    weights: np.ndarray
    vertices: np.ndarray


class Retargeter:
    """Per-frame retargeting of 468-point displacements onto `head` (its registration)."""

    def __init__(
        self,
        head: HeadAsset,
        l2: float = L2,
        l1: float = L1,
        smoothness: float = SMOOTHNESS,
        region_mm: float = REGION_MM,
        pinned=(),
    ):
        """`pinned`: Face Unit names held at weight 0 (e.g. the eyeLook* units: the 468 points have
        no iris, so those would be fitted to eyelid motion)."""
        if head.registration is None:
            raise InputError("the head asset carries no registration of the 468 face points")
        self.head = head
        reg = head.registration
        self.scale, self.rotation = reg.scale, reg.rotation.astype(np.float64)
        self.rest_corr = head.registered_points().astype(np.float64)
        corners = head.triangles[reg.triangle]  # (P, 3) vertex rows
        self._corners, self._bary = corners, reg.bary.astype(np.float64)
        # B: each Face Unit's displacement at the correspondences, (3P, 52).
        cols = []
        for name in head.face_unit_names:
            d = head.face_unit_dense(name).astype(np.float64)
            cols.append(np.einsum("pk,pkd->pd", self._bary, d[corners]).ravel())
        self.basis = np.stack(cols, axis=1)
        self.names = head.face_unit_names
        self._active = np.linalg.norm(self.basis, axis=0) > 1e-6  # units that move the points
        for name in pinned:
            self._active[head.face_unit_number(name)] = False
        self.l2, self.l1 = float(l2), float(l1)
        self._pairs = [(self.names.index(a), self.names.index(b)) for a, b in OPPOSED_PAIRS]
        self._normal_cache: dict = {}
        self._linear: tuple | None = None
        # The direct deformation's sparse system is set up on first use (`_direct_system`): the
        # combined method over many frames needs only its precomputed map (`_linear_maps`).
        self._smoothness, self._region_mm = float(smoothness), float(region_mm)
        self._direct_ready = False

    # -- the motion in the head's frame ---------------------------------------------------------
    def displacements(self, points, rest_points) -> np.ndarray:
        """(frames, 468, 3) database points and the (468, 3) rest face -> head-frame displacements."""
        p = np.asarray(points, np.float64)
        if p.ndim == 2:
            p = p[None]
        if p.shape[1:] != (468, 3):
            raise InputError(f"expected face points of shape (frames, 468, 3), got {p.shape}")
        return self.scale * (p - np.asarray(rest_points, np.float64)) @ self.rotation.T

    def with_point_weights(self, weights) -> Retargeter:
        """A copy whose `weights` fit minimises sum_i weights_i |B_i w - d_i|^2 (+ the same
        regularisation): its basis rows scaled by sqrt(weight_i), so give it displacements scaled
        the same way (`scale_displacements`); itself if every weight is 1."""
        w = np.asarray(weights, np.float64)
        if w.shape != (len(self.rest_corr),):
            raise InputError(f"expected one weight per point ({len(self.rest_corr)}), got shape {w.shape}")
        if np.allclose(w, 1.0):
            return self
        out = copy.copy(self)
        out.basis = self.basis * np.repeat(np.sqrt(w), 3)[:, None]
        out._normal_cache = {}  # the normal matrices belong to the scaled basis
        return out

    @staticmethod
    def scale_displacements(deltas, weights) -> np.ndarray:
        """(..., 468, 3) displacements times sqrt(weight) per point (a weighted copy's data)."""
        return np.asarray(deltas, np.float64) * np.sqrt(np.asarray(weights, np.float64))[:, None]

    # -- (a) weights ------------------------------------------------------------------------------
    def weights(self, delta, point_mask=None) -> np.ndarray:
        """ARKit weights (52,) for one frame's displacements (468, 3)."""
        b = np.asarray(delta, np.float64).reshape(-1)
        if point_mask is None:
            a = self.basis
        else:
            rows = np.repeat(np.asarray(point_mask, bool), 3)
            a, b = self.basis[rows], b[rows]
        key = None if point_mask is None else np.asarray(point_mask, bool).tobytes()
        chol = self._normal_cache.get(key)
        if chol is None:
            chol = self._normal_cache[key] = self._reduced(a)
        rhs = a.T @ b - 0.5 * self.l1  # the L1 term, exact for w >= 0
        upper = self._active.astype(np.float64)
        w = np.zeros(len(self.names))
        for _ in range(len(self._pairs) + 1):
            use = upper > 0
            w[:] = 0
            w[use] = self._bounded_fit(chol, rhs, use, upper[use])
            clash = [(i, j) for i, j in self._pairs if w[i] > 0 and w[j] > 0]
            if not clash:
                break
            for i, j in clash:
                upper[j if w[i] >= w[j] else i] = 0.0
        return w

    def _reduced(self, a: np.ndarray) -> np.ndarray:
        """The normal matrix a^T a + l2 I of the active units (the others are pinned to 0)."""
        g = a.T @ a
        g[np.diag_indices_from(g)] += self.l2
        return g

    @staticmethod
    def _bounded_fit(g: np.ndarray, rhs: np.ndarray, use: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """min w^T g w - 2 w^T rhs over 0 <= w <= upper, as the equivalent small least squares
        |L^T w - L^-1 rhs|^2 (g = L L^T): 52 rows instead of 1404."""
        from scipy.optimize import lsq_linear  # the oracle's solver only: 0.15 s to import

        gu = g[np.ix_(use, use)]
        low = np.linalg.cholesky(gu)
        target = np.linalg.solve(low, rhs[use])
        res = lsq_linear(low.T, target, bounds=(np.zeros(len(upper)), upper), method="bvls")
        return np.clip(res.x, 0.0, upper)

    # -- (b) direct -------------------------------------------------------------------------------
    def _direct_system(self) -> None:
        if not self._direct_ready:
            self._setup_direct(self._smoothness, self._region_mm)
            self._direct_ready = True

    @property
    def region_vertices(self) -> int:
        """Unknowns of the direct deformation: the welded skin vertices of the face region."""
        self._direct_system()
        return self._region_n

    def _setup_direct(self, smoothness: float, region_mm: float) -> None:
        # Only here (once, or when the cached map is missing) and in the per-frame oracle.
        import scipy.sparse as sp
        from scipy.sparse.linalg import factorized
        from scipy.spatial import cKDTree

        head = self.head
        skin = head.part("skin")
        rows = np.arange(skin.vertex_start, skin.vertex_stop)
        # Weld the rows split at texture seams: one unknown per base-mesh vertex.
        src = head.source_index[rows]
        uniq, weld = np.unique(src, return_inverse=True)
        pos = np.zeros((len(uniq), 3))
        pos[weld] = head.vertices[rows]
        d, _ = cKDTree(self.rest_corr).query(pos)  # the distance to the nearest correspondence
        region = d < region_mm
        unknown = -np.ones(len(uniq), np.int64)
        unknown[region] = np.arange(region.sum())
        self._row_unknown = np.full(head.n_vertices, -1, np.int64)
        self._row_unknown[rows] = unknown[weld]
        n = int(region.sum())
        # Data rows: each correspondence is a barycentric mix of (welded) vertices.
        corner_unknown = self._row_unknown[self._corners]  # (P, 3)
        r = np.repeat(np.arange(len(corner_unknown)), 3)
        c = corner_unknown.ravel()
        v = self._bary.ravel()
        keep = c >= 0
        data = sp.csr_matrix((v[keep], (r[keep], c[keep])), shape=(len(corner_unknown), n))
        # Uniform Laplacian over the welded skin edges; neighbours outside the region are still.
        tri = weld[head.triangles[skin.triangle_slice] - skin.vertex_start]
        e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
        e = np.unique(np.sort(e, axis=1), axis=0)
        e = np.concatenate([e, e[:, ::-1]])
        e = e[region[e[:, 0]]]
        deg = np.bincount(e[:, 0], minlength=len(uniq)).astype(np.float64)
        li, lj = unknown[e[:, 0]], unknown[e[:, 1]]
        inside = lj >= 0
        lap = sp.csr_matrix((-1.0 / deg[e[inside, 0]], (li[inside], lj[inside])), shape=(n, n)) + sp.eye(n)
        self._data = data
        self._normal = (data.T @ data + smoothness * (lap.T @ lap)).tocsc()
        self._solve = factorized(self._normal)
        self._masked_solvers: dict = {}
        self._region_n = n
        self._lap = lap

    def direct(self, delta, point_mask=None) -> np.ndarray:
        """(N, 3) skin displacements for one frame's (468, 3) displacements."""
        delta = np.asarray(delta, np.float64).reshape(-1, 3)
        self._direct_system()
        if point_mask is None:
            data, solve = self._data, self._solve
        else:
            mask = np.asarray(point_mask, bool)
            key = mask.tobytes()
            if key not in self._masked_solvers:
                from scipy.sparse.linalg import factorized

                dm = self._data[np.flatnonzero(mask)]
                self._masked_solvers[key] = (
                    dm,
                    factorized((dm.T @ dm + self._smoothness * (self._lap.T @ self._lap)).tocsc()),
                )
            data, solve = self._masked_solvers[key]
            delta = delta[mask]
        rhs = data.T @ delta
        x = np.stack([solve(rhs[:, k]) for k in range(3)], axis=1)
        out = np.zeros((self.head.n_vertices, 3))
        has = self._row_unknown >= 0
        out[has] = x[self._row_unknown[has]]
        return out

    # -- one frame, any method ----------------------------------------------------------------------
    def frame(self, delta, method: str = "combined", point_mask=None, weights=None) -> Frame:
        """The head for one frame's displacements; `weights` reuses weights already fitted."""
        if method not in METHODS:
            raise InputError(f"unknown retargeting method {method!r} (expected one of {', '.join(METHODS)})")
        delta = np.asarray(delta, np.float64).reshape(-1, 3)
        w = np.zeros(len(self.names))
        verts = self.head.vertices.astype(np.float64)
        if method in ("weights", "combined"):
            w = self.weights(delta, point_mask) if weights is None else np.asarray(weights, np.float64)
            verts = self.head.deform(w).astype(np.float64)
        if method in ("direct", "combined"):
            left = delta - (self.basis @ w).reshape(-1, 3)
            verts = verts + self.direct(left, point_mask)
        return Frame(weights=w, vertices=verts)

    def frames(self, points, rest_points, method: str = "combined") -> tuple[np.ndarray, np.ndarray]:
        """Database face points (frames, 468, 3) -> (weights (frames, 52), vertices (frames, N, 3) float32)."""
        deltas = self.displacements(points, rest_points)
        weights = np.zeros((len(deltas), len(self.names)))
        verts = np.empty((len(deltas), self.head.n_vertices, 3), np.float32)
        for i, d in enumerate(deltas):
            f = self.frame(d, method)
            weights[i], verts[i] = f.weights, f.vertices
        return weights, verts

    # -- the combined method for many frames: one C++ call for the weights, then linear maps -----
    def _linear_maps(self) -> tuple:
        """(gram, upper, pairs, the Face Units (rows they move, (52, rows * 3) map), the direct map
        per head row it moves (rows, 468) float32, those rows): the direct deformation is
        linear in what the weights leave, so its sparse system is solved once for each of the 468
        points instead of three times a frame. Kept in the user cache (`linear_maps_file`)."""
        if self._linear is None:
            gram = self._reduced(self.basis)
            upper = self._active.astype(np.float64)
            pairs = np.asarray(self._pairs, np.int32).reshape(-1, 2)
            head = self.head
            # The Face Units over the rows any of them moves, dense: (52, rows * 3).
            moved = np.unique(head.face_unit_index)
            dense = np.zeros((len(self.names), len(moved), 3), np.float32)
            for k in range(len(self.names)):
                a, b = int(head.face_unit_offsets[k]), int(head.face_unit_offsets[k + 1])
                dense[k, np.searchsorted(moved, head.face_unit_index[a:b])] = head.face_unit_delta[a:b]
            units = (moved, dense.reshape(len(self.names), -1))
            direct, row_unknown = self._direct_map()
            has = np.flatnonzero(row_unknown >= 0)
            self._linear = (gram, upper, pairs, units, direct[row_unknown[has]], has)
        return self._linear

    def linear_maps_file(self) -> Path:
        """The cache entry of this head's direct map: named by a digest of what it depends on."""
        h = hashlib.sha1(LINEAR_MAPS_VERSION.encode())
        reg = self.head.registration
        assert reg is not None  # __init__ refuses a head without one
        for a in (self.head.vertices, self.head.triangles, self.head.source_index, reg.triangle, reg.bary):
            h.update(np.ascontiguousarray(a).tobytes())
        h.update(repr((self.head.parts["skin"], self._smoothness, self._region_mm)).encode())
        return cache_dir() / "head" / f"retarget-{h.hexdigest()[:16]}.npz"

    def _direct_map(self) -> tuple[np.ndarray, np.ndarray]:
        def build():
            self._direct_system()
            rhs = self._data.T.toarray()
            direct = np.stack([self._solve(rhs[:, k]) for k in range(rhs.shape[1])], axis=1).astype(np.float32)
            return {"direct": direct, "row_unknown": self._row_unknown}

        def valid(z):
            return z["direct"].dtype == np.float32 and z["row_unknown"].shape == (self.head.n_vertices,)

        z = cached_arrays(self.linear_maps_file(), build, valid, "fitting the head's face to the motion's points")
        return z["direct"], z["row_unknown"]

    def combined_frames(self, deltas) -> tuple[np.ndarray, np.ndarray]:
        """Head-frame displacements (frames, 468, 3) -> (weights (frames, 52), vertices (frames, N, 3)
        float32) by the combined method: the same result as `frame(delta, "combined")` a frame at a
        time (to rounding), the weights by `_core.bounded_weights`, the rest by matrix products."""
        d = np.asarray(deltas, np.float64)
        if d.ndim != 3 or d.shape[1:] != (468, 3):
            raise InputError(f"expected displacements of shape (frames, 468, 3), got {d.shape}")
        gram, upper, pairs, units, direct_rows, has = self._linear_maps()
        f = len(d)
        with _one_blas_thread():
            rhs = d.reshape(f, -1) @ self.basis - 0.5 * self.l1  # the L1 term, exact for w >= 0
            w = _core.bounded_weights(gram, rhs, upper, pairs)
            left = (d - (w @ self.basis.T).reshape(f, -1, 3)).astype(np.float32)
            moved = (direct_rows @ left.transpose(1, 0, 2).reshape(468, -1)).reshape(-1, f, 3)
            verts = np.repeat(self.head.vertices[None], f, axis=0)
            unit_rows, unit_map = units
            verts[:, unit_rows] += (w.astype(np.float32) @ unit_map).reshape(f, -1, 3)
            verts[:, has] += moved.transpose(1, 0, 2)
        return w, verts

    def correspondence_motion(self, vertices) -> np.ndarray:
        """The correspondences' displacements (468, 3) on deformed `vertices`."""
        v = np.asarray(vertices, np.float64)
        return np.einsum("pk,pkd->pd", self._bary, v[self._corners]) - self.rest_corr


class MouthEdges:
    """The mouth opening's edges seen from the front, on any vertices of `head`: per column x (mm,
    every `step_mm` over the middle `reach` of the way to each mouth corner) the lowest point of the
    upper lip and the highest of the lower lip (y, mm). The lips are the skin triangles round the
    mouth that stay when the head's jaw opens (upper) or drop with it (lower), by its jawOpen."""

    def __init__(self, head: HeadAsset, step_mm: float = 1.0, reach: float = 0.7):
        mouth = head_mouth_landmarks(head)
        corner_x = 0.5 * (mouth["mouth_corner_left"][0] - mouth["mouth_corner_right"][0])
        y0 = 0.5 * (mouth["upper_lip_inner"][1] + mouth["lower_lip_inner"][1])
        z0 = max(mouth["upper_lip_inner"][2], mouth["lower_lip_inner"][2])
        ratio = jaw_ratio_of_head(head)
        tri = head.triangles[head.part("skin").triangle_slice]
        c = head.vertices[tri].mean(axis=1)
        near = (np.abs(c[:, 0]) < corner_x + 4) & (np.abs(c[:, 1] - y0) < 15) & (c[:, 2] > z0 - 20)
        r = ratio[tri]
        self.upper_tris = tri[near & (r.max(axis=1) <= 0.5)]
        self.lower_tris = tri[near & (r.min(axis=1) > 0.5)]
        n = int(reach * corner_x / step_mm)
        self.xs = step_mm * np.arange(-n, n + 1)

    @staticmethod
    def _extreme(v: np.ndarray, tris: np.ndarray, xs: np.ndarray, sign: float) -> np.ndarray:
        """Per column x, the largest sign * y where the triangles' edges cross the plane at x."""
        edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
        a, b = v[edges[:, 0]], v[edges[:, 1]]
        dx = b[:, 0] - a[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (xs[None, :] - a[:, None, 0]) / dx[:, None]
        y = a[:, None, 1] + t * (b[:, None, 1] - a[:, None, 1])
        ok = (t >= 0) & (t <= 1) & np.isfinite(t)
        return sign * np.where(ok, sign * y, -np.inf).max(axis=0)

    def __call__(self, vertices) -> tuple[np.ndarray, np.ndarray]:
        """(upper lip's lowest y, lower lip's highest y) per column of `xs`, mm."""
        v = np.asarray(vertices, np.float64)
        return self._extreme(v, self.upper_tris, self.xs, -1.0), self._extreme(v, self.lower_tris, self.xs, 1.0)

    @staticmethod
    def roughness(edge: np.ndarray) -> float:
        """The largest bend of an edge: max |second difference| of y over neighbouring columns (mm)."""
        return float(np.abs(np.diff(edge, 2)).max())


def held_out_sentences(db, n: int = 50, seed: int = 0) -> np.ndarray:
    """`n` sentence indices of the database chosen by a fixed seed."""
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(db.n_sentences, size=min(n, db.n_sentences), replace=False))


def evaluate(
    head: HeadAsset,
    db,
    n_sentences: int = 50,
    seed: int = 0,
    frame_step: int = 10,
    holdout_every: int = 10,
    progress=None,
) -> dict:
    """Residual (mm) between the head's correspondences and the recorded points' motion, per method.

    Frames: every `frame_step`-th 300 Hz frame of `n_sentences` sentences chosen by `seed` (the
    motion is recorded, never fitted: the only fit is the registration to the rest face).
    "all points": the fit uses all 468 points and the residual is measured at them. "held-out
    points": every `holdout_every`-th point is left out of the fit and the residual measured there.
    """
    rt = Retargeter(head)
    rest = db.points(db.rest_pcs()[None])[0]
    idx = held_out_sentences(db, n_sentences, seed)
    mask = np.ones(468, bool)
    mask[::holdout_every] = False
    res: dict[str, dict[str, list[np.ndarray]]] = {m: {"all": [], "held_out": []} for m in ("none",) + METHODS}
    active: dict[str, list[int]] = {"weights": []}
    edges = MouthEdges(head)
    lips: list[tuple[float, float, float, float]] = []  # (opening, upper, lower roughness, narrowest gap)
    frames = 0
    for k, s in enumerate(idx):
        pcs = db.pcs[db.offsets[s] : db.offsets[s + 1]][::frame_step]
        deltas = rt.displacements(db.points(pcs), rest)
        for delta in deltas:
            frames += 1
            still = np.linalg.norm(delta, axis=1)  # the head left at rest
            res["none"]["all"].append(still)
            res["none"]["held_out"].append(still[~mask])
            w_all, w_held = rt.weights(delta), rt.weights(delta, mask)
            active["weights"].append(int((w_all > 1e-3).sum()))
            for m in METHODS:
                f = rt.frame(delta, m, weights=w_all)
                err = np.linalg.norm(rt.correspondence_motion(f.vertices) - delta, axis=1)
                res[m]["all"].append(err)
                if m == "combined":
                    up, low = edges(f.vertices)
                    gap = up - low
                    lips.append((gap[len(gap) // 2], edges.roughness(up), edges.roughness(low), gap.min()))
                f = rt.frame(delta, m, point_mask=mask, weights=w_held)
                err = np.linalg.norm(rt.correspondence_motion(f.vertices) - delta, axis=1)
                res[m]["held_out"].append(err[~mask])
        if progress is not None:
            progress(k + 1, len(idx))
    # Silence: the middle thirds of the held-out sentences' pauses should map to (near) zero weights.
    start, end = db.phone_frames()
    sentence = db.phone_sentence()
    sil = (db.phone_id == phones.PHONE_ID[phones.SIL]) & np.isin(sentence, idx)
    silent_weights: list[np.ndarray] = []
    for a, b in zip(start[sil], end[sil]):
        third = (b - a) // 3
        if third < 1:
            continue
        pts = db.points(db.pcs[a + third : b - third][::frame_step])
        silent_weights.extend(rt.weights(d) for d in rt.displacements(pts, rest))
    silent = np.array(silent_weights)
    out: dict[str, Any] = {
        "sentences": [db.sentence_ids[i] for i in idx],
        "frames": frames,
        "seed": seed,
        "frame_step": frame_step,
        "region_vertices": rt.region_vertices,
        "silence": {
            "frames": int(len(silent)),
            "active_weights_mean": round(float((silent > 1e-3).sum(1).mean()), 2),
            "weight_sum_mean": round(float(silent.sum(1).mean()), 3),
            "weight_max_p95": round(float(np.percentile(silent.max(1), 95)), 3),
        },
    }
    # The lips' edges on the combined method's frames with the mouth open (4 mm or more apart in the middle).
    lip = np.array(lips).reshape(-1, 4)
    opened = lip[lip[:, 0] >= 4.0]
    if len(opened):
        out["mouth_edges_open"] = {
            "frames": int(len(opened)),
            "upper_roughness_mm": {
                "p95": round(float(np.percentile(opened[:, 1], 95)), 3),
                "max": round(float(opened[:, 1].max()), 3),
            },
            "lower_roughness_mm": {
                "p95": round(float(np.percentile(opened[:, 2], 95)), 3),
                "max": round(float(opened[:, 2].max()), 3),
            },
            "narrowest_gap_mm": {
                "min": round(float(opened[:, 3].min()), 3),
                "p5": round(float(np.percentile(opened[:, 3], 5)), 3),
            },
        }
    for m in ("none",) + METHODS:
        out[m] = {}
        for which in ("all", "held_out"):
            e = np.concatenate(res[m][which])
            out[m][which] = {"mean": round(float(e.mean()), 3), "p95": round(float(np.percentile(e, 95)), 3)}
        if m in active:
            out[m]["active_weights_mean"] = round(float(np.mean(active[m])), 2)
    return out


@main_guard
def main(argv=None) -> int:
    ap = ArgumentParser(
        prog="python -m thinkhead_native.face.head.retarget",
        description="Measure the three ways of retargeting the face motion onto the head.",
    )
    ap.add_argument("--database", default=None, help="motion database (default: the shipped one)")
    ap.add_argument("--head", default=None, help="head asset (default: the shipped one)")
    ap.add_argument("--sentences", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frame-step", type=int, default=10, help="use every n-th 300 Hz frame (10: 30 fps)")
    args = ap.parse_args(argv)

    db = MotionDatabase.load(args.database)
    head = load_head_asset(args.head)
    bar = Progress(args.sentences, "retarget")

    def progress(done, total):
        bar.update(done - bar.done)

    out = evaluate(head, db, args.sentences, args.seed, args.frame_step, progress=progress)
    bar.close()
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
