"""The head pose the capture removes: recovered from the rigid fit, kept in the database's
versioned pose section, absent (None) from files written before it."""

import numpy as np
import pytest
from synth import grid_sentences, make_db

from thinkhead_native.build.capture import head_pose, kabsch
from thinkhead_native.errors import InputError
from thinkhead_native.motion import dbfile
from thinkhead_native.motion.database import POSE_CHANNELS, POSE_VERSION, MotionDatabase, format_summary
from thinkhead_native.motion.life import angles_from_matrix, rotation_matrix


def test_rotation_matrix_follows_the_documented_conventions():
    yaw, pitch, roll = (rotation_matrix(a) for a in ([0.3, 0, 0], [0, 0.3, 0], [0, 0, 0.3]))
    assert (yaw @ [0, 0, 1])[0] > 0.29  # the face turns to its left (+x)
    assert (pitch @ [0, 0, 1])[1] > 0.29  # the face tilts up
    assert (roll @ [0, 1, 0])[0] > 0.29  # the crown tips to the left shoulder
    a = np.random.default_rng(1).uniform(-0.6, 0.6, (50, 3))
    np.testing.assert_allclose(angles_from_matrix(rotation_matrix(a)), a, atol=1e-12)
    r = rotation_matrix(a)
    np.testing.assert_allclose(r @ np.transpose(r, (0, 2, 1)), np.broadcast_to(np.eye(3), r.shape), atol=1e-12)


def test_head_pose_inverts_the_rigid_fit_and_fills_gaps():
    rng = np.random.default_rng(0)
    ref = rng.normal(size=(24, 3)) * 40
    angles = np.stack([np.linspace(-0.1, 0.1, 8), 0.05 * np.sin(np.arange(8)), np.full(8, -0.02)], axis=1)
    centres = np.stack([np.linspace(0, 5, 8), np.zeros(8), np.ones(8)], axis=1) + [200.0, -180.0, 0.0]
    rots, trans = [], []
    for ang, c in zip(angles, centres):
        cam = ref @ rotation_matrix(ang).T + c  # the head in the camera: R_h @ local + centre
        rot, t = kabsch(cam, ref)  # what rigid_remove keeps: local = R @ camera + t
        rots.append(rot)
        trans.append(t)
    valid = np.ones(8, bool)
    valid[3] = False
    pose = head_pose(np.array(rots), np.array(trans), valid)
    assert pose.shape == (8, 6) and pose.dtype == np.float32
    keep = valid.copy()
    np.testing.assert_allclose(pose[keep, :3], angles[keep], atol=1e-5)
    np.testing.assert_allclose(pose[keep, 3:], centres[keep], atol=1e-3)
    np.testing.assert_allclose(pose[3], 0.5 * (pose[2] + pose[4]), atol=1e-5)  # interpolated


@pytest.fixture
def db():
    d = make_db(grid_sentences(4, seed=3))
    d.pose = np.random.default_rng(2).normal(size=(len(d.pcs_src), 6)).astype(np.float32)
    return d


def test_the_pose_section_round_trips_and_is_summarised(db, tmp_path):
    path = tmp_path / "p.thdb"
    db.save(path)
    back = MotionDatabase.load(path)
    np.testing.assert_array_equal(back.pose, db.pose)
    assert back.meta["sections"]["pose"] == {"version": POSE_VERSION, "channels": list(POSE_CHANNELS)}
    s = back.summary()
    assert s["pose"]["frames"] == len(db.pcs_src) and len(s["pose"]["sd_within_sentence"]) == 6
    assert "head pose    section v1" in format_summary(s)


def test_a_file_without_the_pose_section_loads_with_pose_none(db, tmp_path):
    db.pose = None
    path = tmp_path / "old.thdb"
    db.save(path)
    back = MotionDatabase.load(path)
    assert back.pose is None and "sections" not in back.meta
    assert back.summary()["pose"] is None
    assert "head pose    none" in format_summary(back.summary())


def test_a_wrong_pose_section_is_refused(db, tmp_path):
    path = tmp_path / "bad.thdb"
    db.save(path)
    arrays, meta = dbfile.read_container(path)
    arrays = dict(arrays)
    arrays["pose"] = arrays["pose"][:-1]
    dbfile.write_container(path, arrays, meta)
    with pytest.raises(InputError, match="pose size"):
        MotionDatabase.load(path)
    arrays["pose"] = np.zeros((len(db.pcs_src), 6), np.float32)
    meta = dict(meta, sections={"pose": {"version": POSE_VERSION + 1}})
    dbfile.write_container(path, arrays, meta)
    with pytest.raises(InputError, match="pose section version"):
        MotionDatabase.load(path)
