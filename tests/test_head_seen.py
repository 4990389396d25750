"""The video's skin leaves out the triangles never seen (face/head/renderer.py `skin_seen`): found
by a render of the triangles' numbers (`set_ids`), drawn seen-first, and the rest left out only
from the views they were looked for from. Leaving them out must change no pixel."""

import numpy as np
import pytest

from thinkhead_native.face.head.life import HeadLife
from thinkhead_native.face.head.renderer import MESHES, SEEN_YAW_DEG, HeadRenderer
from thinkhead_native.face.head.retarget import Retargeter, held_out_sentences
from thinkhead_native.motion.database import MotionDatabase

W, H = 640, 480


def _both(r, v, phone=None, pose=None):
    """The frame as drawn (the hidden skin left out where the view allows) and with every skin
    triangle drawn, at the same pose."""
    a = r.render(v, phone, pose=pose).copy()
    r.native().set_draw_count(r._mesh["skin"], len(r.skin_triangles))
    try:
        parts = r.parts(v, phone)
        return a, r.native().render([parts[n] for n in MESHES], None)
    finally:
        r.set_pose(None)


def test_a_good_share_of_the_skin_is_never_seen_and_left_out(renderer):
    n = len(renderer.skin_triangles)
    assert renderer.lod_px and 0.6 * n < renderer.n_skin_seen < 0.95 * n
    assert renderer.in_seen_views(renderer.view)


@pytest.mark.parametrize(
    "rotation",
    [(0.0, 0.0, 0.0), (27.0, -13.0, 4.0), (-33.0, 17.0, -8.0), (12.0, 8.0, 0.0), (-8.0, -18.0, 10.0), (38, 19, 0)],
)
def test_leaving_out_the_hidden_skin_changes_no_pixel(head, renderer, rotation):
    life = HeadLife(head)
    pose = life.model_matrix(np.radians(rotation), [3.0, -4.0, 5.0])
    assert renderer.in_seen_views(renderer.view @ pose)
    wide = head.deform({"jawOpen": 0.9, "mouthFunnel": 0.6})
    smile = head.deform({"mouthSmileLeft": 0.8, "mouthSmileRight": 0.8, "eyeBlinkLeft": 0.5, "jawOpen": 0.3})
    for v, phone in ((head.vertices, None), (wide, "TH"), (wide, "K"), (smile, "L")):
        a, b = _both(renderer, v, phone, pose)
        assert not (renderer.n_skin_seen < len(renderer.skin_triangles)) or np.array_equal(a, b), (
            rotation,
            phone,
            int((a != b).any(axis=2).sum()),
        )


def test_recorded_motion_shows_no_left_out_triangle(head, renderer):
    db = MotionDatabase.load()
    rt = Retargeter(head)
    rest = db.points(db.rest_pcs()[None])[0]
    idx = held_out_sentences(db, 2, seed=11)
    pts = np.concatenate([db.points(db.pcs[db.offsets[s] : db.offsets[s + 1]][::12]) for s in idx])
    _, verts = rt.combined_frames(rt.displacements(pts, rest))
    pose = HeadLife(head).model_matrix(np.radians([-20.0, 10.0, 0.0]), [0.0, 0.0, 0.0])
    for k, v in enumerate(verts):
        a, b = _both(renderer, v, "TH" if k % 3 == 0 else None, pose if k % 2 else None)
        assert np.array_equal(a, b), (k, int((a != b).any(axis=2).sum()))


def test_outside_the_views_looked_from_the_whole_skin_is_drawn(head, renderer):
    life = HeadLife(head)
    for yaw in (SEEN_YAW_DEG + 15.0, -SEEN_YAW_DEG - 25.0, 90.0):
        pose = life.model_matrix(np.radians([yaw, 0.0, 0.0]), [0.0, 0.0, 0.0])
        assert not renderer.in_seen_views(renderer.view @ pose)
        a, b = _both(renderer, head.vertices, None, pose)
        assert np.array_equal(a, b)
    for rotation in ([0.0, 60.0, 0.0], [0.0, -35.0, 0.0]):
        assert not renderer.in_seen_views(renderer.view @ life.model_matrix(np.radians(rotation), [0.0, 0.0, 0.0]))
    # Nor from much nearer or farther.
    assert not renderer.in_seen_views(renderer.view @ life.model_matrix(np.zeros(3), [0.0, 0.0, 0.3 * renderer._dist]))


def test_what_is_left_out_is_there_behind_the_eyeballs(head, renderer):
    # Not a vacuous cut: with the eyeballs hidden, the left-out skin (the lids' inside, behind
    # them) would be missed: background or cavity shows where the whole skin has skin.
    native, skin = renderer.native(), renderer._mesh["skin"]
    eyes = [renderer._mesh["eye_left"], renderer._mesh["eye_right"]]
    for k in eyes:
        native.set_visible(k, False)
    try:
        only = renderer.render(head.vertices).copy()
        native.set_draw_count(skin, len(renderer.skin_triangles))
        full = native.render([renderer.parts(head.vertices)[n] for n in MESHES], None)
    finally:
        for k in eyes:
            native.set_visible(k, True)
        renderer.set_pose(None)
    assert (only != full).any(axis=2).sum() > 200


def test_lod_full_and_the_pictures_draw_every_triangle(head):
    with HeadRenderer(head, 64, 48, lod="full") as r:
        assert r.n_skin_seen == len(r.skin_triangles)
    with HeadRenderer(head, 64, 48, samples=4) as r:
        assert r.n_skin_seen == len(r.skin_triangles)


def test_the_numbers_render_names_the_triangle_under_each_pixel(head, renderer):
    native = renderer.native()
    native.set_ids(True)
    try:
        img = renderer.render(head.vertices).astype(np.int64)
    finally:
        native.set_ids(False)
    assert (img[0, 0] == 0).all()  # nothing drawn: 0
    skin = img[..., 0] == MESHES.index("skin") + 1
    assert skin.sum() > 20_000
    assert set(np.unique(img[..., 0])) <= set(range(len(MESHES) + 1)) - {MESHES.index("lashes") + 1}
    ids = img[..., 1] | (img[..., 2] << 8)
    assert ids[skin].max() < renderer.n_skin_seen  # only seen triangles are drawn from the front
    # At sampled pixels, the named triangle's projection holds the pixel's centre.
    s = head.part("skin").vertex_slice
    xy = renderer.project(head.vertices[s])
    ys, xs = np.nonzero(skin)
    for k in np.linspace(0, len(ys) - 1, 40).astype(int):
        y, x = ys[k], xs[k]
        a, b, c = xy[renderer.skin_triangles[ids[y, x]]]
        p = np.array([x + 0.5, y + 0.5])

        def side(u, v):
            return (v[0] - u[0]) * (p[1] - u[1]) - (v[1] - u[1]) * (p[0] - u[0])

        s1, s2, s3 = side(a, b), side(b, c), side(c, a)
        assert (s1 >= -1e-3 and s2 >= -1e-3 and s3 >= -1e-3) or (s1 <= 1e-3 and s2 <= 1e-3 and s3 <= 1e-3)
