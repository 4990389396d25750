"""A life track on the whole head (OSMesa): shut lids, turned eyes, a turned head; and the
talking head's utterances carrying one."""

import numpy as np
import pytest

from thinkhead_native import TalkingHead
from thinkhead_native.face.head.life import HeadLife
from thinkhead_native.face.head.renderer import HeadRenderer
from thinkhead_native.face.render.renderer import BACKGROUND
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.life_generator import LifeOptions
from thinkhead_native.run import life_options, parser

W, H = 320, 240


@pytest.fixture(scope="module")
def life(head):
    return HeadLife(head)


@pytest.fixture(scope="module")
def renderer(head):
    with HeadRenderer(head, W, H) as r:
        yield r


def _eye_box(renderer, head, side):
    c = head.joints[f"eye_{side}"]
    ((x, y),) = renderer.project([c + np.array([0.0, 0.0, 12.0])])
    return int(y) - 5, int(y) + 6, int(x) - 9, int(x) + 10


def _dark(img, box):
    y0, y1, x0, x1 = box
    return img[y0:y1, x0:x1].astype(int).sum(axis=2) < 200  # iris and pupil, not sclera or skin


def test_a_blink_frame_has_shut_lids(renderer, head, life):
    rest = renderer.render(head.vertices).copy()
    shut = renderer.render(life.eyes(head.vertices, [1.0, 1.0], [0.0, 0.0])).copy()
    half = renderer.render(life.eyes(head.vertices, [1.0, 0.0], [0.0, 0.0])).copy()
    for side in ("left", "right"):
        box = _eye_box(renderer, head, side)
        assert _dark(rest, box).sum() > 15, side  # the iris shows
        assert _dark(shut, box).sum() < 0.2 * _dark(rest, box).sum(), side  # the lid covers it
    # only the left eye's lid closed: the right iris still shows
    assert (
        _dark(half, _eye_box(renderer, head, "right")).sum()
        > 0.8 * _dark(rest, _eye_box(renderer, head, "right")).sum()
    )
    assert (
        _dark(half, _eye_box(renderer, head, "left")).sum() < 0.2 * _dark(rest, _eye_box(renderer, head, "left")).sum()
    )


def _sclera(img, box):
    y0, y1, x0, x1 = box
    return img[y0 + 4 : y1 - 2, x0:x1].astype(int).sum(axis=2) > 600  # the white of the eye


def test_the_eyes_turn_with_the_gaze(renderer, head, life):
    rest = renderer.render(head.vertices).copy()
    turned = renderer.render(life.eyes(head.vertices, [0.0, 0.0], [0.35, 0.0])).copy()
    for side in ("left", "right"):
        box = _eye_box(renderer, head, side)
        x_rest = np.flatnonzero(_sclera(rest, box).any(axis=0)).mean()
        x_turn = np.flatnonzero(_sclera(turned, box).any(axis=0)).mean()
        # gaze yaw > 0: the iris toward the face's left (the image's right), the white shows on the other side
        assert x_turn < x_rest - 1.0, side


def _silhouette(img):
    return np.abs(img.astype(int) - np.array(BACKGROUND)).sum(axis=2) > 30


def test_a_yawed_head_moves_its_silhouette_and_its_eyes(renderer, head, life):
    rest = renderer.render(head.vertices).copy()
    yawed = renderer.render(head.vertices, pose=life.model_matrix([0.3, 0.0, 0.0], [0.0, 0.0, 0.0])).copy()
    a, b = _silhouette(rest), _silhouette(yawed)
    assert (a ^ b).sum() > 0.02 * a.sum()
    # the same picture as the head's vertices turned by the model matrix themselves (the hair cap
    # and the hidden mouth parts aside), and far from the rest picture
    model = life.model_matrix([0.3, 0.0, 0.0], [0.0, 0.0, 0.0])
    turned_vertices = (head.vertices.astype(np.float64) @ model[:3, :3].T + model[:3, 3]).astype(np.float32)
    by_vertices = renderer.render(turned_vertices).copy()
    face = a | b
    diff_turned = np.abs(by_vertices.astype(int) - yawed.astype(int)).sum(axis=2)[face]
    diff_rest = np.abs(rest.astype(int) - yawed.astype(int)).sum(axis=2)[face]
    assert np.median(diff_turned) < 0.25 * np.median(diff_rest) + 1
    assert (diff_turned > 60).mean() < 0.3 * (diff_rest > 60).mean()
    # and back at rest the next frame draws the rest image again
    np.testing.assert_array_equal(renderer.render(head.vertices), rest)
    # a translation moves the whole silhouette by about its projected size
    moved = _silhouette(renderer.render(head.vertices, pose=life.model_matrix([0, 0, 0], [0.0, 20.0, 0.0])))
    top = lambda m: np.flatnonzero(m.any(axis=1))[0]  # noqa: E731
    assert top(moved) < top(a) - 3


TIMING = [("SIL", 0.0, 0.6), ("B", 0.6, 0.68), ("IH", 0.68, 0.8), ("N", 0.8, 0.9), ("B", 0.9, 0.98)]
TIMING += [("L", 0.98, 1.05), ("UW", 1.05, 1.25), ("SIL", 1.25, 2.6)]


def _db_with_pose():
    db = MotionDatabase.load()
    if db.pose is None:  # a shipped database built before the pose section: give it a recorded-like one
        t = np.arange(len(db.pcs_src)) / db.source_rate
        db.pose = np.stack([0.02 * np.sin(1.3 * t + k) for k in range(6)], axis=1).astype(np.float32)
    return db


@pytest.fixture(scope="module")
def talking():
    with TalkingHead(_db_with_pose()) as h:
        yield h


def test_utterances_carry_a_life_track_the_same_for_the_same_phones(talking):
    a, b = talking.from_timing(TIMING), talking.from_timing(TIMING)
    assert a.life is not None and a.life.n_frames >= 2.6 * 100
    np.testing.assert_array_equal(a.life.blink, b.life.blink)
    np.testing.assert_array_equal(a.life.head_rotation, b.life.head_rotation)
    assert np.any(a.life.head_rotation) and np.any(a.life.gaze)
    fm = talking.face_motion(a, 25.0)
    assert fm.life is not None and fm.life.n_frames == a.motion.n_frames(25.0) and fm.life.fps == 25.0
    other = talking.life(a, LifeOptions(seed=5))
    assert not np.array_equal(other.head_rotation, a.life.head_rotation)


def test_the_rendered_frames_move_the_head_and_shut_the_lids(talking):
    utt = talking.from_timing(TIMING)
    utt.life.blink[:] = 0.0
    utt.life.blink[100:130] = 1.0  # shut from 1.0 to 1.3 s
    frames = [f.copy() for f in talking.frames(utt, 25.0, (W, H))]
    still = talking.from_timing(TIMING)
    still.life = None
    rest = [f.copy() for f in talking.frames(still, 25.0, (W, H))]
    assert len(frames) == len(rest)
    moved = [np.abs(f.astype(int) - r.astype(int)).sum(axis=2).mean() for f, r in zip(frames, rest)]
    assert max(moved) > 2.0  # the head turns and the lids move
    # at 1.1 s (frame 27) the lids are shut: the eyes' whites are gone
    hr = talking.head_renderer((W, H))
    for side in ("left", "right"):
        box = _eye_box(hr, hr.head, side)
        y0, y1, x0, x1 = box
        model = talking.head_poses(utt, 25.0)[27]
        assert _sclera(rest[27], box).sum() > 3, side
        ((cx, cy),) = hr.project([(model @ np.r_[hr.head.joints[f"eye_{side}"] + [0, 0, 12.0], 1.0])[:3]])
        dx, dy = int(round(cx)) - (x0 + 9), int(round(cy)) - (y0 + 5)
        assert _sclera(frames[27], (y0 + dy, y1 + dy, x0 + dx, x1 + dx)).sum() == 0, side


def test_run_takes_the_life_flags():
    opt = life_options(parser().parse_args(["hi", "--no-blink", "--seed", "7"]))
    assert opt == LifeOptions(blink=False, seed=7)
    opt = life_options(parser().parse_args(["hi", "--life", "off"]))
    assert not (opt.blink or opt.gaze or opt.head_motion)
    assert not life_options(parser().parse_args(["hi", "--no-head-motion"])).head_motion
