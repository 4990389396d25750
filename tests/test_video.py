"""VideoWriter: H.264 MP4 by either encoder (PyAV in the process, or an ffmpeg process), duration,
AAC audio, nothing left behind on failure; the two encoders' files decode to the same."""

from __future__ import annotations

import json
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest
from conftest import have

from thinkhead_native.errors import InputError, ToolError
from thinkhead_native.face import video

pytestmark = pytest.mark.skipif(not (have("ffmpeg") and have("ffprobe")), reason="needs ffmpeg/ffprobe")


@pytest.fixture(params=video.BACKENDS)
def backend(request):
    """Each encoder in turn: the behaviour tests hold for both."""
    return request.param


def probe(path) -> dict:
    res = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-show_entries",
            "stream=codec_type,codec_name,pix_fmt,width,height,start_time,duration,nb_frames:format=duration",
            "-of",
            "json",
            str(path),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    info = json.loads(res.stdout)
    return {"format": info["format"], **{s["codec_type"]: s for s in info["streams"]}}


def make_wav(path, seconds: float, rate: int = 16000) -> None:
    t = np.arange(int(round(seconds * rate))) / rate
    pcm = (0.3 * np.sin(2 * np.pi * 440 * t) * 32767).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm.tobytes())


def frame(i: int, w: int = 64, h: int = 48) -> np.ndarray:
    f = np.zeros((h, w, 3), np.uint8)
    f[..., 0] = (37 * i) % 256
    f[..., 1] = 255 - (37 * i) % 256
    f[..., 2] = 128
    return f


def decoded(path, w=64, h=48) -> np.ndarray:
    """All frames, decoded: (F, h, w, 3)."""
    res = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(path), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
        capture_output=True,
        check=True,
    )
    return np.frombuffer(res.stdout, np.uint8).reshape(-1, h, w, 3)


def frame_times(path) -> np.ndarray:
    res = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "frame=best_effort_timestamp_time",
            "-of",
            "csv=p=0",
            str(path),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    return np.array([float(t.strip(",")) for t in res.stdout.split()])


def leftovers(d):
    return sorted(p.name for p in d.iterdir())


def test_duration_is_frames_over_fps_and_first_frame_at_zero(tmp_path, backend):
    out = tmp_path / "v.mp4"
    with video.VideoWriter(out, 64, 48, fps=10, backend=backend) as vw:
        assert vw.frames_needed is None
        for i in range(20):
            vw.write(frame(i))
    info = probe(out)
    assert "audio" not in info
    v = info["video"]
    assert (v["codec_name"], v["pix_fmt"], v["width"], v["height"]) == ("h264", "yuv420p", 64, 48)
    assert int(v["nb_frames"]) == 20
    assert float(v["duration"]) == pytest.approx(2.0, abs=1e-3)
    assert float(v["start_time"]) == pytest.approx(0.0, abs=1e-3)
    # Frame i is shown at i / fps, the first at t = 0, in order (H.264 at CRF 18: close, not exact).
    np.testing.assert_allclose(frame_times(out), np.arange(20) / 10, atol=1e-3)
    frames = decoded(out)
    assert len(frames) == 20
    for i in (0, 5, 19):
        assert np.abs(frames[i].astype(int) - frame(i)).mean() < 4
    assert leftovers(tmp_path) == ["v.mp4"]


def test_audio_is_aac_and_video_lasts_as_long_as_the_audio(tmp_path, backend):
    wav = tmp_path / "speech.wav"
    make_wav(wav, 1.23)
    out = tmp_path / "talk.mp4"
    with video.VideoWriter(out, 64, 48, fps=25, audio_wav=wav, backend=backend) as vw:
        assert vw.frames_needed == 31  # ceil(1.23 * 25)
        for i in range(vw.frames_needed):
            vw.write(frame(i))
    info = probe(out)
    assert info["audio"]["codec_name"] == "aac"
    assert float(info["audio"]["duration"]) == pytest.approx(1.23, abs=0.03)
    assert int(info["video"]["nb_frames"]) == 31
    assert float(info["video"]["duration"]) == pytest.approx(31 / 25, abs=1e-3)
    # Within one frame of the audio, and no -shortest: the format lasts as long as both.
    assert abs(float(info["video"]["duration"]) - 1.23) <= 1 / 25
    assert float(info["format"]["duration"]) >= 1.23 - 1e-3


def test_too_few_frames_are_padded_to_the_audio(tmp_path, backend):
    wav = tmp_path / "a.wav"
    make_wav(wav, 0.5)
    out = tmp_path / "v.mp4"
    with video.VideoWriter(out, 64, 48, fps=20, audio_wav=wav, backend=backend) as vw:
        for i in range(3):
            vw.write(frame(i))
    assert vw.frames_written == 10
    assert int(probe(out)["video"]["nb_frames"]) == 10


def test_exception_inside_the_block_leaves_no_file(tmp_path, backend):
    out = tmp_path / "v.mp4"
    with pytest.raises(KeyboardInterrupt):
        with video.VideoWriter(out, 64, 48, fps=25, backend=backend) as vw:
            vw.write(frame(0))
            raise KeyboardInterrupt
    assert leftovers(tmp_path) == []


def test_failing_ffmpeg_leaves_no_file_and_keeps_the_old_one(tmp_path):
    out = tmp_path / "v.mp4"
    out.write_bytes(b"old")
    with pytest.raises(ToolError, match="ffmpeg"):
        with video.VideoWriter(out, 64, 48, fps=25, backend="ffmpeg") as vw:
            vw.write(frame(0))
            vw._proc.kill()  # ffmpeg dies mid-way
            vw._proc.wait()
            for i in range(200):
                vw.write(frame(i))
    assert leftovers(tmp_path) == ["v.mp4"] and out.read_bytes() == b"old"


def test_bad_frames_and_sizes(tmp_path, backend):
    with pytest.raises(InputError, match="even"):
        video.VideoWriter(tmp_path / "v.mp4", 63, 48, fps=25, backend=backend)
    with pytest.raises(InputError, match="fps"):
        video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=0, backend=backend)
    with pytest.raises(InputError, match=r"frame 1 must be \(48, 64, 3\) uint8"):
        with video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25, backend=backend) as vw:
            vw.write(frame(0))
            vw.write(frame(1).astype(np.float32))
    with pytest.raises(InputError, match="no frames"):
        with video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25, backend=backend):
            pass
    assert leftovers(tmp_path) == []


def test_bad_audio_names_the_file(tmp_path, backend):
    bad = tmp_path / "not.wav"
    bad.write_bytes(b"RIFF....garbage")
    with pytest.raises(InputError, match="not.wav"):
        video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25, audio_wav=bad, backend=backend)
    with pytest.raises(InputError, match="missing.wav"):
        video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25, audio_wav=tmp_path / "missing.wav", backend=backend)
    assert leftovers(tmp_path) == ["not.wav"]


def test_missing_ffmpeg_is_a_tool_error(tmp_path, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(ToolError, match="install the Debian package ffmpeg"):
        video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25, backend="ffmpeg")
    assert leftovers(tmp_path) == []


def test_rendered_face_to_video(tmp_path, backend):
    from pathlib import Path

    from thinkhead_native import facemesh
    from thinkhead_native.face import render

    data = Path(__file__).parent / "data"
    faces = [np.load(data / f"face_bbaf2n_{k}.npy") for k in ("closed", "open")]
    out = tmp_path / "face.mp4"
    img = np.empty((120, 160, 3), np.uint8)
    with (
        render.Renderer(facemesh.triangles(), 160, 120, mean_points=faces[0]) as r,
        video.VideoWriter(out, 160, 120, fps=25, backend=backend) as vw,
    ):
        for i in range(10):
            vw.write(r.render(faces[i % 2], out=img))
    assert int(probe(out)["video"]["nb_frames"]) == 10


def ffmpeg_i420(rgb: np.ndarray) -> np.ndarray:
    """ffmpeg's own rgb24 -> yuv420p conversion of one image: (h * 3 / 2, w)."""
    h, w, _ = rgb.shape
    res = subprocess.run(
        ["ffmpeg", "-v", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-i", "-"]
        + ["-f", "rawvideo", "-pix_fmt", "yuv420p", "-"],
        input=np.ascontiguousarray(rgb).tobytes(),
        capture_output=True,
        check=True,
    )
    return np.frombuffer(res.stdout, np.uint8).reshape(h * 3 // 2, w)


def smooth_image(w: int = 64, h: int = 48) -> np.ndarray:
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([255 * x / (w - 1), 255 * y / (h - 1), 255 * (1 - x / (w - 1)) * (1 - y / (h - 1))], axis=-1)
    return np.round(img).astype(np.uint8)


def test_the_i420_conversion_is_bt601_limited_range_as_ffmpeg_makes_it():
    from thinkhead_native import _render

    # Known colours, one per 2x2 block: BT.601 limited range by the formula.
    colours = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [255, 255, 255], [0, 0, 0], [219, 160, 130]], float)
    img = np.repeat(np.repeat(colours[None].astype(np.uint8), 2, axis=0), 2, axis=1)  # (2, 12, 3)
    yuv = _render.rgb_to_i420(img)
    assert yuv.shape == (3, 12) and yuv.dtype == np.uint8
    r, g, b = colours.T / 255
    luma = 0.299 * r + 0.587 * g + 0.114 * b
    want_y = 16 + 219 * luma
    want_u = 128 + 224 * (b - luma) / 1.772
    want_v = 128 + 224 * (r - luma) / 1.402
    np.testing.assert_allclose(yuv[0, ::2], want_y, atol=0.51)
    np.testing.assert_allclose(yuv[2, :6], want_u, atol=0.51)
    np.testing.assert_allclose(yuv[2, 6:], want_v, atol=0.51)
    assert (yuv[0, 0], yuv[0, 2], yuv[0, 6], yuv[0, 8]) == (81, 145, 235, 16)  # red, green, white, black
    # And what ffmpeg itself makes of a smooth picture (its default scaler filters the chroma a
    # little differently from the 2x2 mean: within 2 levels).
    pic = smooth_image()
    ours, theirs = _render.rgb_to_i420(pic).astype(int), ffmpeg_i420(pic).astype(int)
    assert np.abs(ours[:48] - theirs[:48]).max() <= 1
    assert np.abs(ours[48:] - theirs[48:]).max() <= 2
    # Into a caller's buffer; bad shapes are refused.
    out = np.empty((72, 64), np.uint8)
    assert _render.rgb_to_i420(pic, out) is not None and np.array_equal(out, ours)
    with pytest.raises(ValueError, match="even"):
        _render.rgb_to_i420(np.zeros((3, 4, 3), np.uint8))
    with pytest.raises(ValueError, match="out must have shape"):
        _render.rgb_to_i420(pic, np.empty((48, 64), np.uint8))


def test_a_known_colour_frame_keeps_its_colour_in_the_video(tmp_path, backend):
    # A skin colour over the renderer's background: the video's YUV samples are BT.601 limited
    # range (what players assume for yuv420p), and they decode back to the same RGB.
    img = np.empty((48, 64, 3), np.uint8)
    img[:] = (26, 28, 33)
    img[:, 32:] = (219, 160, 130)
    out = tmp_path / "c.mp4"
    with video.VideoWriter(out, 64, 48, fps=25, backend=backend) as vw:
        for _ in range(3):
            vw.write(img)
    res = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(out), "-f", "rawvideo", "-pix_fmt", "yuv420p", "-"],
        capture_output=True,
        check=True,
    )
    yuv = np.frombuffer(res.stdout, np.uint8).reshape(-1, 72, 64)[0].astype(int)
    y, u, v = yuv[:48], yuv[48:60].reshape(24, 32), yuv[60:].reshape(24, 32)
    # skin: luma 0.6832, so Y 16 + 219 * 0.6832 = 165.6, U 128 + 224 * (0.5098 - 0.6832) / 1.772
    # = 106.1, V 128 + 224 * (0.8588 - 0.6832) / 1.402 = 156.1; the background's Y 40.0
    assert abs(y[:, 40:].mean() - 165.6) < 1.5 and abs(u[:, 20:].mean() - 106.1) < 1.5
    assert abs(v[:, 20:].mean() - 156.1) < 1.5
    assert abs(y[:, :24].mean() - 40.0) < 1.5
    rgb = decoded(out)[0].astype(int)
    assert np.abs(rgb[:, 40:] - (219, 160, 130)).max() <= 3
    assert np.abs(rgb[:, :24] - (26, 28, 33)).max() <= 3


def _decoded_audio(path) -> np.ndarray:
    res = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(path), "-f", "s16le", "-ac", "1", "-ar", "16000", "-"],
        capture_output=True,
        check=True,
    )
    return np.frombuffer(res.stdout, "<i2")


def test_an_encoder_started_ahead_writes_the_same_video(tmp_path, backend):
    wav = tmp_path / "a.wav"
    make_wav(wav, 0.8)
    enc = video.start_encoder(64, 48, 25, audio=True, backend=backend)
    assert isinstance(enc, video.Encoder if backend == "ffmpeg" else video.AvEncoder)
    assert enc.alive
    files = {}
    for name, encoder in (("ahead.mp4", enc), ("own.mp4", None)):
        with video.VideoWriter(tmp_path / name, 64, 48, 25, audio_wav=wav, encoder=encoder, backend=backend) as vw:
            if encoder is not None:
                assert vw._encoder is enc  # the one started ahead, not a new one
                assert vw._proc is enc.proc  # for ffmpeg, its process
            for i in range(vw.frames_needed):
                vw.write(frame(i))
        files[name] = tmp_path / name
    assert not enc.alive and not enc.output.parent.exists()  # used up, its folder removed
    a, b = (decoded(files[n]) for n in ("ahead.mp4", "own.mp4"))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(_decoded_audio(files["ahead.mp4"]), _decoded_audio(files["own.mp4"]))
    assert leftovers(tmp_path) == ["a.wav", "ahead.mp4", "own.mp4"]


def test_an_encoder_for_other_settings_is_replaced(tmp_path, backend):
    # With sound; the writer has none, and 10 fps. Then one of the other encoder, same settings.
    other = "av" if backend == "ffmpeg" else "ffmpeg"
    for enc in (
        video.start_encoder(64, 48, 25, True, backend=backend),
        video.start_encoder(64, 48, 10, False, backend=other),
    ):
        with video.VideoWriter(tmp_path / "v.mp4", 64, 48, 10, encoder=enc, backend=backend) as vw:
            assert vw._encoder is not enc and vw._encoder.key[-1] == backend
            for i in range(5):
                vw.write(frame(i))
        assert not enc.alive and not enc.output.parent.exists()  # the mismatching one was stopped
        assert int(probe(tmp_path / "v.mp4")["video"]["nb_frames"]) == 5
    with pytest.raises(InputError, match="unknown encoding"):
        video.VideoWriter(tmp_path / "w.mp4", 64, 48, 10, encoding="tiny", backend=backend)
    with pytest.raises(InputError, match="unknown encoder 'gst'"):
        video.VideoWriter(tmp_path / "w.mp4", 64, 48, 10, backend="gst")
    assert leftovers(tmp_path) == ["v.mp4"]


def test_the_small_encoding_is_smaller_and_both_are_close_to_the_frames(tmp_path, backend):
    y, x = np.mgrid[0:48, 0:64]
    texture = 60 * np.sin(x / 3.0) * np.cos(y / 2.5) + 20 * np.sin((x + 2 * y) / 1.3)  # detail to code
    base = np.clip(texture[..., None] + [120, 100, 90], 0, 255).astype(np.uint8)
    sizes = {}
    for encoding in video.ENCODINGS:
        out = tmp_path / f"{encoding}.mp4"
        with video.VideoWriter(out, 64, 48, 25, encoding=encoding, backend=backend) as vw:
            for i in range(10):
                vw.write(np.roll(base, i, axis=1))
        sizes[encoding] = out.stat().st_size
        frames = decoded(out)
        assert len(frames) == 10
        assert np.abs(frames[3].astype(int) - np.roll(base, 3, axis=1)).mean() < 4
    assert sizes["small"] < sizes["fast"]


def test_an_unused_encoder_is_killed_with_its_folder():
    enc = video.Encoder(64, 48, 25, audio=True)
    folder, proc = enc.output.parent, enc.proc
    assert folder.is_dir() and proc.poll() is None
    enc.kill()
    enc.kill()  # idempotent
    assert proc.poll() is not None and not folder.exists() and not enc.alive
    av_enc = video.start_encoder(64, 48, 25, audio=True, backend="av")
    folder = av_enc.output.parent
    assert folder.is_dir() and av_enc.alive
    av_enc.kill()
    av_enc.kill()
    assert not folder.exists() and not av_enc.alive


def test_without_pyav_the_av_encoder_is_a_tool_error_and_the_default_is_ffmpeg(tmp_path, monkeypatch):
    from thinkhead_native.face import av_encoder

    monkeypatch.setitem(sys.modules, "av", None)  # `import av` raises ImportError
    monkeypatch.setattr(av_encoder, "_available", None)
    with pytest.raises(ToolError, match="cannot encode with PyAV .*use the ffmpeg encoder"):
        with video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25, backend="av") as vw:
            vw.write(frame(0))
    assert leftovers(tmp_path) == []
    assert video.default_backend() == "ffmpeg"  # a Python without PyAV: ffmpeg by default
    with video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25) as vw:
        assert vw._proc is not None
        vw.write(frame(0))
    assert leftovers(tmp_path) == ["v.mp4"]


def test_a_bad_x264_setting_is_a_one_line_tool_error(tmp_path, backend):
    with pytest.raises(ToolError) as err:
        with video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25, tune="nonsense", backend=backend) as vw:
            for i in range(3):
                vw.write(frame(i))
    assert "\n" not in str(err.value) and leftovers(tmp_path) == []


def test_an_encoder_stopped_mid_way_leaves_no_file_and_keeps_the_old_one(tmp_path):
    out = tmp_path / "v.mp4"
    out.write_bytes(b"old")
    wav = tmp_path / "a.wav"
    make_wav(wav, 2.0)
    with pytest.raises(ToolError, match="libav stopped while writing .*v.mp4: the encoder was stopped"):
        with video.VideoWriter(out, 64, 48, fps=25, audio_wav=wav, backend="av") as vw:
            vw.write(frame(0))
            vw._encoder.kill()  # interrupted mid-way, the sound's thread perhaps still encoding
            for i in range(5):
                vw.write(frame(i))
    assert leftovers(tmp_path) == ["a.wav", "v.mp4"] and out.read_bytes() == b"old"


def top_level_boxes(path) -> list[str]:
    """The MP4's top-level box types, in file order."""
    data, boxes, at = Path(path).read_bytes(), [], 0
    while at + 8 <= len(data):
        size, kind = int.from_bytes(data[at : at + 4], "big"), data[at + 4 : at + 8].decode("latin-1")
        if size == 1:
            size = int.from_bytes(data[at + 8 : at + 16], "big")
        boxes.append(kind)
        if size < 8:
            break
        at += size
    return boxes


def speech_like(path, seconds: float, rate: int = 16000) -> np.ndarray:
    """Speech-like sound: harmonics of a gliding pitch under a syllable-rate envelope (vowels),
    noise between them (fricatives), pauses."""
    t = np.arange(int(round(seconds * rate))) / rate
    f0 = 120 + 30 * np.sin(2 * np.pi * 0.7 * t)
    phase = 2 * np.pi * np.cumsum(f0) / rate
    voice = sum(np.sin(k * phase) / k for k in range(1, 12))
    syllable = np.sin(2 * np.pi * 3.1 * t)
    noise = np.random.default_rng(7).standard_normal(len(t))
    fricative = np.diff(noise, prepend=0) * np.clip(-syllable - 0.6, 0, None)
    pcm = np.round(5000 * voice * np.clip(syllable, 0, None) ** 0.5 + 3000 * fricative).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm.tobytes())
    return pcm.astype(float)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(float) - b.astype(float)) ** 2)
    return float("inf") if mse == 0 else 10 * np.log10(255**2 / mse)


def snr(signal: np.ndarray, decoded: np.ndarray) -> float:
    return 10 * np.log10(np.sum(signal**2) / np.sum((decoded - signal) ** 2))


@pytest.mark.parametrize("encoding", list(video.ENCODINGS))
def test_both_encoders_make_the_same_video_and_sound(tmp_path, encoding):
    """The same frames and sound through PyAV and through ffmpeg: the same streams (H.264
    yuv420p, AAC, faststart), frame count and durations, frames that decode to the same
    pixels, as close to the source (PSNR), and sound as close to the WAV (SNR)."""
    from thinkhead_native import facemesh
    from thinkhead_native.face import render

    data = Path(__file__).parent / "data"
    faces = [np.load(data / f"face_bbaf2n_{k}.npy") for k in ("closed", "open")]
    wav = tmp_path / "speech.wav"
    pcm = speech_like(wav, 1.5)
    with render.Renderer(facemesh.triangles(), 160, 120, mean_points=faces[0]) as r:
        source = [r.render(faces[0] + (faces[1] - faces[0]) * (0.5 - 0.5 * np.cos(i / 3))).copy() for i in range(38)]
    got = {}
    for backend in video.BACKENDS:
        out = tmp_path / f"{backend}.mp4"
        with video.VideoWriter(out, 160, 120, 25, audio_wav=wav, encoding=encoding, backend=backend) as vw:
            assert vw.frames_needed == 38
            vw.write_rendered(lambda i, buf: np.copyto(buf, source[i]), range(30))  # padded to 38
        info = probe(out)
        assert (info["video"]["codec_name"], info["video"]["pix_fmt"], info["audio"]["codec_name"]) == (
            "h264",
            "yuv420p",
            "aac",
        )
        assert int(info["video"]["nb_frames"]) == 38
        assert float(info["video"]["duration"]) == pytest.approx(38 / 25, abs=1e-3)
        assert float(info["audio"]["duration"]) == pytest.approx(1.5, abs=0.03)
        boxes = top_level_boxes(out)
        assert boxes.index("moov") < boxes.index("mdat")  # faststart
        frames = decoded(out, 160, 120)
        want = source[:30] + [source[29]] * 8
        assert len(frames) == 38
        got[backend] = frames, _decoded_audio(out)[: len(pcm)].astype(float), out.stat().st_size
        assert min(psnr(f, w) for f, w in zip(frames, want)) > 35  # about 39 (fast) and 38 dB (small)
        assert snr(pcm, got[backend][1]) > 30  # about 40 dB
    (va, aa, size_a), (vf, af, size_f) = got["av"], got["ffmpeg"]
    np.testing.assert_array_equal(va, vf)  # the same x264 settings: the same pictures
    # Two versions of libavcodec's AAC encoder (PyAV's and the system's ffmpeg): not the same
    # samples, as close to the WAV (Festival's speech: 41.0 against 41.1 dB).
    assert abs(snr(pcm, aa) - snr(pcm, af)) < 3 and snr(af, aa) > 30
    assert abs(size_a - size_f) < 0.05 * size_f


def test_the_writer_returns_once_ffmpeg_reports_the_file_written(tmp_path):
    """close() takes ffmpeg's last progress report (after the MP4's trailer) for its success when
    ffmpeg logged no error, and leaves the process to exit on its own: the file is whole by then,
    and the process ends with status 0."""
    out = tmp_path / "v.mp4"
    vw = video.VideoWriter(out, 64, 48, fps=25, backend="ffmpeg")
    proc = vw._proc
    for i in range(12):
        vw.write(frame(i))
    vw.close()
    assert len(decoded(out)) == 12 and leftovers(tmp_path) == ["v.mp4"]
    assert proc.wait(timeout=30) == 0


def test_an_ffmpeg_gone_before_its_last_report_is_a_failure(tmp_path):
    """No "progress=end" (ffmpeg killed after the last frame): close() waits for the exit status
    and fails, leaving no file."""
    out = tmp_path / "v.mp4"
    with pytest.raises(ToolError, match=r"ffmpeg failed \(exit -9\)"):
        with video.VideoWriter(out, 64, 48, fps=25, backend="ffmpeg") as vw:
            for i in range(5):
                vw.write(frame(i))
            vw._proc.kill()
            vw._proc.wait()
    assert leftovers(tmp_path) == []
