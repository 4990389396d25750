"""Blink and head-pose statistics of a corpus from `extract.py`'s features and a database's phones.

    .venv/bin/python docs/life/measure.py life-features.npz [--db grid-s1.thdb] [--json out.json]

Blinks: per sentence the eyelid aperture (both eyes' mean) is turned into a closure
1 - aperture / open, `open` the sentence's 80th percentile; a blink is a run of frames with
closure above BLINK_ON whose peak reaches BLINK_PEAK, and is at most MAX_BLINK_FRAMES long
(a longer run is a downward look or a squint, not a blink). Its duration is the run's length at
half its peak closure; closing = frames from the run's start to the peak, opening = from the peak
to the run's end. Where a blink falls: in the GRID words (speech) or in sil/sp, and against the
database's forced-aligned bilabial phones (P B M) of the sentence.
Head pose: each sentence's pose about its median; amplitudes, velocities, and their relation to
speech energy and pitch.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from thinkhead_native import phones
from thinkhead_native.motion.database import MotionDatabase

BLINK_ON = 0.12
BLINK_PEAK = 0.25
MAX_BLINK_FRAMES = 10
BILABIALS = ("P", "B", "M")
#: The stretch before a phrase's end where this speaker's blinks gather (docs/life.md).
PHRASE_END_S = 0.75


def load(path):
    z = np.load(path)
    o = z["offsets"]
    sents = []
    for s, sid in enumerate(z["ids"]):
        a, b = int(o[s]), int(o[s + 1])
        sents.append({k: z[k][a:b] for k in ("aperture", "pose", "energy", "f0", "speech", "valid")} | {"id": str(sid)})
    return sents, float(z["fps"])


def runs(mask):
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def closure(ap: np.ndarray) -> np.ndarray:
    ok2 = np.isfinite(ap).any(axis=1)
    a = np.full(len(ap), np.nan)
    a[ok2] = np.nanmean(ap[ok2], axis=1)
    ok = np.isfinite(a)
    if ok.sum() < 10:
        return np.full(len(a), np.nan)
    open_ = np.percentile(a[ok], 80)
    c = 1.0 - a / open_
    return np.where(ok, c, 0.0)


def blinks(c: np.ndarray):
    """[(start, peak, stop, peak closure, half-peak frames)] of one sentence's closure."""
    out = []
    for a, b in runs(c > BLINK_ON):
        seg = c[a:b]
        k = int(np.argmax(seg))
        if seg[k] < BLINK_PEAK or b - a > MAX_BLINK_FRAMES:
            continue
        out.append((a, a + k, b, float(seg[k]), int((seg >= 0.5 * seg[k]).sum())))
    return out


def bilabial_mask(db, sid: str, n: int, fps: float):
    if db is None or sid not in db.sentence_ids:
        return None
    s = db.sentence_ids.index(sid)
    t = (np.arange(n) + 0.5) / fps
    m = np.zeros(n, bool)
    for q in range(int(db.phone_offsets[s]), int(db.phone_offsets[s + 1])):
        if phones.PHONES[db.phone_id[q]] in BILABIALS:
            m |= (t >= db.phone_start[q]) & (t < db.phone_end[q])
    return m


def corr(x, y):
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if len(x) < 3 or x.std() == 0 or y.std() == 0:
        return np.nan
    return float(np.corrcoef(x, y)[0, 1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("features")
    ap.add_argument("--db", help="database with the sentences' forced-aligned phones (default: the shipped one)")
    ap.add_argument("--json")
    a = ap.parse_args(argv)
    sents, fps = load(a.features)
    db = MotionDatabase.load(a.db)
    peaks_hist = []
    ev = []  # per blink: dict
    t_speech = t_pause = t_bilabial = 0.0
    in_lead = in_trail = in_speech = in_inner_pause = 0
    rel_onset, rel_end = [], []
    ibi = []
    t_end = t_mid = 0.0  # speech time in the last PHRASE_END_S and before it
    n_end = n_mid = 0
    bil_end = bil_mid = 0.0  # bilabial time in each
    hit_end = hit_mid = 0  # blinks peaking in a bilabial, in each
    # blinks and exposure (s) by position: bins of 0.25 s from the speech onset and to its end
    edges = np.arange(-1.0, 3.01, 0.25)
    by_onset, exp_onset = np.zeros(len(edges) - 1), np.zeros(len(edges) - 1)
    by_end, exp_end = np.zeros(len(edges) - 1), np.zeros(len(edges) - 1)
    pose_dev, vel_speech, vel_pause = [], [], []
    r_f0_pitch, r_f0_yawvel, r_energy_speed, r_f0_speed = [], [], [], []
    for s in sents:
        n = len(s["speech"])
        c = closure(s["aperture"])
        for lo, hi in runs(c > BLINK_ON):
            peaks_hist.append(float(np.max(c[lo:hi])))
        sp = s["speech"]
        words = np.flatnonzero(sp)
        if len(words) == 0:
            continue
        first, last = words[0], words[-1]
        bil = bilabial_mask(db, s["id"], n, fps)
        t_speech += sp.sum() / fps
        t_pause += (~sp).sum() / fps
        if bil is not None:
            t_bilabial += bil.sum() / fps
        tt = np.arange(n) / fps
        exp_onset += np.histogram(tt - first / fps, edges)[0] / fps
        exp_end += np.histogram(last / fps - tt, edges)[0] / fps
        found = blinks(c)
        near_end = sp & (tt > last / fps - PHRASE_END_S)
        t_end += near_end.sum() / fps
        t_mid += (sp & ~near_end).sum() / fps
        if bil is not None:
            bil_end += (bil & near_end).sum() / fps
            bil_mid += (bil & sp & ~near_end).sum() / fps
        for _, pk, _, _, _ in found:
            if sp[pk]:
                n_end += int(near_end[pk])
                n_mid += int(not near_end[pk])
                if bil is not None and bil[pk]:
                    hit_end += int(near_end[pk])
                    hit_mid += int(not near_end[pk])
        ibi += [(b[1] - a_[1]) / fps for a_, b in zip(found, found[1:])]
        for st, pk, en, peak, half in found:
            by_onset += np.histogram([(pk - first) / fps], edges)[0]
            by_end += np.histogram([(last - pk) / fps], edges)[0]
            shut = np.arange(st, en)
            e = {
                "peak": peak,
                "half_s": half / fps,
                "close_s": (pk - st + 0.5) / fps,
                "open_s": (en - pk - 0.5) / fps,
                "speech": bool(sp[pk]),
                "bilabial_overlap": bool(bil is not None and bil[shut].any()),
                "bilabial_at_peak": bool(bil is not None and bil[pk]),
            }
            ev.append(e)
            if pk < first:
                in_lead += 1
            elif pk > last:
                in_trail += 1
            elif sp[pk]:
                in_speech += 1
            else:
                in_inner_pause += 1
            rel_onset.append((pk - first) / fps)
            rel_end.append((pk - last) / fps)
        p = s["pose"].astype(np.float64)
        dev = p - np.median(p, axis=0)
        dev[:, :3] = np.degrees(dev[:, :3])
        pose_dev.append(dev)
        vel = np.gradient(dev[:, :3], axis=0) * fps  # deg/s
        speed = np.linalg.norm(vel, axis=1)
        vel_speech.append(speed[sp])
        vel_pause.append(speed[~sp])
        floor = np.median(s["energy"][~sp]) if (~sp).any() else -60
        voiced = sp & (s["f0"] > 0) & (s["energy"] > floor + 12)
        if voiced.sum() > 10:
            r_f0_pitch.append(corr(s["f0"][voiced], dev[voiced, 1]))
            r_f0_yawvel.append(corr(s["f0"][voiced], np.abs(vel[voiced, 0])))
            r_f0_speed.append(corr(s["f0"][voiced], speed[voiced]))
        r_energy_speed.append(corr(s["energy"], speed))
    minutes = (t_speech + t_pause) / 60
    nb = len(ev)
    dev = np.concatenate(pose_dev)
    names = ["yaw", "pitch", "roll", "x", "y", "z"]
    out = {
        "sentences": len(sents),
        "minutes": round(minutes, 2),
        "speech_minutes": round(t_speech / 60, 2),
        "closure_peak_histogram": np.histogram(peaks_hist, bins=[0.12, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0])[
            0
        ].tolist(),
        "blinks": nb,
        "blinks_per_minute": round(nb / minutes, 2),
        "blinks_per_minute_speech": round(sum(e["speech"] for e in ev) / (t_speech / 60), 2),
        "blinks_per_minute_pause": round(sum(not e["speech"] for e in ev) / (t_pause / 60), 2),
        "where": {
            "leading_silence": in_lead,
            "inside_speech": in_speech,
            "inner_pause": in_inner_pause,
            "trailing_silence": in_trail,
        },
        "peak_closure_median": round(float(np.median([e["peak"] for e in ev])), 3) if ev else None,
        "half_peak_duration_s": np.percentile([e["half_s"] for e in ev], [25, 50, 75]).round(3).tolist()
        if ev
        else None,
        "closing_s_median": round(float(np.median([e["close_s"] for e in ev])), 3) if ev else None,
        "opening_s_median": round(float(np.median([e["open_s"] for e in ev])), 3) if ev else None,
        "closing_s_mean": round(float(np.mean([e["close_s"] for e in ev])), 3) if ev else None,
        "opening_s_mean": round(float(np.mean([e["open_s"] for e in ev])), 3) if ev else None,
        "bilabial_share_of_speech_time": round(t_bilabial / t_speech, 3) if t_speech else None,
        "blinks_in_speech_with_peak_in_bilabial": sum(e["bilabial_at_peak"] for e in ev if e["speech"]),
        "blinks_in_speech": sum(e["speech"] for e in ev),
        "bilabial_ratio_to_chance": round(
            sum(e["bilabial_at_peak"] for e in ev if e["speech"])
            / (sum(e["speech"] for e in ev) * t_bilabial / t_speech),
            3,
        )
        if ev
        else None,
        "bilabial_ratio_to_chance_by_position": round(
            (hit_end + hit_mid) / (n_end * bil_end / t_end + n_mid * bil_mid / t_mid), 3
        ),
        "bilabial_share_last_0.75s_and_before": [round(bil_end / t_end, 3), round(bil_mid / t_mid, 3)],
        "blinks_per_minute_last_0.75s_of_speech": round(60 * n_end / t_end, 1),
        "blinks_per_minute_speech_before_that": round(60 * n_mid / t_mid, 1),
        "blinks_overlapping_bilabial": sum(e["bilabial_overlap"] for e in ev),
        "blink_peak_minus_speech_onset_s": np.percentile(rel_onset, [10, 25, 50, 75, 90]).round(2).tolist()
        if ev
        else None,
        "blink_peak_minus_speech_end_s": np.percentile(rel_end, [10, 25, 50, 75, 90]).round(2).tolist() if ev else None,
        "inter_blink_interval_s_p5_p25_p50": np.percentile(ibi, [5, 25, 50]).round(2).tolist() if ibi else None,
        "rate_per_min_by_time_from_speech_onset": {
            f"{lo:+.2f}": round(float(60 * k / e), 1) for lo, k, e in zip(edges, by_onset, exp_onset) if e > 60
        },
        "rate_per_min_by_time_before_speech_end": {
            f"{lo:+.2f}": round(float(60 * k / e), 1) for lo, k, e in zip(edges, by_end, exp_end) if e > 60
        },
        "pose_sd_within_sentence": dict(zip(names, np.std(dev, axis=0).round(3).tolist())),
        "pose_abs_p50_p90_p99": {
            k: np.percentile(np.abs(dev[:, j]), [50, 90, 99]).round(2).tolist() for j, k in enumerate(names)
        },
        "head_speed_deg_s_median_speech": round(float(np.median(np.concatenate(vel_speech))), 2),
        "head_speed_deg_s_median_pause": round(float(np.median(np.concatenate(vel_pause))), 2),
        "r_f0_head_pitch_mean": round(float(np.nanmean(r_f0_pitch)), 3),
        "r_f0_abs_yaw_velocity_mean": round(float(np.nanmean(r_f0_yawvel)), 3),
        "r_f0_head_speed_mean": round(float(np.nanmean(r_f0_speed)), 3),
        "r_energy_head_speed_mean": round(float(np.nanmean(r_energy_speed)), 3),
    }
    print(json.dumps(out, indent=1))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
