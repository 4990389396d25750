"""The registration of the 468 MediaPipe points to the head's skin, stored in the head asset."""

import numpy as np
import pytest

from thinkhead_native import facemesh
from thinkhead_native.face.head.asset import Registration, surface_points
from thinkhead_native.face.head.registration import (
    _closest_on_triangles,
    head_landmarks,
    register,
    umeyama,
)


def test_closest_points_on_a_triangle_cover_its_face_edges_and_corners():
    tri = np.array([[[0.0, 0, 0], [2, 0, 0], [0, 2, 0]]])
    for p, want in (
        ([0.5, 0.5, 3], [0.5, 0.5, 0]),  # above the face: straight down
        ([1, -1, 0], [1, 0, 0]),  # beside edge ab
        ([3, 3, 1], [1, 1, 0]),  # beside edge bc
        ([-1, -1, 0], [0, 0, 0]),  # beyond corner a
        ([5, -1, 0], [2, 0, 0]),
    ):  # beyond corner b
        c, b = _closest_on_triangles(np.array(p, float), tri)
        np.testing.assert_allclose(c[0], want, atol=1e-12)
        np.testing.assert_allclose(b[0].sum(), 1.0)
        assert b.min() >= -1e-12


def test_umeyama_recovers_a_similarity(rng):
    src = rng.normal(size=(40, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    dst = 1.7 * src @ q.T + [3.0, -2.0, 5.0]
    s, r, t = umeyama(src, dst)
    assert s == pytest.approx(1.7)
    np.testing.assert_allclose(r, q, atol=1e-9)
    np.testing.assert_allclose(t, [3, -2, 5], atol=1e-9)


def test_the_stored_registration_puts_every_point_on_the_skin(head):
    reg = head.registration
    assert isinstance(reg, Registration)
    skin = head.part("skin")
    assert reg.triangle.min() >= skin.triangle_start and reg.triangle.max() < skin.triangle_stop
    assert reg.bary.min() >= -1e-5
    np.testing.assert_allclose(reg.bary.sum(1), 1.0, atol=1e-5)
    pts = head.registered_points()
    assert pts.shape == (468, 3)
    # A deformation moves the registered points with the skin.
    moved = head.registered_points(head.deform({"jawOpen": 1.0}))
    chin = moved[facemesh.CHIN] - pts[facemesh.CHIN]
    assert chin[1] < -5 and np.abs(moved[facemesh.FOREHEAD] - pts[facemesh.FOREHEAD]).max() < 0.5


def test_the_fit_is_close_and_the_landmarks_land_on_their_features(head):
    reg = head.registration
    rep = reg.meta["report"]
    # mm; ASSET.md has the measured values. The final residual includes the mouth's move to the
    # head's lips (the speaker's mouth sits lower and is wider), so it is larger.
    assert rep["similarity_residual_mm"]["mean"] < 5 and rep["similarity_residual_mm"]["p95"] < 10
    assert rep["residual_mm"]["mean"] < 12 and rep["residual_mm"]["p95"] < 25
    assert 0.8 < reg.scale < 1.3  # the head is about a real face's size
    pts = head.registered_points()
    lm = head_landmarks(head)
    assert np.linalg.norm(pts[facemesh.NOSE_TIP] - lm["nose_tip"]) < 8
    # The eye corners land beside their eyeball: outside it in x, at its height.
    for side, sign, outer, inner in (
        ("left", 1, facemesh.EYE_OUTER_LEFT, facemesh.EYE_INNER_LEFT),
        ("right", -1, facemesh.EYE_OUTER_RIGHT, facemesh.EYE_INNER_RIGHT),
    ):
        eye = head.vertices[head.part(f"eye_{side}").vertex_slice]
        c = eye.mean(0)
        r = np.linalg.norm(eye - c, axis=1).max()
        assert sign * (pts[outer, 0] - c[0]) > 0.5 * r and sign * (pts[inner, 0] - c[0]) < -0.5 * r
        for i in (outer, inner):
            assert abs(pts[i, 1] - c[1]) < 0.5 * r and np.linalg.norm(pts[i] - c) < r + 8
    # The mouth points lie between the eyes and the chin, in front of the teeth.
    teeth = head.vertices[head.part("teeth_upper").vertex_slice]
    for i in (facemesh.MOUTH_CORNER_LEFT, facemesh.MOUTH_CORNER_RIGHT, facemesh.UPPER_LIP_OUTER):
        assert pts[facemesh.CHIN, 1] < pts[i, 1] < lm["nose_tip"][1]
        assert pts[i, 2] > teeth[:, 2].min()
    assert pts[facemesh.MOUTH_CORNER_LEFT, 0] > 15 > -15 > pts[facemesh.MOUTH_CORNER_RIGHT, 0]
    # The database's left is the head's left: no mirror in the fit.
    assert np.linalg.det(reg.rotation) > 0.99


def test_registering_points_taken_from_the_head_itself_recovers_them(head):
    """Points on the skin, moved by a known similarity, register back onto the skin at ~zero residual."""
    target = head.registered_points().astype(np.float64)
    angle = np.radians(4.0)
    rot = np.array([[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]])
    face_local = ((target - [0.0, 10.0, 90.0]) @ rot) / 1.1  # the inverse of a similarity
    reg, report = register(head, face_local)
    assert reg.scale == pytest.approx(1.1, rel=0.02)
    assert report["similarity_residual_mm"]["p95"] < 0.5
    got = surface_points(head.vertices, head.triangles, reg)
    assert np.percentile(np.linalg.norm(got - target, axis=1), 95) < 1.0
    with pytest.raises(ValueError, match="468 points"):
        register(head, face_local[:10])


def test_each_lip_point_lands_on_the_lip_that_moves_as_it_does(head):
    """Upper-lip points stay when the head's jaw opens, lower-lip points drop with it."""
    from thinkhead_native.face.head.registration import jaw_ratio_of_points
    from thinkhead_native.motion.database import MotionDatabase

    rest = head.registered_points()
    opened = head.registered_points(head.deform({"jawOpen": 1.0}))
    drop = rest[:, 1] - opened[:, 1]
    assert drop[facemesh.UPPER_LIP_INNER] < 2 and drop[facemesh.UPPER_LIP_OUTER] < 3
    assert drop[facemesh.LOWER_LIP_INNER] > 20 and drop[facemesh.LOWER_LIP_OUTER] > 20
    ratio = jaw_ratio_of_points(MotionDatabase.load())
    # The corners (61, 78, 291, 308) sit where the head's lips meet: its jawOpen moves them half-way.
    lips = np.array(sorted(set(facemesh.LIPS) - {61, 78, 291, 308}))
    assert np.all(drop[lips][ratio[lips] < 0.2] < 8) and np.all(drop[lips][ratio[lips] > 0.8] > 20)
    assert np.corrcoef(drop, ratio)[0, 1] > 0.7


def test_every_point_of_the_lip_rings_lands_on_its_own_lip(head):
    """All 72 ring points, not only the 40 contour points: an upper-lip point on the head's lower
    lip held the lower lip up when the jaw opened (the ragged inner edge), and a lower-lip point
    near a corner on the upper lip pulled the upper lip down."""
    from thinkhead_native.face.head.registration import LOWER_LIP, MOUTH_CORNERS, UPPER_LIP, jaw_ratio_of_head

    assert len(set(UPPER_LIP) | set(LOWER_LIP) | set(MOUTH_CORNERS)) == 80
    assert set(facemesh.LIPS) <= set(UPPER_LIP) | set(LOWER_LIP) | set(MOUTH_CORNERS)
    reg = head.registration
    ratio = jaw_ratio_of_head(head)[head.triangles[reg.triangle]]  # (468, 3) at each point's corners
    assert ratio[list(UPPER_LIP)].max() <= 0.5
    assert ratio[list(LOWER_LIP)].min() > 0.5
