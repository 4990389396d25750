"""The generated life's statistics over a database's own phone timings, to set beside measure.py's.

    .venv/bin/python docs/life/generated_stats.py [--db grid-s1.thdb] [--fps 25]

Every sentence of the database is given a life track from its forced-aligned phones (seed = the
sentence's index; head motion off, it is compared on held-out sentences by evaluate_head.py);
blinks are counted at their onsets and timed by the same rules as the corpus's; saccades are the
runs of gaze speed above 20 deg/s at 200 Hz.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from thinkhead_native import phones
from thinkhead_native.motion import life_generator as lg
from thinkhead_native.motion.database import MotionDatabase


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db")
    ap.add_argument("--fps", type=float, default=25.0)
    a = ap.parse_args(argv)
    db = MotionDatabase.load(a.db)
    gen = lg.LifeGenerator(db, head_motion=False)
    n_end = n_speech = n_pause = 0
    t_end = t_speech = t_total = 0.0
    half, ibi, bil_hits, bil_expected = [], [], 0, 0.0
    amps, fix = [], []
    for s in range(db.n_sentences):
        q0, q1 = int(db.phone_offsets[s]), int(db.phone_offsets[s + 1])
        seq = [(phones.PHONES[db.phone_id[q]], float(db.phone_start[q]), float(db.phone_end[q])) for q in range(q0, q1)]
        end = seq[-1][2]
        seeds = np.random.SeedSequence(s).spawn(4)
        onsets = lg.blink_onsets(seq, end, np.random.default_rng(seeds[0]))
        track = gen.generate(seq, a.fps, seed=s)
        ph = lg.phrases(seq)
        zone = [(max(x, y - lg.PHRASE_END_S), y) for x, y in ph]
        ne = int(lg.in_spans(onsets, zone).sum())
        ns = int(lg.in_spans(onsets, ph).sum()) - ne
        n_end, n_speech, n_pause = n_end + ne, n_speech + ns, n_pause + len(onsets) - ne - ns
        te = sum(y - x for x, y in zone)
        t_end += te
        t_speech += sum(y - x for x, y in ph) - te
        t_total += end
        ibi += np.diff(onsets).tolist()
        lips = lg.bilabial_spans(seq)
        # blinks peaking in a lip closure, against chance at the same phrase positions (as measure.py)
        peak = onsets + lg.BLINK_CLOSE_S + 0.5 * lg.BLINK_HOLD_S
        bil_hits += int(lg.in_spans(peak[lg.in_spans(peak, ph)], lips).sum())
        grid = np.arange(0.0, end, 0.005)
        in_end, in_sp, in_lip = lg.in_spans(grid, zone), lg.in_spans(grid, ph), lg.in_spans(grid, lips)
        mid = in_sp & ~in_end
        pe, pm = lg.in_spans(peak, zone), lg.in_spans(peak, ph) & ~lg.in_spans(peak, zone)
        bil_expected += pe.sum() * (in_lip & in_end).sum() / max(in_end.sum(), 1)
        bil_expected += pm.sum() * (in_lip & mid).sum() / max(mid.sum(), 1)
        c = track.blink[:, 0].astype(np.float64)
        for x0, x1 in zip(*[np.flatnonzero(np.diff(np.r_[0, (c > 0.2).astype(int), 0]) == d) for d in (1, -1)]):
            pk = c[x0:x1].max()
            half.append(((c[x0:x1] >= 0.5 * pk).sum()) / a.fps)
        hi = gen.generate(seq, 200.0, seed=s, blink=False)
        g = np.degrees(hi.gaze.astype(np.float64))
        moving = np.linalg.norm(np.diff(g, axis=0), axis=1) * 200.0 > 20.0
        m = np.diff(np.r_[0, moving.astype(int), 0])
        starts, stops = np.flatnonzero(m == 1), np.flatnonzero(m == -1)
        amps += [float(np.linalg.norm(g[b] - g[x])) for x, b in zip(starts, stops)]
        fix += (np.diff(starts) / 200.0).tolist()
    minutes = t_total / 60
    n = n_end + n_speech + n_pause
    out = {
        "sentences": db.n_sentences,
        "blinks_per_minute": round(n / minutes, 2),
        "blinks_per_minute_speech": round((n_end + n_speech) / ((t_end + t_speech) / 60), 2),
        "blinks_per_minute_pause": round(n_pause / ((t_total - t_end - t_speech) / 60), 2),
        "blinks_per_minute_last_0.75s_of_speech": round(n_end / (t_end / 60), 1),
        "blinks_per_minute_speech_before_that": round(n_speech / (t_speech / 60), 1),
        "half_peak_duration_s_at_fps": np.percentile(half, [25, 50, 75]).round(3).tolist(),
        "inter_blink_interval_s_p5_p25_p50": np.percentile(ibi, [5, 25, 50]).round(2).tolist(),
        "bilabial_ratio_to_chance_by_position": round(bil_hits / bil_expected, 3),
        "saccades_per_second": round(len(amps) / t_total, 2),
        "saccade_amplitude_deg_p50_p90": np.percentile(amps, [50, 90]).round(2).tolist(),
        "inter_saccade_interval_s_p50": round(float(np.median(fix)), 2),
    }
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
