"""Live phones measured against forced alignment on a GRID corpus (``live --evaluate``)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import audio
from .. import phones as ph
from ..build.alignment import align_sentence
from ..build.corpus import align_path, corpus_ids, video_path
from ..cli import Progress
from ..errors import InputError
from ..head import TalkingHead
from ..speech.recognise import FRAME_S, RATE
from .head import run_live


def frame_labels(segs, n: int) -> np.ndarray:
    """Phones [(phone, start_s, end_s)] -> the phone of each of `n` 10 ms frames (SIL elsewhere)."""
    out = np.full(n, ph.SIL, object)
    for p, s, e in segs:
        out[int(round(s / FRAME_S)) : int(round(e / FRAME_S))] = p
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
        out.update(
            viseme_speech=float(np.mean(va[sp] == vb[sp])),
            phone_speech=float(np.mean(a[sp] == b[sp])),
            chance_speech=float(pa @ pb),
        )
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


def pearson_common(x, y) -> float:
    """Pearson R of two signals over their common length; 0 when either is constant."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    n = min(len(x), len(y))
    x, y = x[:n] - x[:n].mean(), y[:n] - y[:n].mean()
    d = math.sqrt(float(x @ x) * float(y @ y))
    return float(x @ y / d) if d > 0 else 0.0


def evaluate(
    corpus_dir,
    n: int = 20,
    chunk_s: float = 0.16,
    warm: bool = False,
    head=None,
    progress: bool = True,
    **phone_options,
) -> dict:
    """Live phones against the forced alignment (build.alignment.align_sentence with the .align
    transcript) on `n` GRID sentences spread over the corpus (every len/n-th id of ids.txt).

    Each sentence is a fresh session (cold cepstral mean) unless warm=True: then all n are one
    continuous session (sentences back to back), as a person talking for a minute.
    Returns per-sentence rows and means: viseme/phone agreement, chance, PC1 R of live-driven
    against alignment-driven motion (25 fps), phone counts and the latency summary.
    """
    corpus = Path(corpus_dir)
    ids = corpus_ids(corpus)
    if not 1 <= int(n) <= len(ids):
        raise InputError(f"--sentences must be between 1 and {len(ids)}, got {n}")
    picked = ids[:: max(1, len(ids) // int(n))][: int(n)]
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
    latency = {
        "mean_s": round(float(a.mean()), 4),
        "p95_s": round(float(np.percentile(a, 95)), 4),
        "max_s": round(float(a.max()), 4),
    }
    return {
        "sentences": len(rows),
        "warm": bool(warm),
        "chunk_s": float(chunk_s),
        "mean": mean,
        "latency": latency,
        "rows": rows,
    }


def _row(sid, mine, ref, dur, pc_live, pc_ref) -> dict:
    r = {"id": sid, **{k: round(v, 4) for k, v in agreement(mine, ref, dur).items()}}
    r["per"] = round(phone_error_rate(mine, ref), 4)
    r["pc1_r"] = round(pearson_common(pc_live, pc_ref), 4)
    sp = [(s, e) for p, s, e in ref if p != ph.SIL]
    if sp:  # the same, inside the reference's speech only (first to last speech phone)
        k0, k1 = int(math.floor(sp[0][0] * 25)), int(math.ceil(sp[-1][1] * 25))
        r["pc1_r_speech"] = round(pearson_common(pc_live[k0:k1], pc_ref[k0:k1]), 4)
    r["phones_live"] = sum(p != ph.SIL for p, _, _ in mine)
    r["phones_ref"] = sum(p != ph.SIL for p, _, _ in ref)
    return r
