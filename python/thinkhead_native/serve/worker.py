"""The one warm head, shared by every session through one worker thread.

TalkingHead is not thread-safe (one Festival process, one generator, one temporary folder), so
all work on it runs on a single thread (`ThreadPoolExecutor(max_workers=1)`): sessions submit
one sentence at a time, so a long paragraph of one session never holds the others back by more
than a sentence. A pool of heads would only pay on more cores: synthesis and motion are CPU
work under the GIL or in Festival, and this machine has two cores, one of them Festival's. To
use more cores run more server processes (docs/protocol.md, "Scaling out").
"""

from __future__ import annotations

import asyncio
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .. import phones as phone_set
from ..face.export import load_description, solve_blendshape_weights
from ..head import TalkingHead, Utterance


@dataclass
class SentencePayload:
    """One sentence made ready for the wire: sound, timing and the motion at the session's fps."""

    index: int
    text: str | None
    offset_s: float  # start of this sentence in the utterance's audio
    duration_s: float
    samples: np.ndarray | None  # int16 mono
    rate: int | None
    phones: list  # [(phone, start_s, end_s)] in the sentence's time
    fps: float
    pcs: np.ndarray  # (F, K)
    arkit: np.ndarray | None  # (F, S) in [0, 1]
    head_pose: np.ndarray  # (F, 6): yaw, pitch, roll (rad), x, y, z (mm)
    blink: np.ndarray  # (F, 2)
    gaze: np.ndarray  # (F, 2)
    seconds: float  # worker time spent on it
    words: tuple = ()  # [(word, start_s, end_s)] in the sentence's time, when the speech tells them


class HeadWorker:
    """Owns the TalkingHead; `sentences(...)` is an async iterator of SentencePayload."""

    def __init__(self, head: TalkingHead):
        self.head = head
        self.description = load_description()
        self.arkit_names = list(self.description.shape_names)
        self.n_pcs = int(head.db.n_pcs)
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="thinkhead-head")
        self.busy_seconds = 0.0
        self.sentences_made = 0

    async def run(self, fn, *args):
        return await asyncio.get_running_loop().run_in_executor(self._executor, fn, *args)

    def payload(
        self, utt: Utterance, index: int, offset: float, fps: float, arkit: bool, t0: float | None = None
    ) -> SentencePayload:
        """One utterance (a sentence) made ready for the wire; call it on the worker thread."""
        t0 = time.perf_counter() if t0 is None else t0
        pcs = utt.motion.at_fps(fps)
        n = len(pcs)
        weights = None
        if arkit:
            weights = np.clip(solve_blendshape_weights(self.head.face_motion(utt, fps), self.description), 0.0, 1.0)
        head_pose = np.zeros((n, 6), np.float32)
        blink = np.zeros((n, 2), np.float32)
        gaze = np.zeros((n, 2), np.float32)
        life = utt.life
        if life is not None and life.n_frames:
            # The track's frame nearest each of ours (it may run at another rate than the session's).
            idx = np.clip(np.round(np.arange(n) / fps * life.fps).astype(int), 0, life.n_frames - 1)
            head_pose = np.concatenate([life.head_rotation[idx], life.head_translation[idx]], axis=1)
            blink, gaze = life.blink[idx], life.gaze[idx]
        b = utt.motion.bounds
        segs = [(p, float(b[i]), float(b[i + 1])) for i, p in enumerate(utt.motion.phones)]
        elapsed = time.perf_counter() - t0
        self.busy_seconds += elapsed
        self.sentences_made += 1
        return SentencePayload(
            index,
            utt.text,
            offset,
            float(utt.duration),
            utt.samples,
            utt.rate,
            segs,
            fps,
            pcs,
            weights,
            head_pose,
            blink,
            gaze,
            elapsed,
            tuple((str(w), float(a), float(b)) for w, a, b in utt.words),
        )

    def _next_sentence(self, it, index: int, offset: float, fps: float, arkit: bool):
        t0 = time.perf_counter()
        utt = next(it, None)
        if utt is None:
            return None
        return self.payload(utt, index, offset, fps, arkit, t0)

    def _from_timing(self, segments, fps: float, arkit: bool):
        t0 = time.perf_counter()
        return self.payload(self.head.from_timing(list(segments)), 0, 0.0, fps, arkit, t0)

    async def sentences(self, text: str, fps: float, arkit: bool):
        """Text -> SentencePayload one sentence at a time (each one job on the worker thread)."""
        it = await self.run(self.head.say_sentences, text)
        index, offset = 0, 0.0
        try:
            while True:
                p = await self.run(self._next_sentence, it, index, offset, fps, arkit)
                if p is None:
                    return
                yield p
                index, offset = index + 1, offset + p.duration_s
        finally:
            await self.run(it.close)  # the generator is closed on the thread that runs it

    async def timing(self, segments, fps: float, arkit: bool):
        yield await self.run(self._from_timing, segments, fps, arkit)

    def close(self) -> None:
        self._executor.submit(self.head.close).result()
        self._executor.shutdown(wait=True)


def viseme_of(phone: str) -> str:
    return phone_set.VISEME_OF.get(phone, "SIL")
