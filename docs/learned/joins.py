"""Smoothness of the generator's output on the free-text sample (no recording: behaviour), per
join option: the 99th percentile and the maximum of |frame-to-frame change| of PC1 at 300 Hz and
of lip aperture at 25 fps over the speech of every sentence of data/free_text.txt in Festival's
kal timing, unit selection alone and the default blend; and the largest PC1 step at the joins of
spliced monophones (the frame pair straddling the boundary).

    .venv/bin/python docs/learned/joins.py [--timings /tmp/ft_timings.pkl] [--limit N]
"""

import argparse
import pickle
import sys
from pathlib import Path

import numpy as np

from thinkhead_native.evaluate import distances
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator

TEXT = Path(__file__).resolve().parents[2] / "python/thinkhead_native/data/free_text.txt"
VARIANTS = (
    ("off (join_mode 0)", dict(join_mode=0)),
    ("offset 20 ms", dict(join_mode=1, join_s=0.02)),
    ("offset 40 ms", dict(join_mode=1, join_s=0.04)),
    ("**offset 60 ms (default)**", dict(join_mode=1, join_s=0.06)),
    ("offset 100 ms", dict(join_mode=1, join_s=0.1)),
    ("crossfade 20 ms", dict(join_mode=2, join_s=0.02)),
    ("crossfade 40 ms", dict(join_mode=2, join_s=0.04)),
    ("crossfade 80 ms", dict(join_mode=2, join_s=0.08)),
)


def timings(path, limit):
    if path and Path(path).exists():
        out = pickle.loads(Path(path).read_bytes())
    else:
        from thinkhead_native.speech.tts import Festival

        lines = [s.strip() for s in TEXT.read_text().splitlines() if s.strip() and not s.startswith("#")]
        out = []
        with Festival("kal") as tts:
            for s in lines:
                out.append(tts.synthesize_sentence(s).timing)
        if path:
            Path(path).write_bytes(pickle.dumps(out))
    return out[:limit] if limit else out


def joins_of(m):
    r = m.raw
    first, ln, unit = r["piece_first"], r["piece_len"], r["piece_unit"]
    return [
        int(first[p]) + 1
        for p in range(len(first) - 1)
        if ln[p] == 1 and ln[p + 1] == 1 and unit[p] == unit[p + 1] and first[p + 1] == first[p] + 1
    ]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--timings", default="/tmp/hjoin/ft_timings.pkl")
    ap.add_argument("--limit", type=int, default=0)
    args = ap.parse_args(argv)
    db = MotionDatabase.load()
    tims = timings(args.timings, args.limit)
    print(f"{len(tims)} sentences", file=sys.stderr)
    print(
        "| variant | unit sel. PC1 300 Hz p99 / max | lip 25 fps p99 / max (mm) | blend PC1 p99 / max"
        " | blend lip p99 / max | step at a monophone join, PC1 unit sel.: mean / max |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for name, kw in VARIANTS:
        gen = Generator(db, **kw)
        d_u, d_b, l_u, l_b, steps = [], [], [], [], []
        for tm in tims:
            m = gen.generate(tm)
            speech = [(c.start, c.end) for c in m.coverage if c.phone != "SIL"]
            s0, s1 = speech[0][0], speech[-1][1]
            unit = m.raw["unit_pcs"]
            f = np.arange(len(unit)) / m.rate + m.t0
            sp = (f >= s0) & (f <= s1)
            d_u.append(np.abs(np.diff(unit[sp, 0])))
            d_b.append(np.abs(np.diff(m.pcs300[sp, 0])))
            for pcs, acc in ((unit, l_u), (m.pcs300, l_b)):
                mm = type(m)(**{**m.__dict__, "pcs300": pcs})
                y = mm.at_fps(25)
                t = mm.frame_times(25)
                lip = distances(db.points(y), db.point_ids)["lip_aperture"]
                k = (t >= s0) & (t <= s1)
                acc.append(np.abs(np.diff(lip[k])))
            for i in joins_of(m):
                fb = int(np.ceil((m.bounds[i] - m.t0) * m.rate - 1e-9))
                if 0 < fb < len(unit):
                    steps.append(abs(float(unit[fb, 0] - unit[fb - 1, 0])))
        cat = [np.concatenate(x) for x in (d_u, l_u, d_b, l_b)]
        cells = " | ".join(f"{np.percentile(c, 99):.3f} / {c.max():.3f}" for c in cat)
        st = np.array(steps) if steps else np.zeros(1)
        print(f"| {name} | {cells} | {st.mean():.3f} / {st.max():.3f} ({len(steps)} joins) |", flush=True)


if __name__ == "__main__":
    main()
