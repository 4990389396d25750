"""Sound files: the one reader and writer of PCM .wav files, decoding any file with ffmpeg, resampling.

Samples are mono int16 throughout the package; a wav with several channels is averaged to one.
"""

from __future__ import annotations

import io
import os
import shutil
import stat
import struct
import subprocess
import wave
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .errors import InputError, ToolError
from .files import atomic_output, file_kind, find_program, format_size, one_line_reason

#: Recordings longer than this are refused (the live input and recorded speech).
MAX_RECORDING_S = 3600.0
#: Sample rates outside this range are refused: no recorder writes them, and a 1 Hz header is
#: damage, not sound.
MIN_RATE, MAX_RATE = 4000, 384000

#: The most sample data and the most RIFF chunks before it that a wav may have.
MAX_WAV_BYTES = 2 << 30
MAX_WAV_CHUNKS = 10000

_PCM, _FLOAT, _EXTENSIBLE = 1, 3, 0xFFFE


class WavLayout(NamedTuple):
    """Where a RIFF/WAVE file's samples are and how they are coded (the data size already clamped
    to what the file holds, whole frames only)."""

    code: int  # _PCM or _FLOAT
    channels: int
    rate: int
    width: int  # bytes per sample
    offset: int  # of the first sample
    frames: int

    @property
    def duration(self) -> float:
        return self.frames / self.rate


def _wav_layout(f, size: int, path) -> WavLayout | None:
    """Parse the chunks of a RIFF/WAVE file open in `f` (of `size` bytes); None when the file is
    not RIFF/WAVE or codes its samples in a way read here (then ffmpeg decodes it).

    Headers lie: the RIFF and data sizes of a file written to a pipe are 0 or 0xFFFFFFFF, a
    truncated file claims more than it holds, an odd size leaves half a frame. The data chunk is
    taken as what the file really holds, in whole frames."""
    head = f.read(12)
    if len(head) < 12 or head[:4] not in (b"RIFF", b"RF64") or head[8:12] != b"WAVE":
        return None
    fmt = None
    pos = 12
    for _ in range(MAX_WAV_CHUNKS):  # a file of a million empty chunks is not a recording
        if pos + 8 > size:
            break
        f.seek(pos)
        cid, clen = struct.unpack("<4sI", f.read(8))
        body = pos + 8
        if cid == b"fmt ":
            raw = f.read(min(clen, 64))
            if len(raw) < 16:
                raise InputError(f"{path}: damaged wav header (a fmt chunk of {len(raw)} bytes)")
            code, channels, rate, _, align, bits = struct.unpack_from("<HHIIHH", raw)
            if code == _EXTENSIBLE and len(raw) >= 40:
                code = struct.unpack_from("<H", raw, 24)[0]  # the sub-format GUID's first two bytes
            fmt = (code, channels, rate, align, bits)
        elif cid == b"data":
            if fmt is None:
                raise InputError(f"{path}: damaged wav header (the data chunk comes before its format)")
            code, channels, rate, align, bits = fmt
            width = (bits + 7) // 8
            if code not in (_PCM, _FLOAT) or (code == _PCM and width not in (1, 2, 3, 4)):
                return None
            if code == _FLOAT and width not in (4, 8):
                return None
            if channels < 1:
                raise InputError(f"{path}: damaged wav header ({channels} channels)")
            if not MIN_RATE <= rate <= MAX_RATE:
                raise InputError(
                    f"{path}: the wav header gives a sample rate of {rate} Hz; expected {MIN_RATE}..{MAX_RATE} Hz"
                )
            held = max(0, size - body)
            claimed = held if clen in (0, 0xFFFFFFFF) or head[:4] == b"RF64" else clen
            frames = min(claimed, held) // (channels * width)
            return WavLayout(code, channels, rate, width, body, frames)
        pos = body + clen + (clen & 1)  # chunks are padded to even sizes
    else:
        raise InputError(f"{path}: damaged wav file (more than {MAX_WAV_CHUNKS} chunks before the data)")
    raise InputError(f"{path}: damaged wav file (no {'data' if fmt else 'fmt'} chunk)")


def _open_regular(path):
    """Open a sound file for reading: only a regular file (a FIFO or a device is refused)."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror or exc})") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise InputError(f"{path}: is {file_kind(st.st_mode)}, expected a sound file (a regular file)")
    os.set_blocking(fd, True)
    return os.fdopen(fd, "rb"), st.st_size


def _decode_layout(raw: bytes, lay: WavLayout) -> np.ndarray:
    if lay.code == _FLOAT:
        a = np.frombuffer(raw, "<f4" if lay.width == 4 else "<f8").astype(np.float64)
        a = np.nan_to_num(a, nan=0.0, posinf=1.0, neginf=-1.0) * 32767.0
    elif lay.width == 1:
        a = (np.frombuffer(raw, np.uint8).astype(np.float64) - 128.0) * 256.0
    elif lay.width == 2:
        a = np.frombuffer(raw, "<i2").astype(np.float64)
    elif lay.width == 3:
        b = np.frombuffer(raw, np.uint8).reshape(-1, 3).astype(np.int32)
        v = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        a = (np.where(v >= 1 << 23, v - (1 << 24), v)).astype(np.float64) / 256.0
    else:
        a = np.frombuffer(raw, "<i4").astype(np.float64) / 65536.0
    a = a.reshape(-1, lay.channels).mean(axis=1)
    return np.clip(np.round(a), -32768, 32767).astype(np.int16)


def read_wav(path) -> tuple[np.ndarray, int]:
    """A sound file -> (samples int16 mono, its rate). RIFF/WAVE PCM (8, 16, 24, 32 bit), float
    (32, 64 bit) and WAVE_FORMAT_EXTENSIBLE of either are read here; anything else (MP3, M4A,
    FLAC, A-law, ...) is decoded by ffmpeg. Channels are averaged. A header that claims more (or
    less) than the file holds is read for what the file holds; more than MAX_RECORDING_S, a
    rate outside MIN_RATE..MAX_RATE or no samples at all are refused."""
    f, size = _open_regular(path)
    with f:
        try:
            lay = _wav_layout(f, size, path)
            if lay is not None:
                if lay.duration > MAX_RECORDING_S:
                    raise InputError(f"{path}: {lay.duration:.0f} s of audio; refusing more than an hour")
                if lay.frames * lay.channels * lay.width > MAX_WAV_BYTES:
                    raise InputError(
                        f"{path}: {lay.channels} channels of {8 * lay.width}-bit samples, more than "
                        f"{format_size(MAX_WAV_BYTES)}; refusing a recording this big"
                    )
                f.seek(lay.offset)
                raw = f.read(lay.frames * lay.channels * lay.width)
        except (OSError, struct.error) as exc:
            raise InputError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    if lay is None:
        samples, rate = decode_audio_native(path)
    else:
        samples, rate = _decode_layout(raw[: lay.frames * lay.channels * lay.width], lay), lay.rate
    check_recording(samples, rate, path)
    return samples, rate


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
    """Duration (s) of a sound file: what a wav really holds (not what its header claims), else
    ffprobe's; InputError naming the file if it is not one."""
    f, size = _open_regular(path)
    with f:
        try:
            lay = _wav_layout(f, size, path)
        except (OSError, struct.error) as exc:
            raise InputError(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    if lay is not None:
        return lay.duration
    dur = probe_duration(path)
    if dur is None:
        raise InputError(f"{path}: not a readable sound file")
    return dur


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


def _ffmpeg_audio(path, out_args: list[str]) -> bytes:
    """Run ffmpeg on a regular file's sound, at most MAX_RECORDING_S (+1 s, so that a longer one
    is seen and refused); its stdout. A failure is one line, ffmpeg's reason condensed."""
    p = Path(path)
    _open_regular(p)[0].close()
    exe = find_program("ffmpeg", "ffmpeg", "needed to read audio from video")
    cmd = [exe, "-nostdin", "-v", "error", "-i", str(p), "-vn", "-t", f"{MAX_RECORDING_S + 1:g}", *out_args, "-"]
    try:
        run = subprocess.run(cmd, capture_output=True)
    except OSError as exc:  # pragma: no cover
        raise ToolError(f"ffmpeg could not be run: {exc}") from None
    if run.returncode != 0:
        msg = run.stderr.decode(errors="replace")
        if "does not contain any stream" in msg or "matches no streams" in msg:
            raise InputError(f"{path}: the file has no sound (no audio stream)")
        raise InputError(f"{path}: ffmpeg cannot read its audio ({one_line_reason(msg)})")
    return run.stdout


def decode_audio(path, rate: int) -> np.ndarray:
    """The sound of a video (or any file ffmpeg reads) as int16 mono samples at `rate` Hz."""
    out = _ffmpeg_audio(path, ["-ac", "1", "-ar", str(int(rate)), "-f", "s16le"])
    a = np.frombuffer(out, np.int16, count=len(out) // 2).copy()
    if a.size == 0:
        raise InputError(f"{path}: the file has no audio")
    return a


def decode_audio_native(path) -> tuple[np.ndarray, int]:
    """Any sound file ffmpeg reads -> (int16 mono samples, its own sample rate)."""
    out = _ffmpeg_audio(path, ["-ac", "1", "-c:a", "pcm_s16le", "-f", "wav"])
    lay = _wav_layout(io.BytesIO(out), len(out), path)
    if lay is None:  # pragma: no cover - ffmpeg was asked for 16-bit PCM
        raise InputError(f"{path}: ffmpeg gave no readable sound")
    raw = out[lay.offset : lay.offset + lay.frames * lay.width]
    return _decode_layout(raw, lay), lay.rate


def read_audio(path, rate: int) -> np.ndarray:
    """A recording (a PCM wav, else any file ffmpeg reads) as int16 mono at `rate` Hz.

    Refuses an empty recording and one longer than MAX_RECORDING_S."""
    samples, got = read_wav(path)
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
