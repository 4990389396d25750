"""Streaming face motion: phones in as they become known, frames out as soon as they are final.

    s = MotionStream(head, fps=25)                # or MotionStream(generator, fps=25)
    for phone, start, end in phones_as_they_arrive:   # an aligner, a TTS, a live recogniser
        chunk = s.push(phone, start, end)          # Chunk: frames start..start+len-1 at 25 fps
        play(chunk.frames)
    play(s.finish().frames)                        # the rest, once no more phones come

    for part in head.stream("A paragraph of several minutes ..."):   # text, sentence by sentence
        play(part.utterance.samples, part.frames)

The frames of phone i are final once phone i + 2 has been pushed (LOOKAHEAD_PHONES), plus the
coalescence delay of dp and the spline window at the output rate; they equal the offline
generator's (300 Hz: bit for bit; at fps: to float32 rounding). docs/generator.md gives the
look-ahead, the tolerances and the memory used. With a life generator (a TalkingHead's, or
`life=`), each chunk also carries the blinks, gaze and head motion that became final
(`Chunk.life`, a `life_generator.LifeChunk`: their own look-ahead, LOOKAHEAD_S = 0.9 s of
phones; docs/life.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _core, phones
from ..errors import InputError
from . import sliding_window
from .generator import (
    CONTEXT_DISTANCE,
    CONTIGUITY_TOLERANCE_S,
    VISEME_TABLE,
    Generator,
    GeneratorOptions,
    check_fps,
    options_from,
    phone_id,
)
from .life import LifeTrack
from .life_generator import LifeChunk, LifeGenerator, LifeStream

LOOKAHEAD_PHONES = 2
SPLINE_MARGIN = 12  # 300 Hz frames beyond an output frame that its spline window reaches


@dataclass
class Chunk:
    """Frames start .. start + len - 1 at `fps` (frame k at k / fps s from time 0)."""

    start: int
    frames: np.ndarray  # (n, K) PCs, or (n, P, 3) face points
    fps: float
    life: LifeChunk | None = None  # the life frames that became final (their own start), or None

    def __len__(self) -> int:
        return len(self.frames)

    @property
    def end(self) -> int:
        return self.start + len(self.frames)

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.start, self.end) / self.fps


def _generator(source) -> Generator:
    gen = getattr(source, "generator", source)
    if not isinstance(gen, Generator):
        raise InputError(f"MotionStream needs a Generator or a TalkingHead, got {type(source).__name__}")
    return gen


class MotionStream:
    """Face motion for phones pushed one at a time (see docs/generator.md, "The stream").

    source: a Generator or a TalkingHead (its generator's database and index are used). fps:
    output frame rate; points=True gives face points (n, P, 3) instead of PCs (n, K). options:
    a GeneratorOptions (default: the generator's), with keyword `changes` applied (options_from,
    e.g. dp_lag=0; docs/generator.md, "The stream", for dp_lag). smooth_hz must be 0.
    life: a LifeGenerator, False for none, or None for the source's (a TalkingHead's).
    With the generator's learned model (options.w_model > 0) a 300 Hz frame also waits until
    the timing reaches `lookahead_s` beyond it (the model's windows), then is blended as offline;
    with the coverage gate (options.model_gate > 0) also until the levels of the phones within
    sliding_window.GATE_CROSSFADE_S after it are known (a phone's once the next is pushed:
    within unit selection's own two-phone look-ahead unless a phone is shorter than 30 ms).
    """

    lookahead_phones = LOOKAHEAD_PHONES

    def __init__(
        self,
        source,
        fps: float = 25.0,
        points: bool = False,
        options: GeneratorOptions | None = None,
        life: LifeGenerator | bool | None = None,
        **changes,
    ):
        self.generator = gen = _generator(source)
        self.options = options_from(gen.options if options is None else options, **changes)
        if self.options.smooth_hz:
            raise InputError(
                "a stream cannot smooth (minimum jerk solves over the whole utterance): use options with smooth_hz=0"
            )
        self.fps = check_fps(fps)
        self.points = bool(points)
        self._s = _core.GeneratorStream(
            gen.index, gen.substitute, self.options, viseme=VISEME_TABLE, distance=CONTEXT_DISTANCE
        )
        self.rate = float(gen.db.rate)
        self._K = gen.db.n_pcs
        self._buf = np.empty((0, self._K), np.float32)  # 300 Hz rows buf0 .. buf0 + len - 1
        self._buf0 = 0
        self._n300 = 0  # 300 Hz frames final so far
        self._next = 0  # next output frame
        self._t0: float | None = None
        self._end: float | None = None
        self._names: list[str] = []
        self._done = False
        if life is None:
            life = getattr(source, "life_generator", None)
        self.life = LifeStream(life, self.fps) if isinstance(life, LifeGenerator) else None
        # The learned model's blend: unit-selection frames wait in _pending until the timing
        # reaches model.lookahead_s beyond them; the phones are kept as ids and boundaries.
        self._model = gen.model if gen.model is not None and self.options.w_model > 0 else None
        self._ids: list[int] = []
        self._bounds: list[float] = []
        self._pending = np.empty((0, self._K), np.float32)
        self._pending0 = 0

    @property
    def lookahead_s(self) -> float:
        """Seconds of timing a 300 Hz frame waits for beyond its time for the learned model (0 without)."""
        # The silence weight reads the speech up to SILENCE_RAMP_S ahead (within the windows' reach).
        return max(self._model.lookahead_s, sliding_window.SILENCE_RAMP_S) if self._model is not None else 0.0

    # -- state ---------------------------------------------------------------------------------
    @property
    def n_phones(self) -> int:
        return len(self._names)

    @property
    def frames_out(self) -> int:
        """Output frames delivered so far."""
        return self._next

    @property
    def frames_300(self) -> int:
        """300 Hz frames final so far."""
        return self._n300

    @property
    def forced(self) -> int:
        """dp segments decided by the lag limit rather than by the survivors' coalescence."""
        return int(self._s.forced)

    @property
    def finished(self) -> bool:
        return self._done

    def held(self) -> dict:
        """What the stream holds right now (segments, candidates, 300 Hz frames open or buffered)."""
        p, c, f = self._s.held
        return {
            "segments": int(p),
            "candidates": int(c),
            "frames_open": int(f),
            "frames_buffered": len(self._buf) + len(self._pending),
        }

    # -- input ---------------------------------------------------------------------------------
    def push(self, phone, start: float, end: float) -> Chunk:
        """One more phone (canonical or any phone set phones.canonical maps), start and end in s.
        Returns the output frames that became final (often none)."""
        self._push_one(phone, start, end)
        return self._with_life(self._emit(), [(self._names[-1], start, end)])

    def push_timing(self, timing) -> Chunk:
        """Several phones at once ((phone, start, end) items or a PhoneTiming); not the end of
        the stream. Returns the frames that became final."""
        items = list(timing)
        if not items:
            return self._emit()
        first = self.n_phones
        ids: list[int] = []
        ends: list[float] = []
        for item in items:
            try:
                ph, a, b = item
            except (TypeError, ValueError):
                raise InputError(
                    f"phone {self.n_phones + len(ids)}: expected (phone, start_s, end_s), got {item!r}"
                ) from None
            if self._t0 is None and not ids:
                self._push_one(ph, a, b)
                continue
            pid, b = self._check(ph, a, b, self.n_phones + len(ids), ends[-1] if ends else self._end)
            ids.append(pid)
            ends.append(b)
        if ids:
            try:
                self._s.push_many(np.array(ids, np.uint8), np.array(ends, np.float64))
            except ValueError as exc:
                raise InputError(str(exc)) from None
            self._names += [phones.PHONES[i] for i in ids]
            self._ids += ids
            self._bounds += ends
            self._end = ends[-1]
        pushed = [(self._names[first + j], float(it[1]), float(it[2])) for j, it in enumerate(items)]
        return self._with_life(self._emit(), pushed)

    def finish(self) -> Chunk:
        """No more phones: the rest of the frames (the last two phones and what waited on them)."""
        if not self._done:
            if self._t0 is None:
                raise InputError("the phone sequence is empty")
            self._s.finish()
            self._done = True
            chunk = self._emit()
            if self.life is not None:
                chunk.life = self.life.finish()
            return chunk
        return self._emit()

    def _with_life(self, chunk: Chunk, pushed) -> Chunk:
        if self.life is not None:
            parts = [self.life.push(p, a, b) for p, a, b in pushed]
            live = [c for c in parts if len(c)]
            if live:
                tracks = [c.track for c in live]
                chunk.life = LifeChunk(live[0].start, _concat(tracks))
            else:
                chunk.life = parts[-1]
        return chunk

    def _check(self, phone, start, end, i: int, prev_end):
        if self._done:
            raise InputError("the stream is finished: no more phones")
        pid = phone_id(phone, i)
        name = phones.PHONES[pid]
        try:
            a, b = float(start), float(end)
        except (TypeError, ValueError):
            raise InputError(f"phone {i} ({name}): start and end must be numbers, got {start!r}, {end!r}") from None
        if not (math.isfinite(a) and math.isfinite(b)):
            raise InputError(f"phone {i} ({name}): start and end must be finite numbers, got {a}, {b}")
        if not b > a:
            raise InputError(
                f"phone {i} ({name}): ends at {b:.4f} s, not after its start {a:.4f} s (times must increase)"
            )
        if prev_end is None:
            if a < 0:
                raise InputError(f"phone 0 ({name}): starts at {a:.4f} s, before time 0")
        elif abs(a - prev_end) > CONTIGUITY_TOLERANCE_S:
            raise InputError(
                f"phone {i} ({name}) starts at {a:.4f} s but phone {i - 1} ends at {prev_end:.4f} s "
                "(phones must be contiguous and in time order)"
            )
        elif not b > prev_end:
            raise InputError(f"phone {i} ({name}): ends at {b:.4f} s, not after the previous phone's end")
        return pid, b

    def _push_one(self, phone, start, end) -> None:
        i = self.n_phones
        pid, b = self._check(phone, start, end, i, self._end)
        try:
            if self._t0 is None:
                self._s.push_first(pid, float(start), b)
            else:
                self._s.push(pid, b)
        except ValueError as exc:
            raise InputError(str(exc)) from None
        if self._t0 is None:
            self._t0 = float(start)
            self._bounds.append(self._t0)
        self._names.append(phones.PHONES[pid])
        self._ids.append(pid)
        self._bounds.append(b)
        self._end = b

    # -- output --------------------------------------------------------------------------------
    def _blend_final(self, new: np.ndarray) -> np.ndarray:
        """Unit-selection frames in, the blended frames that are final out (the learned model's
        look-ahead; all of them once the stream is finished)."""
        model = self._model
        assert model is not None and self._t0 is not None and self._end is not None
        if len(new):
            self._pending = np.concatenate([self._pending, new]) if len(self._pending) else new
        have = self._pending0 + len(self._pending)
        if self._done:
            upto = have
        else:
            ok = math.floor((self._end - self.lookahead_s - self._t0) * self.rate - 1e-9) + 1
            upto = min(have, max(self._pending0, ok))
        n = upto - self._pending0
        if n <= 0:
            return self._pending[:0]
        ids = np.array(self._ids, np.uint8)
        bounds = np.array(self._bounds, np.float64)
        w, gate = float(self.options.w_model), float(self.options.model_gate)
        kw: dict = {}
        if gate > 0:
            # The coverage gate: per-phone weights from the levels known so far; a frame waits
            # until the levels of the phones within GATE_CROSSFADE_S after it are known.
            levels = self._s.phone_levels
            if not self._done:
                unknown = np.flatnonzero(levels < 0)
                if len(unknown):
                    edge = bounds[unknown[0]] - sliding_window.GATE_CROSSFADE_S
                    upto = min(upto, max(self._pending0, math.floor((edge - self._t0) * self.rate - 1e-9) + 1))
                    n = upto - self._pending0
                    if n <= 0:
                        return self._pending[:0]
            sub = self.generator.substitute
            kw = {
                "phone_weights": sliding_window.gate_phone_weights(levels, sub[ids] != ids, w, gate),
                "crossfade": sliding_window.GATE_CROSSFADE_S,
            }
            w = 1.0
        out = np.array(self._pending[:n], np.float32, order="C")
        model.native().blend(
            ids,
            bounds,
            self.rate,
            w,
            out=out,
            f0=self._pending0,
            f1=upto,
            silence_ramp=sliding_window.SILENCE_RAMP_S,
            **kw,
        )
        self._pending = self._pending[n:]
        self._pending0 = upto
        return out

    def _emit(self) -> Chunk:
        new = self._s.take()
        if self._model is not None and self._t0 is not None:
            new = self._blend_final(new)
        if len(new):
            self._buf = np.concatenate([self._buf, new]) if len(self._buf) else new
            self._n300 += len(new)
        fps, rate, M = self.fps, self.rate, SPLINE_MARGIN
        k0 = self._next
        if self._done:
            assert self._end is not None  # finish() refuses an empty stream
            k1 = max(1, int(math.ceil(self._end * fps - 1e-6)))
        elif self._t0 is None or self._n300 == 0:
            k1 = k0
        else:
            # frame k is final when floor((k / fps - t0) * rate) + M + 2 <= frames final
            ok = lambda k: math.floor((k / fps - self._t0) * rate) + M + 2 <= self._n300  # noqa: E731
            k1 = max(k0, int(math.floor((self._t0 + (self._n300 - M - 2) / rate) * fps)) - 1)
            while k1 > k0 and not ok(k1 - 1):
                k1 -= 1
            while ok(k1):
                k1 += 1
        if k1 <= k0:
            return Chunk(k0, self._shape(np.empty((0, self._K), np.float32)), fps)
        t0 = self._t0
        assert t0 is not None  # frames become final only once a phone is pushed
        times = np.arange(k0, k1) / fps - t0
        x0 = math.floor(times[0] * rate)
        x1 = math.floor(times[-1] * rate)
        w0 = max(0, x0 - M)
        w1 = min(self._n300, x1 + M + 2)
        if w1 - w0 < 3:
            w0 = max(0, w1 - 3)
        y = self._buf[w0 - self._buf0 : w1 - self._buf0]
        if len(y) < 3:  # an utterance of < 3 frames at 300 Hz: as Motion.at_fps
            y = np.concatenate([y, np.repeat(y[-1:], 3 - len(y), 0)])
        out = _core.spline_at_times(np.ascontiguousarray(y), rate, times - w0 / rate)
        self._next = k1
        # keep what later frames' windows reach
        keep = max(0, min(math.floor((k1 / fps - t0) * rate) - M - 1, self._n300 - 3)) if not self._done else w1
        if keep > self._buf0:
            self._buf = self._buf[keep - self._buf0 :]
            self._buf0 = keep
        return Chunk(k0, self._shape(out), fps)

    def _shape(self, pcs: np.ndarray) -> np.ndarray:
        if not self.points:
            return pcs
        if len(pcs) == 0:
            return np.empty((0, len(self.generator.db.mean) // 3, 3), np.float32)
        return self.generator.db.points(pcs)


def _concat(tracks):
    return LifeTrack.concat(tracks)


@dataclass
class SentenceFrames:
    """One sentence of a `TalkingHead.stream`: its utterance, its frames, where it starts."""

    index: int
    utterance: object  # head.Utterance (sound, timing, motion)
    offset_s: float  # start of this sentence in the whole text's audio
    frames: np.ndarray  # (n, K) PCs or (n, P, 3) points at fps, from the sentence's time 0
    fps: float
    life: object = None  # motion.life.LifeTrack at fps, one frame per frame (None: the utterance has none)


def stream_utterances(utterances, fps: float = 25.0, points: bool = False):
    """Utterances (an iterator, consumed lazily) -> SentenceFrames, one at a time."""
    fps = check_fps(fps)
    offset = 0.0
    for i, utt in enumerate(utterances):
        frames = utt.motion.points(fps) if points else utt.motion.at_fps(fps)
        life = getattr(utt, "life", None)
        yield SentenceFrames(i, utt, offset, frames, fps, None if life is None else life.resampled(fps, len(frames)))
        offset += utt.duration
