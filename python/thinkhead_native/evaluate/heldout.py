"""Held-out protocols inside one database: folds of sentences, or of every sentence with a word.

    run_heldout(db, "letter", words=grid_words(corpus, db.sentence_ids))

The shortcut of `--folds` (docs/evaluation.md, "Unseen words"): instead of a database built
from the tracked corpus per fold (with its own PCA), the fold's sentences are left out of the
database's segment index (`Generator(db, exclude=fold)`) and of the learned model's training
(`sliding_window.train_model(db, exclude=fold)`), then synthesised from their recorded phone
timing and compared with their recorded motion in the database. The PCA basis still saw them
(their motion did not reach the synthesis); docs/free_text.md measured that the shortcut
reproduces the fold databases' means within 0.015 for unit selection.

Folds: "sentence", the 10 seeded folds of `folds_of`; a GRID slot ("command", "colour",
"preposition", "letter", "digit", "adverb"), one fold per word of the slot holding out every
sentence with that word, so the word is unseen by the index and the model. Each sentence is
measured twice from one synthesis: unit selection alone (the Motion's `unit_pcs`) and the
output with the learned model blended in (options.w_model), over the speech and over the
held-out word's own frames.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path

import numpy as np

from .. import phones
from ..build.corpus import NON_WORDS, align_path, read_grid_align
from ..cache import cache_dir
from ..cli import Progress
from ..errors import InputError
from ..motion import sliding_window as sw
from ..motion.database import MotionDatabase
from ..motion.generator import Generator, GeneratorOptions
from .metrics import distances, pearson, speech_span
from .protocol import folds_of

GRID_SLOTS = ("command", "colour", "preposition", "letter", "digit", "adverb")
FOLDS_BY = ("sentence", *GRID_SLOTS)
METHODS = ("unit", "blend")


def grid_words(corpus, sentence_ids) -> dict[str, list[tuple[float, float, str]]]:
    """sentence id -> its six GRID words (start_s, end_s, word) from the corpus's align files;
    sentences without a file or without six words are left out."""
    out = {}
    for sid in sentence_ids:
        path = align_path(corpus, sid)
        if not Path(path).is_file():
            continue
        ws = [w for w in read_grid_align(path) if w[2] not in NON_WORDS]
        if len(ws) == len(GRID_SLOTS):
            out[sid] = ws
    return out


def heldout_folds(db: MotionDatabase, by: str, words=None, k: int = 10) -> list[tuple[str, list[str]]]:
    """(label, sentence ids) of every fold of protocol `by` (FOLDS_BY)."""
    if by == "sentence":
        return [(f"fold {i + 1}", f) for i, f in enumerate(folds_of(list(db.sentence_ids), k))]
    if by not in GRID_SLOTS:
        raise InputError(f"--folds-by must be one of {', '.join(FOLDS_BY)}, got {by!r}")
    if not words:
        raise InputError(f"--folds-by {by} needs the corpus's GRID word alignments (align/<id>.align)")
    j = GRID_SLOTS.index(by)
    vocab = sorted({ws[j][2] for sid, ws in words.items() if sid in set(db.sentence_ids)})
    return [(w, [sid for sid in db.sentence_ids if sid in words and words[sid][j][2] == w]) for w in vocab]


def recorded_timing(db: MotionDatabase, s: int) -> list[tuple[str, float, float]]:
    """Sentence s's phone timing from the database. x (1 + 1e-6): the database's own float32
    times would match its entries "exactly" at tolerance 0 and starve the context cost."""
    a, b = int(db.phone_offsets[s]), int(db.phone_offsets[s + 1])
    return [
        (phones.PHONES[db.phone_id[i]], float(db.phone_start[i]) * (1 + 1e-6), float(db.phone_end[i]) * (1 + 1e-6))
        for i in range(a, b)
    ]


def fold_model(db: MotionDatabase, held, samples, training: dict | None = None, cache: bool = False, log=None):
    """The learned model of `db` trained without the sentences `held` (sliding_window.train_model).

    cache: keep it in the user cache (``<cache>/folds/``, named after the database's checksum,
    the held-out ids, the window configuration and the training settings), and reuse it there: a fold's
    MLP takes minutes to train, and the coverage-matched run and the folds share the folds. A
    cached model is used only when its file is tied to this database and its `trained_on` is
    every sentence but `held` (else it is trained again)."""
    held = sorted(held)
    path = None
    if cache:
        # Settings that are None (off) are left out of the key: a model trained before the setting
        # existed is the same model.
        settings = {k: v for k, v in {**sw.CHOSEN_TRAINING, **(training or {})}.items() if v is not None}
        key = json.dumps([held, dataclasses.asdict(sw.CHOSEN_CONFIG), sw.CHOSEN_EVERY, settings], sort_keys=True)
        path = cache_dir() / "folds" / f"{sw.database_checksum(db)}-{hashlib.sha1(key.encode()).hexdigest()[:16]}.swm"
        if path.is_file():
            try:
                model = sw.load_model(path, db)
            except InputError:
                model = None
            if model is not None and model.trained_on == frozenset(db.sentence_ids) - set(held):
                if log:
                    log(f"fold model from the cache: {path}")
                return model
    model = sw.train_model(db, exclude=held, samples=samples, **(training or {}))
    if model.trained_on & set(held):
        raise AssertionError("a fold's model saw its held-out sentences")
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        sw.save_model(model, path, db, training)
    return model


def lip_aperture(db: MotionDatabase, pcs) -> np.ndarray | None:
    """(F,) lip aperture (mm) of PC frames, or None when the database lacks the lip points."""
    return distances(db.points(pcs), db.point_ids).get("lip_aperture")


def measure_motion(db, motion, rec, rec_lip, span) -> dict:
    fps = float(db.source_rate)
    syn = motion.at_fps(fps)
    n = min(len(syn), len(rec))
    span = slice(span.start, min(span.stop, n))
    lip = lip_aperture(db, syn[:n])
    r_lip = pearson(lip[span], rec_lip[:n][span]) if lip is not None and rec_lip is not None else float("nan")
    return {"pc1": pearson(syn[span, 0], rec[span, 0]), "lip": r_lip}


def run_heldout(
    db: MotionDatabase,
    by: str,
    options: GeneratorOptions | None = None,
    words=None,
    progress: bool = False,
    log=None,
    folds=None,
    training: dict | None = None,
    cache: bool = False,
) -> list[dict]:
    """Every fold of `by` (or `folds`, [(label, ids)]): its model trained without it
    (sliding_window.CHOSEN_TRAINING with `training` applied; `cache`: see fold_model), its
    sentences synthesised and measured. Rows: {"id", "fold", "unit": {"pc1", "lip", "word_pc1",
    "word_lip"}, "blend": {...}}."""
    options = options or GeneratorOptions()
    folds = folds if folds is not None else heldout_folds(db, by, words)
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    slot = GRID_SLOTS.index(by) if by in GRID_SLOTS else None
    fps = float(db.source_rate)
    samples = LazySamples(db) if options.w_model > 0 else None
    rows: list[dict] = []
    bar = Progress(sum(len(f) for _, f in folds), f"held out by {by}", enabled=None if progress else False)
    for label, held in folds:
        t0 = time.perf_counter()
        model = fold_model(db, held, samples, training, cache, log) if samples is not None else None
        gen = Generator(db, options, exclude=held, model=model)
        for sid in held:
            s = where[sid]
            timing = recorded_timing(db, s)
            rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
            rec_lip = lip_aperture(db, rec)
            m = gen.generate(timing)
            unit = dataclasses.replace(m, pcs300=m.raw["unit_pcs"]) if "unit_pcs" in m.raw else m
            speech = speech_span(timing, len(rec), fps)
            row: dict = {"id": sid, "fold": label}
            for name, motion in (("unit", unit), ("blend", m)):
                row[name] = measure_motion(db, motion, rec, rec_lip, speech)
                if slot is not None and words and sid in words:
                    a, b, _ = words[sid][slot]
                    frames = slice(int(np.ceil(a * fps - 1e-6)), int(np.floor(b * fps + 1e-6)) + 1)
                    w = measure_motion(db, motion, rec, rec_lip, frames)
                    row[name].update(word_pc1=w["pc1"], word_lip=w["lip"])
            rows.append(row)
            bar.update(1, sid)
        if log:
            log(f"fold {label}: {len(held)} sentences in {time.perf_counter() - t0:.0f} s")
    bar.close()
    return rows


class LazySamples:
    """sliding_window.all_samples of a database, computed on first use (not at all when every
    fold's model comes from the cache); unpacks as the tuple train_model takes."""

    def __init__(self, db):
        self.db, self._value = db, None

    def __iter__(self):
        if self._value is None:
            self._value = sw.all_samples(self.db, sw.CHOSEN_CONFIG, every=sw.CHOSEN_EVERY)
        return iter(self._value)


def summarise_heldout(rows: list[dict]) -> dict:
    """Means over sentences (NaN, a constant signal, left out) per method and metric."""
    out: dict = {}
    for method in METHODS:
        keys = sorted({k for r in rows for k in r[method]})
        out[method] = {}
        for k in keys:
            v = np.array([r[method].get(k, np.nan) for r in rows], np.float64)
            out[method][k] = float(v[np.isfinite(v)].mean()) if np.isfinite(v).any() else float("nan")
    return out


def format_heldout(by: str, rows: list[dict], weight: float, gate: float = 0.0) -> str:
    s = summarise_heldout(rows)
    keys = [k for k in ("pc1", "lip", "word_pc1", "word_lip") if k in s["unit"]]
    head = {"pc1": "speech PC1 R", "lip": "speech lip R", "word_pc1": "word PC1 R", "word_lip": "word lip R"}
    lines = [
        f"held out by {by}: {len(rows)} sentences, {len({r['fold'] for r in rows})} folds",
        "| synthesis | " + " | ".join(head[k] for k in keys) + " |",
        "|---|" + "---:|" * len(keys),
    ]
    for method, name in (
        ("unit", "unit selection"),
        ("blend", f"with the model (w_model {weight:g}" + (f", model_gate {gate:g})" if gate else ")")),
    ):
        lines.append(f"| {name} | " + " | ".join(f"{s[method][k]:.3f}" for k in keys) + " |")
    return "\n".join(lines)
