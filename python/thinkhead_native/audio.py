"""Sound files: the one reader and writer of PCM .wav files, decoding any file with ffmpeg, resampling.

Samples are mono int16 throughout the package; a wav with several channels is averaged to one.
"""

from __future__ import annotations

import shutil
import subprocess
import wave
from pathlib import Path

import numpy as np

from .errors import InputError, ToolError
from .files import atomic_output, find_program

#: Recordings longer than this are refused (the live input and recorded speech).
MAX_RECORDING_S = 3600.0


def read_wav(path) -> tuple[np.ndarray, int]:
    """A PCM .wav file -> (samples int16 mono, rate). 8-, 16- and 32-bit; channels are averaged."""
    try:
        with wave.open(str(path), "rb") as w:
            nch, width, rate, n = w.getnchannels(), w.getsampwidth(), w.getframerate(), w.getnframes()
            raw = w.readframes(n)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except (wave.Error, EOFError) as exc:
        raise InputError(f"{path}: not a PCM wav file ({exc})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if width == 2:
        a = np.frombuffer(raw, "<i2").astype(np.float64)
    elif width == 1:
        a = (np.frombuffer(raw, np.uint8).astype(np.float64) - 128.0) * 256.0
    elif width == 4:
        a = np.frombuffer(raw, "<i4").astype(np.float64) / 65536.0
    else:
        raise InputError(f"{path}: {8 * width}-bit samples are not supported (16-bit PCM expected)")
    a = a.reshape(-1, nch).mean(axis=1)
    return np.clip(np.round(a), -32768, 32767).astype(np.int16), int(rate)


def write_wav(path, samples, rate: int) -> None:
    """Write int16 mono samples as a 16-bit PCM .wav, atomically."""
    samples = np.asarray(samples)
    if samples.ndim != 1 or samples.dtype != np.int16:
        raise InputError(f"a wav is written from 1-D int16 samples, got {samples.dtype} {samples.shape}")
    with atomic_output(path, suffix=".wav") as tmp:
        with wave.open(str(tmp), "wb") as w:
            w.setnchannels(1)
            w.setsampwidth(2)
            w.setframerate(int(rate))
            w.writeframes(samples.astype("<i2").tobytes())


def wav_duration(path) -> float:
    """Duration (s) of a wav file; InputError naming the file if it is not one."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such audio file")
    try:
        with wave.open(str(path), "rb") as w:
            rate, n = w.getframerate(), w.getnframes()
    except (wave.Error, EOFError) as exc:
        # wave knows PCM only; let ffprobe try (float wav, other containers).
        dur = probe_duration(path)
        if dur is None:
            raise InputError(f"{path}: not a readable wav file ({exc})") from None
        return dur
    if rate <= 0:
        raise InputError(f"{path}: wav header gives a sample rate of {rate}")
    return n / rate


def probe_duration(path) -> float | None:
    """ffprobe's duration (s) of any media file; None without ffprobe or when it cannot tell."""
    if not shutil.which("ffprobe"):
        return None
    res = subprocess.run(
        ["ffprobe", "-v", "error", "-show_entries", "format=duration", "-of", "csv=p=0", str(path)],
        capture_output=True,
        text=True,
    )
    try:
        return float(res.stdout.strip()) if res.returncode == 0 else None
    except ValueError:
        return None


def decode_audio(path, rate: int) -> np.ndarray:
    """The sound of a video (or any file ffmpeg reads) as int16 mono samples at `rate` Hz."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such file")
    try:
        run = subprocess.run(
            [
                find_program("ffmpeg", "ffmpeg", "needed to read audio from video"),
                "-nostdin",
                "-v",
                "error",
                "-i",
                str(p),
                "-vn",
                "-ac",
                "1",
                "-ar",
                str(int(rate)),
                "-f",
                "s16le",
                "-",
            ],
            capture_output=True,
        )
    except OSError as exc:  # pragma: no cover
        raise ToolError(f"ffmpeg could not be run: {exc}") from None
    if run.returncode != 0:
        msg = run.stderr.decode(errors="replace").strip().splitlines()
        if any("does not contain any stream" in m or "matches no streams" in m for m in msg):
            raise InputError(f"{path}: the file has no sound (no audio stream)")
        raise InputError(f"{path}: ffmpeg cannot read its audio ({msg[-1] if msg else 'no reason'})")
    a = np.frombuffer(run.stdout, np.int16).copy()
    if a.size == 0:
        raise InputError(f"{path}: the file has no audio")
    return a


def read_audio(path, rate: int) -> np.ndarray:
    """A recording (a PCM wav, else any file ffmpeg reads) as int16 mono at `rate` Hz.

    Refuses an empty recording and one longer than MAX_RECORDING_S."""
    if not Path(path).is_file():
        raise InputError(f"{path}: no such file")
    try:
        samples, got = read_wav(path)
    except InputError:
        samples, got = decode_audio(path, rate), rate  # not a PCM wav: let ffmpeg read it
    check_recording(samples, got, path)
    return resample(samples, got, rate)


def check_recording(samples: np.ndarray, rate: int, path) -> None:
    """InputError for a recording without samples or longer than MAX_RECORDING_S."""
    if samples.size == 0:
        raise InputError(f"{path}: the recording has no samples")
    if samples.size / rate > MAX_RECORDING_S:
        raise InputError(f"{path}: {samples.size / rate:.0f} s of audio; refusing more than an hour")


def resample(samples: np.ndarray, rate: int, new_rate: int) -> np.ndarray:
    """Band-limited (FFT) resampling of a mono int16 signal."""
    if rate == new_rate:
        return np.asarray(samples, np.int16)
    x = np.asarray(samples, np.float64)
    n_new = int(round(x.size * new_rate / rate))
    spec = np.fft.rfft(x)
    keep = n_new // 2 + 1
    spec = spec[:keep] if spec.size >= keep else np.concatenate([spec, np.zeros(keep - spec.size)])
    y = np.fft.irfft(spec, n_new) * (n_new / x.size)
    return np.clip(np.round(y), -32768, 32767).astype(np.int16)
