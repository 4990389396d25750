"""Live phone recognition: audio chunks in, timed phones out as soon as they are final, no transcript.

    lp = LivePhones()                         # pocketsphinx allphone decoder, 16 kHz mono
    for samples in microphone_chunks():       # int16 (or float32 in [-1, 1])
        new = lp.push(samples)                # [(phone, start_s, end_s), ...] newly final
    rest = lp.finish()

pocketsphinx 5 decodes the audio in *allphone* mode (a phone loop weighted by its shipped phone
trigram model); a phone is final once it ends `LAG_FRAMES` 10 ms frames behind the decoder's
newest frame, and an energy gate turns phones too close to the noise floor into SIL. The rules,
the constants and what they were measured on are in docs/live.md. pocketsphinx (the ``align``
extra) is imported when the first recogniser is made.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .. import phones as ph
from ..errors import InputError, ToolError

RATE = 16000
FRAME_S = 0.01
HOP = 160  # samples per 10 ms frame
LAG_FRAMES = 10  # a phone is final when it ends more than this many frames before the newest
LW = 3.0  # phone-LM weight (pocketsphinx's default 6.5 is for words; measured, docs/live.md)
GATE_DB = 15.0  # a phone this close to the noise floor (its loudest frame) is silence
RESTART_SIL_S = 0.5  # emitted silence after which the decoder's utterance is restarted
MAX_UTT_S = 20.0  # longest decoder utterance without a pause
SIL_PIECE_FRAMES = 5  # an ongoing silence is emitted in pieces of at least this many frames
MAX_CHUNK_S = 60.0


def decoder(lw: float, cmninit: str | None = None):
    try:
        from pocketsphinx import Decoder, get_model_path  # the align extra: imported when first used
    except ImportError:  # pragma: no cover
        raise ToolError("pocketsphinx is not installed: pip install 'thinkhead-native[align]'") from None
    mp = Path(get_model_path())
    hmm, plm = mp / "en-us" / "en-us", mp / "en-us" / "en-us-phone.lm.bin"
    if not plm.is_file():  # pragma: no cover - shipped with the package
        raise ToolError(f"{plm}: pocketsphinx's phone language model is missing")
    kw = {} if cmninit is None else {"cmninit": str(cmninit)}
    try:
        return Decoder(
            hmm=str(hmm),
            allphone=str(plm),
            lm=None,
            lw=float(lw),
            samprate=RATE,
            bestpath=False,
            loglevel="FATAL",
            **kw,
        )
    except (RuntimeError, ValueError) as exc:
        raise InputError(f"pocketsphinx refused the live decoder's settings ({exc})") from None


def as_int16(samples, rate: int | None = None, expected_rate: int = RATE) -> np.ndarray:
    """Check one chunk of audio: 1-D int16, or float32/float64 in [-1, 1], finite -> int16."""
    if rate is not None and int(rate) != expected_rate:
        raise InputError(f"audio at {rate} Hz: live input must be {expected_rate} Hz mono (resample it first)")
    a = np.asarray(samples)
    if a.dtype not in (np.int16, np.float32, np.float64):
        raise InputError(f"audio chunk must be int16 or float32 samples, got {a.dtype}")
    if a.ndim == 2 and 1 in a.shape:
        a = a.reshape(-1)
    if a.ndim != 1:
        raise InputError(f"audio chunk must be 1-D mono samples, got shape {a.shape}")
    if a.dtype == np.int16:
        return a
    if a.size and not np.all(np.isfinite(a)):
        bad = int(np.flatnonzero(~np.isfinite(a))[0])
        raise InputError(f"audio chunk has a non-finite sample ({a[bad]}) at index {bad}")
    if a.size and float(np.max(np.abs(a))) > 1.0 + 1e-6:
        raise InputError(
            f"float audio must lie in [-1, 1], got a sample of {float(np.max(np.abs(a))):.4g} "
            "(int16-scaled floats? pass int16)"
        )
    return np.clip(np.round(a * 32767.0), -32768, 32767).astype(np.int16)


def frame_db(x: np.ndarray) -> np.ndarray:
    """Energy in dB of consecutive 10 ms frames (pre-emphasised), one value a frame."""
    n = x.size // HOP
    if n == 0:
        return np.empty(0)
    y = x[: n * HOP].astype(np.float64)
    y = np.append(y[0], y[1:] - 0.97 * y[:-1])
    return 10 * np.log10(np.mean(y.reshape(n, HOP) ** 2, axis=1) + 1.0)


class LivePhones:
    """Phones of live speech, as soon as they are final (docs/live.md, "How it works").

    push(samples) -> [(phone, start_s, end_s), ...] newly final; finish() -> the rest.
    lag_frames: the finality rule's lag (10 ms frames); gate_db: the energy gate (None: off);
    cmninit: the decoder's initial cepstral mean, e.g. `cmn` of an earlier session with the
    same speaker and microphone (pocketsphinx adapts it at each pause; a cold start is less
    accurate for the first sentence, see docs/live.md).
    """

    def __init__(
        self,
        rate: int = RATE,
        lag_frames: int = LAG_FRAMES,
        lw: float = LW,
        gate_db: float | None = GATE_DB,
        cmninit: str | None = None,
    ):
        if int(rate) != RATE:
            raise InputError(f"live input must be {RATE} Hz (pocketsphinx's en-us model), got {rate} Hz")
        if int(lag_frames) < 0:
            raise InputError(f"lag_frames must be >= 0, got {lag_frames}")
        self.rate = RATE
        self.lag_frames = int(lag_frames)
        self.gate_db = None if gate_db is None else float(gate_db)
        self._dec = decoder(lw, cmninit)
        self._dec.start_utt()
        self._utt0 = 0  # first frame (global, 10 ms) of the decoder's utterance
        self._utt_fed = 0  # samples fed into this utterance
        self._samples = 0  # samples pushed in all
        self._done_f = 0  # global frame up to which phones are emitted
        self._energy = np.empty(0)  # dB of every complete frame so far
        self._tail = np.empty(0, np.int16)  # samples not yet a whole frame (energy)
        self._recent = np.empty(0, np.int16)  # the last HOP samples pushed
        self._floor: float | None = None
        self._sil_run = 0  # frames of silence emitted at the end
        self.phones: list = []  # everything emitted: (phone, start_s, end_s)
        self.restarts = 0
        self.decode_seconds = 0.0
        self._finished = False

    @property
    def time(self) -> float:
        """Seconds of audio pushed so far."""
        return self._samples / self.rate

    @property
    def cmn(self) -> str:
        """The decoder's current cepstral mean (pass it as `cmninit` to a later session)."""
        return self._dec.get_cmn(False)

    @property
    def emitted_until(self) -> float:
        """End of the last emitted phone (s)."""
        return self._done_f * FRAME_S

    # -- input ---------------------------------------------------------------------------------
    def push(self, samples) -> list:
        if self._finished:
            raise InputError("the live input is finished: no more audio")
        a = as_int16(samples)
        if a.size > MAX_CHUNK_S * self.rate:
            raise InputError(f"audio chunk of {a.size / self.rate:.0f} s: push at most {MAX_CHUNK_S:.0f} s at a time")
        if a.size == 0:
            return []
        self._samples += a.size
        self._recent = np.concatenate([self._recent, a])[-HOP:]
        self._energy_of(a)
        t0 = time.perf_counter()
        self._dec.process_raw(a.tobytes(), False, False)
        self._utt_fed += a.size
        out = self._collect(final=False)
        if self._sil_run * FRAME_S >= RESTART_SIL_S or self._utt_fed >= MAX_UTT_S * self.rate:
            out += self._restart()
        self.decode_seconds += time.perf_counter() - t0
        return out

    def finish(self) -> list:
        """No more audio: the phones up to the last sample (SIL if nothing was said)."""
        if self._finished:
            return []
        self._finished = True
        t0 = time.perf_counter()
        self._dec.end_utt()
        out = self._collect(final=True)
        end_f = int(math.ceil(self._samples / HOP - 1e-9))
        if end_f > self._done_f:
            out += self._emit([(ph.SIL, self._done_f, end_f)])
        # the last phone ends at the last sample exactly
        if self.phones:
            p, s, _ = self.phones[-1]
            e = max(self._samples / self.rate, s + 1e-3)
            self.phones[-1] = (p, s, e)
            if out:
                out[-1] = (p, s, e)
        self.decode_seconds += time.perf_counter() - t0
        return out

    # -- internals -----------------------------------------------------------------------------
    def _energy_of(self, a: np.ndarray) -> None:
        x = np.concatenate([self._tail, a]) if self._tail.size else a
        n = (x.size // HOP) * HOP
        if n:
            e = frame_db(x[:n])
            self._energy = np.concatenate([self._energy, e])
            # the noise floor: a low percentile of everything heard (slowly rising if always loud)
            lo = float(np.percentile(self._energy[-3000:], 5))
            self._floor = lo if self._floor is None else min(self._floor + 0.01 * e.size, lo)
        self._tail = x[n:].copy()

    def _segments(self):
        """The decoder's segmentation, global frames [start, end), canonical names."""
        out = []
        cap = int(math.ceil(self._samples / HOP - 1e-9))  # never beyond the audio pushed
        for s in self._dec.seg() or ():
            try:
                name = ph.canonical(s.word)
            except InputError:
                name = ph.SIL  # a filler the phone set does not know
            a, b = self._utt0 + s.start_frame, min(cap, self._utt0 + s.end_frame + 1)
            if b > a:
                out.append((name, a, b))
        return out

    def _collect(self, final: bool) -> list:
        segs = self._segments()
        newest = self._utt0 + self._dec.n_frames() if not final else None
        limit = (newest - self.lag_frames) if newest is not None else None
        todo = []
        done = self._done_f
        for name, a, b in segs:
            if b <= done:
                continue
            a = max(a, done)
            if limit is not None and b > limit:
                # the open phone: an ongoing silence is emitted up to the limit, in pieces
                if name == ph.SIL and limit - a >= SIL_PIECE_FRAMES:
                    todo.append((name, a, limit))
                break
            todo.append((name, a, b))
            done = b
        return self._emit(todo)

    def _gate(self, name: str, a: int, b: int) -> str:
        if name == ph.SIL or self.gate_db is None or self._floor is None:
            return name
        e = self._energy[a:b]
        if e.size and float(e.max()) < self._floor + self.gate_db:
            return ph.SIL
        return name

    def _emit(self, todo) -> list:
        out = []
        for name, a, b in todo:
            if b <= self._done_f:
                continue
            a = self._done_f
            name = self._gate(name, a, b)
            seg = (name, round(a * FRAME_S, 6), round(b * FRAME_S, 6))
            out.append(seg)
            self.phones.append(seg)
            self._done_f = b
            self._sil_run = self._sil_run + (b - a) if name == ph.SIL else 0
        return out

    def _restart(self) -> list:
        """End the decoder's utterance (everything in it becomes final) and start a new one."""
        self._dec.end_utt()
        out = self._collect(final=True)
        g = self._samples // HOP
        if g > self._done_f:
            out += self._emit([(ph.SIL, self._done_f, g)])
        # the new utterance starts at frame g: the samples after g * HOP (< 10 ms) are fed again
        left = self._recent[self._recent.size - (self._samples - g * HOP) :]
        self._utt0 = g
        self._utt_fed = left.size
        self._sil_run = 0
        self.restarts += 1
        self._dec.start_utt()
        if left.size:
            self._dec.process_raw(left.tobytes(), False, False)
        return out
