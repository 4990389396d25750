"""MP4 writing: RGB frames, converted to YUV 4:2:0 here, encoded as H.264 with the speech as AAC,
by libavcodec in this process (PyAV, `av_encoder`: the default) or by an ffmpeg process fed
through pipes (`Encoder`; backend="ffmpeg", `run --encoder ffmpeg`).

    with VideoWriter("out.mp4", 640, 480, fps=25, audio_wav="speech.wav") as vw:
        for img in frames:              # (480, 640, 3) uint8 RGB, top row first
            vw.write(img)

Frame i is shown from i / fps seconds: the first frame at time 0, the audio from time 0 too.
The output is written under a temporary name beside `path` and renamed onto it only when the
encoder succeeds, so an error or an interruption leaves no partial file. With ffmpeg, success is
its last progress report (after the MP4's trailer) with nothing on its error log, or else its
exit status 0; ffmpeg's own clean-up and exit are not waited for (`Encoder.finish`).

Frames go to the encoder as I420 (yuv420p), converted from RGB in C++ (`_render.rgb_to_i420`,
BT.601 limited range as ffmpeg's own rgb24 to yuv420p conversion, the GIL released) on the
thread that writes them: half the bytes of RGB, and the encoder does no conversion of its own.

Duration: no ``-shortest``; the video lasts as long as the audio to within one frame when the
caller supplies `frames_needed` = ceil(audio duration x fps) frames. If fewer are written,
`close()` repeats the last frame up to that count (the face holds still to the end of the
sound); more frames are kept (the picture then outlasts the sound).
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import shutil
import subprocess
import tempfile
import threading
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .. import _render
from ..audio import wav_duration
from ..errors import InputError, ToolError
from ..files import atomic_output, find_program, one_line_reason
from . import av_encoder
from .av_encoder import AvEncoder

#: x264's (preset, crf, threads) per encoding. "fast", the default: ultrafast at crf 21, about
#: 40 % of veryfast's CPU for the head's frames and a closer picture (PSNR 52.6 against 49.2 dB,
#: SSIM 0.9973 against 0.9967 for 55 frames of the head) in a file about 2.6x as large (about 1.2
#: Mbit/s at 640x480), on one encoding thread (about 1 ms a frame, well within the drawing's
#: pace; x264's frame threads cost 8-10 ms more of CPU a sentence and shortened nothing);
#: "small": veryfast at crf 18, the former default, x264's own threads (docs/performance.md).
ENCODINGS = {"fast": ("ultrafast", 21, 1), "small": ("veryfast", 18, None)}
DEFAULT_ENCODING = "fast"
#: Frames `VideoWriter.write_rendered` may draw ahead of the encoder (its buffers).
WRITE_AHEAD = 3
#: Who encodes: "av", libavcodec in this process through PyAV (`face.av_encoder`), the default;
#: "ffmpeg", an ffmpeg process fed through pipes (`Encoder`). The same streams and settings, the
#: same pictures (docs/performance.md).
BACKENDS = ("av", "ffmpeg")


def default_backend() -> str:
    """ "av" when PyAV is installed (a dependency, but its wheels need Python 3.11), else "ffmpeg"."""
    return "av" if av_encoder.available() else "ffmpeg"


def _rate(fps: float):
    """fps as a fraction of denominator at most 1001 (29.97 -> 30000/1001): (numerator, denominator)."""
    if fps.is_integer():  # the usual case, without importing fractions (and decimal)
        return int(fps), 1
    from fractions import Fraction

    f = Fraction(fps).limit_denominator(1001)
    return f.numerator, f.denominator


def _check_size_rate(width, height, fps) -> float:
    for name, v in (("width", width), ("height", height)):
        if not isinstance(v, (int, np.integer)) or v < 2 or v % 2:
            raise InputError(f"video {name} must be a positive even integer (H.264 yuv420p), got {v!r}")
    try:
        fps_f = float(fps)
    except (TypeError, ValueError):
        raise InputError(f"fps must be a number, got {fps!r}") from None
    if not (math.isfinite(fps_f) and 0 < fps_f <= 1000):
        raise InputError(f"fps must be in (0, 1000], got {fps!r}")
    return fps_f


class Encoder:
    """A started ffmpeg waiting for one video: I420 frames on its stdin, the sound (a WAV file's
    bytes) on a second pipe, the MP4 written into a temporary folder of its own.

    Made by `VideoWriter` when it is given none; made ahead (`TalkingHead.prepare`, or after a
    video for the next one) it takes ffmpeg's start-up off the path from text to file: loading
    its 200-odd shared libraries costs 50-90 ms of CPU before it reads a frame. One video each;
    `kill()` one that is not used (the process also ends when its pipes close with its parent).
    """

    def __init__(
        self,
        width: int,
        height: int,
        fps: float,
        audio: bool = True,
        *,
        encoding: str = DEFAULT_ENCODING,
        crf: int | None = None,
        preset: str | None = None,
        threads: int | None = None,
        tune: str | None = None,
        audio_bitrate: str = "128k",
    ):
        fps_f = _check_size_rate(width, height, fps)
        #: What the encoder was started for: a VideoWriter uses it only for the same.
        self.key = encoder_key(
            width,
            height,
            fps_f,
            audio,
            encoding=encoding,
            crf=crf,
            preset=preset,
            threads=threads,
            tune=tune,
            audio_bitrate=audio_bitrate,
            backend="ffmpeg",
        )
        rate, preset, crf, threads = self.key[2], self.key[4], self.key[5], self.key[6]
        exe = find_program("ffmpeg", "ffmpeg", "needed to encode the video")
        self._dir = Path(tempfile.mkdtemp(prefix="thinkhead-video-"))
        self.output = self._dir / "video.mp4"
        self.log = tempfile.TemporaryFile()
        self._audio_fd: int | None = None
        self._progress = None  # ffmpeg's -progress report: "progress=end" once the MP4 is written
        # -progress: the last report comes after the MP4's trailer is written and the file
        # closed, before ffmpeg's own clean-up and exit (10-15 ms: freeing, the destructors of
        # its 200-odd libraries, the kernel unmapping them), which `finish` then need not wait
        # for. A huge -stats_period: no other report than the first and the last.
        progress_r, progress_w = os.pipe()
        cmd = [exe, "-hide_banner", "-nostats", "-loglevel", "error", "-y"]
        cmd += ["-progress", f"pipe:{progress_w}", "-stats_period", "100000"]
        cmd += ["-f", "rawvideo", "-pix_fmt", "yuv420p", "-s", f"{int(width)}x{int(height)}"]
        cmd += ["-framerate", f"{rate[0]}/{rate[1]}", "-i", "pipe:0"]
        read_fd = None
        if audio:
            read_fd, self._audio_fd = os.pipe()
            cmd += ["-f", "wav", "-i", f"pipe:{read_fd}", "-map", "0:v:0", "-map", "1:a:0"]
        cmd += ["-c:v", "libx264", "-preset", preset, "-crf", str(crf), "-pix_fmt", "yuv420p"]
        if tune:
            cmd += ["-tune", tune]
        if threads is not None:
            cmd += ["-threads", str(int(threads))]
        if audio:
            # The fast coder: 10 ms of ffmpeg's CPU for a sentence's sound instead of the default
            # twoloop's 27 (2.2 s of Festival's 16 kHz mono at 128 kbit/s), the decoded sound as
            # close to the WAV (SNR 41.1 against 40.5 dB; docs/performance.md).
            cmd += ["-c:a", "aac", "-aac_coder", "fast", "-b:a", audio_bitrate]
        cmd += ["-movflags", "+faststart", "-f", "mp4", str(self.output)]
        try:
            self.proc = subprocess.Popen(
                cmd,
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                stderr=self.log,
                pass_fds=(progress_w,) if read_fd is None else (read_fd, progress_w),
            )
        except OSError as exc:
            os.close(progress_r)
            self.kill()
            raise ToolError(f"cannot start ffmpeg: {exc}") from None
        finally:
            os.close(progress_w)
            if read_fd is not None:
                os.close(read_fd)
        self._progress = os.fdopen(progress_r, "rb")
        # Pipes of a few frames instead of 64 KiB: fewer wake-ups of ffmpeg per frame.
        assert self.proc.stdin is not None  # started with stdin=PIPE
        for fd in (self.proc.stdin.fileno(), self._audio_fd):
            if fd is not None:
                with contextlib.suppress(OSError, AttributeError):
                    fcntl.fcntl(fd, fcntl.F_SETPIPE_SZ, 1 << 20)

    #: How errors name this encoder.
    name = "ffmpeg"

    @property
    def alive(self) -> bool:
        """Started and not yet ended (nor killed)."""
        return getattr(self, "proc", None) is not None and self.proc.poll() is None and self._dir.is_dir()

    def write(self, yuv: np.ndarray) -> None:
        """Send one I420 frame, (height * 3 / 2, width) uint8, down the pipe (reusable when
        this returns); ToolError if ffmpeg has stopped (`failure` says why)."""
        try:
            assert self.proc.stdin is not None  # started with stdin=PIPE
            self.proc.stdin.write(yuv.data.cast("B"))  # .data: the array's memoryview
        except (BrokenPipeError, ValueError, OSError):
            raise ToolError("ffmpeg stopped") from None

    def end_input(self) -> None:
        """No more frames: close the frames' pipe."""
        assert self.proc.stdin is not None  # started with stdin=PIPE
        try:
            self.proc.stdin.close()
        except (BrokenPipeError, OSError):
            pass

    def failure(self) -> str:
        """ffmpeg's last error line."""
        try:
            self.log.seek(0)
            lines = self.log.read().decode(errors="replace").strip().splitlines()
            return one_line_reason("\n".join(lines)) if lines else "no message"
        except (OSError, ValueError):
            return "no message"

    def failed(self, rc: int) -> str:
        return f"ffmpeg failed (exit {rc})"

    def send_audio(self, wav) -> None:
        """Copy the WAV file into ffmpeg's sound pipe on a thread (ffmpeg reads it as it needs
        it, between the frames), then close the pipe."""
        fd, self._audio_fd = self._audio_fd, None
        if fd is None:
            return

        def copy():
            try:
                with open(wav, "rb") as f:
                    while chunk := f.read(1 << 16):
                        os.write(fd, chunk)  # a short write is impossible on a blocking pipe
            except OSError:  # ffmpeg stopped (the frames' side reports it) or the file went away
                pass
            finally:
                os.close(fd)

        threading.Thread(target=copy, name="video-audio", daemon=True).start()

    def finish(self) -> int:
        """After the frames' pipe is closed: ffmpeg's exit status, 0 as soon as it reports the
        MP4 written (its last progress report) with nothing on its error log, without waiting
        for the process to be gone (it is reaped on a thread); otherwise the exit status it
        ends with (an error, a crash)."""
        done = False
        progress, self._progress = self._progress, None
        if progress is not None:
            with progress:
                for line in progress:
                    if line.strip() == b"progress=end":
                        done = True
                        break
        with contextlib.suppress(OSError, ValueError):
            if done and os.fstat(self.log.fileno()).st_size == 0:
                threading.Thread(target=self.proc.wait, name="ffmpeg-reaper", daemon=True).start()
                return 0
        return self.proc.wait()

    def release(self) -> None:
        """After `finish` gave 0 and the MP4 was moved away: remove the folder, close the log,
        leave the process to end by itself (it has written everything)."""
        self._released = True
        with contextlib.suppress(Exception):
            self.log.close()
        shutil.rmtree(self._dir, ignore_errors=True)

    def kill(self) -> None:
        """Stop ffmpeg (if running) and remove its folder; idempotent."""
        if self._progress is not None:
            with contextlib.suppress(OSError):
                self._progress.close()
            self._progress = None
        proc = None if getattr(self, "_released", False) else getattr(self, "proc", None)
        if proc is not None:
            if proc.poll() is None:
                proc.kill()
            with contextlib.suppress(BrokenPipeError, OSError):
                proc.stdin.close()
            proc.wait()
        if self._audio_fd is not None:
            with contextlib.suppress(OSError):
                os.close(self._audio_fd)
            self._audio_fd = None
        with contextlib.suppress(Exception):
            self.log.close()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __del__(self):
        with contextlib.suppress(Exception):
            self.kill()


class VideoWriter:
    """Encode (height, width, 3) uint8 RGB frames into an H.264 MP4, with optional wav audio as AAC.

    width and height must be even (yuv420p). fps may be fractional (29.97). Use as a context
    manager, or call `close()` to finish (rename into place) and `abort()` to give up.
    encoding: "fast" (the default) or "small" (`ENCODINGS`); crf, preset, threads, tune
    override x264's. backend: "av" (libavcodec in this process, the default when PyAV is
    installed) or "ffmpeg" (an ffmpeg process) (`BACKENDS`). encoder: one started ahead for
    these settings (`start_encoder`; used if it matches and is still unused; it is this
    writer's from then on), else one is started here.
    """

    def __init__(
        self,
        path,
        width: int,
        height: int,
        fps: float,
        audio_wav=None,
        *,
        crf: int | None = None,
        preset: str | None = None,
        audio_bitrate: str = "128k",
        encoding: str = DEFAULT_ENCODING,
        threads: int | None = None,
        tune: str | None = None,
        encoder: Encoder | AvEncoder | None = None,
        backend: str | None = None,
    ):
        fps_f = _check_size_rate(width, height, fps)
        self.path = Path(path)
        self.width, self.height, self.fps = int(width), int(height), fps_f
        self.audio_wav = None if audio_wav is None else Path(audio_wav)
        self.audio_duration = None if self.audio_wav is None else wav_duration(self.audio_wav)
        self.frames_written = 0
        # The last frame as I420, (height * 3 / 2, width): reused for every frame, and what
        # `close` repeats to pad the video to the audio.
        self._yuv = np.empty((self.height * 3 // 2, self.width), np.uint8)
        audio = self.audio_wav is not None
        settings: dict = dict(encoding=encoding, crf=crf, preset=preset, threads=threads, tune=tune, backend=backend)
        key = encoder_key(self.width, self.height, fps_f, audio, audio_bitrate=audio_bitrate, **settings)
        self._encoder: Encoder | AvEncoder | None = None
        # None once closed or aborted.
        self._atomic: contextlib.AbstractContextManager[Path] | None = atomic_output(self.path, suffix=".mp4")
        self._tmp = self._atomic.__enter__()
        try:
            if encoder is None or not encoder.alive or encoder.key != key:
                if encoder is not None:
                    encoder.kill()
                encoder = start_encoder(self.width, self.height, fps_f, audio, audio_bitrate=audio_bitrate, **settings)
            self._encoder = encoder
            self._proc = encoder.proc  # the ffmpeg process; None in this one's
            if self.audio_wav is not None:
                encoder.send_audio(self.audio_wav)
        except BaseException as exc:
            self.abort(exc)
            raise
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
        """Send the frame in the I420 buffer to the encoder."""
        encoder = self._encoder
        assert encoder is not None  # an open writer has its encoder
        try:
            encoder.write(self._yuv)
        except ToolError:
            self._fail(ToolError(f"{encoder.name} stopped while writing {self.path}: {encoder.failure()}"))
        except InputError as exc:  # the sound, read by the encoder's thread
            self._fail(exc)
        self.frames_written += 1

    def write_rendered(self, render, items) -> int:
        """Draw and append a frame per item, drawing frame k+1 while frame k is encoded.

        `render(item, out)` draws an item into `out`, a (height, width, 3) uint8 buffer.
        `WRITE_AHEAD` buffers take turns; one writer thread converts and feeds the encoder. Drawing (C++, GIL
        released) and the conversion and encoding (GIL released: in C++, in libavcodec through
        PyAV, or the pipe write to ffmpeg) then overlap on two cores instead of taking turns. An
        error of either side is raised here after the other has stopped. Returns the frames
        written.
        """
        bufs = [np.empty((self.height, self.width, 3), np.uint8) for _ in range(WRITE_AHEAD)]
        n, pending = 0, deque[Future]()
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="video-writer") as pool:
            try:
                for item in items:
                    if len(pending) == len(bufs):  # the buffer's last write (frame n - len(bufs)) ends first
                        pending.popleft().result()
                    buf = bufs[n % len(bufs)]
                    render(item, buf)
                    pending.append(pool.submit(self.write, buf))
                    n += 1
            except BaseException:
                for done in pending:  # let the writes finish; the drawing's error is the one raised
                    with contextlib.suppress(Exception):
                        done.result()
                raise
            while pending:
                pending.popleft().result()
        return n

    def close(self) -> Path:
        """Finish the file: pad to `frames_needed`, wait for the encoder, rename into place."""
        if not self._open:
            return self.path
        if self.frames_written == 0:
            self._fail(InputError(f"{self.path}: no frames were written"))
        need = self.frames_needed
        while need is not None and self.frames_written < need:
            self._pipe()  # the last frame again
        encoder = self._encoder
        assert encoder is not None  # an open writer has its encoder
        encoder.end_input()
        rc = encoder.finish()
        if rc != 0:
            self._fail(ToolError(f"{encoder.failed(rc)} writing {self.path}: {encoder.failure()}"))
        try:
            shutil.move(encoder.output, self._tmp)  # a rename on the same file system
        except OSError as exc:
            self._fail(OSError(exc.errno, exc.strerror or str(exc), str(self.path)))
        self._open = False
        encoder.release()  # its folder
        atomic, self._atomic = self._atomic, None
        assert atomic is not None  # an open writer has its temporary file
        atomic.__exit__(None, None, None)  # rename onto the real name
        return self.path

    def abort(self, exc: BaseException | None = None) -> None:
        """Stop the encoder and remove the temporary file; nothing is left at `path`."""
        if not getattr(self, "_open", False) and getattr(self, "_atomic", None) is None:
            return
        self._open = False
        encoder = getattr(self, "_encoder", None)
        if encoder is not None:
            encoder.kill()
        atomic, self._atomic = self._atomic, None
        if atomic is not None:
            exc = exc if exc is not None else InputError("aborted")
            atomic.__exit__(type(exc), exc, None)  # deletes the temporary file

    def _fail(self, exc: BaseException):
        self.abort(exc)
        raise exc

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


def encoder_key(width, height, fps, audio: bool, **settings) -> tuple:
    """The `Encoder.key` of an encoder started with these arguments (without starting one)."""
    encoding = settings.get("encoding", DEFAULT_ENCODING)
    if encoding not in ENCODINGS:
        raise InputError(f"unknown encoding {encoding!r} (expected one of {', '.join(ENCODINGS)})")
    preset = settings.get("preset") or ENCODINGS[encoding][0]
    crf = settings.get("crf")
    crf = ENCODINGS[encoding][1] if crf is None else int(crf)
    threads = settings.get("threads")
    threads = ENCODINGS[encoding][2] if threads is None else int(threads)
    backend = settings.get("backend") or default_backend()
    if backend not in BACKENDS:
        raise InputError(f"unknown encoder {backend!r} (expected one of {', '.join(BACKENDS)})")
    rate = _rate(float(fps))
    return (
        int(width),
        int(height),
        rate,
        bool(audio),
        preset,
        crf,
        threads,
        settings.get("tune"),
        settings.get("audio_bitrate", "128k"),
        backend,
    )


def start_encoder(width, height, fps, audio: bool, **settings) -> Encoder | AvEncoder:
    """An encoder for one video of these settings (`VideoWriter`'s, `backend` among them), set
    up now: started ahead of a video, it takes the set-up off the path from text to file."""
    if (settings.get("backend") or default_backend()) == "ffmpeg":
        settings = {k: v for k, v in settings.items() if k != "backend"}
        return Encoder(width, height, fps, audio, **settings)
    fps_f = _check_size_rate(width, height, fps)
    key = encoder_key(width, height, fps_f, audio, **settings)
    return AvEncoder(key)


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
