"""The coverage-matched evaluation: held-out recorded sentences served as a text is served.

    text = text_records("free_text.txt", db)        # the text's coverage, phone by phone
    rows = run_covmatch(db, text, seed=0)           # the 10 sentence folds, restricted

A free text has no recording, so its quality cannot be measured directly; its coverage report
(`thinkhead_native.coverage`) says how the database serves it: per phone the level (triphone,
diphone, monophone, a viseme stand-in) and whether the chosen recordings had the text's
neighbours on both, one or no side. This module replays that coverage onto held-out GRID
sentences, whose motion was recorded, so that their R against the recording is the expected
quality of the text (docs/evaluation.md, "Coverage-matched").

The replay. Every speech phone of the text (SIL left out) becomes a record of what the database
lacked around it: no triphone centred on it (its level is not "triphone"), no piece across the
boundary before or after it (no piece of any unit spanned it: the database has no diphone
there), a side unmatched (coverage's share of that edge's candidates with the text's neighbour
class is at most one half), a stand-in (level "viseme"). The records of the whole text, in its
order, form a ring; each held-out sentence takes a seeded random offset into it and its speech
phones, in order, take consecutive records (so the runs of poorly covered phones that real text
has are kept, and every record is drawn equally often in expectation). A record becomes the
generator's per-phone restriction (cpp/generator.h RestrictFlag: the triphone not looked up, no
piece across a cut boundary, only candidates whose source neighbour on an unmatched side is of
another viseme class) and, for a stand-in, a seeded other phone of the same viseme class that
the fold's index holds is looked up instead (the learned model still reads the phone itself).

Each sentence is synthesised once under its restriction (and once without, for reference) from
its recorded phone timing, with its fold left out of the index and of the learned model's
training (evaluate.heldout); R of PC1 and of lip aperture over the speech, for unit selection
alone and for the blend with the model. The drawn (level, context) distribution is reported next
to the text's, and the one the generator really produced (the coverage report of the restricted
motion, `coverage.phone_reports`) next to both.
"""

from __future__ import annotations

import dataclasses
import time
from collections import Counter

import numpy as np

from .. import phones
from ..cli import Progress
from ..coverage import LEVELS, MATCH_SHARE, MATCHES, generated_sentences, phone_reports, read_lines
from ..errors import InputError
from ..motion.database import MotionDatabase
from ..motion.generator import VISEME_TABLE, Generator, GeneratorOptions
from ..reference.generator import CUT_AFTER, NO_TRIPHONE, UNMATCHED_LEFT, UNMATCHED_RIGHT  # cpp RestrictFlag
from .heldout import LazySamples, fold_model, heldout_folds, lip_aperture, measure_motion, recorded_timing
from .metrics import speech_span

_SIL = phones.PHONE_ID[phones.SIL]
CELLS = tuple((lv, m) for lv in LEVELS for m in MATCHES)


@dataclasses.dataclass(frozen=True)
class Record:
    """What the database lacked around one speech phone of the text."""

    level: str  # coverage.LEVELS
    match: str  # coverage.MATCHES
    no_triphone: bool
    cut_before: bool  # no piece spans this phone and the one before
    cut_after: bool
    unmatched_left: bool
    unmatched_right: bool
    stand_in: bool


def spanned_boundaries(raw: dict, n: int) -> np.ndarray:
    """(n - 1,) bool: whether some piece (of any unit) covers both phones of each boundary."""
    out = np.zeros(max(n - 1, 0), bool)
    for f, ln in zip(raw["piece_first"], raw["piece_len"]):
        out[int(f) : int(f) + int(ln) - 1] = True
    return out


def motion_records(motion, db) -> list[Record]:
    """The records of the speech phones of one generated Motion (SIL left out)."""
    reps = phone_reports(motion, db)
    n = len(reps)
    spanned = spanned_boundaries(motion.raw, n)
    out = []
    for i, r in enumerate(reps):
        if r.phone == phones.SIL:
            continue
        out.append(
            Record(
                r.level,
                r.match,
                r.level != "triphone",
                i > 0 and not spanned[i - 1],
                i + 1 < n and not spanned[i],
                r.left <= MATCH_SHARE,
                r.right <= MATCH_SHARE,
                r.level == "viseme",
            )
        )
    return out


def text_records(arg: str, db=None, voice: str = "kal", progress: bool | None = None) -> dict:
    """TEXT_OR_FILE `arg` through Festival and the default generator on `db` (a MotionDatabase,
    a path or None: the shipped one), as `coverage` reports it: {"records": [Record, ...] (the
    text's speech phones in order), "sentences": n, "source": ...}."""
    lines, source = read_lines(arg)
    db = db if isinstance(db, MotionDatabase) else MotionDatabase.load(db)
    gen = Generator(db, model=None)
    records: list[Record] = []
    n = 0
    for _, _, motion in generated_sentences(lines, gen, voice, progress, "coverage of the text"):
        records += motion_records(motion, db)
        n += 1
    if not records:
        raise InputError(f"{source or 'text'}: no speech phones to match (only silence)")
    return {"records": records, "sentences": n, "source": source or "text", "voice": voice}


def distribution(cells) -> dict:
    """{(level, match): share} over an iterable of (level, match) pairs (every cell, 0 if none)."""
    c = Counter(cells)
    n = sum(c.values())
    return {cell: (c[cell] / n if n else 0.0) for cell in CELLS}


def marginals(dist: dict) -> dict:
    """{"level": {level: share}, "match": {match: share}} of a distribution()."""
    return {
        "level": {lv: sum(dist[lv, m] for m in MATCHES) for lv in LEVELS},
        "match": {m: sum(dist[lv, m] for lv in LEVELS) for m in MATCHES},
    }


def stand_ins(present) -> dict[int, list[int]]:
    """phone id -> the other phones of its viseme class that `present` ((40,) bool) holds."""
    out = {}
    for p in range(len(phones.PHONES)):
        if p == _SIL:
            continue
        out[p] = [
            q
            for q in range(len(phones.PHONES))
            if q not in (p, _SIL) and present[q] and VISEME_TABLE[q] == VISEME_TABLE[p]
        ]
    return out


@dataclasses.dataclass
class Draw:
    """A held-out sentence's restriction: per phone the RestrictFlag bits and the query id, and
    the records drawn for its speech phones (None at SIL)."""

    restriction: np.ndarray  # (N,) uint8
    query_ids: np.ndarray  # (N,) uint8
    records: list  # (N,) Record or None
    stand_in_missing: int  # stand-ins drawn for phones whose class has no other phone


def draw(ids, records: list[Record], rng: np.random.Generator, candidates: dict[int, list[int]]) -> Draw:
    """The restriction of one sentence of phone ids `ids`: its speech phones take consecutive
    records of the ring `records` from a random offset; `candidates`: stand_ins()."""
    ids = np.asarray(ids, np.uint8)
    n = len(ids)
    flags = np.zeros(n, np.uint8)
    query = ids.copy()
    drawn: list = [None] * n
    missing = 0
    at = int(rng.integers(len(records)))
    for i in range(n):
        if ids[i] == _SIL:
            continue
        r = records[at % len(records)]
        at += 1
        drawn[i] = r
        f = 0
        if r.no_triphone:
            f |= NO_TRIPHONE
        if r.cut_after and i + 1 < n:
            f |= CUT_AFTER
        if r.cut_before and i > 0:
            flags[i - 1] |= CUT_AFTER
        if r.unmatched_left:
            f |= UNMATCHED_LEFT
        if r.unmatched_right:
            f |= UNMATCHED_RIGHT
        flags[i] |= f
        if r.stand_in:
            options = candidates.get(int(ids[i]), [])
            if options:
                query[i] = options[int(rng.integers(len(options)))]
            else:
                missing += 1
    return Draw(flags, query, drawn, missing)


def sampling_bound(shares: dict, n_sentences: int, z: float = 4.0) -> dict:
    """Per cell, the largest difference between a drawn and the target share that sampling
    explains: z standard errors of a share estimated from `n_sentences` independent draws
    (a sentence's phones are consecutive records, so the sentence, not the phone, is the
    independent unit: conservative)."""
    return {c: z * np.sqrt(max(p * (1 - p), 1e-4) / max(n_sentences, 1)) for c, p in shares.items()}


def run_covmatch(
    db: MotionDatabase,
    text: dict,
    options: GeneratorOptions | None = None,
    seed: int = 0,
    folds=None,
    progress: bool = False,
    log=None,
    training: dict | None = None,
    cache: bool = False,
) -> dict:
    """Every sentence of `folds` ([(label, ids)]; default the 10 sentence folds) synthesised
    from its recorded timing with its fold held out, under the restriction drawn from the
    text's records (text_records) and without any; returns {"rows": [...], "drawn": [(level,
    match), ...], "realised": [...], "stand_in_missing": n}."""
    options = options or GeneratorOptions()
    records = text["records"]
    folds = folds if folds is not None else heldout_folds(db, "sentence")
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    fps = float(db.source_rate)
    rng = np.random.default_rng(seed)
    samples = LazySamples(db) if options.w_model > 0 else None
    rows, drawn, realised, missing = [], [], [], 0
    bar = Progress(sum(len(f) for _, f in folds), "coverage-matched", enabled=None if progress else False)
    for label, held in folds:
        t0 = time.perf_counter()
        model = fold_model(db, held, samples, training, cache, log) if samples is not None else None
        gen = Generator(db, options, exclude=held, model=model)
        candidates = stand_ins(gen.present)
        for sid in held:
            s = where[sid]
            timing = recorded_timing(db, s)
            ids = np.array([phones.PHONE_ID[p] for p, _, _ in timing], np.uint8)
            bounds = np.array([timing[0][1]] + [e for _, _, e in timing], np.float64)
            d = draw(ids, records, rng, candidates)
            missing += d.stand_in_missing
            rec = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
            rec_lip = lip_aperture(db, rec)
            speech = speech_span(timing, len(rec), fps)
            row: dict = {"id": sid, "fold": label}
            for name, kw in (("restricted", {"restriction": d.restriction, "query_ids": d.query_ids}), ("free", {})):
                m = gen.generate_arrays(ids, bounds, **kw)
                unit = dataclasses.replace(m, pcs300=m.raw["unit_pcs"]) if "unit_pcs" in m.raw else m
                row[name] = {
                    "unit": measure_motion(db, unit, rec, rec_lip, speech),
                    "blend": measure_motion(db, m, rec, rec_lip, speech),
                }
                if name == "restricted":
                    reps = phone_reports(m, db)
                    got = [(r.level, r.match) for r, dr in zip(reps, d.records) if dr is not None]
                    realised += got
                    row["realised"] = distribution(got)
            drawn += [(r.level, r.match) for r in d.records if r is not None]
            rows.append(row)
            bar.update(1, sid)
        if log:
            log(f"fold {label}: {len(held)} sentences in {time.perf_counter() - t0:.0f} s")
    bar.close()
    return {"rows": rows, "drawn": drawn, "realised": realised, "stand_in_missing": missing}


def summarise_covmatch(result: dict) -> dict:
    """Means over sentences (NaN left out) of every (run, method, metric)."""
    out: dict = {}
    for run in ("restricted", "free"):
        for method in ("unit", "blend"):
            for k in ("pc1", "lip"):
                v = np.array([r[run][method][k] for r in result["rows"]], np.float64)
                out[f"{run}_{method}_{k}"] = float(v[np.isfinite(v)].mean()) if np.isfinite(v).any() else float("nan")
    return out


def format_covmatch(text: dict, result: dict, weight: float, gate: float = 0.0) -> str:
    """The distributions (target, drawn, realised) and the R table, in markdown."""
    target = distribution((r.level, r.match) for r in text["records"])
    dr = distribution(result["drawn"])
    got = distribution(result["realised"])
    n = len(result["rows"])
    bound = sampling_bound(target, n)
    lines = [
        f"coverage-matched: {n} held-out sentences, {len({r['fold'] for r in result['rows']})} folds; "
        f"the text: {text['source']}, {text['sentences']} sentences, {len(text['records'])} speech phones",
        "",
        "| level | context | text (target) | drawn | realised |",
        "|---|---|---:|---:|---:|",
    ]
    for lv, m in CELLS:
        if target[lv, m] or dr[lv, m] or got[lv, m]:
            lines.append(
                f"| {lv} | {m} | {100 * target[lv, m]:.1f}% | {100 * dr[lv, m]:.1f}% | {100 * got[lv, m]:.1f}% |"
            )
    mt, md, mg = marginals(target), marginals(dr), marginals(got)
    for kind, keys in (("level", LEVELS), ("match", MATCHES)):
        lines.append(
            f"| {kind} | | "
            + " / ".join(f"{100 * mt[kind][k]:.1f}" for k in keys)
            + " | "
            + " / ".join(f"{100 * md[kind][k]:.1f}" for k in keys)
            + " | "
            + " / ".join(f"{100 * mg[kind][k]:.1f}" for k in keys)
            + " |"
        )
    worst = max(abs(dr[c] - target[c]) / bound[c] for c in CELLS)
    lines.append(
        f"(drawn against target: largest cell difference {worst:.2f} of its 4-standard-error bound; "
        f"stand-ins without another phone of their class: {result['stand_in_missing']})"
    )
    s = summarise_covmatch(result)
    lines += [
        "",
        "| synthesis | coverage-matched: speech PC1 R | lip-aperture R | unrestricted: speech PC1 R | lip-aperture R |",
        "|---|---:|---:|---:|---:|",
    ]
    for method, name in (
        ("unit", "unit selection (w_model 0)"),
        ("blend", f"with the model (w_model {weight:g}" + (f", model_gate {gate:g})" if gate else ")")),
    ):
        lines.append(
            f"| {name} | {s[f'restricted_{method}_pc1']:.3f} | {s[f'restricted_{method}_lip']:.3f} | "
            f"{s[f'free_{method}_pc1']:.3f} | {s[f'free_{method}_lip']:.3f} |"
        )
    return "\n".join(lines)
