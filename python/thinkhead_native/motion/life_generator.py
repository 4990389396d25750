"""The life generator: blinks, gaze and head motion that go with a sentence's phone timing.

    life = LifeGenerator(db).generate(phones, fps=25.0, seed=0)   # a motion.life.LifeTrack

What each part does (the measurements behind the numbers are in docs/life.md):

- blinks: a point process in continuous time (so the same seed gives the same blinks at any
  frame rate) with the rates measured in the corpus by phrase position (most in the last
  0.75 s of a phrase, fewer in the rest of the speech and in pauses), a refractory interval
  after each blink, and a factor in bilabial closures (/p b m/: 1, the corpus shows no
  avoidance); each blink closes fast and opens slower, with the durations measured;
- gaze: fixations on the target (the camera unless `LifeOptions.gaze_target`) with small
  fixational saccades, and a look away at some phrase onsets; saccades follow the main
  sequence (duration = 21 ms + 2.2 ms per degree, Carpenter 1988); the lids follow the eyes
  down (a downward look closes the upper lid in proportion);
- head motion: unit selection on the recorded head pose of the database (`MotionDatabase.pose`):
  each phrase of the target (speech between pauses) takes the recorded pose of a sentence whose
  speech lasts about as long (one of the `head_candidates` closest, chosen by the seed), time-
  warped so that its speech onset and end fall on the phrase's, faded to rest in long pauses.
  docs/life.md compares it on held-out sentences with no motion and with a random recorded clip.

Everything is deterministic for a given seed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from .. import phones as phoneset
from ..errors import InputError
from .life import LifeTrack

# -- measured in GRID s1 (docs/life.md; docs/life/measure.py) ----------------------------------
#: Blinks a minute: in the last PHRASE_END_S of a phrase's speech (where this speaker's blinks
#: gather), in the rest of the speech, and in pauses.
BLINK_RATE_PHRASE_END = 73.7
PHRASE_END_S = 0.75
BLINK_RATE_SPEECH = 19.6
BLINK_RATE_PAUSE = 17.6
#: Seconds of lid closing (open -> shut) and opening (shut -> open); the lid stays shut between.
BLINK_CLOSE_S = 0.08
BLINK_HOLD_S = 0.04
BLINK_OPEN_S = 0.16
#: Peak closure of a generated blink (a full blink shuts the lid).
BLINK_DEPTH = 1.0
#: No blink starts within this many seconds after the start of the previous one (the 5th
#: percentile of the intervals between blinks: double blinks are common).
BLINK_REFRACTORY_S = 0.24
#: Phones that close the lips, and the hazard's factor where the lids would be shut during one.
#: 1: the corpus shows no avoidance (its blinks peak in a bilabial 0.94 times as often as chance
#: at the same phrase positions, 52 against 55; docs/life.md), so none is made.
BILABIALS = ("P", "B", "M")
BILABIAL_GAIN = 1.0

# -- gaze (published figures: docs/life.md) ---------------------------------------------------
#: Saccade duration = SACCADE_BASE_S + SACCADE_S_PER_DEG * amplitude (Carpenter 1988).
SACCADE_BASE_S = 0.021
SACCADE_S_PER_DEG = 0.0022
#: Fixation durations: lognormal with this median and log-sd (conversation, mutual gaze).
FIXATION_MEDIAN_S = 0.6
FIXATION_LOG_SD = 0.5
#: The shortest fixation between two saccades (s).
MIN_FIXATION_S = 0.1
#: Fixational saccades stay within this sd (degrees) of the target.
FIXATION_SD_DEG = 0.8
#: Probability that a phrase starts with a look away, its size (deg) and how long it lasts (s).
AVERSION_P = 0.3
AVERSION_DEG = 6.0
AVERSION_S = 0.8
#: Upper-lid closure per radian of downward gaze (the lid follows the eye down).
LID_FOLLOW_PER_RAD = 1.2

# -- head motion -------------------------------------------------------------------------------
#: Pauses at least this long separate phrases.
PHRASE_PAUSE_S = 0.15
#: Seconds of recorded motion kept before a phrase's speech onset and after its end.
HEAD_LEAD_S = 0.4
HEAD_TAIL_S = 0.5
#: Seconds over which the head fades to rest where no phrase's motion reaches.
HEAD_FADE_S = 0.3


@dataclass(frozen=True)
class LifeOptions:
    """What the life generator makes. blink, gaze, head_motion: each part on or off (off: the
    rest value). seed: the random choices. gaze_target: (yaw, pitch) radians of where the eyes
    fixate (None: the camera). head_gain scales the head motion; head_candidates: how many of
    the closest recorded sentences each phrase chooses from."""

    blink: bool = True
    gaze: bool = True
    head_motion: bool = True
    seed: int = 0
    gaze_target: tuple[float, float] | None = None
    head_gain: float = 1.0
    head_candidates: int = 8

    def __post_init__(self):
        if self.gaze_target is not None:
            t = tuple(float(v) for v in self.gaze_target)
            if len(t) != 2 or not all(math.isfinite(v) and abs(v) < math.pi / 2 for v in t):
                raise InputError(
                    f"gaze target must be (yaw, pitch) radians within +-90 degrees, got {self.gaze_target!r}"
                )
            object.__setattr__(self, "gaze_target", t)
        if not (math.isfinite(self.head_gain) and self.head_gain >= 0):
            raise InputError(f"head gain must be a non-negative number, got {self.head_gain!r}")
        if int(self.head_candidates) < 1:
            raise InputError(f"head candidates must be at least 1, got {self.head_candidates!r}")


LIFE_PARTS = ("blink", "gaze", "head")


def parse_life(spec: str) -> dict:
    """`--life` values: "on", "off", or a comma list of parts (blink,gaze,head) -> LifeOptions changes."""
    s = spec.strip().lower()
    if s in ("on", "all", ""):
        return {"blink": True, "gaze": True, "head_motion": True}
    if s in ("off", "none"):
        return {"blink": False, "gaze": False, "head_motion": False}
    parts = [p.strip() for p in s.split(",") if p.strip()]
    bad = [p for p in parts if p not in LIFE_PARTS]
    if bad:
        raise InputError(f"--life: unknown part {bad[0]!r} (expected on, off or a list of {', '.join(LIFE_PARTS)})")
    return {"blink": "blink" in parts, "gaze": "gaze" in parts, "head_motion": "head" in parts}


# -- the phone timing -----------------------------------------------------------------------------
def phrases(phone_seq, min_pause: float = PHRASE_PAUSE_S) -> list[tuple[float, float]]:
    """(speech onset, speech end) seconds of each phrase: runs of phones between pauses of at
    least `min_pause` seconds (SIL phones, or gaps in the timing)."""
    out: list[list[float]] = []
    for p, a, b in phone_seq:
        if str(p).upper() in (phoneset.SIL, "PAU", "SIL", "SP"):
            continue
        if out and a - out[-1][1] < min_pause:
            out[-1][1] = float(b)
        else:
            out.append([float(a), float(b)])
    return [(a, b) for a, b in out]


def bilabial_spans(phone_seq) -> list[tuple[float, float]]:
    return [(float(a), float(b)) for p, a, b in phone_seq if str(p).upper() in BILABIALS]


def in_spans(times: np.ndarray, spans) -> np.ndarray:
    m = np.zeros(times.shape, bool)
    for a, b in spans:
        m |= (times >= a) & (times < b)
    return m


# -- blinks -----------------------------------------------------------------------------------------
def blink_rate(t: np.ndarray, phone_seq, open_end: bool = False) -> np.ndarray:
    """The blink hazard (blinks a second) at times `t` (a blink starting at t): by phrase position
    (the last PHRASE_END_S of a phrase, the rest of the speech, pauses), times BILABIAL_GAIN where
    the lids would be shut (t + close .. t + close + hold) during a lip closure. open_end: more
    phones may follow, so a last phrase not yet PHRASE_PAUSE_S behind the known end goes on (its
    end is not known to be near)."""
    ph = phrases(phone_seq)
    if open_end and ph and phone_seq[-1][2] - ph[-1][1] < PHRASE_PAUSE_S:
        ph[-1] = (ph[-1][0], math.inf)
    rate = np.where(in_spans(t, ph), BLINK_RATE_SPEECH, BLINK_RATE_PAUSE) / 60.0
    rate[in_spans(t, [(max(a, b - PHRASE_END_S), b) for a, b in ph])] = BLINK_RATE_PHRASE_END / 60.0
    lo, hi = t + BLINK_CLOSE_S, t + BLINK_CLOSE_S + BLINK_HOLD_S
    for a, b in bilabial_spans(phone_seq):
        rate[(lo < b) & (hi > a)] *= BILABIAL_GAIN
    return rate


class BlinkProcess:
    """Blink onsets of a hazard process (`blink_rate`) stepped every `step` s from time 0,
    advanced as far as the phones are known (`advance`): offline once to the end, in a stream
    chunk by chunk, with the same onsets for the same seed either way."""

    def __init__(self, rng: np.random.Generator, step: float = 0.01):
        self.rng, self.step = rng, float(step)
        self.next = 0  # the next step's index
        self.onsets: list[float] = []

    def advance(self, until: float, phone_seq, open_end: bool = False) -> None:
        """Decide every step before `until` s (the phones must be known to `until` + LOOKAHEAD_S,
        or to the end, for the offline blinks; with less, open_end=True, see blink_rate)."""
        stop = int(math.ceil(until / self.step - 1e-9))
        if stop <= self.next:
            return
        t = np.arange(self.next, stop) * self.step
        self.next = stop
        rate = blink_rate(t, phone_seq, open_end)
        # The refractory interval is dead time: raise the hazard so that the rates come out as
        # measured (a dead-time process of rate r has r / (1 - r * tau) when it is live).
        rate = rate / np.maximum(1.0 - rate * BLINK_REFRACTORY_S, 0.2)
        u = self.rng.random(len(t))
        for i in np.flatnonzero(u < rate * self.step):
            if self.onsets and t[i] - self.onsets[-1] < BLINK_REFRACTORY_S - 1e-9:
                continue
            self.onsets.append(float(t[i]))


def blink_onsets(phone_seq, duration: float, rng: np.random.Generator, step: float = 0.01) -> np.ndarray:
    """Blink onset times (s) over [0, duration): a hazard process stepped every `step` s."""
    proc = BlinkProcess(rng, step)
    proc.advance(max(duration, 0.0), phone_seq)
    return np.asarray(proc.onsets)


def blink_profile(dt: np.ndarray) -> np.ndarray:
    """Closure 0..1 at `dt` seconds after a blink's onset: a smooth fast close, a short hold,
    a slower opening (the measured durations)."""
    dt = np.asarray(dt, np.float64)
    out = np.zeros(dt.shape)
    c = (dt >= 0) & (dt < BLINK_CLOSE_S)
    out[c] = 0.5 - 0.5 * np.cos(np.pi * dt[c] / BLINK_CLOSE_S)
    h = (dt >= BLINK_CLOSE_S) & (dt < BLINK_CLOSE_S + BLINK_HOLD_S)
    out[h] = 1.0
    o0 = BLINK_CLOSE_S + BLINK_HOLD_S
    o = (dt >= o0) & (dt < o0 + BLINK_OPEN_S)
    out[o] = 0.5 + 0.5 * np.cos(np.pi * (dt[o] - o0) / BLINK_OPEN_S)
    return out * BLINK_DEPTH


def blink_track(onsets: np.ndarray, times: np.ndarray) -> np.ndarray:
    out = np.zeros(times.shape)
    for t0 in onsets:
        out = np.maximum(out, blink_profile(times - t0))
    return out


# -- gaze ---------------------------------------------------------------------------------------------
def saccade_duration(amplitude_deg):
    """The main sequence: seconds a saccade of `amplitude_deg` degrees lasts."""
    return SACCADE_BASE_S + SACCADE_S_PER_DEG * np.abs(amplitude_deg)


class GazeProcess:
    """Fixations about the target and looks away at phrase onsets, made as far as asked
    (`advance`), the same for the same seeds offline and in a stream: the fixations come from
    `fixation_rng` in time order, the looks away from `aversion_rng` in phrase order."""

    def __init__(self, fixation_rng: np.random.Generator, aversion_rng: np.random.Generator, target=None):
        self.base = np.zeros(2) if target is None else np.asarray(target, np.float64)
        self._fr, self._ar = fixation_rng, aversion_rng
        self._sd = math.radians(FIXATION_SD_DEG)
        self.fixations: list[tuple[float, np.ndarray]] = []
        self.aversions: list[tuple[float, np.ndarray, np.ndarray]] = []  # (onset, away, back)
        self._next = self._interval() * float(self._fr.random())
        self._phrases = 0

    def _interval(self) -> float:
        return float(self._fr.lognormal(math.log(FIXATION_MEDIAN_S), FIXATION_LOG_SD))

    def advance(self, horizon: float, phrase_onsets) -> None:
        """Fixations before `horizon` s; a look-away decision for every new phrase onset."""
        while self._next < horizon:
            self.fixations.append((self._next, self.base + self._fr.normal(0.0, self._sd, 2)))
            self._next += self._interval()
        for a in list(phrase_onsets)[self._phrases :]:
            if self._ar.random() < AVERSION_P:
                ang = self._ar.uniform(0, 2 * np.pi)
                away = self.base + math.radians(AVERSION_DEG) * np.array([np.cos(ang), 0.5 * np.sin(ang) - 0.3])
                self.aversions.append((float(a), away, self.base + self._ar.normal(0.0, self._sd, 2)))
            self._phrases += 1

    def values(self, times: np.ndarray) -> np.ndarray:
        """(len(times), 2) gaze yaw, pitch (rad) at `times`, from the events made so far."""
        windows = [(a - 0.1, a + AVERSION_S) for a, _, _ in self.aversions]
        events = [e for e in self.fixations if not any(lo <= e[0] < hi for lo, hi in windows)]
        for a, away, back in self.aversions:
            events += [(max(a - 0.1, 0.0), away), (a + AVERSION_S, back)]
        events.sort(key=lambda e: e[0])
        times = np.asarray(times, np.float64)
        out = np.empty((len(times), 2))
        current = self.base.copy()
        free = -np.inf  # the eye is free to move again from this time
        done = 0  # frames before this one are set
        for t0, goal in events:
            t0 = max(t0, free)  # a saccade waits for the fixation before it to last MIN_FIXATION_S
            amp = math.degrees(float(np.linalg.norm(goal - current)))
            d = float(saccade_duration(amp))
            free = t0 + d + MIN_FIXATION_S
            a, b = np.searchsorted(times, [t0, t0 + d], side="left")
            out[done:a] = current  # the fixation before the saccade
            s = np.clip((times[a:b] - t0) / d, 0.0, 1.0)
            s = s * s * s * (10 - 15 * s + 6 * s * s)  # minimum-jerk: a bell-shaped velocity
            out[a:b] = current + s[:, None] * (goal - current)
            done = max(done, int(b))
            current = goal
        out[done:] = current
        return out


def gaze_track(phone_seq, times: np.ndarray, duration: float, rngs, target=None) -> np.ndarray:
    """(F, 2) gaze yaw, pitch (rad): fixations about the target joined by main-sequence saccades;
    rngs: (fixation, aversion) generators."""
    proc = GazeProcess(rngs[0], rngs[1], target)
    proc.advance(duration, [a for a, _ in phrases(phone_seq)])
    return proc.values(times)


# -- head motion ----------------------------------------------------------------------------------------
class _CentredPoses(Sequence):
    """Each sentence's recorded pose about its own median, computed when first asked for: a
    command uses one or two of the database's 900 sentences, and the medians of all of them
    cost 40-70 ms of its start-up."""

    def __init__(self, pose: np.ndarray, starts: np.ndarray, stops: np.ndarray):
        self._pose, self._starts, self._stops = pose, starts, stops
        self._done: dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self._starts)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return [self[i] for i in range(*k.indices(len(self)))]
        k = range(len(self))[k]  # negative indices; IndexError past the end
        if k not in self._done:
            p = np.asarray(self._pose[self._starts[k] : self._stops[k]], np.float64)
            self._done[k] = p - np.median(p, axis=0)
        return self._done[k]


@dataclass
class PoseSource:
    """Recorded head pose of a database's sentences, ready for selection: per sentence its
    pose (F, 6) at `rate` about the sentence's median, its speech onset and end (s)."""

    rate: float
    poses: Sequence[np.ndarray]
    onsets: np.ndarray
    ends: np.ndarray
    ids: list[str]

    @classmethod
    def from_database(cls, db, exclude=()) -> PoseSource:
        if db.pose is None:
            raise InputError(
                f"{db.path}: the database has no head pose section (built before it): "
                "rebuild it with build_db, or turn head motion off"
            )
        # Each sentence's first and last speech phone, all sentences at once.
        sil = phoneset.PHONE_ID[phoneset.SIL]
        speech = np.flatnonzero(np.asarray(db.phone_id) != sil)
        po = np.asarray(db.phone_offsets, np.int64)
        first = np.searchsorted(speech, po[:-1])
        last = np.searchsorted(speech, po[1:]) - 1
        so = np.asarray(db.src_offsets, np.int64)
        skip = set(exclude)
        keep = (first <= last) & (np.diff(so) >= 3) & np.array([sid not in skip for sid in db.sentence_ids], bool)
        if not keep.any():
            raise InputError(f"{db.path}: no sentence with speech and head pose to take motion from")
        onsets = np.asarray(db.phone_start, np.float64)[speech[first[keep]]]
        ends = np.asarray(db.phone_end, np.float64)[speech[last[keep]]]
        poses = _CentredPoses(db.pose, so[:-1][keep], so[1:][keep])
        ids = [sid for sid, k in zip(db.sentence_ids, keep, strict=True) if k]
        return cls(float(db.source_rate), poses, onsets, ends, ids)

    def at(self, k: int, t: np.ndarray) -> np.ndarray:
        """Sentence k's pose (len(t), 6) at source times t (s), held beyond its ends."""
        p = self.poses[k]
        src = np.arange(len(p)) / self.rate
        return np.stack([np.interp(t, src, p[:, j]) for j in range(p.shape[1])], axis=1)

    def choose(self, length: float, rng: np.random.Generator, candidates: int) -> int:
        """One of the `candidates` sentences whose speech lasts closest to `length` s."""
        order = np.argsort(np.abs((self.ends - self.onsets) - length), kind="stable")
        return int(order[rng.integers(min(candidates, len(order)))])


def head_pose_track(
    source: PoseSource, phone_seq, times: np.ndarray, rng: np.random.Generator, candidates: int = 8
) -> np.ndarray:
    """(F, 6) head pose (rad, mm) by unit selection: each phrase takes a recorded sentence's pose,
    warped piecewise linearly so that its speech onset and end land on the phrase's, faded to rest
    where no phrase's lead or tail reaches."""
    ph = phrases(phone_seq)
    out = np.zeros((len(times), 6))
    weight = np.zeros(len(times))
    for i, (a, b) in enumerate(ph):
        k = source.choose(b - a, rng, candidates)
        sa, sb = source.onsets[k], source.ends[k]
        gap_before = a - (ph[i - 1][1] if i else -np.inf)
        gap_after = (ph[i + 1][0] if i + 1 < len(ph) else np.inf) - b
        lead = min(HEAD_LEAD_S, sa, 0.5 * gap_before)
        tail = min(HEAD_TAIL_S, len(source.poses[k]) / source.rate - sb, 0.5 * gap_after)
        lo, hi = a - lead, b + tail
        inside = (times >= lo - HEAD_FADE_S) & (times < hi + HEAD_FADE_S)
        t = times[inside]
        src_t = np.interp(t, [a - lead, a, b, b + tail], [sa - lead, sa, sb, sb + tail], left=np.nan, right=np.nan)
        src_t = np.where(t < lo, sa - lead, np.where(t > hi, sb + tail, src_t))
        # a raised-cosine fade over HEAD_FADE_S outside the phrase's window
        d = np.maximum(lo - t, t - hi).clip(0.0)
        w = 0.5 + 0.5 * np.cos(np.pi * np.clip(d / HEAD_FADE_S, 0.0, 1.0))
        out[inside] += w[:, None] * source.at(k, src_t)
        weight[inside] += w
    # where two phrases' fades overlap, their weights are normalised; alone, a fade goes to rest
    scale = np.where(weight > 1.0, 1.0 / np.maximum(weight, 1e-9), 1.0)
    return out * scale[:, None]


def random_clip_track(source: PoseSource, n_frames: int, fps: float, rng: np.random.Generator) -> np.ndarray:
    """The evaluation's baseline: one random recorded sentence's pose from its start, cut or
    held to `n_frames`, ignoring the target's speech."""
    k = int(rng.integers(len(source.poses)))
    return source.at(k, np.arange(n_frames) / fps)


class LifeGenerator:
    """Blinks, gaze and head motion for phone timings, from a database's recorded head pose.

    db: a MotionDatabase (its `pose` section is needed for head motion, only when it is on);
    options: LifeOptions, keyword changes applied to it. exclude: sentence ids not to take head
    motion from (held-out evaluation)."""

    def __init__(self, db=None, options: LifeOptions | None = None, exclude=(), **changes):
        self.options = replace(options or LifeOptions(), **changes)
        self.db = db
        self._exclude = tuple(exclude)
        self._source: PoseSource | None = None

    @property
    def source(self) -> PoseSource:
        if self._source is None:
            if self.db is None:
                raise InputError("head motion needs a motion database with a head pose section")
            self._source = PoseSource.from_database(self.db, self._exclude)
        return self._source

    def generate(
        self,
        phone_seq,
        fps: float,
        n_frames: int | None = None,
        duration: float | None = None,
        options: LifeOptions | None = None,
        **changes,
    ) -> LifeTrack:
        """A LifeTrack at `fps` for phones [(phone, start_s, end_s), ...]: `n_frames` frames
        (default: to the last phone's end) from time 0."""
        opt = replace(options or self.options, **changes)
        if not (math.isfinite(fps) and fps > 0):
            raise InputError(f"fps must be a positive number, got {fps!r}")
        seq = [(str(p), float(a), float(b)) for p, a, b in phone_seq]
        end = max((b for _, _, b in seq), default=0.0) if duration is None else float(duration)
        n = int(math.ceil(end * fps - 1e-6)) + 1 if n_frames is None else int(n_frames)
        span = max(end, n / fps)
        times = np.arange(n) / fps
        # One independent stream per part: switching one part off leaves the others unchanged.
        seeds = np.random.SeedSequence(int(opt.seed)).spawn(4)
        track = LifeTrack.still(n, fps)
        blink = np.zeros(n)
        gaze = np.zeros((n, 2)) if opt.gaze_target is None else np.tile(opt.gaze_target, (n, 1))
        if opt.blink:
            blink = blink_track(blink_onsets(seq, span, np.random.default_rng(seeds[0])), times)
        if opt.gaze:
            rngs = (np.random.default_rng(seeds[1]), np.random.default_rng(seeds[3]))
            gaze = gaze_track(seq, times, span, rngs, opt.gaze_target)
        if opt.blink or opt.gaze:
            follow = LID_FOLLOW_PER_RAD * np.clip(-gaze[:, 1], 0.0, None)
            blink = np.maximum(blink, follow.clip(0.0, 1.0))
        track.blink = np.repeat(np.clip(blink, 0.0, 1.0)[:, None], 2, axis=1).astype(np.float32)
        track.gaze = gaze.astype(np.float32)
        if opt.head_motion and opt.head_gain > 0:
            pose = head_pose_track(self.source, seq, times, np.random.default_rng(seeds[2]), opt.head_candidates)
            track.head_rotation = (opt.head_gain * pose[:, :3]).astype(np.float32)
            track.head_translation = (opt.head_gain * pose[:, 3:]).astype(np.float32)
        return LifeTrack(fps, track.head_rotation, track.head_translation, track.blink, track.gaze)


#: Seconds of phones beyond a frame that its life needs: a blink's hazard depends on whether a
#: phrase ends within PHRASE_END_S, and a pause is a phrase break once it has lasted
#: PHRASE_PAUSE_S (the bilabials a blink's lids would meet lie nearer).
LOOKAHEAD_S = PHRASE_END_S + PHRASE_PAUSE_S


@dataclass
class LifeChunk:
    """Life frames start .. start + n - 1 at the track's fps (frame k at k / fps s)."""

    start: int
    track: LifeTrack

    def __len__(self) -> int:
        return self.track.n_frames


class LifeStream:
    """Life for phones pushed one at a time: frames out once the phones reach LOOKAHEAD_S past
    them (or the stream is finished).

    Blinks and gaze are the offline generator's for the same seed and phones, frame for frame.
    Head motion cannot wait for a phrase's end to choose a recording by its length: in a stream
    each phrase takes, at its onset, a recorded sentence chosen by the seed among all, played at
    its own pace from its speech onset, faded in from the onset and out after the phrase's end.
    Phones are kept for the whole stream (a few bytes each).

    lookahead_s (0 .. LOOKAHEAD_S): with less than LOOKAHEAD_S, frames come out sooner and the
    blinks are decided without knowing whether a phrase ends within PHRASE_END_S (the speech rate
    until the phrase's pause is known; the live head uses 0, docs/live.md); gaze and head motion
    are the same either way.
    """

    def __init__(
        self,
        generator: LifeGenerator,
        fps: float,
        options: LifeOptions | None = None,
        lookahead_s: float = LOOKAHEAD_S,
        **changes,
    ):
        if not (math.isfinite(fps) and fps > 0):
            raise InputError(f"fps must be a positive number, got {fps!r}")
        if not 0.0 <= float(lookahead_s) <= LOOKAHEAD_S:
            raise InputError(f"life look-ahead must be between 0 and {LOOKAHEAD_S} s, got {lookahead_s!r}")
        self.lookahead_s = float(lookahead_s)
        self.fps = float(fps)
        self.options = opt = replace(options or generator.options, **changes)
        self._gen = generator
        seeds = np.random.SeedSequence(int(opt.seed)).spawn(4)
        self._blinks = BlinkProcess(np.random.default_rng(seeds[0]))
        self._gaze = GazeProcess(np.random.default_rng(seeds[1]), np.random.default_rng(seeds[3]), opt.gaze_target)
        self._head_rng = np.random.default_rng(seeds[2])
        self._heads: list[int] = []  # the recording each phrase plays, in phrase order
        self._seq: list[tuple[str, float, float]] = []
        self._next = 0
        self._done = False

    @property
    def known_until(self) -> float:
        return self._seq[-1][2] if self._seq else 0.0

    def push(self, phone, start: float, end: float) -> LifeChunk:
        """One more phone (times in s, contiguous with the last); the frames that became final."""
        if self._done:
            raise InputError("the life stream is finished: no more phones")
        self._seq.append((str(phone).upper(), float(start), float(end)))
        return self._emit(self.known_until - self.lookahead_s)

    def finish(self) -> LifeChunk:
        """No more phones: the rest of the frames, to the last phone's end."""
        self._done = True
        return self._emit(self.known_until + 1e-9)

    def _emit(self, until: float) -> LifeChunk:
        fps, opt = self.fps, self.options
        k1 = int(math.ceil(until * fps - 1e-9)) if until > 0 else 0
        if self._done:
            k1 = max(k1, int(math.ceil(self.known_until * fps - 1e-6)) + 1)
        k0 = self._next
        if k1 <= k0:
            return LifeChunk(k0, LifeTrack.still(0, fps))
        times = np.arange(k0, k1) / fps
        seq = self._seq
        ph = phrases(seq)
        if not self._done and ph and self.known_until - ph[-1][1] < PHRASE_PAUSE_S:
            ph[-1] = (ph[-1][0], math.inf)  # the last phrase goes on
        horizon = self.known_until if not self._done else max(self.known_until, times[-1] + 1e-9)
        blink = np.zeros(len(times))
        gaze = np.zeros((len(times), 2)) if opt.gaze_target is None else np.tile(opt.gaze_target, (len(times), 1))
        if opt.blink:
            self._blinks.advance(times[-1] + 1.0 / fps if self._done else until, seq, not self._done)
            blink = blink_track(np.asarray(self._blinks.onsets), times)
        if opt.gaze:
            self._gaze.advance(horizon, [a for a, _ in ph])
            gaze = self._gaze.values(times)
        if opt.blink or opt.gaze:
            blink = np.maximum(blink, (LID_FOLLOW_PER_RAD * np.clip(-gaze[:, 1], 0.0, None)).clip(0.0, 1.0))
        rot = np.zeros((len(times), 3))
        trans = np.zeros((len(times), 3))
        if opt.head_motion and opt.head_gain > 0:
            pose = self._head(ph, times)
            rot, trans = opt.head_gain * pose[:, :3], opt.head_gain * pose[:, 3:]
        self._next = k1
        b2 = np.repeat(np.clip(blink, 0.0, 1.0)[:, None], 2, axis=1)
        return LifeChunk(k0, LifeTrack(fps, rot, trans, b2, gaze))

    def _head(self, ph, times: np.ndarray) -> np.ndarray:
        src = self._gen.source
        while len(self._heads) < len(ph):
            self._heads.append(int(self._head_rng.integers(len(src.poses))))
        out = np.zeros((len(times), 6))
        weight = np.zeros(len(times))
        for (a, b), k in zip(ph, self._heads):
            near = (times >= a) & (times < b + HEAD_TAIL_S + HEAD_FADE_S)
            if not near.any():
                continue
            t = times[near]
            w_in = 0.5 - 0.5 * np.cos(np.pi * np.clip((t - a) / HEAD_FADE_S, 0.0, 1.0))
            w_out = 0.5 + 0.5 * np.cos(np.pi * np.clip((t - b - HEAD_TAIL_S) / HEAD_FADE_S, 0.0, 1.0))
            w = w_in * w_out
            out[near] += w[:, None] * src.at(k, src.onsets[k] + (t - a))
            weight[near] += w
        scale = np.where(weight > 1.0, 1.0 / np.maximum(weight, 1e-9), 1.0)
        return out * scale[:, None]
