"""Registration of the 468 MediaPipe face points to the head's skin, fitted once.

1. Landmarks: the database's rest face (the mean of its silences) and the head are both face-local
   (y up, looking along +z, +x the face's own left), so the rotation starts at identity; the scale
   starts from the outer eye corners' distance and the translation from the nose tips.
2. A similarity ICP (Umeyama) of the stable points (forehead, nose bridge, eye corners, temples:
   `facemesh.STABLE`) plus the nose tip and mouth corners to their closest points on the skin.
3. The mouth: a thin-plate warp takes the lips' corners and inner middles to the head's (found
   from its jawOpen shape), the eyes, nose, forehead, cheeks and chin held in place.
4. Non-rigid: a few rounds of moving every point part of the way to its closest skin point, the
   moves smoothed over the MediaPipe mesh's neighbours (so neighbouring points stay neighbours),
   then a final closest-point projection giving each point a skin triangle and barycentric
   coordinates. The 72 points of MediaPipe's lip rings (all but the mouth's corners) search only
   their own lip on the head: the upper lip's points the skin that stays when the jaw opens, the
   lower lip's the skin that drops with it (judged by the head's jawOpen).

The residual reported is the distance from each similarity-fitted rest point to its final surface
point: how far the speaker's face shape differs from the head's where the points land.
"""

from __future__ import annotations

import numpy as np

from ... import facemesh
from .asset import HeadAsset, Registration

# MediaPipe's lip rings (its face-mesh annotations lipsUpperOuter, lipsUpperSemiOuter,
# lipsUpperSemiInner, lipsUpperInner and the lower ones), without the corners the rings share.
UPPER_LIP = (
    (185, 40, 39, 37, 0, 267, 269, 270, 409)
    + (184, 74, 73, 72, 11, 302, 303, 304, 408)
    + (183, 42, 41, 38, 12, 268, 271, 272, 407)
    + (191, 80, 81, 82, 13, 312, 311, 310, 415)
)
LOWER_LIP = (
    (146, 91, 181, 84, 17, 314, 405, 321, 375)
    + (77, 90, 180, 85, 16, 315, 404, 320, 307)
    + (96, 89, 179, 86, 15, 316, 403, 319, 325)
    + (95, 88, 178, 87, 14, 317, 402, 318, 324)
)
MOUTH_CORNERS = (61, 291, 76, 306, 62, 292, 78, 308)  # where the lips meet: either lip

NON_RIGID_ROUNDS = 5
NON_RIGID_STEP = 0.6
SMOOTHING_PASSES = 3


def closest_points_on_triangles(
    points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray, candidates: int = 16
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each point its closest point on the mesh: (triangle rows (P,), barycentric (P, 3),
    closest points (P, 3)). Candidates are the triangles around the `candidates` nearest vertices
    (exact for surfaces whose triangles are small next to their curvature, as a head's are)."""
    points = np.asarray(points, np.float64)
    v = np.asarray(vertices, np.float64)
    used = np.unique(triangles)
    d2 = ((points[:, None, :] - v[used][None, :, :]) ** 2).sum(-1)
    k = min(candidates, len(used))
    near = used[np.argpartition(d2, k - 1, axis=1)[:, :k]]  # (P, k) vertex rows
    # Vertex -> triangles incidence (CSR).
    flat = triangles.ravel()
    order = np.argsort(flat, kind="stable")
    starts = np.searchsorted(flat[order], np.arange(len(v) + 1))
    best_t = np.empty(len(points), np.int64)
    best_b = np.empty((len(points), 3))
    best_p = np.empty((len(points), 3))
    for i, p in enumerate(points):
        tris = np.unique(np.concatenate([order[starts[j] : starts[j + 1]] // 3 for j in near[i]]))
        c, b = _closest_on_triangles(p, v[triangles[tris]])
        j = int(np.argmin(((c - p) ** 2).sum(1)))
        best_t[i], best_b[i], best_p[i] = tris[j], b[j], c[j]
    return best_t, best_b, best_p


def _closest_on_triangles(p: np.ndarray, corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Closest points to `p` on each triangle (T, 3, 3) and their barycentric coordinates
    (Ericson, Real-Time Collision Detection, 5.1.5), vectorised over the triangles."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(1), (ac * ap).sum(1)
    bp = p - b
    d3, d4 = (ab * bp).sum(1), (ac * bp).sum(1)
    cp = p - c
    d5, d6 = (ab * cp).sum(1), (ac * cp).sum(1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    bary = np.empty((len(a), 3))
    denom = va + vb + vc
    safe = np.where(np.abs(denom) > 1e-18, denom, 1.0)
    bary[:] = np.stack([va, vb, vc], 1) / safe[:, None]  # interior by default

    def put(mask, w):
        bary[mask] = w[mask]

    e = np.zeros_like(d1)
    # Edge regions, then vertex regions (which take precedence).
    with np.errstate(divide="ignore", invalid="ignore"):
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        m = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        put(m, np.stack([e, 1 - t_bc, t_bc], 1))
        t_ac = d2 / (d2 - d6)
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        put(m, np.stack([1 - t_ac, e, t_ac], 1))
        t_ab = d1 / (d1 - d3)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        put(m, np.stack([1 - t_ab, t_ab, e], 1))
    one, zero = np.ones_like(d1), np.zeros_like(d1)
    put((d6 >= 0) & (d5 <= d6), np.stack([zero, zero, one], 1))
    put((d3 >= 0) & (d4 <= d3), np.stack([zero, one, zero], 1))
    put((d1 <= 0) & (d2 <= 0), np.stack([one, zero, zero], 1))
    bary = np.nan_to_num(bary)
    closest = np.einsum("tk,tkd->td", bary, corners)
    return closest, bary


def umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Similarity (s, R, t) minimising sum |s R src + t - dst|^2 (Umeyama 1991)."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    u, sig, vt = np.linalg.svd(b.T @ a / len(src))
    d = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        d[-1] = -1
    r = u @ np.diag(d) @ vt
    s = float((sig * d).sum() / (a**2).sum() * len(src))
    return s, r, mu_d - s * r @ mu_s


def head_landmarks(head: HeadAsset) -> dict[str, np.ndarray]:
    """Nose tip and outer eye corners on the head's skin, found from its geometry."""
    skin = head.vertices[head.part("skin").vertex_slice].astype(np.float64)
    mid = skin[np.abs(skin[:, 0]) < 3]
    out = {"nose_tip": mid[np.argmax(mid[:, 2])]}
    for side, sign in (("left", 1), ("right", -1)):
        eye = head.vertices[head.part(f"eye_{side}").vertex_slice].astype(np.float64)
        c = eye.mean(0)
        r = np.linalg.norm(eye - c, axis=1).max()
        d = np.linalg.norm(skin - c, axis=1)
        # The lid margin: skin lying on the front of the eyeball; its outermost point is the corner.
        lid = skin[(d < r + 2.5) & (skin[:, 2] > c[2] + 0.3 * r)]
        out[f"eye_outer_{side}"] = lid[np.argmax(sign * lid[:, 0])]
    return out


def jaw_ratio_of_head(head: HeadAsset) -> np.ndarray:
    """Per vertex, how far it follows the jaw: its jawOpen drop over the lower lip's (0 still, 1 jaw)."""
    dy = head.face_unit_dense("jawOpen")[:, 1].astype(np.float64)
    return dy / dy.min()


def head_mouth_landmarks(head: HeadAsset) -> dict[str, np.ndarray]:
    """The mouth's corners and the middle of the upper and lower lips' inner edges on the head,
    found from jawOpen: the corners are where the skin that stays meets the skin that drops (at
    the front), the middles the lowest front midline point that stays and the highest that drops."""
    skin = head.part("skin")
    ratio = jaw_ratio_of_head(head)
    v = head.vertices.astype(np.float64)
    rows = np.arange(skin.vertex_start, skin.vertex_stop)
    nose_z = head_landmarks(head)["nose_tip"][2]
    front = rows[(np.abs(v[rows, 0]) < 1.5) & (v[rows, 2] > nose_z - 25)]
    stays, drops = front[ratio[front] < 0.5], front[ratio[front] >= 0.5]
    tri = head.triangles[skin.triangle_slice]
    e = np.unique(np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1), axis=0)
    seam = e[np.abs(ratio[e[:, 0]] - ratio[e[:, 1]]) > 0.3].ravel()
    seam = seam[v[seam, 2] > nose_z - 35]  # the lips' corners, not the throat
    return {
        "mouth_corner_left": v[seam[np.argmax(v[seam, 0])]],
        "mouth_corner_right": v[seam[np.argmin(v[seam, 0])]],
        "upper_lip_inner": v[stays[np.argmin(v[stays, 1])]],
        "lower_lip_inner": v[drops[np.argmax(v[drops, 1])]],
    }


def thin_plate_warp(src: np.ndarray, dst: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Move `points` by the 3-D thin-plate spline (kernel r, plus an affine part) taking src to dst."""
    n = len(src)
    k = np.linalg.norm(src[:, None] - src[None], axis=2)
    p = np.hstack([np.ones((n, 1)), src])
    a = np.zeros((n + 4, n + 4))
    a[:n, :n], a[:n, n:], a[n:, :n] = k, p, p.T
    rhs = np.zeros((n + 4, 3))
    rhs[:n] = dst - src
    coef = np.linalg.solve(a, rhs)
    kp = np.linalg.norm(points[:, None] - src[None], axis=2)
    return points + kp @ coef[:n] + np.hstack([np.ones((len(points), 1)), points]) @ coef[n:]


def _project(points, v, tris, point_group, group_tris):
    """Closest skin points, each point searching only its group's triangles (-1: all of them)."""
    t_out = np.empty(len(points), np.int64)
    b_out = np.empty((len(points), 3))
    p_out = np.empty((len(points), 3))
    for g in np.unique(point_group):
        idx = np.flatnonzero(point_group == g)
        rows = np.arange(len(tris)) if g < 0 else np.flatnonzero(group_tris[g])
        t, b, p = closest_points_on_triangles(points[idx], v, tris[rows])
        t_out[idx], b_out[idx], p_out[idx] = rows[t], b, p
    return t_out, b_out, p_out


def _neighbours(n: int) -> list[np.ndarray]:
    tri = facemesh.triangles()
    nb: list[set] = [set() for _ in range(n)]
    for a, b, c in tri:
        nb[a].update((b, c))
        nb[b].update((a, c))
        nb[c].update((a, b))
    return [np.fromiter(s, np.int64) if s else np.array([i]) for i, s in enumerate(nb)]


def _smooth(field: np.ndarray, nb: list[np.ndarray], passes: int) -> np.ndarray:
    for _ in range(passes):
        field = np.stack([0.5 * field[i] + 0.5 * field[nb[i]].mean(0) for i in range(len(field))])
    return field


def register(head: HeadAsset, rest_points: np.ndarray, icp_rounds: int = 60) -> tuple[Registration, dict]:
    """Fit the (468, 3) database rest face to the head; returns the registration and a report.

    The lips' points land on their own lip (`UPPER_LIP`, `LOWER_LIP`): an upper-lip point never on
    the head's lower lip, where it would hold the lower lip up when the jaw opens."""
    rest = np.asarray(rest_points, np.float64).reshape(-1, 3)
    if rest.shape != (facemesh.N_POINTS, 3):
        raise ValueError(f"expected {facemesh.N_POINTS} points, got {rest.shape}")
    skin_part = head.part("skin")
    tri_rows = np.arange(skin_part.triangle_start, skin_part.triangle_stop)
    tris = head.triangles[tri_rows]
    v = head.vertices.astype(np.float64)
    lm = head_landmarks(head)

    # 1. Start: identity rotation, scale by the eye corners, nose tips together.
    width_db = np.linalg.norm(rest[facemesh.EYE_OUTER_LEFT] - rest[facemesh.EYE_OUTER_RIGHT])
    width_head = np.linalg.norm(lm["eye_outer_left"] - lm["eye_outer_right"])
    s, r = float(width_head / width_db), np.eye(3)
    t = lm["nose_tip"] - s * rest[facemesh.NOSE_TIP]

    # 2. Similarity ICP on the points whose place on a face varies least between faces.
    anchor = np.array(
        sorted(set(facemesh.STABLE) | {facemesh.NOSE_TIP, facemesh.MOUTH_CORNER_LEFT, facemesh.MOUTH_CORNER_RIGHT})
    )
    for _ in range(icp_rounds):
        fitted = s * rest[anchor] @ r.T + t
        _, _, target = closest_points_on_triangles(fitted, v, tris)
        s, r, t = umeyama(rest[anchor], target)
    fitted = s * rest @ r.T + t
    _, _, first = closest_points_on_triangles(fitted, v, tris)
    rigid_residual = np.linalg.norm(first - fitted, axis=1)

    # 3. The mouth: faces differ most in where the lips sit below the nose, so a thin-plate warp
    # takes the lips' corners and inner middles to the head's, the eyes, nose, forehead, cheeks
    # and chin held where the similarity put them (on their closest skin points).
    mouth = head_mouth_landmarks(head)
    held = np.array(
        [
            facemesh.EYE_OUTER_LEFT,
            facemesh.EYE_OUTER_RIGHT,
            facemesh.EYE_INNER_LEFT,
            facemesh.EYE_INNER_RIGHT,
            facemesh.FOREHEAD,
            facemesh.CHIN,
            234,
            454,
        ]
    )
    moved = {
        facemesh.NOSE_TIP: lm["nose_tip"],
        facemesh.MOUTH_CORNER_LEFT: mouth["mouth_corner_left"],
        facemesh.MOUTH_CORNER_RIGHT: mouth["mouth_corner_right"],
        facemesh.UPPER_LIP_INNER: mouth["upper_lip_inner"],
        facemesh.LOWER_LIP_INNER: mouth["lower_lip_inner"],
    }
    src_idx = np.concatenate([held, list(moved)])
    dst = np.vstack([first[held], np.array(list(moved.values()))])
    warped = thin_plate_warp(fitted[src_idx], dst, fitted)

    # Lip points search only their own lip: the upper lip's the skin that stays when the head's
    # jaw opens, the lower lip's the skin that drops with it.
    group = -np.ones(len(rest), np.int64)
    group[list(UPPER_LIP)] = 0
    group[list(LOWER_LIP)] = 1
    corner_ratio = jaw_ratio_of_head(head)[tris]
    group_tris = {0: corner_ratio.max(axis=1) <= 0.5, 1: corner_ratio.min(axis=1) > 0.5}

    # 4. Non-rigid: smoothed moves towards the surface, then the final projection.
    nb = _neighbours(len(rest))
    moving = warped.copy()
    for _ in range(NON_RIGID_ROUNDS):
        _, _, target = _project(moving, v, tris, group, group_tris)
        moving += NON_RIGID_STEP * _smooth(target - moving, nb, SMOOTHING_PASSES)
    tri_local, bary, final = _project(moving, v, tris, group, group_tris)
    residual = np.linalg.norm(final - fitted, axis=1)
    reg = Registration(
        triangle=tri_rows[tri_local].astype(np.int32),
        bary=bary.astype(np.float32),
        residual=residual.astype(np.float32),
        scale=float(s),
        rotation=r.astype(np.float32),
        translation=t.astype(np.float32),
    )
    report = {
        "scale": float(s),
        "rotation_deg": float(np.degrees(np.arccos(np.clip((np.trace(r) - 1) / 2, -1, 1)))),
        "similarity_residual_mm": _stats(rigid_residual),
        "residual_mm": _stats(residual),
        "mouth_warp_mm": _stats(np.linalg.norm(warped - fitted, axis=1)),
        "surface_gap_after_nonrigid_mm": _stats(np.linalg.norm(final - moving, axis=1)),
    }
    return reg, report


def jaw_ratio_of_points(db) -> np.ndarray:
    """How far each of the database's points follows the jaw (0 still, 1 as the lower lip): their
    mean vertical move over the lower lip's in the 2 % of frames with the widest-open mouth."""
    rest = db.points(db.rest_pcs()[None])[0]
    pts = db.points(db.pcs[::5])
    aperture = pts[:, facemesh.LOWER_LIP_INNER, 1] - pts[:, facemesh.UPPER_LIP_INNER, 1]
    wide = pts[np.argsort(aperture)[: max(20, len(pts) // 50)]]
    dy = wide[:, :, 1] - rest[:, 1]
    return (dy / dy[:, [facemesh.LOWER_LIP_INNER]]).mean(axis=0)


def _stats(x: np.ndarray) -> dict:
    return {
        "mean": round(float(np.mean(x)), 3),
        "p95": round(float(np.percentile(x, 95)), 3),
        "max": round(float(np.max(x)), 3),
    }
