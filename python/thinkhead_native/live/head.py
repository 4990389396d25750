"""The live head: live phones into the motion stream, with the face relaxed to rest in pauses.

    live = LiveHead(TalkingHead(), fps=25)          # or speech.recognise.LivePhones for the phones alone
    for samples in microphone_chunks():             # int16 (or float32 in [-1, 1]) at 16 kHz
        show(live.push(samples).frames)             # motion.stream.Chunk: the frames now final
    show(live.finish().frames)

See docs/live.md for how the phones are found, the latency budget and the measured accuracy.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import phones as ph
from ..errors import InputError
from ..face.head.renderer import phones_at
from ..motion.life import LifeTrack
from ..motion.life_generator import LifeChunk, LifeGenerator, LifeStream
from ..motion.stream import Chunk, MotionStream
from ..speech.recognise import RATE, LivePhones

#: A silence relaxes the face to rest over this time (s).
REST_RAMP_S = 0.2


@dataclass
class LiveStats:
    """Latency of the frames a LiveHead delivered while audio was still coming (not at finish).

    audio_s[i]: seconds of audio pushed when frame `frame[i]` came out, minus the frame's time
    (what the algorithm waits for; add the chunk's own duration for a microphone's buffering
    and the compute time, `wall_s`, for the whole delay).
    """

    frame: list = field(default_factory=list)
    audio_s: list = field(default_factory=list)
    wall: list = field(default_factory=list)  # perf_counter when the frame came out

    def summary(self) -> dict:
        if not self.audio_s:
            return {"frames": 0}
        a = np.asarray(self.audio_s)
        return {
            "frames": len(a),
            "mean_s": round(float(a.mean()), 4),
            "p95_s": round(float(np.percentile(a, 95)), 4),
            "max_s": round(float(a.max()), 4),
        }


class LiveHead:
    """Audio chunks in, face frames out: LivePhones into `TalkingHead.motion_stream()`.

    push(samples) -> stream.Chunk of the frames now final (PCs, or points with points=True, at
    `fps`); finish() -> the rest, to the end of the audio. `phones` is the LivePhones object,
    `stats` the latency of every frame delivered before finish().

    Silence: an ongoing silence reaches the motion stream in pieces (SIL, SIL, ...), which the
    generator would animate like short pauses inside a sentence (lips half open). So inside a
    run of silence the frames are blended towards the database's rest face (`MotionDatabase.rest_pcs`), with
    weight min((t - run start) / REST_RAMP_S, (run end - t) / REST_RAMP_S) clipped to [0, 1]
    (1 from the very start of the audio and up to its end): a pause of a few hundred ms relaxes
    the face, the stream's own motion is kept at the edges, where lips leave or prepare speech.
    The run's end is the latest SIL known when the frame comes out (2 phones ahead, see motion/stream.py).
    The learned model is off here (w_model 0): its 435 ms look-ahead would add about 200 ms to
    the live latency (docs/live.md).

    Life: each chunk's `life` (a LifeChunk with the chunk's own start and length, or None when
    the head's life is all off) holds the blinks, gaze and head motion of its frames. They come
    from a LifeStream with no look-ahead of its own (lookahead_s 0), so they never hold a frame
    back: the blinks are decided without knowing whether a phrase ends within the next 0.75 s
    (docs/live.md, "Life and latency").
    """

    #: Set by `feed_live` (and `run_live`): the perf_counter() time its first chunk of audio started.
    start_wall: float

    def __init__(self, head, fps: float = 25.0, points: bool = False, **phone_options):
        self.head = head
        self.phones = LivePhones(**phone_options)
        self.stream = MotionStream(head, fps, False, life=False, w_model=0.0)
        self.points = bool(points)
        self.fps = self.stream.fps
        self.rest = head.db.rest_pcs()
        self.stats = LiveStats()
        self._finished = False
        gen = getattr(head, "life_generator", None)
        on = isinstance(gen, LifeGenerator) and (gen.options.blink or gen.options.gaze or gen.options.head_motion)
        self.life = LifeStream(gen, self.fps, lookahead_s=0.0) if isinstance(gen, LifeGenerator) and on else None
        self._life_parts: list[LifeTrack] = []  # life frames made but not yet handed out
        self._life0 = 0  # the first of them

    def _life_for(self, start: int, n: int) -> LifeChunk | None:
        """The life of frames start .. start + n - 1 (made ahead of them: no look-ahead)."""
        if self.life is None:
            return None
        have = sum(t.n_frames for t in self._life_parts)
        track = LifeTrack.concat(self._life_parts) if self._life_parts else LifeTrack.still(0, self.fps)
        if self._life0 != start:
            raise AssertionError(f"life frames start at {self._life0}, the face frames at {start}")
        # At the very end the face may have a frame more than the life (rounding): hold the last.
        out = track.fitted(n) if have < n else track.cut(0, n)
        rest = track.cut(n, have) if have > n else None
        self._life_parts = [rest] if rest is not None else []
        self._life0 = start + n
        return LifeChunk(start, out)

    def _push_life(self, timing, final: bool = False) -> None:
        if self.life is None:
            return
        parts = [self.life.push(p, a, b) for p, a, b in timing]
        if final:
            parts.append(self.life.finish())
        self._life_parts += [c.track for c in parts if len(c)]

    def _relax(self, chunk):
        n = len(chunk)
        pcs = chunk.frames
        if n:
            known = self.phones.phones
            ends = np.array([e for _, _, e in known])
            sil = np.array([p == ph.SIL for p, _, _ in known])
            t = np.arange(chunk.start, chunk.end) / self.fps
            j = np.minimum(np.searchsorted(ends, t, side="right"), len(known) - 1)
            w = np.zeros(n)
            for i in np.flatnonzero(sil[j]):
                a = b = j[i]
                while a > 0 and sil[a - 1]:
                    a -= 1
                while b + 1 < len(known) and sil[b + 1]:
                    b += 1
                lead = math.inf if a == 0 else t[i] - known[a][1]
                tail = math.inf if (self._finished and b == len(known) - 1) else ends[b] - t[i]
                w[i] = min(1.0, max(0.0, min(lead, tail) / REST_RAMP_S))
            if w.any():
                pcs = pcs + w[:, None].astype(np.float32) * (self.rest[None, :] - pcs)
        if self.points:
            pcs = self.head.db.points(pcs) if n else np.empty((0, len(self.head.db.mean) // 3, 3), np.float32)
        return Chunk(chunk.start, pcs, chunk.fps, chunk.life)

    def _with_life(self, chunk: Chunk) -> Chunk:
        chunk.life = self._life_for(chunk.start, len(chunk))
        return chunk

    def push(self, samples):
        new = self.phones.push(samples)
        self._push_life(new)
        chunk = self._relax(self._with_life(self.stream.push_timing(new)))
        now, t = time.perf_counter(), self.phones.time
        for k in range(chunk.start, chunk.end):
            self.stats.frame.append(k)
            self.stats.audio_s.append(t - k / self.fps)
            self.stats.wall.append(now)
        return chunk

    def finish(self):
        if self.phones.time == 0:
            raise InputError("no audio was pushed: nothing to animate")
        if self._finished:
            return self._relax(self._with_life(self.stream.finish()))
        rest = self.phones.finish()
        self._push_life(rest, final=True)
        a = self.stream.push_timing(rest)
        self._finished = True
        b = self.stream.finish()
        return self._relax(self._with_life(Chunk(a.start, np.concatenate([a.frames, b.frames]), a.fps)))

    def head_frames(self, chunk: Chunk) -> list:
        """(head vertices, phone, 4x4 model matrix or None) per frame of a points chunk: the
        points retargeted onto the whole head as `TalkingHead.head_frames` does, its lids, eyes
        and pose from the chunk's life."""
        if not len(chunk):
            return []
        _, retarget, rest_points = self.head.head_model()
        head_life = self.head.head_life
        _, verts = retarget.combined_frames(retarget.displacements(chunk.frames, rest_points))
        known = self.phones.phones
        names = [p for p, _, _ in known]
        bounds = [known[0][1]] + [e for _, _, e in known] if known else [0.0]
        phones = phones_at(names, bounds, chunk.times)
        life = None if chunk.life is None else chunk.life.track
        if life is None:
            return [(v, phone, None) for v, phone in zip(verts, phones)]
        out = []
        for k, (v, phone) in enumerate(zip(verts, phones)):
            moved, pose = head_life.frame(life, k, v)
            out.append((moved, phone, pose))
        return out


def run_live(
    head,
    samples,
    chunk_s: float = 0.16,
    fps: float = 25.0,
    points: bool = False,
    realtime: bool = False,
    on_frames=None,
    **phone_options,
):
    """Feed int16 samples at 16 kHz through a LiveHead in chunks of `chunk_s` (paced at real
    time with realtime=True) -> (LiveHead, all frames). on_frames(chunk) sees every chunk."""
    lh = LiveHead(head, fps, points, **phone_options)
    return lh, feed_live(lh, samples, chunk_s, realtime, on_frames)


def feed_live(lh: LiveHead, samples, chunk_s: float = 0.16, realtime: bool = False, on_frames=None) -> np.ndarray:
    """Feed int16 samples at 16 kHz through the LiveHead `lh` in chunks of `chunk_s` (see
    run_live) -> all frames; sets lh.start_wall."""
    if not 0.01 <= float(chunk_s) <= 10:
        raise InputError(f"chunk length must be between 0.01 and 10 s, got {chunk_s}")
    step = int(round(float(chunk_s) * RATE))
    parts = []
    t0 = time.perf_counter()
    for k in range(0, len(samples), step):
        if realtime:  # the chunk starting at sample k is complete when its last sample is spoken
            delay = t0 + (k + min(step, len(samples) - k)) / RATE - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        c = lh.push(samples[k : k + step])
        parts.append(c)
        if on_frames is not None and len(c):
            on_frames(c)
    c = lh.finish()
    parts.append(c)
    if on_frames is not None and len(c):
        on_frames(c)
    lh.start_wall = t0
    return np.concatenate([p.frames for p in parts])
