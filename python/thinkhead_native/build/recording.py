"""Recording a corpus: takes through ffmpeg, each checked at once, kept in the layout `build_db` reads.

A take is recorded by ffmpeg from any input it reads: a camera and a microphone (on Linux v4l2
and PulseAudio or ALSA), a video file standing in for them, or raw ffmpeg input arguments. It is
encoded as H.264 with mono AAC sound, the container the GRID corpus uses. `check_take` looks at a
finished take the way the build will: a face in (nearly) every frame (`capture.track_video`),
speech in the sound (`speech.align.speech_span`), not cut off at either end of the take, the
sound aligned with its prompt (`speech.align.force_align` with the prompt's CMU-lexicon
pronunciation) and not clipped.
`keep_take` moves a take into ``video/<id>.mp4`` with its prompt as ``text/<id>.txt`` and
updates ``ids.txt``. See docs/recording.md.
"""

from __future__ import annotations

import os
import shlex
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..audio import decode_audio
from ..errors import InputError, ToolError
from ..files import atomic_output, find_program
from ..speech import align, lexicon
from .capture import track_video
from .corpus import text_path, video_path

#: The sound of a take: mono AAC at this rate (as the GRID videos).
AUDIO_RATE = 44100
#: A take needs a face in at least this share of its frames.
MIN_FACE_SHARE = 0.9
#: Samples at or above this share of full scale count as clipped ...
CLIP_LEVEL = 0.99
#: ... and a take with more than this share of them is clipped.
MAX_CLIPPED_SHARE = 0.0005
#: The speech must start and end at least this far inside the take (else it was cut off: the
#: build's alignment needs some silence at both edges).
MIN_EDGE_SILENCE_S = 0.15
#: Default sound input beside a v4l2 camera.
DEFAULT_AUDIO = "pulse:default"


def input_arguments(source: str, sid: str, audio: str = DEFAULT_AUDIO) -> tuple[list[str], bool]:
    """(ffmpeg input arguments, live) for one take of prompt `sid`.

    source: a file ffmpeg reads (``{id}`` in it is replaced by the prompt's id: a folder of
    recordings stands in for the camera, one file a prompt); a video device (``/dev/video0``:
    v4l2, with `audio` as ``FORMAT:DEVICE``, e.g. ``pulse:default`` or ``alsa:hw:1``); or raw
    ffmpeg input arguments (``"-f avfoundation -i 0:0"``). live: the take runs until stopped."""
    source = source.replace("{id}", sid)
    if source.startswith("-"):
        args = shlex.split(source)
        if "-i" not in args:
            raise InputError(f"--input {source!r}: raw ffmpeg input arguments need an -i")
        return args, True
    if source.startswith("/dev/"):
        fmt, _, dev = audio.partition(":")
        if not fmt or not dev:
            raise InputError(f"--audio {audio!r}: expected FORMAT:DEVICE, e.g. pulse:default or alsa:hw:1")
        return ["-f", "v4l2", "-i", source, "-f", fmt, "-i", dev], True
    path = Path(source)
    if not path.is_file():
        raise InputError(f"{source}: no such recording (give a video file, a {{id}} pattern or a device)")
    return ["-i", str(path)], False


def encode_arguments(out, audio_input: int = 0) -> list[str]:
    """ffmpeg output arguments of a take: H.264 (yuv420p, even size) and mono AAC, the sound from
    input `audio_input` (1 when camera and microphone are separate inputs)."""
    return [
        "-map", "0:v:0", "-map", f"{audio_input}:a:0",
        "-c:v", "libx264", "-preset", "veryfast", "-crf", "20", "-pix_fmt", "yuv420p",
        "-vf", "scale=trunc(iw/2)*2:trunc(ih/2)*2",
        "-c:a", "aac", "-ac", "1", "-ar", str(AUDIO_RATE),
        "-f", "mp4", str(out),
    ]  # fmt: skip


def ffmpeg_command(input_args: list[str], out) -> list[str]:
    """The whole ffmpeg command of a take."""
    exe = find_program("ffmpeg", "ffmpeg", "needed to record")
    audio_input = 1 if input_args.count("-i") > 1 else 0
    return [exe, "-hide_banner", "-loglevel", "error", "-y", *input_args, *encode_arguments(out, audio_input)]


def record_take(input_args: list[str], out, live: bool, wait_stop=None) -> None:
    """Record one take into `out`. live: ffmpeg runs until `wait_stop()` returns (then it is
    told to stop, "q" on its standard input, and finishes the file); otherwise until its input
    ends. A ToolError with ffmpeg's own message when it fails."""
    cmd = ffmpeg_command(input_args, out)
    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    except OSError as exc:  # pragma: no cover - find_program found it
        raise ToolError(f"ffmpeg could not be run: {exc}") from None
    try:
        if live and wait_stop is not None:
            wait_stop()
            if proc.poll() is None and proc.stdin is not None:
                try:
                    proc.stdin.write(b"q")
                    proc.stdin.flush()
                except BrokenPipeError:  # it ended by itself
                    pass
        _, err = proc.communicate(timeout=None)
    except BaseException:
        proc.kill()
        proc.wait()
        raise
    if proc.returncode != 0 or not Path(out).is_file() or Path(out).stat().st_size == 0:
        msg = err.decode(errors="replace").strip().splitlines()
        raise ToolError(f"ffmpeg could not record the take: {msg[-1] if msg else f'exit {proc.returncode}'}")


@dataclass
class TakeCheck:
    """What `check_take` found; `problems` empty when the take is fit for the database."""

    frames: int = 0
    face_frames: int = 0
    seconds: float = 0.0
    speech: tuple | None = None  # (onset_s, offset_s)
    phones: int = 0  # aligned speech phones
    peak: float = 0.0  # of full scale
    clipped_share: float = 0.0
    problems: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def summary(self) -> str:
        face = f"face in {self.face_frames}/{self.frames} frames"
        speech = f"speech {self.speech[0]:.2f}-{self.speech[1]:.2f} s" if self.speech else "no speech"
        aligned = f"{self.phones} phones aligned" if self.phones else "not aligned"
        peak = f"peak {20 * np.log10(max(self.peak, 1e-6)):.1f} dBFS"
        head = f"{self.seconds:.1f} s, {face}, {speech}, {aligned}, {peak}"
        return head + (": ok" if self.ok else ": " + "; ".join(self.problems))


def prompt_words(text: str) -> list[tuple[str, tuple[str, ...]]]:
    """[(word, phones)] of a prompt; an InputError naming the word the lexicon cannot pronounce."""
    words = lexicon.transcript_phones(text)
    if not words:
        raise InputError(f"the prompt {text!r} has no words to say")
    return words


def check_take(video, text: str) -> TakeCheck:
    """Check a take against its prompt `text` (module docstring)."""
    words = prompt_words(text)
    check = TakeCheck()
    samples = decode_audio(video, AUDIO_RATE)
    check.seconds = samples.size / AUDIO_RATE
    level = np.abs(samples.astype(np.int32)) / 32768.0
    check.peak = float(level.max()) if level.size else 0.0
    check.clipped_share = float(np.mean(level >= CLIP_LEVEL)) if level.size else 0.0
    if check.clipped_share > MAX_CLIPPED_SHARE:
        check.problems.append(f"clipped ({100 * check.clipped_share:.2f}% of samples at full scale: speak softer)")
    x16 = align.speech_span(samples, AUDIO_RATE) if samples.size else None
    check.speech = x16
    if x16 is None:
        check.problems.append("no speech found in the sound (is the microphone on?)")
    else:
        if x16[0] < MIN_EDGE_SILENCE_S:
            check.problems.append(f"speech from {x16[0]:.2f} s: cut off at the start (wait a moment before speaking)")
        if x16[1] > check.seconds - MIN_EDGE_SILENCE_S:
            check.problems.append(f"speech until {x16[1]:.2f} s of {check.seconds:.2f}: cut off at the end (stop later)")
        try:
            segs = align.force_align(samples, AUDIO_RATE, [w for w, _ in words], pronounce=dict(words).__getitem__)
            check.phones = sum(1 for p, _, _ in segs if p != "SIL")
        except InputError as exc:
            check.problems.append(f"the speech does not fit the prompt ({exc})")
    tr = track_video(video, use_cache=False)
    check.frames, check.face_frames = tr.n_frames, int(tr.found.sum())
    if check.face_frames < MIN_FACE_SHARE * max(check.frames, 1):
        check.problems.append(
            f"a face in only {check.face_frames} of {check.frames} frames (face the camera, more light)"
        )
    return check


def take_path(corpus, sid: str) -> Path:
    """Where a take is recorded before it is kept (beside its final place, so keeping is a rename)."""
    return Path(corpus) / "video" / f".{sid}.take.mp4"


def kept_ids(corpus) -> list[str]:
    """The ids in ``ids.txt`` (none when it does not exist yet)."""
    f = Path(corpus) / "ids.txt"
    return f.read_text(errors="replace").split() if f.is_file() else []


def keep_take(corpus, sid: str, text: str, order=None) -> None:
    """Make the recorded take of `sid` part of the corpus: ``video/<id>.mp4``, ``text/<id>.txt``
    (the prompt), ``ids.txt`` (the corpus's ids, in the order of `order` when given)."""
    corpus = Path(corpus)
    take = take_path(corpus, sid)
    if not take.is_file():
        raise InputError(f"{take}: no take recorded for {sid}")
    text_path(corpus, sid).parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(text_path(corpus, sid)) as tmp:
        Path(tmp).write_text(text.strip() + "\n", encoding="utf-8")
    os.replace(take, video_path(corpus, sid))
    ids = set(kept_ids(corpus)) | {sid}
    ordered = [i for i in (order or []) if i in ids]
    ordered += sorted(ids - set(ordered))
    with atomic_output(corpus / "ids.txt") as tmp:
        Path(tmp).write_text("\n".join(ordered) + "\n")
