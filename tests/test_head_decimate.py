"""The skin's decimation (face/head/decimate.py): collapses only where allowed, no cracks, no flips;
and the shipped head keeps its face region whole."""

import numpy as np

from thinkhead_native.face.head.decimate import collapse_edges, grow, open_edge_vertices
from thinkhead_native.face.head.retarget import REGION_MM


def grid(n: int = 12, bump: float = 0.0):
    """An n x n grid of vertices over the unit square (z = bump * a hill in one corner), wound +z."""
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="xy")
    z = bump * np.exp(-((x - 0.8) ** 2 + (y - 0.8) ** 2) / 0.01)
    v = np.stack([x, y, z], axis=-1).reshape(-1, 3) * 100.0
    tris = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            tris += [(a, b, d), (a, d, c)]
    return v, np.asarray(tris)


def edges(t):
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def test_a_flat_grid_loses_its_free_vertices_and_keeps_frozen_ones_and_its_rim():
    v, t = grid()
    frozen = np.zeros(len(v), bool)
    frozen[:30] = True  # the first rows
    kept, new, origin = collapse_edges(v, t, frozen, max_error=1e-6)
    rim = open_edge_vertices(t, len(v))
    assert kept[frozen].all() and kept[rim].all()
    assert len(new) < len(t) / 2  # a flat field needs few triangles
    # Triangles whose corners are all frozen are untouched, and come out in order.
    whole = frozen[t].all(axis=1)
    np.testing.assert_array_equal(new[np.isin(origin, np.flatnonzero(whole))], t[whole])
    assert (np.diff(origin) > 0).all()
    # Still a surface: only kept rows, each edge in at most two triangles, the rim whole, no flips.
    assert kept[new].all()
    _, count = edges(new)
    assert count.max() <= 2
    assert open_edge_vertices(new, len(v))[rim].all()
    n = np.cross(v[new[:, 1]] - v[new[:, 0]], v[new[:, 2]] - v[new[:, 0]])
    assert (n[:, 2] > 0).all()
    # The area is unchanged (no hole, no overlap).
    assert np.isclose(0.5 * np.linalg.norm(n, axis=1).sum(), 100.0 * 100.0)


def test_curvature_and_other_poses_keep_their_vertices():
    v, t = grid(bump=0.2)
    frozen = np.zeros(len(v), bool)
    kept_rest, _, _ = collapse_edges(v, t, frozen, max_error=0.01)
    hill = np.linalg.norm(v[:, :2] - 80.0, axis=1) < 15
    assert kept_rest[hill].mean() > 0.5
    # A flat rest pose, but a second pose that bends it: the bend keeps the vertices too.
    flat = v.copy()
    flat[:, 2] = 0
    kept_one, _, _ = collapse_edges(flat, t, frozen, max_error=0.01)
    kept_two, _, _ = collapse_edges(np.stack([flat, v]), t, frozen, max_error=0.01)
    assert kept_two[hill].sum() > kept_one[hill].sum()


def test_grow_adds_one_ring():
    v, t = grid(5)
    m = np.zeros(len(v), bool)
    m[12] = True  # the centre
    g = grow(m, t, 1)
    assert g[12] and 6 <= g.sum() <= 9


def test_the_shipped_skin_is_decimated_away_from_the_face_only(head):
    d = head.meta["decimation"]
    before, after = d["skin_triangles"]
    assert after < before and head.part("skin").triangle_stop - head.part("skin").triangle_start == after
    assert d["removed_vertex_to_surface_mm"]["any_pose_max"] < 2.0
    skin = head.part("skin")
    tri = head.triangles[skin.triangle_slice]
    # The face region the retargeting deforms is whole: as many skin rows lie within REGION_MM of
    # a correspondence as before the decimation (which counted them on the full skin).
    corr = head.registered_points().astype(np.float64)
    v = head.vertices[skin.vertex_slice].astype(np.float64)
    near = np.linalg.norm(v[:, None] - corr[None], axis=2).min(axis=1) < REGION_MM
    assert near.sum() == d["face_region_vertices"] > 2000
    _, count = edges(tri)
    assert count.max() <= 2
