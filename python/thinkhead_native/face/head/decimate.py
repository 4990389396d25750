"""Fewer skin triangles where nothing needs them: quadric edge collapse outside a frozen region.

The head's skin is drawn every frame, and the renderer (llvmpipe) pays per triangle; most of the
skin's triangles away from the face (the neck, the ears, the back of the skull) are small next to
their curvature. `collapse_edges` removes vertices there by half-edge collapses (a vertex merges
into a neighbour that keeps its position, so every kept vertex keeps its row's position, texture
coordinate and Face Unit deltas exactly), cheapest first by Garland and Heckbert's quadric error,
summed over several poses of the mesh (the rest and each Face Unit at full weight), so the
decimated surface follows the skin in every expression, not only at rest.

Never collapsed: the frozen vertices (the caller's: the face region the retargeting deforms and a
ring around it) and every vertex on an open edge (the neck's cut, the eyes' and the mouth's
openings, and the texture seams, where the rows are split: a seam stays whole on both sides, so
the surface has no cracks). A collapse is refused if it would make the mesh non-manifold, flip or
squash a triangle in any pose, or leave a needle triangle.
"""

from __future__ import annotations

import heapq

import numpy as np

from .registration import closest_points_on_triangles


def open_edge_vertices(triangles: np.ndarray, n_vertices: int) -> np.ndarray:
    """Mask (n_vertices,) of the vertices on an edge that is not shared by exactly two triangles."""
    t = np.asarray(triangles, np.int64)
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    edges, count = np.unique(e, axis=0, return_counts=True)
    mask = np.zeros(n_vertices, bool)
    mask[edges[count != 2].ravel()] = True
    return mask


def boundary_vertices(triangles: np.ndarray, weld: np.ndarray) -> np.ndarray:
    """Mask of the vertices on the surface's true open edges (holes and cuts), the rows first
    welded by `weld` (rows with the same number are one point: the texture seams close)."""
    w = np.asarray(weld, np.int64)
    t = w[np.asarray(triangles, np.int64)]
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    edges, count = np.unique(e, axis=0, return_counts=True)
    on = np.zeros(w.max() + 1, bool)
    on[edges[count == 1].ravel()] = True
    return on[w]


def grow(mask: np.ndarray, triangles: np.ndarray, rings: int = 1) -> np.ndarray:
    """`mask` grown by `rings` rings of neighbours over the triangles."""
    out = np.asarray(mask, bool).copy()
    t = np.asarray(triangles, np.int64)
    for _ in range(rings):
        touch = out[t].any(axis=1)
        nxt = out.copy()
        nxt[t[touch].ravel()] = True
        out = nxt
    return out


def _quality(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """4 sqrt(3) area / sum of squared edges: 1 for an equilateral triangle, 0 for a degenerate one."""
    n = np.cross(b - a, c - a)
    area = 0.5 * np.linalg.norm(n, axis=-1)
    edges = ((b - a) ** 2).sum(-1) + ((c - b) ** 2).sum(-1) + ((a - c) ** 2).sum(-1)
    return 4.0 * np.sqrt(3.0) * area / np.maximum(edges, 1e-30)


def collapse_edges(
    poses: np.ndarray,
    triangles: np.ndarray,
    frozen: np.ndarray,
    max_error: float,
    min_quality: float = 0.2,
    max_turn_cos: float = 0.3,
    worst_pose: bool = False,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half-edge collapses of the vertices not `frozen`, cheapest first, while the cost stays
    under `max_error` (mm^2: the pose-averaged sum of squared distances from a merged vertex's
    position to the planes of the triangles that were around the vertices merged into it; with
    `worst_pose`, that sum in the pose where it is largest, so no single expression is spared).

    poses (P, n, 3): the mesh's vertices in P poses (the first is the rest); triangles (T, 3).
    Returns (the vertices kept (n,) bool, the new triangles over the old rows (T', 3), the input
    triangle each comes from (T',), in input order). Deterministic: ties break by vertex number.
    """
    x = np.asarray(poses, np.float64)
    if x.ndim == 2:
        x = x[None]
    n_poses, n = x.shape[0], x.shape[1]
    tris = np.asarray(triangles, np.int64).copy()
    stuck = np.asarray(frozen, bool) | open_edge_vertices(tris, n)

    # Each triangle's plane in each pose, and each vertex's quadric: the sum over its triangles.
    a, b, c = x[:, tris[:, 0]], x[:, tris[:, 1]], x[:, tris[:, 2]]
    nrm = np.cross(b - a, c - a)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=-1, keepdims=True), 1e-30)
    plane = np.concatenate([nrm, -(nrm * a).sum(-1, keepdims=True)], axis=-1)  # (P, T, 4)
    k = plane[..., :, None] * plane[..., None, :]  # (P, T, 4, 4)
    q_by_vertex = np.zeros((n, n_poses, 4, 4))
    for j in range(3):
        np.add.at(q_by_vertex, tris[:, j], k.transpose(1, 0, 2, 3))
    q = np.ascontiguousarray(q_by_vertex.transpose(1, 0, 2, 3)) / n_poses
    h = np.concatenate([x, np.ones((n_poses, n, 1))], axis=-1)  # homogeneous positions

    alive = np.ones(len(tris), bool)
    faces: list[set[int]] = [set() for _ in range(n)]
    for t, corners in enumerate(tris.tolist()):
        for i in corners:
            faces[i].add(t)
    version = np.zeros(n, np.int64)
    kept = np.ones(n, bool)

    def neighbours(v: int) -> set[int]:
        out: set[int] = set()
        for t in faces[v]:
            out.update(tris[t].tolist())
        out.discard(v)
        return out

    def cost(u: int, v: int) -> float:
        qq = q[:, u] + q[:, v]
        hv = h[:, v]
        if worst_pose:
            return float(np.einsum("pi,pij,pj->p", hv, qq, hv).max()) * n_poses
        return float(np.einsum("pi,pij,pj->", hv, qq, hv))

    heap: list[tuple[float, int, int, int, int]] = []

    def push(u: int, v: int) -> None:
        if not stuck[u]:
            heapq.heappush(heap, (cost(u, v), u, v, int(version[u]), int(version[v])))

    for u in range(n):
        if not stuck[u]:
            for v in sorted(neighbours(u)):
                push(u, v)

    def valid(u: int, v: int) -> bool:
        shared = faces[u] & faces[v]
        if len(shared) != 2:
            return False
        # The link condition: u and v have no common neighbour but the two across their edge.
        across = {w for t in shared for w in tris[t].tolist()} - {u, v}
        if (neighbours(u) & neighbours(v)) != across:
            return False
        moved = sorted(faces[u] - shared)
        if not moved:
            return False
        old = tris[moved]
        new = old.copy()
        new[new == u] = v
        pa, pb, pc = x[:, old[:, 0]], x[:, old[:, 1]], x[:, old[:, 2]]
        na, nb, nc = x[:, new[:, 0]], x[:, new[:, 1]], x[:, new[:, 2]]
        n_old = np.cross(pb - pa, pc - pa)
        n_new = np.cross(nb - na, nc - na)
        len_old = np.linalg.norm(n_old, axis=-1)
        len_new = np.linalg.norm(n_new, axis=-1)
        if (len_new <= 1e-9 * np.maximum(len_old, 1e-30)).any():
            return False
        turn = (n_old * n_new).sum(-1) / np.maximum(len_old * len_new, 1e-30)
        if (turn < max_turn_cos).any():
            return False
        q_new = _quality(na[0], nb[0], nc[0])
        q_old = _quality(pa[0], pb[0], pc[0])
        return bool(q_new.min() >= min(min_quality, q_old.min()))

    while heap:
        c0, u, v, vu, vv = heapq.heappop(heap)
        if c0 > max_error:
            break
        if not (kept[u] and kept[v]) or version[u] != vu or version[v] != vv:
            continue
        if not valid(u, v):
            continue
        shared = faces[u] & faces[v]
        for t in shared:
            alive[t] = False
            for w in tris[t].tolist():
                faces[w].discard(t)
        for t in faces[u]:
            tris[t][tris[t] == u] = v
            faces[v].add(t)
        faces[u] = set()
        kept[u] = False
        q[:, v] += q[:, u]
        ring = neighbours(v)
        version[v] += 1
        for w in ring:
            version[w] += 1
        for w in sorted(ring):
            push(w, v)
            push(v, w)
            for z in sorted(neighbours(w) - {v}):
                push(w, z)
    return kept, tris[alive], np.flatnonzero(alive)


def surface_error(poses: np.ndarray, kept: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The distance (P, removed) in each pose from each removed vertex to the decimated surface."""
    x = np.asarray(poses, np.float64)
    if x.ndim == 2:
        x = x[None]
    gone = np.flatnonzero(~np.asarray(kept, bool))
    out = np.zeros((x.shape[0], len(gone)))
    for p in range(x.shape[0]):
        _, _, near = closest_points_on_triangles(x[p, gone], x[p], np.asarray(triangles, np.int64))
        out[p] = np.linalg.norm(near - x[p, gone], axis=1)
    return out
