"""MP4 writing: RGB frames, converted to YUV 4:2:0 here, piped into ffmpeg (H.264) with the speech as AAC.

    with VideoWriter("out.mp4", 640, 480, fps=25, audio_wav="speech.wav") as vw:
        for img in frames:              # (480, 640, 3) uint8 RGB, top row first
            vw.write(img)

Frame i is shown from i / fps seconds: the first frame at time 0, the audio from time 0 too.
The output is written under a temporary name beside `path` and renamed onto it only when
ffmpeg succeeds, so an error or an interruption leaves no partial file.

Frames go down the pipe as I420 (yuv420p), converted from RGB in C++ (`_render.rgb_to_i420`,
BT.601 limited range as ffmpeg's own rgb24 to yuv420p conversion, the GIL released) on the
thread that writes them: half the bytes of RGB, and ffmpeg does no conversion of its own.

Duration: no ``-shortest``; the video lasts as long as the audio to within one frame when the
caller supplies `frames_needed` = ceil(audio duration x fps) frames. If fewer are written,
`close()` repeats the last frame up to that count (the face holds still to the end of the
sound); more frames are kept (the picture then outlasts the sound).
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .. import _render
from ..audio import wav_duration
from ..errors import InputError, ToolError
from ..files import atomic_output, find_program, one_line_reason


def _rate(fps: float):
    """fps as a fraction of denominator at most 1001 (29.97 -> 30000/1001): (numerator, denominator)."""
    if fps.is_integer():  # the usual case, without importing fractions (and decimal)
        return int(fps), 1
    from fractions import Fraction

    f = Fraction(fps).limit_denominator(1001)
    return f.numerator, f.denominator


class VideoWriter:
    """Pipe (height, width, 3) uint8 RGB frames into an H.264 MP4, with optional wav audio as AAC.

    width and height must be even (yuv420p). fps may be fractional (29.97). Use as a context
    manager, or call `close()` to finish (rename into place) and `abort()` to give up.
    """

    def __init__(
        self,
        path,
        width: int,
        height: int,
        fps: float,
        audio_wav=None,
        *,
        crf: int = 18,
        preset: str = "veryfast",
        audio_bitrate: str = "128k",
    ):
        for name, v in (("width", width), ("height", height)):
            if not isinstance(v, (int, np.integer)) or v < 2 or v % 2:
                raise InputError(f"video {name} must be a positive even integer (H.264 yuv420p), got {v!r}")
        try:
            fps_f = float(fps)
        except (TypeError, ValueError):
            raise InputError(f"fps must be a number, got {fps!r}") from None
        if not (math.isfinite(fps_f) and 0 < fps_f <= 1000):
            raise InputError(f"fps must be in (0, 1000], got {fps!r}")
        self.path = Path(path)
        self.width, self.height, self.fps = int(width), int(height), fps_f
        self.audio_wav = None if audio_wav is None else Path(audio_wav)
        self.audio_duration = None if self.audio_wav is None else wav_duration(self.audio_wav)
        self.frames_written = 0
        # The last frame as I420, (height * 3 / 2, width): reused for every frame, and what
        # `close` repeats to pad the video to the audio.
        self._yuv = np.empty((self.height * 3 // 2, self.width), np.uint8)
        exe = find_program("ffmpeg", "ffmpeg", "needed to encode the video")
        rate = _rate(fps_f)
        # None once closed or aborted.
        self._atomic: contextlib.AbstractContextManager[Path] | None = atomic_output(self.path, suffix=".mp4")
        self._tmp = self._atomic.__enter__()
        self._log = tempfile.TemporaryFile()
        cmd = [
            exe,
            "-hide_banner",
            "-nostats",
            "-loglevel",
            "error",
            "-y",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "yuv420p",
            "-s",
            f"{self.width}x{self.height}",
            "-framerate",
            f"{rate[0]}/{rate[1]}",
            "-i",
            "pipe:0",
        ]
        if self.audio_wav is not None:
            cmd += ["-i", str(self.audio_wav), "-map", "0:v:0", "-map", "1:a:0"]
        cmd += ["-c:v", "libx264", "-preset", preset, "-crf", str(int(crf)), "-pix_fmt", "yuv420p"]
        if self.audio_wav is not None:
            cmd += ["-c:a", "aac", "-b:a", audio_bitrate]
        cmd += ["-movflags", "+faststart", "-f", "mp4", str(self._tmp)]
        try:
            self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._log)
        except OSError as exc:
            self._fail(ToolError(f"cannot start ffmpeg: {exc}"))
        # A pipe of a few frames instead of 64 KiB: fewer wake-ups of ffmpeg per frame.
        with contextlib.suppress(OSError, AttributeError):
            assert self._proc.stdin is not None  # started with stdin=PIPE
            fcntl.fcntl(self._proc.stdin.fileno(), fcntl.F_SETPIPE_SZ, 1 << 20)
        self._open = True

    @property
    def frames_needed(self) -> int | None:
        """Frames that make the video as long as the audio (ceil(duration x fps)); None without audio."""
        if self.audio_duration is None:
            return None
        return max(1, math.ceil(self.audio_duration * self.fps - 1e-6))

    def write(self, frame) -> None:
        """Append one (height, width, 3) uint8 RGB frame (top row first)."""
        if not self._open:
            raise InputError(f"{self.path}: the video writer is closed")
        f = np.asarray(frame)
        if f.shape != (self.height, self.width, 3) or f.dtype != np.uint8:
            raise InputError(
                f"{self.path}: frame {self.frames_written} must be ({self.height}, {self.width}, 3) "
                f"uint8 RGB, got {f.shape} {f.dtype}"
            )
        _render.rgb_to_i420(f, self._yuv)  # copies a non-contiguous f first (forcecast)
        self._pipe()

    def _pipe(self) -> None:
        """Send the frame in the I420 buffer down the pipe."""
        try:
            assert self._proc.stdin is not None  # started with stdin=PIPE
            self._proc.stdin.write(self._yuv.data.cast("B"))  # .data: the array's memoryview
        except (BrokenPipeError, ValueError, OSError):
            self._fail(ToolError(f"ffmpeg stopped while writing {self.path}: {self._stderr_tail()}"))
        self.frames_written += 1

    def write_rendered(self, render, items) -> int:
        """Draw and append a frame per item, drawing frame k+1 while frame k goes down the pipe.

        `render(item, out)` draws an item into `out`, a (height, width, 3) uint8 buffer. Two
        buffers take turns; one writer thread feeds ffmpeg. Drawing (C++, GIL released) and the
        pipe write (GIL released) then overlap on two cores instead of taking turns. An error of
        either side is raised here after the other has stopped. Returns the frames written.
        """
        bufs = [np.empty((self.height, self.width, 3), np.uint8) for _ in range(2)]
        n, pending = 0, None
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="video-writer") as pool:
            try:
                for item in items:
                    buf = bufs[n % 2]  # its previous write (frame n - 2) has finished: waited below
                    render(item, buf)
                    if pending is not None:
                        pending.result()
                    pending = pool.submit(self.write, buf)
                    n += 1
            except BaseException:
                if pending is not None:  # let the write finish; the drawing's error is the one raised
                    with contextlib.suppress(Exception):
                        pending.result()
                raise
            if pending is not None:
                pending.result()
        return n

    def close(self) -> Path:
        """Finish the file: pad to `frames_needed`, wait for ffmpeg, rename into place."""
        if not self._open:
            return self.path
        if self.frames_written == 0:
            self._fail(InputError(f"{self.path}: no frames were written"))
        need = self.frames_needed
        while need is not None and self.frames_written < need:
            self._pipe()  # the last frame again
        assert self._proc.stdin is not None  # started with stdin=PIPE
        try:
            self._proc.stdin.close()
        except (BrokenPipeError, OSError):
            pass
        rc = self._proc.wait()
        if rc != 0:
            self._fail(ToolError(f"ffmpeg failed (exit {rc}) writing {self.path}: {self._stderr_tail()}"))
        self._open = False
        self._log.close()
        atomic, self._atomic = self._atomic, None
        assert atomic is not None  # an open writer has its temporary file
        atomic.__exit__(None, None, None)  # rename onto the real name
        return self.path

    def abort(self, exc: BaseException | None = None) -> None:
        """Stop ffmpeg and remove the temporary file; nothing is left at `path`."""
        if not getattr(self, "_open", False) and getattr(self, "_atomic", None) is None:
            return
        self._open = False
        proc = getattr(self, "_proc", None)
        if proc is not None:
            if proc.poll() is None:
                proc.kill()
            with contextlib.suppress(BrokenPipeError, OSError):
                proc.stdin.close()
            proc.wait()
        with contextlib.suppress(Exception):
            self._log.close()
        atomic, self._atomic = self._atomic, None
        if atomic is not None:
            exc = exc if exc is not None else InputError("aborted")
            atomic.__exit__(type(exc), exc, None)  # deletes the temporary file

    def _fail(self, exc: BaseException):
        self.abort(exc)
        raise exc

    def _stderr_tail(self) -> str:
        try:
            self._log.seek(0)
            lines = self._log.read().decode(errors="replace").strip().splitlines()
            return one_line_reason("\n".join(lines)) if lines else "no message"
        except (OSError, ValueError):
            return "no message"

    def __enter__(self):
        return self

    def __exit__(self, typ, val, tb) -> None:
        if typ is None:
            self.close()
        else:
            self.abort(val)

    def __del__(self):
        with contextlib.suppress(Exception):
            if getattr(self, "_open", False):
                self.abort()


def write_video(path, frames, fps: float, audio_wav=None, **kw) -> Path:
    """Write an iterable of (H, W, 3) uint8 frames (size from the first) as an MP4."""
    it = iter(frames)
    try:
        first = np.asarray(next(it))
    except StopIteration:
        raise InputError(f"{path}: no frames to write") from None
    if first.ndim != 3:
        raise InputError(f"{path}: frames must be (H, W, 3) uint8, got {first.shape}")
    with VideoWriter(path, first.shape[1], first.shape[0], fps, audio_wav, **kw) as vw:
        vw.write(first)
        for f in it:
            vw.write(f)
    return Path(path)
