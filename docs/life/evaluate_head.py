"""Head motion on held-out sentences: unit selection against no motion and a random recorded clip.

    .venv/bin/python docs/life/evaluate_head.py life-features.npz [--db grid-s1.thdb] [--held 100] [--seed 0]

`--held` sentences of the database (chosen by the seed) are held out: their head motion is
taken from none of the methods' sources (motion_life_generator.PoseSource with them excluded);
each is synthesised from its own forced-aligned phones (as TTS timing would come) and compared
with its recorded pose (about the sentence's median). The methods: none (the head at rest), a
random recorded clip of the same length, a prosody regression (ridge regression of the pose on
the held-out recording's own energy, pitch and phrase position at lags of +-6 frames, fitted on
the other sentences) and unit selection (`life_generator.head_pose_track`, what the generator
does). Per method:

- rmse_deg: yaw/pitch/roll RMS error against the recording (lower is closer);
- r_pitch, r_yaw: Pearson r of the generated and recorded nod (pitch) and turn (yaw) per sentence;
- sd_deg: the generated channels' spread (the recording's beside it: amplitude distribution);
- ks_speed: Kolmogorov-Smirnov distance of the head's angular speed distribution to the recording's;
- r_f0_yawvel, r_energy_speed: correlation of the held-out audio's pitch with |yaw velocity| and of
  its energy with the head's angular speed, per sentence, mean (the recording's in its own row).
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from thinkhead_native import phones
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.life_generator import PoseSource, head_pose_track, random_clip_track


def corr(x, y):
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if len(x) < 3 or x.std() < 1e-9 or y.std() < 1e-9:
        return np.nan
    return float(np.corrcoef(x, y)[0, 1])


def ks(a, b):
    a, b = np.sort(a), np.sort(b)
    grid = np.concatenate([a, b])
    return float(
        np.max(np.abs(np.searchsorted(a, grid, "right") / len(a) - np.searchsorted(b, grid, "right") / len(b)))
    )


LAGS = range(-6, 7)


def prosody_features(f0, energy, speech, fps):
    """Per frame: energy (dB about the sentence's speech median), F0 (semitones about the
    sentence's voiced median, 0 unvoiced), speech, and time from the speech onset / to its end
    in 0.2 s bins (a phrase-position code); at lags -6..6 frames; a constant."""
    n = len(f0)
    floor = np.median(energy[~speech]) if (~speech).any() else -60.0
    voiced = speech & (f0 > 0) & (energy > floor + 12)
    st = np.zeros(n)
    if voiced.any():
        st[voiced] = 12 * np.log2(f0[voiced] / np.median(f0[voiced]))
    en = energy - (np.median(energy[speech]) if speech.any() else 0.0)
    idx = np.flatnonzero(speech)
    t = np.arange(n) / fps
    pos = np.zeros((n, 8))
    if len(idx):
        a, b = t[idx[0]], t[idx[-1]]
        for j in range(4):
            pos[:, j] = (t - a >= 0.2 * j - 0.4) & (t - a < 0.2 * j - 0.2)
            pos[:, 4 + j] = (t - b >= 0.2 * j) & (t - b < 0.2 * j + 0.2)
    base = np.column_stack([en / 10.0, st / 5.0, voiced, speech, pos])
    cols = [np.roll(base, lag, axis=0) for lag in LAGS]
    return np.column_stack(cols + [np.ones(n)])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("features", help="extract.py output (audio pitch and energy of every sentence)")
    ap.add_argument("--db")
    ap.add_argument("--held", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--candidates", type=int, default=8)
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    db = MotionDatabase.load(a.db)
    z = np.load(a.features)
    fidx = {str(s): i for i, s in enumerate(z["ids"])}
    off = z["offsets"]
    if db.pose is None:  # a database built before the pose section: take it from the features
        db.pose = np.concatenate([z["pose"][off[fidx[s]] : off[fidx[s] + 1]] for s in db.sentence_ids])
    rng = np.random.default_rng(a.seed)
    held = sorted(rng.choice(db.n_sentences, size=a.held, replace=False).tolist())
    held_ids = [db.sentence_ids[s] for s in held]
    source = PoseSource.from_database(db, exclude=held_ids)
    fps = db.source_rate
    methods = ["recorded", "none", "random clip", "prosody regression", "unit selection"]
    # The prosody model: ridge regression of the pose on prosodic features, fitted on the others.
    xs, ys = [], []
    for s, sid in enumerate(db.sentence_ids):
        if sid in held_ids or sid not in fidx:
            continue
        i = fidx[sid]
        rec = np.asarray(db.pose[db.src_offsets[s] : db.src_offsets[s + 1]], np.float64)
        rec = rec - np.median(rec, axis=0)
        f0, energy, speech = (z[k][off[i] : off[i + 1]][: len(rec)] for k in ("f0", "energy", "speech"))
        xs.append(prosody_features(f0, energy, speech, fps))
        ys.append(rec)
    x, y = np.concatenate(xs), np.concatenate(ys)
    ridge = np.linalg.solve(x.T @ x + 1.0 * np.eye(x.shape[1]), x.T @ y)
    acc: dict[str, dict[str, list]] = {
        m: {k: [] for k in ("err", "r_pitch", "r_yaw", "dev", "speed", "r_f0", "r_en")} for m in methods
    }
    for s, sid in zip(held, held_ids):
        rec = np.asarray(db.pose[db.src_offsets[s] : db.src_offsets[s + 1]], np.float64)
        rec = rec - np.median(rec, axis=0)
        n = len(rec)
        a0, b0 = int(db.phone_offsets[s]), int(db.phone_offsets[s + 1])
        seq = [(phones.PHONES[db.phone_id[q]], float(db.phone_start[q]), float(db.phone_end[q])) for q in range(a0, b0)]
        times = np.arange(n) / fps
        r = np.random.default_rng([a.seed, s])
        i = fidx[sid]
        f0, energy, speech = (z[k][off[i] : off[i + 1]][:n] for k in ("f0", "energy", "speech"))
        gen = {
            "recorded": rec,
            "none": np.zeros_like(rec),
            "random clip": random_clip_track(source, n, fps, r),
            "prosody regression": prosody_features(f0, energy, speech, fps) @ ridge,
            "unit selection": head_pose_track(source, seq, times, r, a.candidates),
        }
        floor = np.median(energy[~speech]) if (~speech).any() else -60.0
        voiced = speech & (f0 > 0) & (energy > floor + 12)
        for m, p in gen.items():
            deg = np.degrees(p[:, :3])
            rdeg = np.degrees(rec[:, :3])
            vel = np.gradient(deg, axis=0) * fps
            speed = np.linalg.norm(vel, axis=1)
            d = acc[m]
            d["err"].append(deg - rdeg)
            d["r_pitch"].append(corr(deg[:, 1], rdeg[:, 1]))
            d["r_yaw"].append(corr(deg[:, 0], rdeg[:, 0]))
            d["dev"].append(deg)
            d["speed"].append(speed)
            if voiced.sum() > 10:
                d["r_f0"].append(corr(f0[voiced], np.abs(vel[voiced, 0])))
            d["r_en"].append(corr(energy, speed))
    rec_speed = np.concatenate(acc["recorded"]["speed"])
    rows = {}
    for m in methods:
        d = acc[m]
        err = np.concatenate(d["err"])
        dev = np.concatenate(d["dev"])
        speed = np.concatenate(d["speed"])
        rows[m] = {
            "rmse_deg": np.sqrt(np.mean(err**2, axis=0)).round(3).tolist(),
            "r_pitch": round(float(np.nanmean(d["r_pitch"])), 3) if m != "none" else None,
            "r_yaw": round(float(np.nanmean(d["r_yaw"])), 3) if m != "none" else None,
            "sd_deg": dev.std(axis=0).round(3).tolist(),
            "speed_median_deg_s": round(float(np.median(speed)), 2),
            "ks_speed": round(ks(speed, rec_speed), 3),
            "r_f0_yawvel": round(float(np.nanmean(d["r_f0"])), 3) if m != "none" else None,
            "r_energy_speed": round(float(np.nanmean(d["r_en"])), 3) if m != "none" else None,
        }
    print(f"{len(held)} held-out sentences, seed {a.seed}, {len(source.poses)} source sentences")
    print(
        "| method | RMSE yaw/pitch/roll (deg) | r pitch | r yaw | sd yaw/pitch/roll (deg) | median speed (deg/s) "
        "| KS speed | r(F0, abs yaw vel) | r(energy, speed) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for m, r_ in rows.items():

        def f(v):
            return "-" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.3f}"

        print(
            f"| {m} | {' / '.join(f'{v:.2f}' for v in r_['rmse_deg'])} | {f(r_['r_pitch'])} | {f(r_['r_yaw'])} "
            f"| {' / '.join(f'{v:.2f}' for v in r_['sd_deg'])} | {r_['speed_median_deg_s']:.2f} | {r_['ks_speed']:.3f} "
            f"| {f(r_['r_f0_yawvel'])} | {f(r_['r_energy_speed'])} |"
        )
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
