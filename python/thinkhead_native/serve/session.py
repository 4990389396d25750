"""One client connection: its messages in, its utterances streamed out, with bounded queues.

Three tasks a session: the reader (parses, rate-limits, answers errors, handles stop at once),
the speaker (one utterance at a time from a bounded queue of requests, sentence by sentence
from the worker) and the sender (one bounded queue of outgoing messages; `websocket.send`
waits while the client's socket is full). A slow client therefore fills the outgoing queue,
the speaker waits for room before it asks the worker for the next sentence, and nothing grows
without bound. Barge-in ("stop") marks the utterance stopped: the sender drops what is queued
for it, the speaker stops after the sentence in hand, and "end" (reason "stopped") goes out
at once.
"""

from __future__ import annotations

import asyncio
import itertools
import logging
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..speech.tts import words_of
from . import protocol as P
from .worker import HeadWorker, SentencePayload, viseme_of

log = logging.getLogger("thinkhead_native.serve")

AUDIO_CHUNK_S = 0.2  # audio (and the frames beside it) per message pair
OUT_QUEUE = 32  # outgoing messages held per session
PENDING_UTTERANCES = 4  # say/timing requests waiting behind the one being spoken
RATE_PER_S = 20.0  # client messages a second, on average ...
RATE_BURST = 40.0  # ... with bursts up to this many


@dataclass
class Limits:
    out_queue: int = OUT_QUEUE
    pending: int = PENDING_UTTERANCES
    rate_per_s: float = RATE_PER_S
    rate_burst: float = RATE_BURST

    def to_dict(self) -> dict:
        return {
            "message_bytes": P.MAX_MESSAGE_BYTES,
            "text_chars": P.SCHEMAS["client"]["say"]["properties"]["text"]["maxLength"],
            "phones": P.MAX_PHONES,
            "pending_utterances": self.pending,
            "messages_per_s": self.rate_per_s,
            "burst": self.rate_burst,
        }


@dataclass
class _Utterance:
    id: str
    request: object
    motion: tuple
    stopped: bool = False
    ended: bool = False
    sentences: int = 0
    duration_s: float = 0.0


@dataclass
class _Bucket:
    rate: float
    burst: float
    level: float = 0.0
    stamp: float = field(default_factory=time.monotonic)

    def __post_init__(self):
        self.level = self.burst

    def take(self) -> bool:
        now = time.monotonic()
        self.level = min(self.burst, self.level + (now - self.stamp) * self.rate)
        self.stamp = now
        if self.level >= 1.0:
            self.level -= 1.0
            return True
        return False


_session_numbers = itertools.count(1)


def _round(a: np.ndarray, digits: int = 4) -> list:
    return np.round(np.asarray(a, np.float64), digits).tolist()


class Session:
    def __init__(self, websocket, worker: HeadWorker, fps: float, limits: Limits | None = None):
        self.ws = websocket
        self.worker = worker
        self.limits = limits or Limits()
        self.fps = fps
        self.motion: tuple = P.DEFAULT_MOTION
        self.id = f"s{next(_session_numbers)}"
        self._out: asyncio.Queue = asyncio.Queue(self.limits.out_queue)
        self._requests: asyncio.Queue = asyncio.Queue(self.limits.pending)
        self._current: _Utterance | None = None
        self._stopped_ids: set[str] = set()
        self._bucket = _Bucket(self.limits.rate_per_s, self.limits.rate_burst)
        self._ids = itertools.count(1)
        self._limited = False  # in a rate-limited episode (one error tells the client)
        self._owed: dict | None = None  # an error the full queue could not take, sent next

    # -- sending
    async def _put(self, msg: dict, uid: str | None = None) -> None:
        await self._out.put((uid, msg))

    async def _sender(self) -> None:
        while True:
            uid, msg = await self._out.get()
            if uid is not None and uid in self._stopped_ids and msg["type"] != "end":
                continue  # barge-in: what was queued for a stopped utterance is dropped
            await self.ws.send(P.dumps(msg))
            if self._owed is not None:
                owed, self._owed = self._owed, None
                await self.ws.send(P.dumps(owed))

    def _put_now(self, msg: dict, owed: bool = False) -> None:
        """For the reader's answers: never waits on a slow client. When the queue is full the
        answer is dropped (a pong), or (owed) kept as the one message sent after the next."""
        try:
            self._out.put_nowait((None, msg))
        except asyncio.QueueFull:
            if owed:
                self._owed = msg
            else:
                log.info("%s: outgoing queue full, %s dropped", self.id, msg["type"])

    # -- the connection
    async def run(self) -> None:
        await self._put(
            {
                "type": "ready",
                "version": P.PROTOCOL_VERSION,
                "server": "thinkhead-native",
                "session": self.id,
                "fps": self.fps,
                "motion": list(self.motion),
                "pcs": self.worker.n_pcs,
                "arkit": self.worker.arkit_names,
                "limits": self.limits.to_dict(),
            }
        )
        tasks = [asyncio.create_task(self._sender()), asyncio.create_task(self._speaker())]
        try:
            async for raw in self.ws:
                self._on_message(raw)
        finally:
            for t in tasks:
                t.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)

    def _on_message(self, raw) -> None:
        if not self._bucket.take():
            if not self._limited:  # one error an episode, not one per refused message
                self._limited = True
                self._put_now(P.error("rate_limited", f"more than {self.limits.rate_per_s:g} messages a second"), True)
            return
        self._limited = False
        try:
            msg = P.parse_client_message(raw)
        except P.ProtocolError as exc:
            self._put_now(P.error(exc.code, exc.message, exc.id))
            return
        if isinstance(msg, P.Hello):
            if msg.motion is not None:
                self.motion = msg.motion
            if msg.fps is not None:
                self.fps = msg.fps
        elif isinstance(msg, (P.Say, P.Timing)):
            motion = msg.motion if msg.motion is not None else self.motion
            try:
                self._requests.put_nowait(_Utterance(msg.id, msg, motion))
            except asyncio.QueueFull:
                self._put_now(P.error("busy", f"{self.limits.pending} utterances already waiting", msg.id))
        elif isinstance(msg, P.Stop):
            self._stop(msg.id)
        elif isinstance(msg, P.Ping):
            self._put_now({"type": "pong", "nonce": msg.nonce})

    def _stop(self, uid: str | None) -> None:
        """Barge-in: the utterance `uid` (None: the current one and every waiting one) stops now."""
        victims: list[_Utterance] = []
        if self._current is not None and (uid is None or self._current.id == uid):
            victims.append(self._current)
        kept: list[_Utterance] = []
        while not self._requests.empty():
            u = self._requests.get_nowait()
            (victims if uid is None or u.id == uid else kept).append(u)
        for u in kept:
            self._requests.put_nowait(u)
        for u in victims:
            u.stopped = True
            self._stopped_ids.add(u.id)
            if not u.ended:
                u.ended = True
                self._put_now(self._end(u, "stopped"))

    @staticmethod
    def _end(u: _Utterance, reason: str) -> dict:
        return {
            "type": "end",
            "id": u.id,
            "reason": reason,
            "sentences": u.sentences,
            "duration_s": round(u.duration_s, 6),
        }

    # -- speaking
    async def _speaker(self) -> None:
        while True:
            u = await self._requests.get()
            self._stopped_ids.discard(u.id)  # an id may be reused after its utterance ended
            self._current = u
            try:
                await self._speak(u)
            finally:
                self._current = None

    async def _speak(self, u: _Utterance) -> None:
        arkit = "arkit" in u.motion
        req = u.request
        if isinstance(req, P.Say):
            source = self.worker.sentences(req.text, self.fps, arkit)
        else:
            assert isinstance(req, P.Timing)
            source = self.worker.timing(req.phones, self.fps, arkit)
        reason = "done"
        try:
            async for p in source:
                if u.stopped:
                    break
                await self._send_sentence(u, p)
                u.sentences += 1
                u.duration_s = p.offset_s + p.duration_s
                if u.stopped:
                    break
        except InputError as exc:
            await self._put(P.error("bad_input", str(exc), u.id))
            reason = "error"
        except Exception:
            log.exception("%s: utterance %s failed", self.id, u.id)
            await self._put(P.error("internal", "the server could not make this utterance", u.id))
            reason = "error"
        finally:
            await source.aclose()
        if not u.ended:
            u.ended = True
            await self._put(self._end(u, reason))

    async def _send_sentence(self, u: _Utterance, p: SentencePayload) -> None:
        await self._put(
            {
                "type": "sentence",
                "id": u.id,
                "index": p.index,
                "offset_s": round(p.offset_s, 6),
                "duration_s": round(p.duration_s, 6),
                "text": p.text,
                "words": words_of(p.text) if p.text else [],
                # added within version 1: old clients read "words" as before
                "word_times": [{"word": w, "start": round(a, 4), "end": round(b, 4)} for w, a, b in p.words],
                "phones": [
                    {"phone": ph, "viseme": viseme_of(ph), "start": round(a, 4), "end": round(b, 4)}
                    for ph, a, b in p.phones
                ],
                "rate": p.rate,
                "frames": len(p.pcs),
            },
            u.id,
        )
        fps, n = p.fps, len(p.pcs)
        pcm = None if p.samples is None else np.ascontiguousarray(p.samples, "<i2")
        step = max(1, round(AUDIO_CHUNK_S * fps))
        for first in range(0, max(n, 1), step):
            if u.stopped:
                return
            t_start, t_stop = first / fps, (first + step) / fps
            if pcm is not None and p.rate:
                a = round(t_start * p.rate)
                b = len(pcm) if first + step >= n else round(t_stop * p.rate)
                if b > a:
                    await self._put(P.audio(u.id, p.index, p.offset_s + a / p.rate, p.rate, pcm[a:b].tobytes()), u.id)
            frames = []
            for i in range(first, min(first + step, n)):
                f = {
                    "t": round(p.offset_s + i / fps, 6),
                    "head": _round(p.head_pose[i]),
                    "blink": _round(p.blink[i]),
                    "gaze": _round(p.gaze[i]),
                }
                if "pcs" in u.motion:
                    f["pcs"] = _round(p.pcs[i])
                if p.arkit is not None:
                    f["arkit"] = _round(p.arkit[i])
                frames.append(f)
            if frames:
                await self._put(
                    {"type": "frames", "id": u.id, "index": p.index, "fps": fps, "first": first, "frames": frames}, u.id
                )
