"""Small synthetic motion databases for tests: each phone has a target pose, and the
"recorded" PC trajectories glide between the targets, so synthesis can be checked."""

from __future__ import annotations

import numpy as np

from thinkhead_native import phones
from thinkhead_native.motion.database import MotionDatabase


def phone_targets(k: int, seed: int = 7) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = rng.normal(size=(len(phones.PHONES), k)).astype(np.float32)
    t[phones.PHONE_ID["SIL"]] = 0.0
    return t


def sentence_motion(seq, durations, targets, source_rate=25.0, smooth=0.04):
    """PC trajectory (frames, K) at `source_rate` gliding to each phone's target at its centre."""
    ends = np.cumsum(durations)
    starts = ends - durations
    total = ends[-1]
    n = int(np.floor(total * source_rate)) + 1
    t = np.arange(n) / source_rate
    centres = (starts + ends) / 2
    ids = [phones.PHONE_ID[p] for p in seq]
    traj = np.stack([np.interp(t, centres, targets[ids, c]) for c in range(targets.shape[1])], 1)
    return traj.astype(np.float32), starts.astype(np.float32), ends.astype(np.float32)


def make_db(
    sentences,
    k: int = 4,
    points: int = 6,
    source_rate=25.0,
    seed: int = 7,
    with_texture: bool = False,
    noise: float = 0.0,
) -> MotionDatabase:
    """sentences: list of (phone list, duration list) pairs; `noise`: standard deviation of
    Gaussian "tracking noise" added to the PC trajectories."""
    rng = np.random.default_rng(seed)
    noise_rng = np.random.default_rng(seed + 1)
    targets = phone_targets(k, seed)
    pcs, src_off, pid, pst, pen, ph_off = [], [0], [], [], [], [0]
    for seq, durs in sentences:
        traj, st, en = sentence_motion(seq, np.asarray(durs, np.float64), targets, source_rate)
        # The last phone must end within the tracked frames.
        en[-1] = min(en[-1], (len(traj) - 1) / source_rate)
        if noise:
            traj = traj + noise_rng.normal(scale=noise, size=traj.shape).astype(np.float32)
        pcs.append(traj)
        src_off.append(src_off[-1] + len(traj))
        pid += [phones.PHONE_ID[p] for p in seq]
        pst.append(st)
        pen.append(en)
        ph_off.append(ph_off[-1] + len(seq))
    d = points * 3
    q, _ = np.linalg.qr(rng.normal(size=(d, k)))
    db = MotionDatabase(
        mean=rng.normal(size=d).astype(np.float32) * 10,
        basis=q.T.astype(np.float32),
        variance=np.linspace(4, 1, k).astype(np.float32),
        triangles=np.array([[0, 1, 2], [2, 3, 4]], np.int32) if points >= 5 else np.zeros((0, 3), np.int32),
        point_ids=np.arange(points, dtype=np.int32),
        pcs_src=np.concatenate(pcs),
        src_offsets=np.array(src_off, np.int64),
        source_rate=source_rate,
        phone_id=np.array(pid, np.uint8),
        phone_start=np.concatenate(pst),
        phone_end=np.concatenate(pen),
        phone_offsets=np.array(ph_off, np.int64),
        sentence_ids=[f"s{i}" for i in range(len(sentences))],
        texture=rng.integers(0, 255, size=(8, 8, 3), dtype=np.uint8) if with_texture else None,
        uv=rng.uniform(size=(points, 2)).astype(np.float32) if with_texture else None,
        meta={"marker_set": "synthetic", "total_variance": 12.0, "source": "tests/synth.py"},
    )
    db.upsample()
    return db


GRIDLIKE = [
    ("SIL B IH N B L UW AE T EH F T UW N AW SIL".split(), [0.5] + [0.09] * 14 + [0.5]),
    ("SIL P L EY S R EH D W IH TH JH IY S EH V AH N S UW N SIL".split(), [0.4] + [0.08] * 20 + [0.6]),
    ("SIL S EH T G R IY N B AY K EY TH R IY AH G EH N SIL".split(), [0.45] + [0.085] * 18 + [0.5]),
]


# -- GRID-like random sentences (a small lexicon in a fixed grammar, so triphones recur) ----------

LEXICON = {
    "bin": "B IH N",
    "lay": "L EY",
    "place": "P L EY S",
    "set": "S EH T",
    "blue": "B L UW",
    "green": "G R IY N",
    "red": "R EH D",
    "white": "W AY T",
    "at": "AE T",
    "by": "B AY",
    "in": "IH N",
    "with": "W IH TH",
    "a": "EY",
    "f": "EH F",
    "j": "JH EY",
    "q": "K Y UW",
    "s": "EH S",
    "x": "EH K S",
    "z": "Z IY",
    "one": "W AH N",
    "two": "T UW",
    "three": "TH R IY",
    "four": "F AO R",
    "five": "F AY V",
    "six": "S IH K S",
    "seven": "S EH V AH N",
    "eight": "EY T",
    "nine": "N AY N",
    "zero": "Z IY R OW",
    "now": "N AW",
    "please": "P L IY Z",
    "again": "AH G EH N",
    "soon": "S UW N",
}
GRAMMAR = [
    ["bin", "lay", "place", "set"],
    ["blue", "green", "red", "white"],
    ["at", "by", "in", "with"],
    ["a", "f", "j", "q", "s", "x", "z"],
    ["one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "zero"],
    ["now", "please", "again", "soon"],
]


def phone_duration(p: str) -> float:
    """Typical duration (s) of a phone in the synthetic corpus."""
    if p == phones.SIL:
        return 0.4
    return 0.11 if p in phones.VOWELS else 0.07


def grid_sentences(n: int, seed: int = 0, jitter: float = 0.3, words=None):
    """`n` random GRID-grammar sentences as (phone list, duration list) pairs, durations
    jittered by up to +-jitter of their typical value."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        ws = words or [slot[rng.integers(len(slot))] for slot in GRAMMAR]
        seq = [phones.SIL] + [p for w in ws for p in LEXICON[w].split()] + [phones.SIL]
        durs = [phone_duration(p) * (1 + jitter * rng.uniform(-1, 1)) for p in seq]
        out.append((seq, durs))
    return out


def timing_of(seq, durs, t0: float = 0.0):
    """[(phone, start, end), ...] of a phone list and its durations."""
    ends = t0 + np.cumsum(durs)
    starts = ends - np.asarray(durs)
    return [(p, float(a), float(b)) for p, a, b in zip(seq, starts, ends)]


def db_timing(db, s: int):
    """The timing of database sentence s."""
    a, b = int(db.phone_offsets[s]), int(db.phone_offsets[s + 1])
    st = db.phone_start[a:b].astype(np.float64)
    en = db.phone_end[a:b].astype(np.float64)
    st[1:] = en[:-1]  # contiguous
    return [(phones.PHONES[db.phone_id[q]], float(x), float(y)) for q, x, y in zip(range(a, b), st, en)]
