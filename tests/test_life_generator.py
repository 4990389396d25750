"""The life generator: blinks, gaze and head motion, deterministic per seed, with the statistics
it is built to have."""

import math

import numpy as np
import pytest
from synth import grid_sentences, make_db, timing_of

from thinkhead_native import phones
from thinkhead_native.errors import InputError
from thinkhead_native.motion import life_generator as lg
from thinkhead_native.motion.generator import Generator
from thinkhead_native.motion.life_generator import LifeGenerator, LifeOptions, parse_life
from thinkhead_native.motion.stream import MotionStream


@pytest.fixture(scope="module")
def db():
    d = make_db(grid_sentences(12, seed=5))
    rng = np.random.default_rng(4)
    # a slow, smooth recorded pose per frame: radians and mm
    t = np.arange(len(d.pcs_src)) / d.source_rate
    d.pose = np.stack([0.03 * np.sin(2 * t + k) + 0.002 * rng.normal(size=len(t)) for k in range(6)], 1).astype(
        np.float32
    )
    return d


def speech(n_sentences=40, seed=1):
    """A long phone timing: GRID sentences one after another, each with its pauses."""
    seq = []
    t = 0.0
    for ph, durs in grid_sentences(n_sentences, seed=seed):
        part = timing_of(ph, durs, t)
        seq += part
        t = part[-1][2]
    return seq


def test_the_same_seed_gives_the_same_track_and_another_a_different_one(db):
    seq = speech(3)
    g = LifeGenerator(db)
    a, b = g.generate(seq, 25.0, seed=3), g.generate(seq, 25.0, seed=3)
    c = g.generate(seq, 25.0, seed=4)
    for name in ("blink", "gaze", "head_rotation", "head_translation"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert not np.array_equal(a.blink, c.blink) or not np.array_equal(a.gaze, c.gaze)
    assert not np.array_equal(a.head_rotation, c.head_rotation)


def test_each_part_can_be_switched_off_without_changing_the_others(db):
    seq = speech(3)
    g = LifeGenerator(db)
    full = g.generate(seq, 25.0)
    no_head = g.generate(seq, 25.0, head_motion=False)
    assert not np.any(no_head.head_rotation) and not np.any(no_head.head_translation)
    np.testing.assert_array_equal(no_head.blink, full.blink)
    still = g.generate(seq, 25.0, blink=False, gaze=False, head_motion=False)
    assert not np.any(still.blink) and not np.any(still.gaze) and not np.any(still.head_rotation)
    assert parse_life("off") == {"blink": False, "gaze": False, "head_motion": False}
    assert parse_life("blink,head") == {"blink": True, "gaze": False, "head_motion": True}
    with pytest.raises(InputError, match="unknown part 'nose'"):
        parse_life("blink,nose")


def test_the_blink_hazard_follows_the_phrase_position_and_the_lip_closures():
    seq = [("SIL", 0.0, 1.0), ("AA", 1.0, 3.0), ("M", 3.0, 3.1), ("AA", 3.1, 4.0), ("SIL", 4.0, 5.0)]
    t = np.array([0.5, 1.5, 3.5, 4.5, 3.0 - lg.BLINK_CLOSE_S])
    r = lg.blink_rate(t, seq) * 60
    np.testing.assert_allclose(
        r[:4], [lg.BLINK_RATE_PAUSE, lg.BLINK_RATE_SPEECH, lg.BLINK_RATE_PHRASE_END, lg.BLINK_RATE_PAUSE]
    )
    assert r[4] == pytest.approx(lg.BLINK_RATE_SPEECH * lg.BILABIAL_GAIN)  # the lids would shut in the /m/
    lg_gain = lg.BILABIAL_GAIN
    try:
        lg.BILABIAL_GAIN = 0.0  # a speaker who never blinks in a lip closure
        assert lg.blink_rate(t, seq)[4] == 0.0 and lg.blink_rate(t, seq)[1] > 0
    finally:
        lg.BILABIAL_GAIN = lg_gain


def test_generated_blinks_have_the_measured_rates(db):
    seq = speech(300)
    g = LifeGenerator(db, head_motion=False, gaze=False)
    rate = 100.0
    track = g.generate(seq, rate)
    onsets = lg.blink_onsets(seq, seq[-1][2], np.random.default_rng(np.random.SeedSequence(0).spawn(4)[0]))
    closed = track.blink[:, 0] > 0.99
    # the track's shut stretches are the onsets' (same seed, same stream)
    starts = np.flatnonzero(np.diff(closed.astype(int)) == 1) + 1
    assert len(starts) == len(onsets)
    assert np.diff(onsets).min() >= lg.BLINK_REFRACTORY_S - 1e-9
    ph = lg.phrases(seq)
    end_zone = [(max(a, b - lg.PHRASE_END_S), b) for a, b in ph]
    t_end = sum(b - a for a, b in end_zone) / 60
    t_speech = sum(b - a for a, b in ph) / 60 - t_end
    t_pause = seq[-1][2] / 60 - t_end - t_speech
    n_end = lg.in_spans(onsets, end_zone).sum()
    n_speech = lg.in_spans(onsets, ph).sum() - n_end
    n_pause = len(onsets) - n_end - n_speech
    # each near the rate it is made with (the hazard makes up for the refractory interval)
    for n, t, want in (
        (n_end, t_end, lg.BLINK_RATE_PHRASE_END),
        (n_speech, t_speech, lg.BLINK_RATE_SPEECH),
        (n_pause, t_pause, lg.BLINK_RATE_PAUSE),
    ):
        assert 0.8 * want < n / t < 1.2 * want, (n, t, want)


def test_a_blink_closes_faster_than_it_opens():
    dt = np.arange(0, 0.5, 0.001)
    prof = lg.blink_profile(dt)
    peak = np.flatnonzero(prof >= prof.max() - 1e-12)
    assert prof.max() == pytest.approx(lg.BLINK_DEPTH)
    assert peak[0] * 0.001 == pytest.approx(lg.BLINK_CLOSE_S, abs=0.002)
    opening = (np.flatnonzero(prof > 0)[-1] - peak[-1]) * 0.001
    assert opening > peak[0] * 0.001


def test_gaze_fixates_the_target_with_main_sequence_saccades(db):
    seq = speech(20)
    rate = 200.0
    g = LifeGenerator(db, head_motion=False, blink=False)
    track = g.generate(seq, rate)
    gaze = np.degrees(track.gaze.astype(np.float64))
    # mostly near the camera: fixational saccades, and a few looks away
    assert np.median(np.linalg.norm(gaze, axis=1)) < 2.5
    assert np.linalg.norm(gaze, axis=1).max() < lg.AVERSION_DEG + 4 * lg.FIXATION_SD_DEG
    speed = np.linalg.norm(np.diff(gaze, axis=0), axis=1) * rate
    moving = speed > 5.0
    assert 0.02 < moving.mean() < 0.3  # saccades are short, fixations long
    # the main sequence: each saccade lasts about 21 ms + 2.2 ms per degree
    m = np.concatenate([[False], moving, [False]]).astype(int)
    for a, b in zip(np.flatnonzero(np.diff(m) == 1), np.flatnonzero(np.diff(m) == -1)):
        amp = np.linalg.norm(gaze[b] - gaze[a])
        if amp > 2.0:
            assert (b - a) / rate <= lg.saccade_duration(amp) + 2 / rate
    target = (0.1, -0.05)
    aimed = g.generate(seq, rate, gaze_target=target)
    np.testing.assert_allclose(np.median(aimed.gaze, axis=0), target, atol=0.02)
    # the lids follow the eyes down
    down = aimed.blink[:, 0][aimed.gaze[:, 1] < -0.04]
    assert down.min() > 0.0


def test_head_motion_is_the_recorded_pose_warped_to_the_phrases(db):
    seq = speech(4)
    g = LifeGenerator(db, blink=False, gaze=False)
    track = g.generate(seq, 25.0)
    rot = track.head_rotation
    assert rot.std() > 0.005  # it moves, about as much as the recordings
    rec = np.concatenate(g.source.poses)[:, :3]
    assert 0.3 < rot.std() / rec.std() < 2.0
    # far from any phrase (a long pause) the head comes to rest
    long_pause = [("SIL", 0.0, 3.0)] + [(p, a + 3.0, b + 3.0) for p, a, b in seq]
    t = g.generate(long_pause, 25.0)
    assert not np.any(t.head_rotation[:25])
    doubled = g.generate(seq, 25.0, head_gain=2.0)
    np.testing.assert_allclose(doubled.head_rotation, 2 * track.head_rotation, rtol=1e-5, atol=1e-7)


def test_a_database_without_pose_has_no_head_motion_to_give():
    plain = make_db(grid_sentences(2, seed=1))
    with pytest.raises(InputError, match="no head pose section"):
        LifeGenerator(plain).generate(speech(1), 25.0)
    assert LifeGenerator(plain, head_motion=False).generate(speech(1), 25.0).n_frames > 0


def test_options_are_checked():
    with pytest.raises(InputError, match="gaze target"):
        LifeOptions(gaze_target=(2.0, 0.0))
    with pytest.raises(InputError, match="head gain"):
        LifeOptions(head_gain=-1)
    with pytest.raises(InputError, match="fps"):
        LifeGenerator(None, head_motion=False).generate([("SIL", 0, 1)], 0.0)


def test_the_track_has_the_frames_asked_for_at_any_rate(db):
    seq = speech(1)
    g = LifeGenerator(db)
    end = seq[-1][2]
    assert g.generate(seq, 25.0).n_frames == math.ceil(end * 25 - 1e-6) + 1
    assert g.generate(seq, 30.0, n_frames=7).n_frames == 7
    assert phones.SIL == "SIL"


def test_the_stream_gives_the_offline_blinks_and_gaze_frame_for_frame(db):
    seq = speech(6)
    fps = 25.0
    g = LifeGenerator(db)
    offline = g.generate(seq, fps)
    stream = lg.LifeStream(g, fps)
    chunks = []
    for p, a, b in seq:
        c = stream.push(p, a, b)
        # nothing is given out that the phones do not reach LOOKAHEAD_S beyond
        assert c.start + len(c) <= max(0, math.ceil((b - lg.LOOKAHEAD_S) * fps))
        chunks.append(c)
    chunks.append(stream.finish())
    assert [c.start for c in chunks if len(c)] == sorted(c.start for c in chunks if len(c))
    blink = np.concatenate([c.track.blink for c in chunks])
    gaze = np.concatenate([c.track.gaze for c in chunks])
    head = np.concatenate([c.track.head_rotation for c in chunks])
    assert len(blink) == offline.n_frames
    np.testing.assert_allclose(blink, offline.blink, atol=1e-6)
    np.testing.assert_allclose(gaze, offline.gaze, atol=1e-6)
    # the head moves in the stream too, about as much, continuously
    assert 0.3 < head.std() / offline.head_rotation.std() < 3.0
    assert np.abs(np.diff(head, axis=0)).max() < 0.02
    with pytest.raises(InputError, match="finished"):
        stream.push("SIL", seq[-1][2], seq[-1][2] + 1)


def test_the_motion_stream_carries_the_life_stream(db):
    seq = speech(2)
    g = LifeGenerator(db)
    ms = MotionStream(Generator(db), 25.0, life=g)
    parts = [ms.push(*seq[0]), ms.push_timing(seq[1:5])] + [ms.push(*p) for p in seq[5:]] + [ms.finish()]
    lifes = [c.life for c in parts if c.life is not None and len(c.life)]
    assert [c.start for c in lifes] == sorted(c.start for c in lifes)
    blink = np.concatenate([c.track.blink for c in lifes])
    np.testing.assert_allclose(blink, g.generate(seq, 25.0).blink, atol=1e-6)
    assert MotionStream(Generator(db), 25.0).life is None
