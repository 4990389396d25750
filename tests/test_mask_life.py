"""The life track on the mask: lids closed by blinks, the points turned and moved by the head pose."""

from __future__ import annotations

import numpy as np
import pytest

from thinkhead_native import facemesh
from thinkhead_native.face.render.life import LID_PAIRS, MaskLife
from thinkhead_native.head import TalkingHead
from thinkhead_native.motion.life import rotation_matrix

SIZE = (160, 120)


@pytest.fixture(scope="module")
def head():
    with TalkingHead() as h:
        yield h


@pytest.fixture(scope="module")
def rest(head):
    return head.db.points(head.db.rest_pcs()[None])[0]


def _face(head, pts):
    img = head.renderer(SIZE, texture=False).render(pts)
    return (img.astype(int) - img[0, 0].astype(int)).any(axis=2)  # not background


def test_a_blink_shuts_the_lids(head, rest):
    shut = MaskLife().frame(rest, [1.0, 1.0], [0, 0, 0], [0, 0, 0])
    for pairs in LID_PAIRS:
        up, low = (list(x) for x in zip(*pairs))
        assert np.linalg.norm(rest[up] - rest[low], axis=1).min() > 0.5  # open at rest (mm)
        np.testing.assert_allclose(shut[up], rest[low], atol=1e-4)
    half = MaskLife().frame(rest, [0.5, 0.0], [0, 0, 0], [0, 0, 0])
    up, low = (list(x) for x in zip(*LID_PAIRS[0]))
    np.testing.assert_allclose(half[up], (rest[up] + rest[low]) / 2, atol=1e-4)
    right = [u for u, _ in LID_PAIRS[1]]
    np.testing.assert_array_equal(half[right], rest[right])  # the other eye stays open
    # The picture: pixels change around the eyes only (upper half of the face).
    a = head.renderer(SIZE, texture=False).render(rest).astype(int)
    b = head.renderer(SIZE, texture=False).render(shut).astype(int)
    changed = np.argwhere(np.abs(a - b).sum(axis=2) > 30)
    assert len(changed) > 5
    eye_rows = rest[[u for p in LID_PAIRS for u, _ in p], 1]
    assert eye_rows.min() > rest[:, 1].min() + 0.5 * np.ptp(rest[:, 1])  # the lids are in the upper half
    assert changed[:, 0].max() < SIZE[1] * 0.6


def test_the_pose_turns_the_points_about_the_stable_centroid(rest):
    rot, move = np.radians([5.0, -3.0, 2.0]), np.array([1.0, -2.0, 0.5])
    out = MaskLife().frame(rest, [0, 0], rot, move)
    pivot = rest[list(facemesh.STABLE)].mean(0)
    np.testing.assert_allclose(out, (rest - pivot) @ rotation_matrix(rot).T + pivot + move, atol=1e-3)
    np.testing.assert_allclose(out[list(facemesh.STABLE)].mean(0), pivot + move, atol=1e-3)


def test_pose_pixels_move_the_way_the_conventions_say(head, rest):
    life = MaskLife()
    still = _face(head, rest)
    # x is the face's own left, the viewer's right: the face moves right in the picture.
    moved = _face(head, life.frame(rest, [0, 0], [0, 0, 0], [8.0, 0, 0]))
    assert np.nonzero(moved)[1].mean() > np.nonzero(still)[1].mean() + 1.0

    # roll > 0 tips the head to its left shoulder, clockwise as the viewer sees it: the face's
    # long axis leans so that x falls as the rows go down (and the other way for roll < 0).
    def lean(roll_deg):
        ys, xs = np.nonzero(_face(head, life.frame(rest, [0, 0], [0, 0, np.radians(roll_deg)], [0, 0, 0])))
        return np.corrcoef(xs, ys)[0, 1]

    upright = lean(0)
    assert lean(10) < upright - 0.08 and lean(-10) > upright + 0.08
    # yaw and pitch are the same matrix's other axes (test_the_pose_turns_the_points_...); a
    # silhouette shows them only as a change of shape.
    turned = _face(head, life.frame(rest, [0, 0], [np.radians(10), np.radians(5), 0], [0, 0, 0]))
    assert (turned != still).sum() > 50


def test_mask_points_follow_the_utterance_life(head):
    from thinkhead_native.motion.life import LifeTrack

    utt = head.from_timing([("SIL", 0.0, 0.3), ("AA", 0.3, 0.6), ("SIL", 0.6, 0.9)])
    n = utt.motion.n_frames(25)
    plain = list(head.db.points(utt.motion.at_fps(25)))
    rot = np.zeros((n, 3), np.float32)
    rot[:, 0] = np.radians(4)
    utt.life = LifeTrack(25.0, rot, np.zeros((n, 3)), np.ones((n, 2)) * 0.5, np.zeros((n, 2)))
    got = list(head.mask_points(utt, 25))
    assert len(got) == n
    assert all(np.abs(g - p).max() > 0.1 for g, p in zip(got, plain))
    utt.life = None
    np.testing.assert_array_equal(np.asarray(list(head.mask_points(utt, 25))), np.asarray(plain))
