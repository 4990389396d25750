"""Unseen-word folds by exclusion from the shipped database (a first measurement).

    .venv/bin/python docs/free_text/unseen_words.py [OUT.json]        # about 1.5 min

For every word of a GRID slot (command, colour, preposition, letter, digit, adverb), every
sentence containing it is left out of the index (`Generator(db, exclude=...)`, default options)
and synthesised from its recorded phone timing; against 10 random folds, the same sentences.
Metrics: speech PC1 R and lip-aperture R over the speech and over the word's own frames (GRID's
word times, 25 fps), the levels that served the word's phones and their matched sides. Limits:
the database's PCA still saw the held-out sentences (the motion did not); a slot of 4 words
holds out a quarter of the database per fold, so part of its loss is less data, not only the
unseen word. The issue's protocol (`evaluate --folds-by`, fold databases built without the
sentences) is still to be built; this gives the numbers it should find.
"""

import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from thinkhead_native import coverage
from thinkhead_native.evaluate.metrics import distances
from thinkhead_native.evaluate.protocol import folds_of
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.generator import Generator

sys.path.insert(0, str(Path(__file__).parent))
from context_and_r import compare, recorded_timing

ALIGN = Path("/work/shared/corpus/grid-s1/align")
SLOTS = ("command", "colour", "preposition", "letter", "digit", "adverb")


def grid_words(db):
    """sentence id -> [(start_s, end_s, word)] of its six words (GRID's alignment)."""
    out = {}
    for sid in db.sentence_ids:
        ws = [line.split() for line in (ALIGN / f"{sid}.align").read_text().splitlines()]
        ws = [(int(a) / 25000, int(b) / 25000, w) for a, b, w in ws if w not in ("sil", "sp")]
        if len(ws) == len(SLOTS):
            out[sid] = ws
    return out


def run(db, words, slot, groups):
    j = SLOTS.index(slot)
    fps = float(db.source_rate)
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    rows = []
    for held in groups:
        g = Generator(db, exclude=held)
        for sid in held:
            if sid not in words:
                continue
            s = where[sid]
            a, b, w = words[sid][j]
            timing = recorded_timing(db, s)
            rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
            rec_lip = distances(db.points(rec), db.point_ids)["lip_aperture"]
            m = g.generate(timing)
            pc1_s, lip_s = compare(db, m, timing, rec, rec_lip)
            pc1_w, lip_w = compare(
                db, m, timing, rec, rec_lip, slice(int(np.ceil(a * fps)), int(np.floor(b * fps)) + 1)
            )
            inword = [r for r in coverage.phone_reports(m, db) if r.phone != "SIL" and r.start < b and r.end > a]
            rows.append(
                {
                    "id": sid,
                    "word": w,
                    "pc1_r_speech": pc1_s,
                    "lip_r_speech": lip_s,
                    "pc1_r_word": pc1_w,
                    "lip_r_word": lip_w,
                    "word_levels": dict(Counter(r.level for r in inword)),
                    "word_sides": float(np.mean([(r.left + r.right) / 2 for r in inword])),
                }
            )
    return rows


def main(out="unseen_words.json"):
    db = MotionDatabase.load()
    words = grid_words(db)
    random10 = folds_of(list(db.sentence_ids), 10)
    result = {}
    print(
        "| slot | words | seen: speech PC1 R | lip R | word PC1 R | word lip R | unseen: speech PC1 R | lip R "
        "| word PC1 R | word lip R | word's phones tri / di / mono / viseme | word sides matched |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|")
    for slot in SLOTS:
        vocab = sorted({ws[SLOTS.index(slot)][2] for ws in words.values()})
        unseen = [[sid for sid, ws in words.items() if ws[SLOTS.index(slot)][2] == w] for w in vocab]
        result[slot] = {"seen": run(db, words, slot, random10), "unseen": run(db, words, slot, unseen)}

        def mean(rows, k):
            return np.nanmean([r[k] for r in rows])

        se, un = result[slot]["seen"], result[slot]["unseen"]
        lv = Counter()
        for r in un:
            lv.update(r["word_levels"])
        tot = sum(lv.values())
        levels = " / ".join(f"{100 * lv[k] / tot:.0f}%" for k in coverage.LEVELS)
        print(
            f"| {slot} | {len(vocab)} | "
            + " | ".join(f"{mean(se, k):.3f}" for k in ("pc1_r_speech", "lip_r_speech", "pc1_r_word", "lip_r_word"))
            + " | "
            + " | ".join(f"{mean(un, k):.3f}" for k in ("pc1_r_speech", "lip_r_speech", "pc1_r_word", "lip_r_word"))
            + f" | {levels} | {mean(un, 'word_sides'):.2f} |"
        )
    with open(out, "w") as f:
        json.dump(result, f)


if __name__ == "__main__":
    main(*sys.argv[1:])
