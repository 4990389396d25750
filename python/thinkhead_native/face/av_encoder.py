"""The in-process video encoder: libavcodec's libx264 and AAC and libavformat's MP4 muxer
through PyAV (`av`), the backend "av" of `face.video.VideoWriter`.

The same file as the ffmpeg subprocess makes (H.264 yuv420p by x264 at `video.ENCODINGS`'
settings, AAC by libavcodec's own encoder with its fast coder, MP4 with faststart), without a
process: no 215 libraries to load for each video (PyAV's are loaded once, by the import), no
pipe copying every frame, no 10 ms poll of two pipe inputs, no clean-up of a process at the end.
Each I420 frame is wrapped as it is (`av.VideoFrame.from_numpy_buffer`: no copy; x264 copies it
into its own frame when it is sent) and encoded and muxed on the caller's thread, the GIL
released by PyAV inside libavcodec and libavformat, so `VideoWriter.write_rendered`'s writer
thread overlaps the drawing as with the pipe. The sound is read, encoded and muxed on a thread
of its own as soon as the writer has it.
"""

from __future__ import annotations

import contextlib
import importlib.util
import shutil
import tempfile
import threading
from pathlib import Path

import numpy as np

from ..audio import read_wav, resample
from ..errors import InputError, ToolError
from ..files import one_line_reason

#: AAC frames of this many samples (libavcodec's encoder takes exactly that many).
AAC_FRAME = 1024


_available: bool | None = None


def available() -> bool:
    """PyAV is installed (looked for, not imported)."""
    global _available
    if _available is None:
        try:
            _available = importlib.util.find_spec("av") is not None
        except (ImportError, ValueError):
            _available = False
    return _available


def load():
    """Import PyAV (its libavcodec, libavformat and x264: 50-60 ms of CPU the first time);
    a one-line ToolError when it is not installed."""
    try:
        import av
    except ImportError as exc:  # an incomplete install: the package depends on av
        raise ToolError(f"cannot encode with PyAV ({exc}); pip install av, or use the ffmpeg encoder") from None
    return av


def _reason(exc: BaseException) -> str:
    return one_line_reason(str(exc)) if str(exc) else type(exc).__name__


class AvEncoder:
    """A video being written by libavcodec in this process: the MP4 in a temporary folder of
    its own (`output`), the video stream opened (x264 set up); the sound's stream is added by
    `send_audio`, before the first frame. One video each; `kill()` one that is not used.
    Same interface as `video.Encoder` (the ffmpeg one): `key`, `alive`, `send_audio`,
    `write`, `end_input`, `finish`, `failure`, `release`, `kill`."""

    proc = None  # no process
    #: How errors name this encoder.
    name = "libav"

    def __init__(self, key: tuple):
        self.key = key  # `video.encoder_key`'s
        self._audio = key[3]
        self._audio_bitrate = _bitrate(key[8])
        self._dir = Path(tempfile.mkdtemp(prefix="thinkhead-video-"))
        self.output = self._dir / "video.mp4"
        self._lock = threading.Lock()  # the container: muxed into by the frames' and the sound's threads
        self._audio_thread: threading.Thread | None = None
        self._error: str | None = None
        self._frames = 0
        self._closed = False
        self._stop = False  # set by `kill`: the sound's thread stops
        self._header = threading.Event()  # set once the sound's thread has written the header (or failed)
        self._header_error: BaseException | None = None
        # The set-up (PyAV's import the first time, 50-60 ms of CPU; the container, x264's
        # set-up) on a thread: an encoder made ahead (`TalkingHead.prepare`) has it done beside
        # the first sentence's synthesis, when the second CPU has little else to do. Every
        # method waits for it (`_ready`).
        self._setup_error: ToolError | None = None
        self._setup_thread: threading.Thread | None = threading.Thread(
            target=self._setup, name="video-encoder-setup", daemon=True
        )
        self._setup_thread.start()

    def _ready(self) -> None:
        """Wait for the set-up; its error, if any, raised here."""
        thread = self._setup_thread
        if thread is not None:
            thread.join()
            self._setup_thread = None
        if self._setup_error is not None:
            raise self._setup_error

    def _setup(self) -> None:
        try:
            self._open_container()
        except ToolError as exc:
            self._setup_error = exc
        except BaseException as exc:  # not to be lost on a thread
            self._setup_error = ToolError(f"cannot set up the video encoder: {_reason(exc)}")

    def _open_container(self) -> None:
        from fractions import Fraction  # imported by PyAV anyway; not by the package's import

        av = load()
        width, height, rate, audio, preset, crf, threads, tune = self.key[:8]
        try:
            self._container = av.open(str(self.output), "w", format="mp4", options={"movflags": "+faststart"})
            fps = Fraction(*rate)
            options = {"preset": preset, "crf": str(crf)}
            if tune:
                options["tune"] = tune
            v = self._container.add_stream("libx264", rate=fps, options=options)
            v.width, v.height, v.pix_fmt = int(width), int(height), "yuv420p"
            ctx = v.codec_context
            ctx.time_base = 1 / fps
            # As ffmpeg's command sets them: its default thread count (0: x264 chooses), frame
            # and slice threading both allowed (x264 then uses frame threads, not sliced ones).
            ctx.thread_count = 0 if threads is None else int(threads)
            ctx.thread_type = "AUTO"
            ctx.open()  # x264's set-up, ahead of the first frame
        except Exception as exc:  # av.FFmpegError, OSError, ValueError: a bad setting or file system
            raise ToolError(f"cannot set up the video encoder: {_reason(exc)}") from None
        self._video = v
        self._time_base = ctx.time_base

    @property
    def alive(self) -> bool:
        """Set up (or being set up) without an error, and not yet used (nor killed)."""
        return (
            self._setup_error is None
            and not self._closed
            and self._frames == 0
            and self._audio_thread is None
            and self._dir.is_dir()
        )

    def send_audio(self, wav) -> None:
        """Have the sound encoded on a thread: once the set-up is done it reads the WAV, adds
        the AAC stream and writes the file's header (the first frame waits for that), then
        encodes and muxes the sound; the muxer puts its packets in their place by time. Returns
        at once: the caller draws its first frame meanwhile."""
        if not self._audio or self._audio_thread is not None:
            return
        self._audio_thread = threading.Thread(target=self._sound, args=(wav,), name="video-audio", daemon=True)
        self._audio_thread.start()

    def _sound(self, wav) -> None:
        try:
            stream, pcm, rate = self._add_sound(wav)
        except BaseException as exc:  # raised by `write` and `finish`
            self._header_error = exc
            return
        finally:
            self._header.set()
        self._encode_audio(stream, pcm, rate)

    def _add_sound(self, wav):
        """The sound's stream added and the header written: (stream, int16 samples (1, n), rate)."""
        self._ready()
        samples, rate = read_wav(wav)  # int16 mono (channels averaged, as the speech is mono)
        av = load()
        rates = av.codec.Codec("aac", "w").audio_rates or ()
        if rates and rate not in rates:  # a rate AAC has no tables for: the nearest above it
            new = min((r for r in rates if r >= rate), default=max(rates))
            samples, rate = resample(samples, rate, new), new
        try:
            a = self._container.add_stream("aac", rate=int(rate), options={"aac_coder": "fast"})
            a.layout = "mono"
            a.format = "fltp"
            a.bit_rate = self._audio_bitrate
            a.codec_context.open()
            with self._lock:
                self._container.start_encoding()  # the header: both streams are known now
        except Exception as exc:
            raise ToolError(f"cannot set up the sound's encoder: {_reason(exc)}") from None
        return a, samples.reshape(1, -1), int(rate)

    def _encode_audio(self, stream, pcm: np.ndarray, rate: int) -> None:
        """int16 mono samples (1, n) to AAC packets, muxed: in pieces of 16 AAC frames, which
        PyAV's resampler converts to float planes and cuts into AAC's 1024 samples a frame."""
        from fractions import Fraction

        av = load()
        try:
            for start in range(0, pcm.shape[1], 16 * AAC_FRAME):
                if self._stop:
                    return
                chunk = np.ascontiguousarray(pcm[:, start : start + 16 * AAC_FRAME])
                frame = av.AudioFrame.from_ndarray(chunk, format="s16", layout="mono")
                frame.sample_rate, frame.pts, frame.time_base = rate, start, Fraction(1, rate)
                self._mux(stream.encode(frame))
            self._mux(stream.encode(None))
        except Exception as exc:
            self._error = self._error or f"encoding the sound: {_reason(exc)}"

    def _mux(self, packets) -> None:
        with self._lock:
            if not self._closed:
                self._container.mux(packets)

    def _started(self) -> None:
        """Wait for the set-up and (with sound) the header; their error raised here."""
        try:
            self._ready()
        except ToolError as exc:
            self._error = self._error or str(exc)
            raise
        if self._audio_thread is not None:
            self._header.wait()
            failed = self._header_error
            if failed is not None:
                if not isinstance(failed, (ToolError, InputError)):
                    failed = ToolError(f"cannot set up the sound's encoder: {_reason(failed)}")
                self._error = self._error or str(failed)
                raise failed

    def write(self, yuv: np.ndarray) -> None:
        """Encode and mux one I420 frame, (height * 3 / 2, width) uint8 (not copied; reusable
        when this returns: x264 has copied it)."""
        if self._frames == 0 and not self._closed:
            self._started()
        if self._closed:
            self._error = self._error or "the encoder was stopped"
        if self._error is not None:
            raise ToolError(self._error)
        av = load()
        try:
            frame = av.VideoFrame.from_numpy_buffer(yuv, format="yuv420p")
            frame.pts, frame.time_base = self._frames, self._time_base
            packets = self._video.encode(frame)
            self._mux(packets)
        except Exception as exc:
            self._error = f"encoding frame {self._frames}: {_reason(exc)}"
            raise ToolError(self._error) from None
        self._frames += 1

    def end_input(self) -> None:
        """No more frames: nothing to close here (`finish` flushes x264)."""

    def finish(self) -> int:
        """Flush x264, wait for the sound, write the trailer (and faststart's moov up front) and
        close the file: 0 on success, else 1 (`failure` says why)."""
        if self._closed:
            return 1
        try:
            self._started()
        except (ToolError, InputError):
            return 1
        try:
            self._mux(self._video.encode(None))
        except Exception as exc:
            self._error = self._error or f"finishing the video: {_reason(exc)}"
        if self._audio_thread is not None:
            self._audio_thread.join()
        with self._lock:
            try:
                self._container.close()
            except Exception as exc:
                self._error = self._error or f"writing the file: {_reason(exc)}"
            self._closed = True
        return 0 if self._error is None else 1

    def failure(self) -> str:
        """What went wrong, one line."""
        return self._error or "no message"

    def failed(self, rc: int) -> str:
        return "libav failed"

    def release(self) -> None:
        """After `finish` gave 0 and the MP4 was moved away: remove the folder."""
        shutil.rmtree(self._dir, ignore_errors=True)

    def kill(self) -> None:
        """Stop (the file is left unfinished) and remove the folder; idempotent."""
        self._stop = True
        for name in ("_setup_thread", "_audio_thread"):
            thread = getattr(self, name, None)
            if thread is not None and thread is not threading.current_thread():
                thread.join()  # the set-up ends; the sound's thread stops at its next AAC frame
        with self._lock:
            container = getattr(self, "_container", None)
            if not self._closed and container is not None:
                with contextlib.suppress(Exception):
                    container.close()
            self._closed = True
        shutil.rmtree(self._dir, ignore_errors=True)

    def __del__(self):
        with contextlib.suppress(Exception):
            self.kill()


def _bitrate(text: str) -> int:
    """ffmpeg's way of writing a bit rate ("128k", "1.5M", "96000") in bits per second."""
    s = str(text).strip().lower()
    scale = {"k": 1000, "m": 1000_000}.get(s[-1:], 1)
    try:
        value = float(s[:-1] if scale != 1 else s) * scale
    except ValueError:
        raise InputError(f"bad audio bit rate {text!r} (e.g. 128k)") from None
    if not (8000 <= value <= 1_000_000):
        raise InputError(f"audio bit rate {text!r} out of range (8k to 1M)")
    return int(value)
