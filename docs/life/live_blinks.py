"""Blinks of the live head's life stream (no look-ahead) against the offline ones, on a database's
own phone timings, phone by phone as a live recogniser would push them.

    .venv/bin/python docs/life/live_blinks.py [--db grid-s1.thdb] [--fps 100]

Each sentence gets a LifeStream with seed = its index, the phones pushed one at a time, once
with the default look-ahead (the offline blinks, frame for frame) and once with lookahead_s=0
(docs/live.md, "Life and latency"); blinks are counted as upward crossings of half closure and
placed by phrase position (the last 0.75 s of a phrase, the rest of the speech, the pauses).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from thinkhead_native import phones
from thinkhead_native.motion import life_generator as lg
from thinkhead_native.motion.database import MotionDatabase


def blink_times(gen, seq, fps: float, seed: int, lookahead_s: float) -> np.ndarray:
    s = lg.LifeStream(gen, fps, seed=seed, gaze=False, head_motion=False, lookahead_s=lookahead_s)
    parts = [s.push(*p) for p in seq] + [s.finish()]
    closure = np.concatenate([c.track.blink[:, 0] for c in parts if len(c)])
    up = np.flatnonzero((closure[1:] >= 0.5) & (closure[:-1] < 0.5)) + 1
    return up / fps


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db")
    ap.add_argument("--fps", type=float, default=100.0)
    a = ap.parse_args(argv)
    db = MotionDatabase.load(a.db)
    gen = lg.LifeGenerator(db, head_motion=False)
    counts = {la: np.zeros(3) for la in (lg.LOOKAHEAD_S, 0.0)}
    spans = np.zeros(3)  # seconds: phrase ends, the rest of the speech, pauses
    for s in range(db.n_sentences):
        q0, q1 = int(db.phone_offsets[s]), int(db.phone_offsets[s + 1])
        seq = [(phones.PHONES[db.phone_id[q]], float(db.phone_start[q]), float(db.phone_end[q])) for q in range(q0, q1)]
        ph = lg.phrases(seq)
        ends = [(max(x, y - lg.PHRASE_END_S), y) for x, y in ph]
        t = np.arange(0.0, seq[-1][2], 0.01)
        at_end, in_speech = lg.in_spans(t, ends), lg.in_spans(t, ph)
        spans += 0.01 * np.array([at_end.sum(), (in_speech & ~at_end).sum(), (~in_speech).sum()])
        for la, c in counts.items():
            b = blink_times(gen, seq, a.fps, s, la)
            e, sp = lg.in_spans(b, ends), lg.in_spans(b, ph)
            c += [e.sum(), (sp & ~e).sum(), (~sp).sum()]
    print(f"{db.n_sentences} sentences, {spans.sum() / 60:.1f} min")
    for la, c in counts.items():
        per_min = 60 * c / spans
        print(
            f"look-ahead {la:.2f} s: {60 * c.sum() / spans.sum():.1f} blinks/min; phrase ends {per_min[0]:.1f}, "
            f"rest of speech {per_min[1]:.1f}, pauses {per_min[2]:.1f} per min"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
