"""The warm talking head: load the database once, keep the TTS warm, turn text into sound and motion.

    head = TalkingHead()                       # shipped database, Festival kal voice
    utt = head.say("Bin blue at f two now.")   # speech + timing + face motion
    head.write_video(utt, "hello.mp4")         # rendered face with the speech
    pts = utt.motion.points(25.0)              # (frames, 468, 3) mm, for your own engine

Everything expensive happens once per object: the database load and its segment index,
the Festival process, the GL context. Per sentence only synthesis, the one-call C++
generator and (if asked) rendering and encoding remain.
"""

from __future__ import annotations

import contextlib
import functools
import math
import tempfile
import threading
import time
import weakref
import zlib
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .audio import read_wav
from .errors import InputError
from .face.head.asset import load_head_asset
from .face.head.life import HeadLife
from .face.head.renderer import HeadRenderer, phones_at, play_head
from .face.head.retarget import Retargeter
from .face.render import Renderer, play
from .face.render.life import MaskLife
from .face.video import DEFAULT_ENCODING, AvEncoder, Encoder, VideoWriter, encoder_key, start_encoder
from .motion.database import MotionDatabase
from .motion.generator import Generator, GeneratorOptions, Motion
from .motion.life import LifeTrack
from .motion.life_generator import LifeGenerator, LifeOptions
from .motion.stream import MotionStream, stream_utterances
from .speech import tts
from .speech.timing import PhoneTiming, check_matches_audio, read_timing_words

DEFAULT_FPS = 25.0
DEFAULT_SIZE = (640, 480)
#: What is drawn: "head" (the whole CC0 head, retargeted) or "mask" (the database's own face mesh).
FACES = ("head", "mask")
DEFAULT_FACE = "head"
#: The rate (Hz) of the life track an Utterance carries; it is resampled to the output fps.
LIFE_RATE = 100.0
HEAD_CHUNK = 25  # head frames retargeted together


def check_face(face: str) -> str:
    if face not in FACES:
        raise InputError(f"unknown face {face!r} (expected one of {', '.join(FACES)})")
    return face


def _serialised(method):
    """Run a TalkingHead method under the head's lock: one call at a time (see TalkingHead)."""

    @functools.wraps(method)
    def locked(self, *args, **kwargs):
        with self._lock:
            return method(self, *args, **kwargs)

    return locked


def _serialised_items(method):
    """A TalkingHead generator whose every step runs under the head's lock, so that two threads
    can each iterate one and only the steps take turns (the lock is not held between items)."""

    @functools.wraps(method)
    def locked(self, *args, **kwargs):
        items = method(self, *args, **kwargs)
        while True:
            with self._lock:
                try:
                    item = next(items)
                except StopIteration:
                    return
            yield item

    return locked


def _remove_file(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.unlink()


@dataclass
class Utterance:
    """One spoken sentence: its text, sound, phone timing and face motion."""

    text: str | None
    timing: object  # timing.PhoneTiming or a list of (phone, start_s, end_s)
    motion: Motion
    samples: np.ndarray | None = None  # int16 mono
    rate: int | None = None
    wav_path: Path | None = None
    seconds: dict = field(default_factory=dict)  # stage -> seconds spent
    life: LifeTrack | None = None  # blinks, gaze, head pose at the output rate (None: still)
    words: tuple = ()  # (word, start_s, end_s): Festival's, the forced alignment's or the timing file's

    @property
    def duration(self) -> float:
        audio = len(self.samples) / self.rate if self.samples is not None and self.rate else 0.0
        return max(audio, float(self.motion.end))

    def summary(self, fps: float = DEFAULT_FPS) -> dict:
        counts = self.motion.level_counts()
        n = sum(counts.values())
        tri = self.motion.level_share("triphone")
        frames = max(self.motion.n_frames(fps), math.ceil(self.duration * fps - 1e-6))
        return {
            "duration_s": round(self.duration, 3),
            "frames": frames,
            "fps": fps,
            "phones": n,
            "triphone_share": round(tri, 3),
            "levels": counts,
            "seconds": {k: round(v, 4) for k, v in self.seconds.items()},
        }


class TalkingHead:
    """A warm text-to-talking-face pipeline (see the module docstring).

    db: a MotionDatabase, a path, or None for the shipped one. voice: Festival voice
    ('kal' or 'slt'); tts: 'festival' or 'espeak'. options: the generator's GeneratorOptions
    (default: the evaluated defaults), keyword `changes` applied to it (selection="dp", ...;
    see `Generator`). life: the blinks, gaze and head motion of every utterance
    (`life_generator.LifeOptions`; None: all on, False: a still face); head motion needs the
    database's pose section and is left out without one.

    Threads: one head may be shared. Its calls are serialised by a lock (Festival, the GL
    contexts and the generator's buffers are one each), so concurrent calls take turns and give
    what a serial run gives; the generators (`say_sentences`, `stream`, `frames`) take the lock
    for each item only. For parallel throughput use one head per thread. Temporary files: the
    sound of an utterance made from speech (`Utterance.wav_path`) lives in the head's temporary
    folder while the Utterance is referenced; it is removed with the Utterance, and the folder
    on `close()` and at interpreter exit.
    """

    def __init__(
        self,
        db=None,
        voice: str = "kal",
        tts: str = "festival",
        options: GeneratorOptions | None = None,
        life: LifeOptions | bool | None = None,
        **changes,
    ):
        t0 = time.perf_counter()
        self.db = db if isinstance(db, MotionDatabase) else MotionDatabase.load(db)
        self.generator = Generator(self.db, options, **changes)
        if life is None or life is True:
            life = LifeOptions()
        elif life is False:
            life = LifeOptions(blink=False, gaze=False, head_motion=False)
        if self.db.pose is None:
            life = replace(life, head_motion=False)
        self.life_generator = LifeGenerator(self.db, life)
        self.load_seconds = time.perf_counter() - t0
        if tts not in ("festival", "espeak"):
            raise InputError(f"unknown TTS engine {tts!r}; choose festival or espeak")
        self.voice, self.tts_name = voice, tts
        self._tts = None
        self._tts_starting: Future | None = None  # the TTS started by `prepare`
        self._executor: ThreadPoolExecutor | None = None
        self._renderers: dict = {}
        self._head_parts = None  # (asset, retargeter, rest points), loaded on first use
        self._head_life: HeadLife | None = None
        self._tmp = tempfile.TemporaryDirectory(prefix="thinkhead-")
        self._encoder: Encoder | AvEncoder | None = None  # an encoder set up ahead for the next video
        #: After each `write_video`, set up the encoder of the next one (an ffmpeg's start, 50-90 ms
        #: of CPU, or PyAV's container and x264, then happen between videos); False for a caller
        #: that writes one video.
        self.encoder_ahead = True
        self._count = 0
        self._lock = threading.RLock()

    # -- speech -----------------------------------------------------------------------------
    @property
    def tts(self):
        """The TTS engine, started on first use (or by `prepare`) and kept warm."""
        if self._tts is None:
            starting, self._tts_starting = self._tts_starting, None
            self._tts = starting.result() if starting is not None else self._make_tts()
        return self._tts

    def _make_tts(self):
        return tts.Festival(self.voice) if self.tts_name == "festival" else tts.Espeak(self.voice)

    def prepare(
        self,
        face: str | None = DEFAULT_FACE,
        size=DEFAULT_SIZE,
        backend: str | None = None,
        tts: bool | Future = True,
        fps: float = DEFAULT_FPS,
        encoding: str = DEFAULT_ENCODING,
        encoder: str | None = None,
    ) -> None:
        """Do the one-time set-up now, the pieces side by side: the TTS process starts in the
        background (Festival's start is mostly its own process loading the voice) while this
        thread loads the head and sets up the renderer for `face` at `size` (None: no renderer,
        no encoder); then the encoder of the first video (at `size`, `fps`, `encoding`, with
        sound; `encoder` "av" or "ffmpeg") is set up, its libraries loaded (50-60 ms of CPU) while
        the first sentence is synthesised and its motion made, when the second CPU has little
        else to do, instead of beside the set-up, which keeps both busy. Errors of the TTS
        start are raised at its first use, as without `prepare`; tts=False leaves the TTS alone
        (timing files, recordings); a Future (of an engine for this head's voice, started by
        the caller even earlier) is adopted as the starting TTS."""
        if isinstance(tts, Future) and self._tts is None and self._tts_starting is None:
            self._tts_starting = tts
        elif tts is True and self._tts is None and self._tts_starting is None:
            self._tts_starting = self._pool().submit(self._make_tts)
        if face is not None:
            if check_face(face) == "head":
                self.head_renderer(size, backend)
            else:
                self.renderer(size, backend)
            self._start_encoder(size, fps, True, encoding, encoder)

    @_serialised
    def _start_encoder(self, size, fps: float, audio: bool, encoding: str, backend: str | None = None) -> None:
        """Have an encoder started for the next video of these settings (kept if it has one)."""
        key = encoder_key(int(size[0]), int(size[1]), fps, audio, encoding=encoding, backend=backend)
        if self._encoder is not None and self._encoder.alive and self._encoder.key == key:
            return
        self._drop_encoder()
        try:
            self._encoder = start_encoder(int(size[0]), int(size[1]), fps, audio, encoding=encoding, backend=backend)
        except Exception:  # no ffmpeg, no PyAV: `write_video` says so when it is needed
            self._encoder = None

    def _drop_encoder(self) -> None:
        encoder, self._encoder = self._encoder, None
        if encoder is not None:
            encoder.kill()

    def _pool(self) -> ThreadPoolExecutor:
        if self._executor is None:
            self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="talkinghead-setup")
        return self._executor

    def _from_speech(self, speech, seconds: dict) -> Utterance:
        t0 = time.perf_counter()
        motion = self.generator.generate(speech.timing)
        seconds["motion"] = time.perf_counter() - t0
        self._count += 1
        wav = Path(self._tmp.name) / f"utt{self._count}.wav"
        speech.write_wav(wav)
        utt = Utterance(speech.text, speech.timing, motion, speech.samples, speech.rate, wav, seconds)
        utt.words = tuple(speech.words)
        t1 = time.perf_counter()
        utt.life = self.life(utt)
        seconds["life"] = time.perf_counter() - t1
        weakref.finalize(utt, _remove_file, wav)  # the folder holds only live utterances' sound
        return utt

    @_serialised
    def say(self, text: str) -> Utterance:
        """Text -> sound, phone timing and face motion (one utterance, however long)."""
        t0 = time.perf_counter()
        engine = self.tts
        t1 = time.perf_counter()
        speech = engine.synthesize(text)
        seconds = {"tts start": t1 - t0} if t1 - t0 > 1e-3 else {}
        return self._from_speech(speech, {**seconds, "tts": time.perf_counter() - t1})

    @_serialised_items
    def say_sentences(self, text: str):
        """Text of any length -> one Utterance per sentence, made as they are consumed
        (bounded memory for a paragraph of minutes)."""
        t0 = time.perf_counter()
        for speech in self.tts.synthesize_sentences(text):
            yield self._from_speech(speech, {"tts": time.perf_counter() - t0})
            t0 = time.perf_counter()

    def stream(self, text: str, fps: float = DEFAULT_FPS, points: bool = False):
        """Text of any length -> `stream.SentenceFrames` one sentence at a time: its Utterance
        (sound, timing, motion) and its frames at `fps` (PCs, or face points with points=True),
        so that playback or encoding starts after the first sentence while the rest is still
        being synthesised. Festival gives a sentence's timing at once, so each sentence's
        motion is the offline generator's (every option, smoothing included); one sentence is
        held at a time. For phones arriving one by one use `motion_stream`."""
        return stream_utterances(self.say_sentences(text), fps, points)

    def motion_stream(
        self, fps: float = DEFAULT_FPS, points: bool = False, options: GeneratorOptions | None = None, **changes
    ):
        """A `stream.MotionStream` on this head's generator (its options unless `options`, with
        keyword `changes` such as dp_lag=0): push phones as an aligner or a recogniser delivers
        them, get frames as soon as they are final."""
        return MotionStream(self, fps, points, options, **changes)

    @_serialised
    def from_recording(self, wav_path, transcript: str) -> Utterance:
        """A person's own recorded voice (and its transcript) animates the face ("Wizard of Oz")."""
        t0 = time.perf_counter()
        speech = tts.speech_from_recording(wav_path, transcript)
        return self._from_speech(speech, {"alignment": time.perf_counter() - t0})

    @_serialised
    def from_timing(self, timing, wav_path=None, text: str | None = None) -> Utterance:
        """Given phone timing (a timing file's path or a sequence) and optionally its sound."""
        timing_name, words = "the timing", ()
        if isinstance(timing, (str, Path)):
            # a TextGrid's word tier or a JSON timing's words; other formats carry none
            timing_name = str(timing)
            timing, words = read_timing_words(timing)
        t0 = time.perf_counter()
        motion = self.generator.generate(timing)
        samples = rate = None
        if wav_path is not None:
            samples, rate = read_wav(wav_path)
            end = timing.end if isinstance(timing, PhoneTiming) else max((float(t[2]) for t in timing), default=0.0)
            check_matches_audio(end, samples.size / rate, timing_name, wav_path)
        utt = Utterance(
            text,
            timing,
            motion,
            samples,
            rate,
            None if wav_path is None else Path(wav_path),
            {"motion": time.perf_counter() - t0},
            words=words,
        )
        t1 = time.perf_counter()
        utt.life = self.life(utt)
        utt.seconds["life"] = time.perf_counter() - t1
        return utt

    def life(self, utt: Utterance, options: LifeOptions | None = None) -> LifeTrack:
        """Blinks, gaze and head motion for an utterance's phones at LIFE_RATE, the same for the
        same phones and seed (the seed is mixed with the phone timing)."""
        m = utt.motion
        seq = [(p, float(m.bounds[i]), float(m.bounds[i + 1])) for i, p in enumerate(m.phones)]
        opt = options or self.life_generator.options
        key = zlib.crc32(repr([(p, round(a, 3), round(b, 3)) for p, a, b in seq]).encode())
        n = math.ceil(utt.duration * LIFE_RATE - 1e-6) + 1
        return self.life_generator.generate(seq, LIFE_RATE, n_frames=n, options=opt, seed=(opt.seed + key) % 2**32)

    def life_at(self, utt: Utterance, fps: float, n_frames: int) -> LifeTrack:
        """The utterance's life track at `fps`, `n_frames` long (a still one when it has none)."""
        if utt.life is None:
            return LifeTrack.still(n_frames, fps)
        return utt.life.resampled(fps, n_frames)

    # -- pictures -------------------------------------------------------------------------------
    @_serialised
    def renderer(self, size=DEFAULT_SIZE, backend: str | None = None, texture: bool = True):
        """A renderer of this database's face (cached per size, backend and texture)."""
        if len(self.db.triangles) == 0:
            raise InputError(
                f"{self.db.path}: this database has no face mesh (marker set "
                f"{self.db.meta.get('marker_set')!r}); it can be exported but not rendered"
            )
        key = (tuple(size), backend, texture)
        if key not in self._renderers:
            use_tex = texture and self.db.texture is not None
            self._renderers[key] = Renderer(
                self.db.triangles,
                int(size[0]),
                int(size[1]),
                backend=backend,
                texture=self.db.texture if use_tex else None,
                uv=self.db.uv if use_tex else None,
                mean_points=self.db.mean.reshape(-1, 3),
            )
        return self._renderers[key]

    @_serialised
    def head_model(self):
        """(head asset, Retargeter, the database's rest face (468, 3)), loaded once."""
        if self._head_parts is None:
            if self.db.points(self.db.rest_pcs()[None]).shape[1:] != (468, 3):
                raise InputError(
                    f"{self.db.path}: the whole head needs a database of the 468 face points; "
                    f"use face='mask' (--face mask)"
                )
            asset = load_head_asset()
            self._head_parts = (asset, Retargeter(asset), self.db.points(self.db.rest_pcs()[None])[0])
        return self._head_parts

    @_serialised
    def head_renderer(self, size=DEFAULT_SIZE, backend: str | None = None):
        """A renderer of the whole head (cached per size and backend)."""
        key = ("head", tuple(size), backend)
        if key not in self._renderers:
            self._renderers[key] = HeadRenderer(self.head_model()[0], int(size[0]), int(size[1]), backend=backend)
        return self._renderers[key]

    @_serialised_items
    def head_frames(self, utt: Utterance, fps: float = DEFAULT_FPS):
        """(head vertices (N, 3) float32, phone or None, the head's 4x4 model matrix or None) per
        frame: the generated points' displacements from the rest face, retargeted (ARKit weights,
        then the direct deformation), with the utterance's lids, eyes and pose when it has life."""
        _, rt, rest = self.head_model()
        phones = phones_at(utt.motion.phones, utt.motion.bounds, utt.motion.frame_times(fps))
        life = self.life_at(utt, fps, utt.motion.n_frames(fps)) if utt.life is not None else None
        # HEAD_CHUNK frames at a time: one C++ call for their weights, matrix products for the
        # rest, and memory bounded however long the utterance.
        for a, points in self._point_chunks(utt, fps):
            _, verts = rt.combined_frames(rt.displacements(points, rest))
            for k, (v, phone) in enumerate(zip(verts, phones[a : a + len(points)]), start=a):
                if life is None:
                    yield v, phone, None
                else:
                    moved, pose = self.head_life.frame(life, k, v)
                    yield moved, phone, pose

    def _point_chunks(self, utt: Utterance, fps: float):
        """(first frame, face points (<= HEAD_CHUNK, 468, 3)) of the utterance at `fps`, made a
        chunk at a time from the PCs (small), so that a long utterance's points never all exist."""
        pcs = utt.motion.at_fps(fps)
        for a in range(0, len(pcs), HEAD_CHUNK):
            yield a, self.db.points(pcs[a : a + HEAD_CHUNK])

    def _points(self, utt: Utterance, fps: float):
        for _, chunk in self._point_chunks(utt, fps):
            yield from chunk

    def mask_points(self, utt: Utterance, fps: float = DEFAULT_FPS):
        """The mask's points per frame, with the utterance's life (lids, head pose) when it has
        one and the database has the 468 face points (face/render/life.py)."""
        mask = MaskLife()
        if utt.life is None or not mask.applies(self.db.mean.reshape(-1, 3)):
            return self._points(utt, fps)
        return mask.frames(self.life_at(utt, fps, utt.motion.n_frames(fps)), self._points(utt, fps))

    def head_frames_vertices(self, utt: Utterance, fps: float = DEFAULT_FPS):
        """(head vertices, phone) per frame: `head_frames` without the pose."""
        for verts, phone, _ in self.head_frames(utt, fps):
            yield verts, phone

    @property
    def head_life(self) -> HeadLife:
        """The life track's effect on the head asset (lids, eyeballs, pose), made once."""
        if self._head_life is None:
            self._head_life = HeadLife(self.head_model()[0])
        return self._head_life

    def head_poses(self, utt: Utterance, fps: float = DEFAULT_FPS) -> list:
        """The head's 4x4 model matrix per frame (None per frame without a life track)."""
        n = utt.motion.n_frames(fps)
        if utt.life is None:
            return [None] * n
        life = self.life_at(utt, fps, n)
        return [self.head_life.model_matrix(r, t) for r, t in zip(life.head_rotation, life.head_translation)]

    @_serialised_items
    def frames(
        self,
        utt: Utterance,
        fps: float = DEFAULT_FPS,
        size=DEFAULT_SIZE,
        backend=None,
        texture: bool = True,
        face: str = DEFAULT_FACE,
    ):
        """Rendered frames (H, W, 3) uint8 of an utterance, one buffer reused for every frame."""
        buf = np.empty((int(size[1]), int(size[0]), 3), np.uint8)
        if check_face(face) == "head":
            hr = self.head_renderer(size, backend)
            for verts, phone, pose in self.head_frames(utt, fps):
                yield hr.render(verts, phone=phone, out=buf, pose=pose)
            return
        r = self.renderer(size, backend, texture)
        for pts in self.mask_points(utt, fps):
            yield r.render(pts, out=buf)

    @_serialised
    def write_video(
        self,
        utt: Utterance,
        path,
        fps: float = DEFAULT_FPS,
        size=DEFAULT_SIZE,
        backend: str | None = None,
        texture: bool = True,
        face: str = DEFAULT_FACE,
        encoding: str = DEFAULT_ENCODING,
        encoder: str | None = None,
    ) -> Path:
        """Render the utterance and mux it with its sound into an H.264/AAC MP4 (atomically).

        face="head": the whole head (`texture` does not apply); "mask": the database's face mesh
        with the speaker's texture (or plain skin with texture=False). encoding: "fast" (the
        default) or "small" (face.video.ENCODINGS); encoder: "av" (libavcodec in this process, the
        default when PyAV is installed) or "ffmpeg" (an ffmpeg process; face.video.BACKENDS)."""
        t0 = time.perf_counter()
        if check_face(face) == "head":
            hr = self.head_renderer(size, backend)
            draw, items = (
                (lambda item, out: hr.render(item[0], phone=item[1], out=out, pose=item[2])),
                self.head_frames(utt, fps),
            )
        else:
            r = self.renderer(size, backend, texture)
            draw, items = (lambda pts, out: r.render(pts, out=out)), self.mask_points(utt, fps)
        drawing = [0.0]

        def timed(item, out):
            t = time.perf_counter()
            draw(item, out)
            drawing[0] += time.perf_counter() - t

        def timed_items():  # the head's retargeting happens as the items are drawn from
            it = iter(items)
            while True:
                t = time.perf_counter()
                item = next(it, None)
                drawing[0] += time.perf_counter() - t
                if item is None:
                    return
                yield item

        ahead, self._encoder = self._encoder, None  # started ahead; VideoWriter checks it fits
        with VideoWriter(
            path,
            int(size[0]),
            int(size[1]),
            fps,
            audio_wav=utt.wav_path,
            encoding=encoding,
            encoder=ahead,
            backend=encoder,
        ) as vw:
            # Frames are drawn while the earlier ones are encoded (three buffers, a writer thread).
            vw.write_rendered(timed, timed_items())
        # Wall-clock shares: drawing (retargeting included), then the rest (waits on the
        # encoder, its finish, the rename): together the call's wall time.
        utt.seconds["render"] = drawing[0]
        utt.seconds["encode"] = time.perf_counter() - t0 - drawing[0]
        if self.encoder_ahead:
            self._start_encoder(size, fps, utt.wav_path is not None, encoding, encoder)
        return Path(path)

    @_serialised
    def play(self, utt: Utterance, fps: float = DEFAULT_FPS, size=DEFAULT_SIZE, face: str = DEFAULT_FACE) -> dict:
        """Play the utterance live in a GLFW window (needs a display), with its sound."""
        if check_face(face) == "head":
            frames = list(self.head_frames(utt, fps))
            return play_head(
                self.head_model()[0],
                [v for v, _, _ in frames],
                [p for _, p, _ in frames],
                fps,
                audio=utt.wav_path,
                width=int(size[0]),
                height=int(size[1]),
                poses=[m for _, _, m in frames],
            )
        use_tex = self.db.texture is not None
        return play(
            self.db.triangles,
            np.asarray(list(self.mask_points(utt, fps))),
            fps,
            audio=utt.wav_path,
            width=int(size[0]),
            height=int(size[1]),
            texture=self.db.texture if use_tex else None,
            uv=self.db.uv if use_tex else None,
            mean_points=self.db.mean.reshape(-1, 3),
        )

    # -- exports --------------------------------------------------------------------------------
    @_serialised
    def face_motion(self, utt: Utterance, fps: float = DEFAULT_FPS):
        """The utterance as an export.FaceMotion (for glTF, FAP, blendshapes, CSV)."""
        from .face.export import FaceMotion  # the exports' modules: not imported by a video's run

        return FaceMotion(
            pcs=utt.motion.at_fps(fps),
            fps=fps,
            mean=self.db.mean,
            basis=self.db.basis,
            triangles=self.db.triangles if len(self.db.triangles) else None,
            point_ids=self.db.point_ids,
            variance=self.db.variance,
            neutral=self.db.rest_points(),
            life=None if utt.life is None else self.life_at(utt, fps, utt.motion.n_frames(fps)),
        )

    @_serialised
    def export(self, utt: Utterance, targets: dict, fps: float = DEFAULT_FPS, description=None, **options) -> dict:
        """Write the exports `targets` ({kind: path}, kinds in face.export.EXPORT_KINDS); `options`:
        export_all's fap_expression and glb_correctives."""
        from .face.export import SpeechTrack, export_all

        speech = SpeechTrack(utt.timing, tuple(utt.words), utt.samples, utt.rate)
        motion = self.face_motion(utt, fps)
        return export_all(motion, targets, description=description, fps=fps, speech=speech, **options)

    # -- life cycle -------------------------------------------------------------------------------
    @_serialised
    def close(self, wait: bool = True) -> None:
        """Free the renderers, stop the TTS, remove the temporary folder (idempotent).
        wait=False: do not wait for the killed TTS process to be gone (for a process about to exit)."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
        self._drop_encoder()
        if self._tts_starting is not None:
            try:
                self._tts = self._tts_starting.result()
            except Exception:  # it never started: nothing to close
                self._tts = None
            self._tts_starting = None
        if self._executor is not None:
            self._executor.shutdown()
            self._executor = None
        if self._tts is not None and hasattr(self._tts, "close"):
            if wait:
                self._tts.close()
            else:
                self._tts.close(wait=False)
        self._tts = None
        self._tmp.cleanup()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
