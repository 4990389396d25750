"""The skin's level of detail for video (face/head/renderer.py `skin_lod`, decimate.py): fewer
triangles over the same rows, the rims and the lips kept, no cracks, the picture close to the full
mesh's; lod="full" draws every triangle."""

import numpy as np
import pytest

from thinkhead_native.errors import InputError
from thinkhead_native.face.head.decimate import boundary_vertices, collapse_edges
from thinkhead_native.face.head.renderer import PARTS, HeadRenderer, skin_lod_kept
from thinkhead_native.face.render.renderer import BACKGROUND

W, H = 640, 480  # the video's size: the level of detail is chosen for it


@pytest.fixture(scope="module")
def renderers(head):
    with HeadRenderer(head, W, H, lod="full") as full, HeadRenderer(head, W, H) as lod:
        yield full, lod


@pytest.fixture(scope="module")
def vowel(head):
    return head.deform({"jawOpen": 0.7})


def _welded_open_edges(tris, weld):
    t = weld[tris]
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    edges, count = np.unique(e, axis=0, return_counts=True)
    return {tuple(x) for x in edges[count == 1]}, count.max()


def test_video_draws_fewer_triangles_over_kept_rows_only(head, renderers):
    full, lod = renderers
    assert lod.lod_px and full.lod_px is None
    assert len(lod.skin_triangles) < 0.9 * len(full.skin_triangles)
    used_full = np.unique(full.skin_triangles)
    used = np.unique(lod.skin_triangles)
    assert np.isin(used, used_full).all()  # only rows of the skin the full mesh draws
    # The rows that must stay (rims, lip contours, silhouettes, hairline) are all still drawn.
    keep = skin_lod_kept(head, full.skin_triangles)
    assert np.isin(np.flatnonzero(keep & np.isin(np.arange(len(keep)), used_full)), used).all()
    # Every lip-contour and eyelid row near a true hole keeps its triangles' fan: drawn rows are
    # the asset's own rows, so their positions, UVs and Face Unit deltas apply unchanged.
    assert lod.skin_triangles.dtype == np.int32 and lod.skin_triangles.max() < head.part("skin").vertex_stop


def test_no_cracks_the_open_edges_are_the_full_meshs(head, renderers):
    full, lod = renderers
    s = head.part("skin").vertex_slice
    _, weld = np.unique(head.source_index[s], return_inverse=True)
    open_full, _ = _welded_open_edges(full.skin_triangles, weld)
    open_lod, most = _welded_open_edges(lod.skin_triangles, weld)
    assert most <= 2  # still a manifold surface
    assert open_lod == open_full  # the holes' rims and the cut as they were, no new edge opened
    # Seams (open before welding) are whole too: each row's open edges are unchanged.
    assert boundary_vertices(lod.skin_triangles, weld).sum() == boundary_vertices(full.skin_triangles, weld).sum()


def _dilate(mask, n):
    out = mask.copy()
    for _ in range(n):
        m = out.copy()
        m[1:] |= out[:-1]
        m[:-1] |= out[1:]
        m[:, 1:] |= out[:, :-1]
        m[:, :-1] |= out[:, 1:]
        out = m
    return out


def _erode(mask, n):
    return ~_dilate(~mask, n)


@pytest.mark.parametrize("yaw", [0.0, 35.0])
def test_no_background_shows_through_the_face(head, renderers, vowel, yaw):
    full, lod = renderers
    try:
        for r in renderers:
            r.set_view(yaw)
        for v in (head.vertices, vowel):
            a, b = full.render(v).copy(), lod.render(v).copy()
            inside = _erode((a != BACKGROUND).any(axis=2), 2)
            assert inside.sum() > 50_000
            assert not (b[inside] == BACKGROUND).all(axis=1).any()
    finally:
        for r in renderers:
            r.set_view(0.0)


def _skin_only(r, v):
    """The frame with only the skin and the dark cavity behind the mouth drawn."""
    native = r.native()
    for k in range(1, len(PARTS)):
        native.set_visible(k, False)
    native.set_visible(len(PARTS) + 1, False)  # the hair cap
    try:
        return r.render(v).copy()
    finally:
        for k in range(1, len(PARTS) + 2):
            native.set_visible(k, True)


def test_the_mouth_opening_and_the_lip_edge_stay_on_an_open_vowel(head, renderers, vowel):
    full, lod = renderers
    mouth = full.project(head.registered_points(vowel)[[61, 291, 0, 17]].astype(np.float64))
    (x0, y0), (x1, y1) = mouth.min(0).astype(int) - 12, mouth.max(0).astype(int) + 12
    box = (slice(y0, y1), slice(x0, x1))
    a, b = (_skin_only(r, vowel)[box].astype(int) for r in renderers)
    for name, fa, fb, n in (
        ("the mouth opening", a[..., 1] < 15, b[..., 1] < 15, 1),  # the dark cavity seen through it
        ("the lips", a[..., 0] - a[..., 1] > 60, b[..., 0] - b[..., 1] > 60, 2),  # red over the skin's tone
    ):
        assert fa.sum() > 300, name
        # Each shape within n pixels of the other: no edge moved farther (the lips' mask is a
        # threshold on the texture's shaded red, so the lighting moves it a little too).
        assert not (fb & ~_dilate(fa, n)).any() and not (fa & ~_dilate(fb, n)).any(), name


def test_the_picture_is_close_to_the_full_meshs(head, renderers, vowel):
    full, lod = renderers
    blink = head.deform({"eyeBlinkLeft": 1.0, "eyeBlinkRight": 1.0})
    for v, phone in ((head.vertices, None), (vowel, "AA"), (blink, None)):
        a, b = full.render(v, phone).astype(int), lod.render(v, phone).astype(int)
        d = np.abs(a - b).max(axis=2)[(a != BACKGROUND).any(axis=2)]
        assert d.mean() < 2.0 and np.percentile(d, 99) < 25, (d.mean(), np.percentile(d, 99))
    # And the lod is not the full mesh drawn again.
    a, b = full.render(head.vertices), lod.render(head.vertices)
    assert not np.array_equal(a, b)


def test_full_draws_every_triangle_and_bad_lods_are_one_line(head):
    with HeadRenderer(head, 64, 48, lod="full") as r:
        assert len(r.skin_triangles) == len(r.full_skin_triangles)
    with HeadRenderer(head, 64, 48, samples=4) as r:  # MSAA (the pictures): full by default
        assert r.lod_px is None
    for bad in ("coarse", -1.0, "2"):
        with pytest.raises(InputError, match="lod"):
            HeadRenderer(head, 64, 48, lod=bad)


def test_worst_pose_keeps_what_one_pose_bends():
    # A flat grid in one pose, bent in one of many: averaged, the bend is diluted; worst-pose not.
    n = 12
    x, y = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n), indexing="xy")
    flat = np.stack([x, y, 0 * x], axis=-1).reshape(-1, 3) * 100.0
    bent = flat.copy()
    bent[:, 2] = 20.0 * np.exp(-(((flat[:, 0] - 50) ** 2 + (flat[:, 1] - 50) ** 2) / 300.0))
    tris = []
    for i in range(n - 1):
        for j in range(n - 1):
            a, b, c, d = i * n + j, i * n + j + 1, (i + 1) * n + j, (i + 1) * n + j + 1
            tris += [(a, b, d), (a, d, c)]
    poses = np.stack([flat] * 19 + [bent])
    frozen = np.zeros(len(flat), bool)
    kept_mean, _, _ = collapse_edges(poses, np.asarray(tris), frozen, max_error=0.5)
    kept_worst, _, _ = collapse_edges(poses, np.asarray(tris), frozen, max_error=0.5, worst_pose=True)
    hill = np.linalg.norm(flat[:, :2] - 50.0, axis=1) < 20
    assert kept_worst[hill].sum() > kept_mean[hill].sum()


def test_the_normal_triangles_are_checked(head):
    with HeadRenderer(head, 64, 48) as r:
        with pytest.raises(ValueError, match="out of range"):
            r.native().set_normal_triangles(0, np.array([[0, 1, head.part("skin").vertex_stop]], np.int32))
        with pytest.raises(ValueError, match="triangles"):
            r.native().set_normal_triangles(0, np.zeros((2, 2), np.int32))
        with pytest.raises(IndexError):
            r.native().set_normal_triangles(99, np.zeros((1, 3), np.int32))
