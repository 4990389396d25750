"""The one reader and writer of sound files (thinkhead_native.audio)."""

import shutil
import subprocess
import wave

import numpy as np
import pytest

from thinkhead_native import audio
from thinkhead_native.errors import InputError, ToolError


def test_load_wav_and_resample(tmp_path):
    p = tmp_path / "a.wav"
    t = np.arange(8000) / 8000.0
    left = (8000 * np.sin(2 * np.pi * 440 * t)).astype(np.int16)
    with wave.open(str(p), "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(8000)
        w.writeframes(np.stack([left, left], axis=1).tobytes())
    x, rate = audio.read_wav(p)
    assert rate == 8000 and x.dtype == np.int16 and x.shape == (8000,)
    np.testing.assert_array_equal(x, left)
    y = audio.resample(x, 8000, 16000)
    assert y.shape == (16000,)
    t16 = np.arange(16000) / 16000.0
    np.testing.assert_allclose(y[100:-100], 8000 * np.sin(2 * np.pi * 440 * t16[100:-100]), atol=30)
    bad = tmp_path / "b.wav"
    bad.write_text("RIFF nonsense")
    with pytest.raises(InputError, match="b.wav: ffmpeg cannot read its audio"):
        audio.read_wav(bad)


def test_write_wav_round_trips_and_is_atomic(tmp_path):
    x = (np.arange(-1600, 1600) * 10).astype(np.int16)
    p = tmp_path / "out.wav"
    audio.write_wav(p, x, 16000)
    y, rate = audio.read_wav(p)
    assert rate == 16000
    np.testing.assert_array_equal(y, x)
    assert audio.wav_duration(p) == pytest.approx(x.size / 16000)
    with pytest.raises(InputError, match="int16"):
        audio.write_wav(tmp_path / "f.wav", x.astype(np.float32), 16000)
    assert sorted(f.name for f in tmp_path.iterdir()) == ["out.wav"]  # nothing half-written


def test_eight_and_32_bit_wavs_are_read_as_int16(tmp_path):
    for width, raw in ((1, np.array([0, 128, 255], np.uint8)), (4, np.array([-65536 * 100, 0, 65536 * 100], "<i4"))):
        p = tmp_path / f"w{width}.wav"
        with wave.open(str(p), "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(width)
            w.setframerate(8000)
            w.writeframes(raw.tobytes())
        x, _ = audio.read_wav(p)
        assert x.dtype == np.int16
        assert x[0] < 0 and x[1] == 0 and x[2] > 0


def test_read_audio_takes_a_wav_at_any_rate_and_refuses_empty_ones(tmp_path):
    p = tmp_path / "a.wav"
    audio.write_wav(p, np.zeros(2205, np.int16), 22050)
    assert audio.read_audio(p, 16000).shape == (1600,)
    empty = tmp_path / "e.wav"
    audio.write_wav(empty, np.zeros(0, np.int16), 16000)
    with pytest.raises(InputError, match="e.wav: the recording has no samples"):
        audio.read_audio(empty, 16000)
    with pytest.raises(InputError, match="no such file"):
        audio.read_audio(tmp_path / "missing.wav", 16000)


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not installed")
def test_read_audio_lets_ffmpeg_read_what_is_not_a_pcm_wav(tmp_path):
    wav = tmp_path / "a.wav"
    audio.write_wav(wav, (1000 * np.sin(np.arange(8000) / 5)).astype(np.int16), 8000)
    flac = tmp_path / "a.flac"
    subprocess.run(["ffmpeg", "-v", "error", "-i", str(wav), str(flac)], check=True)
    x = audio.read_audio(flac, 16000)
    assert x.dtype == np.int16 and abs(x.size - 16000) <= 1
    assert audio.wav_duration(wav) == pytest.approx(1.0)


def test_missing_ffmpeg_is_a_tool_error(tmp_path, monkeypatch):
    v = tmp_path / "v.mp4"
    v.write_bytes(b"x")
    monkeypatch.setenv("PATH", str(tmp_path))  # no ffmpeg there
    with pytest.raises(ToolError, match="ffmpeg not found on PATH"):
        audio.decode_audio(v, 16000)
