"""A small asyncio client of the server (protocol.py): the tests and the benchmark use it.

    async with await Client.connect("ws://127.0.0.1:8765/ws", motion=["arkit"]) as c:
        result = await c.speak("Bin blue at f two now.")
    result.audio()          # int16 samples of the whole utterance
    result.frames           # every frame message's frames, in order (t, arkit, head, ...)

Every message received is kept with the monotonic time it arrived (`Result.arrivals`), so that
the time to first audio or frame and whether the stream kept real time can be measured.
"""

from __future__ import annotations

import asyncio
import itertools
import json
import time
from dataclasses import dataclass, field

import numpy as np
from websockets.asyncio.client import ClientConnection, connect

from . import protocol as P


@dataclass
class Result:
    """Everything one utterance brought back."""

    id: str
    sent_at: float  # time.monotonic() when the request went out
    messages: list = field(default_factory=list)
    arrivals: list = field(default_factory=list)  # time.monotonic() of each message
    end: dict | None = None
    errors: list = field(default_factory=list)

    def of(self, kind: str) -> list:
        return [m for m in self.messages if m["type"] == kind]

    @property
    def sentences(self) -> list:
        return self.of("sentence")

    @property
    def frames(self) -> list:
        return [f for m in self.of("frames") for f in m["frames"]]

    def audio(self) -> np.ndarray:
        chunks = [np.frombuffer(P.decode_audio(m), "<i2") for m in self.of("audio")]
        return np.concatenate(chunks) if chunks else np.zeros(0, np.int16)

    def first_arrival(self, kind: str) -> float | None:
        """Seconds from the request to the first message of `kind`."""
        for m, t in zip(self.messages, self.arrivals):
            if m["type"] == kind:
                return t - self.sent_at
        return None

    def lateness(self, buffer_s: float = 0.0) -> float:
        """The latest any audio chunk came against a playback that starts when the first chunk
        arrives (plus `buffer_s`): <= 0 means the stream kept real time."""
        audio = [(m, t) for m, t in zip(self.messages, self.arrivals) if m["type"] == "audio"]
        if not audio:
            return 0.0
        start = audio[0][1] + buffer_s
        return max(t - (start + m["start_s"]) for m, t in audio)


class Client:
    def __init__(self, ws: ClientConnection, ready: dict):
        self.ws = ws
        self.ready = ready
        self._ids = itertools.count(1)
        self._backlog: list[dict] = []

    @classmethod
    async def connect(cls, url: str, token: str | None = None, motion=None, fps: float | None = None, **kw) -> Client:
        if token:
            url += ("&" if "?" in url else "?") + "token=" + token
        ws = await connect(url, max_size=None, compression=None, **kw)
        ready = json.loads(await ws.recv())
        if ready.get("type") != "ready":
            raise ConnectionError(f"expected a ready message, got {ready!r}")
        c = cls(ws, ready)
        hello: dict = {"type": "hello", "version": P.PROTOCOL_VERSION}
        if motion is not None:
            hello["motion"] = list(motion)
        if fps is not None:
            hello["fps"] = fps
        if len(hello) > 2:
            await c.send(hello)
        return c

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc):
        await self.close()

    async def close(self) -> None:
        await self.ws.close()

    async def send(self, msg) -> None:
        await self.ws.send(msg if isinstance(msg, (str, bytes)) else json.dumps(msg))

    async def recv(self, timeout: float | None = 60.0) -> dict:
        if self._backlog:
            return self._backlog.pop(0)
        return json.loads(await asyncio.wait_for(self.ws.recv(), timeout))

    def new_id(self) -> str:
        return f"u{next(self._ids)}"

    async def say(self, text: str, id: str | None = None, motion=None) -> str:
        uid = id or self.new_id()
        msg: dict = {"type": "say", "id": uid, "text": text}
        if motion is not None:
            msg["motion"] = list(motion)
        await self.send(msg)
        return uid

    async def timing(self, phones, id: str | None = None, motion=None) -> str:
        uid = id or self.new_id()
        msg: dict = {"type": "timing", "id": uid, "phones": [list(p) for p in phones]}
        if motion is not None:
            msg["motion"] = list(motion)
        await self.send(msg)
        return uid

    async def stop(self, id: str | None = None) -> None:
        await self.send({"type": "stop", **({"id": id} if id else {})})

    async def collect(self, uid: str, sent_at: float | None = None, on_message=None, timeout: float = 120.0) -> Result:
        """Messages of utterance `uid` up to its end (others are kept for later `recv`)."""
        res = Result(uid, time.monotonic() if sent_at is None else sent_at)
        other = []
        deadline = time.monotonic() + timeout
        while True:
            msg = json.loads(await asyncio.wait_for(self.ws.recv(), max(0.01, deadline - time.monotonic())))
            now = time.monotonic()
            if msg.get("id") != uid:
                other.append(msg)
                continue
            if msg["type"] == "error":
                res.errors.append(msg)
            res.messages.append(msg)
            res.arrivals.append(now)
            if on_message is not None:
                await on_message(msg)
            if msg["type"] == "end":
                res.end = msg
                self._backlog.extend(other)
                return res

    async def speak(self, text: str, motion=None) -> Result:
        t0 = time.monotonic()
        uid = await self.say(text, motion=motion)
        return await self.collect(uid, t0)
