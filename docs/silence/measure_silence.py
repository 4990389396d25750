"""The lips in silence: unit selection, the model blended everywhere, and the model's weight
ramped to 0 inside silences, on held-out GRID sentences against their recorded motion.

    nice -n 10 .venv/bin/python docs/silence/measure_silence.py [--folds 1,2] [--ramps 0.05,0.1,0.2]

The shortcut held-out protocol of evaluate --folds-by sentence (evaluate/heldout.py): the
standard folds' sentences left out of the index and of the fold's model, synthesised from
their recorded timing. Per 25 fps frame: silence = outside every non-SIL phone of the timing
(lead-in, pauses, lead-out); speech-only R as evaluate measures it.
"""

import argparse
import dataclasses

import numpy as np

from thinkhead_native import phones
from thinkhead_native.evaluate import folds_of
from thinkhead_native.evaluate.heldout import lip_aperture, recorded_timing
from thinkhead_native.evaluate.metrics import pearson, speech_span
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator, GeneratorOptions

W = 0.6


def kinds(timing, n, fps):
    """(n,) 0 speech, 1 lead-in, 2 pause, 3 lead-out of the frames k / fps."""
    t = np.arange(n) / fps
    speech = [(a, b) for p, a, b in timing if p != phones.SIL]
    inside = np.zeros(n, bool)
    for a, b in speech:
        inside |= (t >= a) & (t < b)
    k = np.where(inside, 0, 2)
    k[t < speech[0][0]] = 1
    k[t >= speech[-1][1]] = 3
    return k


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--folds", default="1,2")
    ap.add_argument("--ramps", default="0.05,0.1,0.2")
    ap.add_argument(
        "--lead-in", type=float, default=None, help="cut each lead-in to about this many seconds (as TTS timing has)"
    )
    args = ap.parse_args()
    db = MotionDatabase.load()
    fps = float(db.source_rate)
    ramps = [float(r) for r in args.ramps.split(",")]
    variants = ["unit", "blend", *[f"ramp_{r:g}" for r in ramps]]
    folds = folds_of(list(db.sentence_ids), 10)
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    samples = sw.all_samples(db, sw.CHOSEN_CONFIG, every=sw.CHOSEN_EVERY)
    acc = {
        v: {"pc1": [], "lip": [], "sil_lip_err": [], "sil_lip_abs": [], "sil_pc1_err": [], "sil_pc1_sq": []}
        for v in variants
    }
    by_kind = {v: {k: [] for k in (1, 2, 3)} for v in ["rec", *variants]}
    BINS = (0.0, 0.05, 0.1, 0.2, 0.4, np.inf)  # s from the nearest speech, inside silences
    by_dist = {v: [[] for _ in BINS[:-1]] for v in ["rec", *variants]}
    worst_gap = -1.0  # the generator's output against the ramp_SILENCE_RAMP_S variant (after the fix: ~0)
    for f in [int(x) - 1 for x in args.folds.split(",")]:
        held = folds[f]
        model = sw.train_model(db, exclude=held, samples=samples)
        gen = Generator(db, GeneratorOptions(w_model=W), exclude=held, model=model)
        for sid in held:
            s = where[sid]
            timing = recorded_timing(db, s)
            rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
            if args.lead_in is not None:  # drop whole recorded frames before the cut, shift the timing
                cut = max(0, int(np.floor((timing[1][1] - args.lead_in) * fps)))
                dt = cut / fps
                timing = [(p, max(0.0, a - dt), b - dt) for p, a, b in timing if b - dt > 1e-6]
                rec = rec[cut:]
            rec_lip = lip_aperture(db, rec)
            m = gen.generate(timing)
            unit = m.raw["unit_pcs"].astype(np.float64)
            ids = np.array([phones.PHONE_ID[p] for p in m.phones], np.uint8)
            bounds = np.asarray(m.bounds, np.float64)
            model_pcs = model.native().blend(ids, bounds, float(db.rate))
            t300 = bounds[0] + np.arange(len(unit)) / float(db.rate)
            out = {"unit": unit, "blend": sw.blend(unit, model_pcs, W)}
            for r in ramps:
                w = W * sw.silence_weight_curve(ids, bounds, t300, r)
                out[f"ramp_{r:g}"] = sw.blend(unit, model_pcs, w)
            shipped = (
                np.abs(m.pcs300 - out[f"ramp_{sw.SILENCE_RAMP_S:g}"]).max()
                if f"ramp_{sw.SILENCE_RAMP_S:g}" in out
                else None
            )
            worst_gap = max(worst_gap, -1.0 if shipped is None else float(shipped))
            n = len(rec)
            kind = kinds(timing, n, fps)
            sp = speech_span(timing, n, fps)
            sil = kind > 0
            tk = np.arange(n) / fps
            sp_iv = [(a, b) for p, a, b in timing if p != phones.SIL]
            dist = np.min([np.maximum(0, np.maximum(a - tk, tk - b)) for a, b in sp_iv], axis=0)
            dbin = np.digitize(dist, BINS[1:-1])
            for j in range(len(BINS) - 1):
                if (sil & (dbin == j)).any():
                    by_dist["rec"][j].extend(rec_lip[sil & (dbin == j)])
            for k in (1, 2, 3):
                if (kind == k).any():
                    by_kind["rec"][k].append(rec_lip[kind == k].mean())
            for v, pcs in out.items():
                syn = dataclasses.replace(m, pcs300=np.asarray(pcs, np.float32)).at_fps(fps)[:n]
                lip = lip_aperture(db, syn)
                nn = min(len(syn), n)
                a = acc[v]
                a["pc1"].append(pearson(syn[sp, 0], rec[sp, 0]))
                a["lip"].append(pearson(lip[sp], rec_lip[:nn][sp]))
                e = lip[:nn][sil[:nn]] - rec_lip[:nn][sil[:nn]]
                a["sil_lip_err"].extend(e)
                a["sil_lip_abs"].extend(np.abs(e))
                e1 = syn[:nn, 0][sil[:nn]] - rec[:nn, 0][sil[:nn]]
                a["sil_pc1_err"].extend(e1)
                a["sil_pc1_sq"].extend(e1 * e1)
                for j in range(len(BINS) - 1):
                    sel = sil[:nn] & (dbin[:nn] == j)
                    by_dist[v][j].extend(lip[:nn][sel])
                for k in (1, 2, 3):
                    if (kind[:nn] == k).any():
                        by_kind[v][k].append(lip[:nn][kind[:nn] == k].mean())
        print(
            f"fold {f + 1}: {len(held)} sentences; generator vs ramp_{sw.SILENCE_RAMP_S:g}: {worst_gap:.2e}", flush=True
        )
    print(
        "| synthesis | speech PC1 R | speech lip R | silence lip bias mm | silence lip MAE mm"
        " | silence PC1 bias | silence PC1 RMSE | lip lead-in / pause / lead-out mm |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---|")

    def mean(x):
        return f"{np.mean(x):.2f}" if x else "-"

    rec_k = " / ".join(mean(by_kind["rec"][k]) for k in (1, 2, 3))
    print(f"| recorded | | | | | | | {rec_k} |")
    for v in variants:
        a = acc[v]
        ks = " / ".join(mean(by_kind[v][k]) for k in (1, 2, 3))
        print(
            f"| {v} | {np.nanmean(a['pc1']):.3f} | {np.nanmean(a['lip']):.3f} | {np.mean(a['sil_lip_err']):+.2f} | "
            f"{np.mean(a['sil_lip_abs']):.2f} | {np.mean(a['sil_pc1_err']):+.3f} | "
            f"{np.sqrt(np.mean(a['sil_pc1_sq'])):.3f} | {ks} |"
        )
    print()
    heads = [f"{1000 * a:g}-{1000 * b:g} ms" for a, b in zip(BINS[:-1], BINS[1:])]
    print("| silence lip aperture (mm) by distance to speech | " + " | ".join(heads) + " |")
    print("|---|" + "---:|" * len(heads))
    for v in ["rec", *variants]:
        cells = [f"{np.mean(x):.2f} ({len(x)})" if v == "rec" else f"{np.mean(x):.2f}" if x else "" for x in by_dist[v]]
        print(f"| {v} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
