"""Live speech input: audio chunks in, timed phones and face frames out, no transcript.

    live = LiveHead(TalkingHead(), fps=25)          # or LivePhones() for the phones alone
    for samples in microphone_chunks():             # int16 (or float32 in [-1, 1]) at 16 kHz
        show(live.push(samples).frames)             # stream.Chunk: the frames now final
    show(live.finish().frames)

    python -m thinkhead_native.live speech.wav -o face.mp4 [--realtime] [--window]
    python -m thinkhead_native.live --evaluate /work/shared/corpus/grid-s1 -n 20

See docs/live.md for the latency budget and the measured accuracy.

How phones are found
--------------------
pocketsphinx 5 decodes the audio as it arrives in *allphone* mode: a phone loop over its
shipped US-English acoustic model, weighted by the shipped phone trigram model
(``en-us-phone.lm.bin``, language weight `LW`), no words and no transcript. After every
chunk the decoder's partial segmentation (``Decoder.seg()``, 10 ms frames) is read and

**the finality rule**: a phone is final once its last frame lies more than `LAG_FRAMES`
(10 frames, 0.1 s) behind the decoder's newest frame. The partial best path may still
change, but in practice only its last few phones do (the rule is a bet, so its results are
committed: a later change of mind about audio already emitted is ignored and the next phone
starts where the emitted ones end). A silence that is still going on is emitted in pieces
up to that same point, so that the face keeps moving (to rest) while nobody speaks.

Silence: the decoder's own ``SIL`` (and its noise phones ``+NSN+``, ``+SPN+`` ...) is SIL
(`phones.canonical`); in addition an energy gate turns a phone whose loudest 10 ms frame is
less than `GATE_DB` (15 dB) above the running noise floor (the quietest frames heard so far)
into SIL: clicks and breaths in a pause do not move the lips. After `RESTART_SIL_S` of
emitted silence the decoder's utterance is ended and a new one started (bounded memory and
time per chunk, and the live cepstral mean is updated); an utterance is also cut after
`MAX_UTT_S` without a pause.

Phones run from time 0 (the first sample pushed) contiguously to the audio pushed so far,
start and end on the 10 ms grid; `finish()` settles the rest up to the last sample.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import audio
from .. import phones as ph
from ..errors import InputError, ToolError

RATE = 16000
FRAME_S = 0.01
HOP = 160                  # samples per 10 ms frame
LAG_FRAMES = 10            # a phone is final when it ends more than this many frames before the newest
LW = 3.0                   # phone-LM weight (pocketsphinx's default 6.5 is for words; measured, docs/live.md)
GATE_DB = 15.0             # a phone this close to the noise floor (its loudest frame) is silence
RESTART_SIL_S = 0.5        # emitted silence after which the decoder's utterance is restarted
MAX_UTT_S = 20.0           # longest decoder utterance without a pause
SIL_PIECE_FRAMES = 5       # an ongoing silence is emitted in pieces of at least this many frames
MAX_CHUNK_S = 60.0
REST_RAMP_S = 0.2          # a silence relaxes the face to rest over this time (LiveHead)


def _decoder(lw: float, cmninit: str | None = None):
    try:
        from pocketsphinx import Decoder, get_model_path
    except ImportError:  # pragma: no cover
        raise ToolError("pocketsphinx is not installed: pip install 'thinkhead-native[align]'") from None
    from pathlib import Path

    mp = Path(get_model_path())
    hmm, plm = mp / "en-us" / "en-us", mp / "en-us" / "en-us-phone.lm.bin"
    if not plm.is_file():  # pragma: no cover - shipped with the package
        raise ToolError(f"{plm}: pocketsphinx's phone language model is missing")
    kw = {} if cmninit is None else {"cmninit": str(cmninit)}
    try:
        return Decoder(hmm=str(hmm), allphone=str(plm), lm=None, lw=float(lw), samprate=RATE,
                       bestpath=False, loglevel="FATAL", **kw)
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
        raise InputError(f"float audio must lie in [-1, 1], got a sample of {float(np.max(np.abs(a))):.4g} "
                         "(int16-scaled floats? pass int16)")
    return np.clip(np.round(a * 32767.0), -32768, 32767).astype(np.int16)


def _frame_db(x: np.ndarray) -> np.ndarray:
    """Energy in dB of consecutive 10 ms frames (pre-emphasised), one value a frame."""
    n = x.size // HOP
    if n == 0:
        return np.empty(0)
    y = x[:n * HOP].astype(np.float64)
    y = np.append(y[0], y[1:] - 0.97 * y[:-1])
    return 10 * np.log10(np.mean(y.reshape(n, HOP) ** 2, axis=1) + 1.0)


class LivePhones:
    """Phones of live speech, as soon as they are final (see the module docstring).

    push(samples) -> [(phone, start_s, end_s), ...] newly final; finish() -> the rest.
    lag_frames: the finality rule's lag (10 ms frames); gate_db: the energy gate (None: off);
    cmninit: the decoder's initial cepstral mean, e.g. `cmn` of an earlier session with the
    same speaker and microphone (pocketsphinx adapts it at each pause; a cold start is less
    accurate for the first sentence, see docs/live.md).
    """

    def __init__(self, rate: int = RATE, lag_frames: int = LAG_FRAMES, lw: float = LW,
                 gate_db: float | None = GATE_DB, cmninit: str | None = None):
        if int(rate) != RATE:
            raise InputError(f"live input must be {RATE} Hz (pocketsphinx's en-us model), got {rate} Hz")
        if int(lag_frames) < 0:
            raise InputError(f"lag_frames must be >= 0, got {lag_frames}")
        self.rate = RATE
        self.lag_frames = int(lag_frames)
        self.gate_db = None if gate_db is None else float(gate_db)
        self._dec = _decoder(lw, cmninit)
        self._dec.start_utt()
        self._utt0 = 0            # first frame (global, 10 ms) of the decoder's utterance
        self._utt_fed = 0         # samples fed into this utterance
        self._samples = 0         # samples pushed in all
        self._done_f = 0          # global frame up to which phones are emitted
        self._energy = np.empty(0)  # dB of every complete frame so far
        self._tail = np.empty(0, np.int16)   # samples not yet a whole frame (energy)
        self._recent = np.empty(0, np.int16)  # the last HOP samples pushed
        self._floor = None
        self._sil_run = 0         # frames of silence emitted at the end
        self.phones: list = []    # everything emitted: (phone, start_s, end_s)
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
            e = _frame_db(x[:n])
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
        left = self._recent[self._recent.size - (self._samples - g * HOP):]
        self._utt0 = g
        self._utt_fed = left.size
        self._sil_run = 0
        self.restarts += 1
        self._dec.start_utt()
        if left.size:
            self._dec.process_raw(left.tobytes(), False, False)
        return out


# ----------------------------------------------------------------------------------------------
# phones -> face


@dataclass
class LiveStats:
    """Latency of the frames a LiveHead delivered while audio was still coming (not at finish).

    audio_s[i]: seconds of audio pushed when frame `frame[i]` came out, minus the frame's time
    (what the algorithm waits for; add the chunk's own duration for a microphone's buffering
    and the compute time, `wall_s`, for the whole delay).
    """

    frame: list = field(default_factory=list)
    audio_s: list = field(default_factory=list)
    wall: list = field(default_factory=list)      # perf_counter when the frame came out

    def summary(self) -> dict:
        if not self.audio_s:
            return {"frames": 0}
        a = np.asarray(self.audio_s)
        return {"frames": len(a), "mean_s": round(float(a.mean()), 4),
                "p95_s": round(float(np.percentile(a, 95)), 4), "max_s": round(float(a.max()), 4)}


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
    The run's end is the latest SIL known when the frame comes out (2 phones ahead, see stream.py).
    """

    def __init__(self, head, fps: float = 25.0, points: bool = False, **phone_options):
        self.head = head
        self.phones = LivePhones(**phone_options)
        self.stream = head.motion_stream(fps, False)
        self.points = bool(points)
        self.fps = self.stream.fps
        self.rest = head.db.rest_pcs()
        self.stats = LiveStats()
        self._finished = False

    def _relax(self, chunk):
        from ..motion.stream import Chunk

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
        return Chunk(chunk.start, pcs, chunk.fps)

    def push(self, samples):
        new = self.phones.push(samples)
        chunk = self._relax(self.stream.push_timing(new))
        now, t = time.perf_counter(), self.phones.time
        for k in range(chunk.start, chunk.end):
            self.stats.frame.append(k)
            self.stats.audio_s.append(t - k / self.fps)
            self.stats.wall.append(now)
        return chunk

    def finish(self):
        from ..motion.stream import Chunk

        if self.phones.time == 0:
            raise InputError("no audio was pushed: nothing to animate")
        if self._finished:
            return self._relax(self.stream.finish())
        a = self.stream.push_timing(self.phones.finish())
        self._finished = True
        b = self.stream.finish()
        return self._relax(Chunk(a.start, np.concatenate([a.frames, b.frames]), a.fps))


# ----------------------------------------------------------------------------------------------
# accuracy against forced alignment


def frame_labels(segs, n: int) -> np.ndarray:
    """Phones [(phone, start_s, end_s)] -> the phone of each of `n` 10 ms frames (SIL elsewhere)."""
    out = np.full(n, ph.SIL, object)
    for p, s, e in segs:
        out[int(round(s / FRAME_S)):int(round(e / FRAME_S))] = p
    return out


def agreement(live_phones, ref_phones, duration_s: float) -> dict:
    """Frame-level agreement of two phone timings over [0, duration]: viseme class (all frames,
    and the reference's speech frames), phone identity on speech frames, and the viseme
    agreement expected by chance on speech frames (the two label distributions independent)."""
    n = max(1, int(round(duration_s / FRAME_S)))
    a, b = frame_labels(live_phones, n), frame_labels(ref_phones, n)
    va = np.array([ph.VISEME_OF[x] for x in a])
    vb = np.array([ph.VISEME_OF[x] for x in b])
    sp = b != ph.SIL
    out = {"viseme_all": float(np.mean(va == vb))}
    if sp.any():
        classes = list(ph.VISEME_CLASSES)
        pa = np.array([np.mean(va[sp] == c) for c in classes])
        pb = np.array([np.mean(vb[sp] == c) for c in classes])
        out.update(viseme_speech=float(np.mean(va[sp] == vb[sp])), phone_speech=float(np.mean(a[sp] == b[sp])),
                   chance_speech=float(pa @ pb))
    return out


def phone_error_rate(live_phones, ref_phones) -> float:
    """Edit distance (substitutions, insertions, deletions) between the two speech-phone
    sequences (SIL left out), over the reference's number of phones."""
    a = [p for p, _, _ in live_phones if p != ph.SIL]
    b = [p for p, _, _ in ref_phones if p != ph.SIL]
    row = list(range(len(b) + 1))
    for i, x in enumerate(a, 1):
        prev, row[0] = row[0], i
        for j, y in enumerate(b, 1):
            prev, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, prev + (x != y))
    return row[-1] / max(1, len(b))


def _pearson(x, y) -> float:
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    n = min(len(x), len(y))
    x, y = x[:n] - x[:n].mean(), y[:n] - y[:n].mean()
    d = math.sqrt(float(x @ x) * float(y @ y))
    return float(x @ y / d) if d > 0 else 0.0


def run_live(head, samples, chunk_s: float = 0.16, fps: float = 25.0, points: bool = False,
             realtime: bool = False, on_frames=None, **phone_options):
    """Feed int16 samples at 16 kHz through a LiveHead in chunks of `chunk_s` (paced at real
    time with realtime=True) -> (LiveHead, all frames). on_frames(chunk) sees every chunk."""
    if not 0.01 <= float(chunk_s) <= 10:
        raise InputError(f"chunk length must be between 0.01 and 10 s, got {chunk_s}")
    lh = LiveHead(head, fps, points, **phone_options)
    step = int(round(float(chunk_s) * RATE))
    parts = []
    t0 = time.perf_counter()
    for i, k in enumerate(range(0, len(samples), step)):
        if realtime:  # chunk i is complete at (i + 1) * chunk_s on the speaker's clock
            delay = t0 + (k + min(step, len(samples) - k)) / RATE - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        c = lh.push(samples[k:k + step])
        parts.append(c)
        if on_frames is not None and len(c):
            on_frames(c)
    c = lh.finish()
    parts.append(c)
    if on_frames is not None and len(c):
        on_frames(c)
    lh.start_wall = t0
    return lh, np.concatenate([p.frames for p in parts])


def evaluate(corpus_dir, n: int = 20, chunk_s: float = 0.16, warm: bool = False, head=None,
             progress: bool = True, **phone_options) -> dict:
    """Live phones against the forced alignment (build.alignment.align_sentence with the .align
    transcript) on `n` GRID sentences spread over the corpus (every len/n-th id of ids.txt).

    Each sentence is a fresh session (cold cepstral mean) unless warm=True: then all n are one
    continuous session (sentences back to back), as a person talking for a minute.
    Returns per-sentence rows and means: viseme/phone agreement, chance, PC1 R of live-driven
    against alignment-driven motion (25 fps), phone counts and the latency summary.
    """
    from pathlib import Path

    from ..build.alignment import align_sentence
    from ..build.corpus import align_path, corpus_ids, video_path
    from ..cli import Progress
    from ..head import TalkingHead

    corpus = Path(corpus_dir)
    ids = corpus_ids(corpus)
    if not 1 <= int(n) <= len(ids):
        raise InputError(f"--sentences must be between 1 and {len(ids)}, got {n}")
    picked = ids[::max(1, len(ids) // int(n))][:int(n)]
    head = head or TalkingHead()
    bar = Progress(len(picked), "live", enabled=None if progress else False)
    sents = []
    for sid in picked:
        video, al = video_path(corpus, sid), align_path(corpus, sid)
        try:
            ref = align_sentence(video, al)
        except InputError:
            bar.update(1, sid)
            continue  # the aligner left it out (as the database builder does)
        sents.append((sid, audio.decode_audio(video, RATE), ref))
        bar.update(1, sid)
    bar.close()
    if not sents:
        raise InputError(f"{corpus}: none of the chosen sentences could be aligned")

    rows = []
    lat = []
    if warm:
        session = np.concatenate([a for _, a, _ in sents])
        lh, frames = run_live(head, session, chunk_s, **phone_options)
        lat = lh.stats.audio_s
        t = 0.0
        for sid, a, ref in sents:
            d = a.size / RATE
            mine = [(p, s - t, e - t) for p, s, e in lh.phones.phones if e > t and s < t + d]
            mine = [(p, max(0.0, s), min(d, e)) for p, s, e in mine]
            k0, k1 = int(round(t * 25)), int(round((t + d) * 25))
            ref_pc = head.generator.generate(ref).at_fps(25.0)[:, 0]
            rows.append(_row(sid, mine, ref, d, frames[k0:k1, 0], ref_pc))
            t += d
    else:
        for sid, a, ref in sents:
            lh, frames = run_live(head, a, chunk_s, **phone_options)
            lat += lh.stats.audio_s
            ref_pc = head.generator.generate(ref).at_fps(25.0)[:, 0]
            rows.append(_row(sid, lh.phones.phones, ref, a.size / RATE, frames[:, 0], ref_pc))
    keys = [k for k in rows[0] if isinstance(rows[0][k], float)]
    mean = {k: round(float(np.mean([r[k] for r in rows if k in r])), 4) for k in keys}
    mean["phones_live"] = int(sum(r["phones_live"] for r in rows))
    mean["phones_ref"] = int(sum(r["phones_ref"] for r in rows))
    a = np.asarray(lat) if lat else np.zeros(1)
    latency = {"mean_s": round(float(a.mean()), 4), "p95_s": round(float(np.percentile(a, 95)), 4),
               "max_s": round(float(a.max()), 4)}
    return {"sentences": len(rows), "warm": bool(warm), "chunk_s": float(chunk_s), "mean": mean,
            "latency": latency, "rows": rows}


def _row(sid, mine, ref, dur, pc_live, pc_ref) -> dict:
    r = {"id": sid, **{k: round(v, 4) for k, v in agreement(mine, ref, dur).items()}}
    r["per"] = round(phone_error_rate(mine, ref), 4)
    r["pc1_r"] = round(_pearson(pc_live, pc_ref), 4)
    sp = [(s, e) for p, s, e in ref if p != ph.SIL]
    if sp:  # the same, inside the reference's speech only (first to last speech phone)
        k0, k1 = int(math.floor(sp[0][0] * 25)), int(math.ceil(sp[-1][1] * 25))
        r["pc1_r_speech"] = round(_pearson(pc_live[k0:k1], pc_ref[k0:k1]), 4)
    r["phones_live"] = sum(p != ph.SIL for p, _, _ in mine)
    r["phones_ref"] = sum(p != ph.SIL for p, _, _ in ref)
    return r


# ----------------------------------------------------------------------------------------------
# command line


def _parser():
    import argparse

    p = argparse.ArgumentParser(prog="python -m thinkhead_native.live", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("wav", nargs="?", help="speech to feed as if live (a wav, or any file ffmpeg reads)")
    p.add_argument("-o", "--output", help="output video (.mp4) of the face with the sound")
    p.add_argument("--realtime", action="store_true", help="pace the chunks at real time (as a microphone)")
    p.add_argument("--window", action="store_true", help="show the face live in a GLFW window (needs a display)")
    p.add_argument("--chunk-ms", type=float, default=160.0, help="chunk length in ms (default 160)")
    p.add_argument("--lag-frames", type=int, default=LAG_FRAMES,
                   help=f"finality lag in 10 ms frames (default {LAG_FRAMES})")
    p.add_argument("--fps", type=float, default=25.0, help="frames per second (default 25)")
    p.add_argument("--size", default="640x480", help="video size WxH (default 640x480)")
    p.add_argument("--db", help="motion database (default: the shipped one)")
    p.add_argument("--evaluate", metavar="CORPUS", help="measure against forced alignment on a GRID corpus")
    p.add_argument("-n", "--sentences", type=int, default=20, help="sentences for --evaluate (default 20)")
    p.add_argument("--warm", action="store_true", help="--evaluate as one continuous session")
    p.add_argument("--json", action="store_true", help="--evaluate: print the result as JSON")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    return p


def main(argv=None):
    import json
    import sys
    import tempfile
    from pathlib import Path

    from ..cli import main_guard

    @main_guard
    def run(argv):
        args = _parser().parse_args(argv)
        say = (lambda *a: None) if args.quiet else (lambda *a: print(*a, file=sys.stderr))
        from ..head import TalkingHead

        if args.evaluate:
            with TalkingHead(args.db) as head:
                r = evaluate(args.evaluate, args.sentences, args.chunk_ms / 1000, warm=args.warm, head=head,
                             progress=not args.quiet, lag_frames=args.lag_frames)
            if args.json:
                print(json.dumps(r, indent=1))
                return 0
            for row in r["rows"]:
                print(" ".join(f"{k}={v}" for k, v in row.items()))
            m, lat = r["mean"], r["latency"]
            print(f"{r['sentences']} sentences ({'one session' if r['warm'] else 'fresh session each'}): "
                  f"viseme agreement {100 * m['viseme_all']:.1f}% of frames, {100 * m['viseme_speech']:.1f}% "
                  f"of speech frames (chance {100 * m['chance_speech']:.1f}%), phone {100 * m['phone_speech']:.1f}%, "
                  f"phone error rate {100 * m['per']:.1f}%; "
                  f"PC1 R {m['pc1_r']:.3f} ({m.get('pc1_r_speech', float('nan')):.3f} inside speech); phones {m['phones_live']} live / {m['phones_ref']} aligned; "
                  f"latency mean {1e3 * lat['mean_s']:.0f} ms, p95 {1e3 * lat['p95_s']:.0f} ms, "
                  f"max {1e3 * lat['max_s']:.0f} ms")
            return 0
        if not args.wav:
            raise InputError("no input: give a WAV to feed (or --evaluate CORPUS)")
        if not (args.output or args.window):
            raise InputError("nothing to do: give -o OUT.mp4 and/or --window")
        if args.output and Path(args.output).suffix.lower() != ".mp4":
            raise InputError(f"{args.output}: the video output must be an .mp4 file")
        try:
            w, h = (int(v) for v in args.size.lower().split("x"))
        except ValueError:
            raise InputError(f"--size must be WIDTHxHEIGHT, e.g. 640x480, got {args.size!r}") from None
        if not (16 <= w <= 4096 and 16 <= h <= 4096) or w % 2 or h % 2:
            raise InputError(f"--size must be even and between 16 and 4096 pixels, got {args.size!r}")
        if not 1 <= args.fps <= 240:
            raise InputError(f"--fps must be between 1 and 240, got {args.fps:g}")
        samples = audio.read_audio(args.wav, RATE)
        with TalkingHead(args.db) as head, tempfile.TemporaryDirectory(prefix="thinkhead-live-") as tmp:
            wav = Path(tmp) / "audio.wav"
            audio.write_wav(wav, samples, RATE)
            renderer = head.renderer((w, h)) if args.output else None
            win = None
            if args.window:
                from ..face.render import Window

                db = head.db
                tex = db.texture is not None
                win = Window(db.triangles, w, h, texture=db.texture if tex else None, uv=db.uv if tex else None,
                             mean_points=db.mean.reshape(-1, 3))
            buf = np.empty((h, w, 3), np.uint8)
            vw = None
            if args.output:
                from ..face.video import VideoWriter

                vw = VideoWriter(args.output, w, h, args.fps, audio_wav=wav)

            def show(chunk):
                for pts in chunk.frames:
                    if vw is not None:
                        vw.write(renderer.render(pts, out=buf))
                    if win is not None and not win.should_close:
                        win.show(pts)

            try:
                if win is not None and args.realtime:
                    from ..face.render import start_audio

                    start_audio(wav)
                lh, frames = run_live(head, samples, args.chunk_ms / 1000, args.fps, points=True,
                                      realtime=args.realtime, on_frames=show, lag_frames=args.lag_frames)
                if vw is not None:
                    vw.close()
            except BaseException as exc:
                if vw is not None:
                    vw.abort(exc)
                raise
            finally:
                if win is not None:
                    win.close()
        lat = lh.stats.summary()
        lp = lh.phones
        n_sp = sum(p != ph.SIL for p, _, _ in lp.phones)
        if args.output:
            say(f"wrote {args.output}")
        dur = samples.size / RATE
        say(f"{dur:.2f} s of audio in {args.chunk_ms:g} ms chunks: {len(lp.phones)} phones ({n_sp} speech), "
            f"{len(frames)} frames at {args.fps:g} fps; decoding {100 * lp.decode_seconds / dur:.0f}% of real time")
        if lat["frames"]:
            say(f"latency (audio pushed minus frame time when the frame came out): mean {1e3 * lat['mean_s']:.0f} ms, "
                f"p95 {1e3 * lat['p95_s']:.0f} ms, max {1e3 * lat['max_s']:.0f} ms over {lat['frames']} frames")
            if args.realtime:
                wall = np.asarray(lh.stats.wall) - lh.start_wall - np.asarray(lh.stats.frame) / args.fps
                say(f"wall-clock latency (frame out minus its time on the speaker's clock): mean "
                    f"{1e3 * wall.mean():.0f} ms, max {1e3 * wall.max():.0f} ms")
        else:
            say("latency: no frame came out before the end of the audio (too short)")
        return 0

    return run(argv)


if __name__ == "__main__":
    import sys

    sys.exit(main())
