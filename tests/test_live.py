"""Live speech input (thinkhead_native.live): audio chunks -> phones -> face frames, no transcript."""

from __future__ import annotations

import json
import subprocess
import wave

import numpy as np
import pytest
from conftest import have

from thinkhead_native import facemesh, live
from thinkhead_native import phones as P
from thinkhead_native.audio import decode_audio
from thinkhead_native.build import alignment
from thinkhead_native.errors import InputError
from thinkhead_native.head import TalkingHead
from thinkhead_native.live.__main__ import main as live_main

CHUNK = 2560  # 160 ms at 16 kHz
SENTENCES = ("bbaf2n", "bgwb6p", "lwbszn", "pgad8n")


@pytest.fixture(scope="module")
def head():
    with TalkingHead() as h:
        yield h


@pytest.fixture(scope="module")
def grid(corpus_dir):
    """A few GRID sentences: id -> (int16 audio at 16 kHz, forced-aligned phones)."""
    out = {}
    for sid in SENTENCES:
        video, al = corpus_dir / "video" / f"{sid}.mp4", corpus_dir / "align" / f"{sid}.align"
        out[sid] = (decode_audio(video, 16000), alignment.align_sentence(video, al))
    return out


def _feed(lp, a, chunk=CHUNK):
    got = []
    for k in range(0, len(a), chunk):
        got += lp.push(a[k : k + chunk])
    return got + lp.finish()


def _write_wav(path, x, rate=16000):
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(np.asarray(x, "<i2").tobytes())


def _check_contiguous(phones, duration):
    assert phones[0][1] == 0.0
    assert phones[-1][2] == pytest.approx(duration, abs=1e-6)
    for (_, _, e), (_, s, e2) in zip(phones, phones[1:]):
        assert s == pytest.approx(e, abs=1e-9) and e2 > s
    assert all(p in P.PHONE_ID for p, _, _ in phones)


# -- real speech -------------------------------------------------------------------------------


@pytest.mark.corpus
def test_grid_sentence_phones_cover_the_audio_and_agree_with_alignment(grid):
    rows = []
    for a, ref in grid.values():
        lp = live.LivePhones()
        got = _feed(lp, a)
        assert got == lp.phones
        dur = a.size / 16000
        _check_contiguous(got, dur)
        assert got[0][0] == P.SIL and got[-1][0] == P.SIL
        n_speech = sum(p != P.SIL for p, _, _ in got)
        assert 0.5 * 14 <= n_speech <= 2 * 20  # a GRID sentence: six words, about 15-20 phones
        rows.append(live.agreement(got, ref, dur))
    m = {k: np.mean([r[k] for r in rows]) for k in rows[0]}
    # measured on these four (cold start, 160 ms chunks): 0.77 / 0.58 / 0.21
    assert m["viseme_all"] > 0.5
    assert m["viseme_speech"] > 0.4
    assert m["viseme_speech"] > 1.6 * m["chance_speech"]


@pytest.mark.corpus
def test_live_motion_correlates_with_aligned_motion(grid, head):
    rs = []
    for a, ref in grid.values():
        lh, frames = live.run_live(head, a)
        want = head.generator.generate(ref).at_fps(25.0)
        assert frames.shape == want.shape
        rs.append(live.pearson_common(frames[:, 0], want[:, 0]))
    assert np.mean(rs) > 0.5  # measured 0.79 on these four


@pytest.mark.corpus
def test_frames_come_chunk_by_chunk(grid, head):
    a, _ = grid["bbaf2n"]
    lh = live.LiveHead(head)
    first, total_before = None, 0
    starts = []
    for k in range(0, len(a), CHUNK):
        c = lh.push(a[k : k + CHUNK])
        starts.append((c.start, c.end))
        if len(c) and first is None:
            first = (k + CHUNK) / len(a)
        total_before += len(c)
    last = lh.finish()
    n = int(np.ceil(a.size / 16000 * 25 - 1e-6))
    assert total_before + len(last) == n
    assert first is not None and first < 0.4  # frames appear in the first 40% of the audio
    assert total_before > 0.7 * n  # most frames came before the audio ended
    # consecutive, no gaps
    cur = 0
    for s, e in starts + [(last.start, last.end)]:
        assert s == cur
        cur = e
    lat = lh.stats.summary()
    assert lat["frames"] == total_before
    # the latency budget (docs/live.md): audio pushed minus frame time, bounded
    assert 0 < lat["mean_s"] < 0.8 and lat["max_s"] < 1.5


@pytest.mark.corpus
def test_float_input_and_chunk_size(grid):
    a, _ = grid["pgad8n"]
    ints = _feed(live.LivePhones(), a)
    floats = _feed(live.LivePhones(), (a / 32767.0).astype(np.float32))
    assert floats == ints
    big = _feed(live.LivePhones(), a, chunk=3200)  # 200 ms chunks: same kind of result
    _check_contiguous(big, a.size / 16000)


@pytest.mark.corpus
def test_continuous_session_restarts_and_stays_in_time(grid):
    """Four sentences back to back: the decoder restarts at the pauses, and the phones of the
    last sentence still agree with its alignment (no drift from the restarts)."""
    audio = np.concatenate([a for a, _ in grid.values()])
    lp = live.LivePhones()
    got = _feed(lp, audio)
    _check_contiguous(got, audio.size / 16000)
    assert lp.restarts >= 3
    t = sum(a.size for a, _ in list(grid.values())[:-1]) / 16000
    a, ref = list(grid.values())[-1]
    mine = [(p, max(0.0, s - t), e - t) for p, s, e in got if e > t]
    r = live.agreement(mine, ref, a.size / 16000)
    assert r["viseme_speech"] > 0.4


# -- no speech ---------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["zeros", "noise", "hum"])
def test_no_speech_is_silence_and_a_face_at_rest(head, kind):
    rng = np.random.default_rng(3)
    n = 32000
    a = {
        "zeros": np.zeros(n, np.int16),
        "noise": rng.normal(0, 30, n).astype(np.int16),
        "hum": (3000 * np.sin(2 * np.pi * 180 * np.arange(n) / 16000)).astype(np.int16),
    }[kind]
    lh, frames = live.run_live(head, a)
    assert {p for p, _, _ in lh.phones.phones} == {P.SIL}
    _check_contiguous(lh.phones.phones, 2.0)
    assert frames.shape == (50, head.db.n_pcs)
    np.testing.assert_allclose(frames, np.broadcast_to(head.db.rest_pcs(), frames.shape), atol=1e-3)


def test_a_short_chunk_and_points(head):
    lh = live.LiveHead(head, points=True)
    assert len(lh.push(np.zeros(100, np.int16))) == 0
    c = lh.finish()
    assert c.frames.shape == (1, len(head.db.mean) // 3, 3)
    assert lh.phones.phones == [(P.SIL, 0.0, 100 / 16000)]


# -- bad input ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "samples, message",
    [
        (np.zeros(160, np.int32), "int16 or float32"),
        (np.zeros(160, np.uint8), "int16 or float32"),
        (np.zeros(160, np.complex64), "int16 or float32"),
        (np.array([0.1, np.nan, 0.2], np.float32), "non-finite sample"),
        (np.array([0.1, np.inf], np.float64), "non-finite sample"),
        (np.array([0.5, 3000.0], np.float32), "must lie in"),
        (np.zeros((160, 2), np.int16), "1-D mono"),
        ("abc", "int16 or float32"),
    ],
)
def test_bad_chunks_are_input_errors(samples, message):
    lp = live.LivePhones()
    with pytest.raises(InputError, match=message):
        lp.push(samples)


def test_bad_settings_and_order():
    with pytest.raises(InputError, match="16000 Hz"):
        live.LivePhones(rate=8000)
    with pytest.raises(InputError, match="lag_frames"):
        live.LivePhones(lag_frames=-1)
    with pytest.raises(InputError, match="44100 Hz"):
        live.as_int16(np.zeros(10, np.int16), rate=44100)
    lp = live.LivePhones()
    lp.push(np.zeros(1600, np.int16))
    lp.finish()
    with pytest.raises(InputError, match="finished"):
        lp.push(np.zeros(160, np.int16))


def test_finish_without_audio(head):
    with pytest.raises(InputError, match="no audio"):
        live.LiveHead(head).finish()


# -- the command -------------------------------------------------------------------------------


def _probe(path):
    r = subprocess.run(
        ["ffprobe", "-v", "error", "-show_entries", "stream=codec_name,codec_type,nb_frames", "-of", "json", str(path)],
        capture_output=True,
        text=True,
        check=True,
    )
    return {s["codec_type"]: s for s in json.loads(r.stdout)["streams"]}


@pytest.mark.corpus
@pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
def test_cli_end_to_end(grid, tmp_path, capsys):
    a, _ = grid["bbaf2n"]
    wav, out = tmp_path / "speech.wav", tmp_path / "face.mp4"
    _write_wav(wav, a[8000:40000])  # 2 s from the middle of the sentence
    assert live_main([str(wav), "-o", str(out), "--size", "160x120"]) == 0
    s = _probe(out)
    assert s["video"]["codec_name"] == "h264" and s["audio"]["codec_name"] == "aac"
    assert int(s["video"]["nb_frames"]) == 50
    err = capsys.readouterr().err
    assert "latency" in err and "phones" in err and f"wrote {out}" in err


@pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
def test_cli_no_speech_and_errors(tmp_path, capsys):
    wav, out = tmp_path / "quiet.wav", tmp_path / "quiet.mp4"
    _write_wav(wav, np.zeros(16000, np.int16), rate=22050)  # another rate is resampled
    assert live_main([str(wav), "-o", str(out), "--size", "160x120", "-q"]) == 0
    assert int(_probe(out)["video"]["nb_frames"]) == int(np.ceil(16000 / 22050 * 25))
    assert live_main([str(tmp_path / "missing.wav"), "-o", str(out)]) == 1  # runtime error
    assert live_main([str(wav), "-o", str(tmp_path / "x.avi")]) == 2  # usage errors
    assert live_main([str(wav)]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and ".mp4" in err and "nothing to do" in err


def test_phone_error_rate():
    ref = [("SIL", 0, 1), ("B", 1, 2), ("IH", 2, 3), ("N", 3, 4)]
    assert live.phone_error_rate(ref, ref) == 0
    assert live.phone_error_rate([("SIL", 0, 1), ("P", 1, 2), ("IH", 2, 4)], ref) == pytest.approx(2 / 3)
    assert live.phone_error_rate([("SIL", 0, 4)], ref) == 1


# -- life (blinks, gaze, head motion) ------------------------------------------------------------


@pytest.mark.corpus
def test_chunks_carry_their_own_life_without_delaying_frames(grid, head):
    a, _ = grid["lwbszn"]
    lh = live.LiveHead(head)
    chunks = [lh.push(a[k : k + CHUNK]) for k in range(0, len(a), CHUNK)] + [lh.finish()]
    for c in chunks:  # every chunk's life covers exactly its frames: no frame waits for its life
        assert c.life is not None and c.life.start == c.start and len(c.life) == len(c)
    frames = np.concatenate([c.frames for c in chunks])
    rot = np.concatenate([c.life.track.head_rotation for c in chunks])
    gaze = np.concatenate([c.life.track.gaze for c in chunks])
    assert len(rot) == len(frames)
    assert np.abs(rot).max() > np.radians(0.2) and np.abs(gaze).max() > 0  # the head and eyes move
    # The same as without life: life never changes which frames come out when.
    with TalkingHead(life=False) as quiet:
        still = live.LiveHead(quiet)
        plain = [still.push(a[k : k + CHUNK]) for k in range(0, len(a), CHUNK)] + [still.finish()]
    assert [len(c) for c in plain] == [len(c) for c in chunks]
    assert all(c.life is None for c in plain)


def test_live_blinks_gather_at_phrase_ends_less_than_offline():
    # No look-ahead: the blink hazard never sees a phrase's end coming, so it never takes the
    # phrase-end rate before the phrase's pause is known.
    from thinkhead_native.motion import life_generator as lg

    seq = [("SIL", 0.0, 0.5)] + [("AA", 0.5 + 0.1 * i, 0.6 + 0.1 * i) for i in range(10)]
    t = np.array([1.3])
    assert lg.blink_rate(t, seq)[0] == pytest.approx(lg.BLINK_RATE_PHRASE_END / 60)
    assert lg.blink_rate(t, seq, open_end=True)[0] == pytest.approx(lg.BLINK_RATE_SPEECH / 60)
    seq.append(("SIL", 1.5, 1.8))  # the pause is known: the phrase has ended
    assert lg.blink_rate(t, seq, open_end=True)[0] == pytest.approx(lg.BLINK_RATE_PHRASE_END / 60)
    with pytest.raises(InputError, match="look-ahead"):
        lg.LifeStream(lg.LifeGenerator(), 25.0, lookahead_s=2.0)


@pytest.mark.corpus
@pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
@pytest.mark.parametrize("life", ["on", "off"])
def test_cli_draws_the_whole_head_with_its_life(grid, tmp_path, monkeypatch, life):
    from thinkhead_native.face.head.renderer import HeadRenderer

    poses, images = [], []
    render = HeadRenderer.render

    def spy(self, vertices, phone=None, out=None, jaw_angle=None, pose=None):
        poses.append(pose)
        img = render(self, vertices, phone=phone, out=out, jaw_angle=jaw_angle, pose=pose)
        images.append(img.copy())
        return img

    monkeypatch.setattr(HeadRenderer, "render", spy)
    a, _ = grid["bbaf2n"]
    wav, out = tmp_path / "speech.wav", tmp_path / "face.mp4"
    _write_wav(wav, a[8000:40000])
    assert live_main([str(wav), "-o", str(out), "--size", "160x120", "--life", life, "-q"]) == 0
    assert int(_probe(out)["video"]["nb_frames"]) == len(poses) == 50
    # The head's silhouette (not background) in the picture's upper half (forehead and hair,
    # which the mouth's motion does not reach): how many frames differ from the first.
    sil = np.array([(img[:60].astype(int) - img[0, 0].astype(int)).any(axis=2) for img in images])
    moving = int((sil != sil[0]).any(axis=(1, 2)).sum())
    if life == "off":
        assert all(p is None for p in poses) and moving == 0  # a still head
        return
    rots = np.array([p[:3, :3] for p in poses])
    assert np.abs(rots - np.eye(3)).max() > 1e-3  # the head turns, and the picture shows it
    assert moving > 10


@pytest.mark.corpus
@pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
def test_cli_mask_shows_the_head_pose(grid, tmp_path, monkeypatch):
    from thinkhead_native.face.render.renderer import Renderer

    drawn: dict[str, list] = {"on": [], "off": []}
    render = Renderer.render
    a, _ = grid["bbaf2n"]
    wav = tmp_path / "speech.wav"
    _write_wav(wav, a[8000:40000])
    for life in drawn:

        def spy(self, points, out=None, life=life):
            drawn[life].append(np.array(points))
            return render(self, points, out=out)

        monkeypatch.setattr(Renderer, "render", spy)
        args = [str(wav), "-o", str(tmp_path / f"{life}.mp4"), "--size", "160x120", "--face", "mask", "--life", life]
        assert live_main([*args, "-q"]) == 0
    on, off = np.array(drawn["on"]), np.array(drawn["off"])
    assert on.shape == off.shape == (50, 468, 3)
    # The same mouth (the same phones), turned and moved by the head's pose: the stable points move.
    stable = list(facemesh.STABLE)
    assert (np.abs(on[:, stable] - off[:, stable]).max(axis=(1, 2)) > 0.1).sum() > 25
