"""The held-out protocol: generator options to compare, folds (or a database that lacks the
sentences), and every sentence synthesised and measured (docs/evaluation.md)."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..build.builder import assemble, prepare_corpus
from ..build.corpus import corpus_ids
from ..cli import Progress
from ..errors import InputError
from ..motion.database import MotionDatabase
from ..motion.generator import Generator, GeneratorOptions, options_from
from ..motion.resample import spline_at_times
from ..motion.sliding_window import train_model
from .baseline import baseline_trajectory, phone_mean_poses
from .metrics import Recording, compare, recording, served_shares, triphone_coverage
from .report import finite, summarise


class Options:
    """Generator options to evaluate: a GeneratorOptions (`generator`, default the evaluated
    defaults, with keyword `changes` applied: selection="dp", k=5, ...) and the label of their
    row in the tables (`name`, else the fields that differ from the defaults)."""

    __slots__ = ("generator", "name")

    def __init__(self, generator: GeneratorOptions | None = None, name: str | None = None, **changes):
        self.generator = options_from(generator, **changes)
        self.name = name

    def __repr__(self) -> str:
        return f"Options({self.generator!r}, name={self.name!r})"

    @property
    def label(self) -> str:
        if self.name:
            return self.name
        default = GeneratorOptions().to_dict()
        diff = [(k, v) for k, v in self.generator.to_dict().items() if v != default[k]]
        return " ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in diff) or "default"


#: The generator options evaluate takes as flags: every GeneratorOptions field but the stream's.
EVALUATE_OPTIONS = tuple(k for k in GeneratorOptions().to_dict() if k != "dp_lag")

#: The comparison of docs/evaluation.md (--compare-options): each option against the defaults.
OPTION_GRID = (
    [Options(name="default")]
    + [Options(selection="original", warp="c0", exact_tol=0.010, name="original's: greedy, c0, exact 10 ms")]
    + [
        Options(selection=s, warp=w, exact_tol=e)
        for s in ("original", "dp")
        for w in ("c0", "c1")
        for e in (0.010, 0.0)
        if (s, w, e) != ("original", "c0", 0.010)
    ]
    + [Options(selection="kbest", k=k) for k in (1, 3, 5, 10, 40)]
    + [Options(selection="kbest", k=k, exact_tol=0.010) for k in (5, 20)]
    + [Options(selection="kbest", exact_tol=e) for e in (0.005, 0.02, 0.04)]
    + [Options(selection="kbest", warp="c0")]
    + [Options(selection="kbest", smooth_hz=f) for f in (4, 6, 8, 10, 15)]
    + [Options(selection="dp", smooth_hz=f) for f in (6, 10)]
    + [Options(selection="dp", tau=t) for t in (0.01, 0.04)]
    + [Options(selection="kbest", tau=0.04)]
    + [Options(selection="dp", cap=c) for c in (10, 100)]
    + [Options(selection="kbest", cap=10), Options(selection="kbest", k=40, cap=100)]
    + [Options(selection="dp", w_join=w) for w in (0.3, 3.0)]
    + [Options(selection="original", w_cont=w) for w in (0.3, 3.0)]
)


def generator_for(db: MotionDatabase, opts: Options, model="auto"):
    """The generator of `opts` on `db`; model: the learned model to blend in (Generator's
    "auto": the database's .swm file, if any)."""
    return Generator(db, opts.generator, model=model)


def resolved_options(gen) -> dict:
    """The options a Generator really runs with ({field: value}, the enums by name)."""
    return gen.options.to_dict()


def synthesise(gen, rec: Recording):
    """(synthesised PCs at the recording's frame times (F, K), the generator's Motion)."""
    motion = gen.generate(rec.timing)
    y = motion.pcs300
    if len(y) < 3:
        y = np.concatenate([y, np.repeat(y[-1:], 3 - len(y), 0)])
    times = np.arange(rec.n_frames) / rec.fps - motion.t0
    return spline_at_times(y, motion.rate, times), motion


@dataclass
class Evaluation:
    """Per-sentence rows of one option (and the baseline), and PC1 curves for the pictures."""

    options: Options
    rows: list = field(default_factory=list)
    curves: dict = field(default_factory=dict)  # id -> {"synth", "rec", "base"} PC1 (F,), "timing", "fps"
    generator: dict = field(default_factory=dict)  # the resolved generator options
    left_out: dict = field(default_factory=dict)  # id -> why it could not be evaluated
    skipped: list = field(default_factory=list)  # ids the database contains
    folds: int | None = None
    database: str | None = None
    seconds: float = 0.0

    def summary(self) -> dict:
        return {"method": summarise(self.rows, "method"), "baseline": summarise(self.rows, "baseline")}

    def to_json(self) -> dict:
        """The JSON document (NaN, e.g. R of a constant signal, becomes null)."""
        return finite(
            {
                "summary": self.summary(),
                "sentences": self.rows,
                "options": self.generator,
                "folds": self.folds,
                "database": self.database,
                "left_out": self.left_out,
                "skipped": self.skipped,
                "seconds": round(self.seconds, 1),
            }
        )


def evaluate_fold(
    db: MotionDatabase,
    sentences,
    evaluations: list[Evaluation],
    fold: int | None = None,
    bar: Progress | None = None,
    model="auto",
) -> None:
    """Synthesise each of `sentences` (held out of `db`) with every evaluation's options; append
    rows. model: the learned model (trained without `sentences`), passed to generator_for."""
    t0 = time.perf_counter()
    gens = [generator_for(db, ev.options, model) for ev in evaluations]
    for ev, gen in zip(evaluations, gens):
        ev.generator = resolved_options(gen)
    means = phone_mean_poses(db)
    for s in sentences:
        rec = recording(db, s)
        base = baseline_trajectory(means, rec.timing, np.arange(rec.n_frames) / rec.fps)
        base_metrics = compare(db, base, rec)
        base_metrics["triphone_exact_share"] = 0.0
        base_metrics["triphone_share"] = 0.0
        coverage = triphone_coverage(gens[0], rec.timing)
        for ev, gen in zip(evaluations, gens):
            synth, motion = synthesise(gen, rec)
            m = compare(db, synth, rec)
            m["triphone_exact_share"], m["triphone_share"] = coverage
            m.update(served_shares(motion))
            row = {
                "id": rec.id,
                "frames": rec.n_frames,
                "phones": len(rec.timing),
                "speech_frames": rec.speech.stop - rec.speech.start,
                "method": m,
                "baseline": base_metrics,
            }
            if fold is not None:
                row["fold"] = fold
            ev.rows.append(row)
            ev.curves[rec.id] = {
                "synth": synth[:, 0],
                "rec": rec.pcs[:, 0],
                "base": base[:, 0],
                "timing": rec.timing,
                "fps": rec.fps,
            }
        if bar:
            bar.update(1, rec.id)
    dt = time.perf_counter() - t0
    for ev in evaluations:
        ev.seconds += dt / len(evaluations)


def folds_of(ids: list[str], k: int, seed: int = 0) -> list[list[str]]:
    """`k` disjoint folds covering `ids` (a seeded shuffle dealt round-robin; sizes differ by <= 1)."""
    if not 2 <= k <= len(ids):
        raise InputError(f"--folds must be between 2 and the number of sentences ({len(ids)}), got {k}")
    order = np.random.default_rng(seed).permutation(len(ids))
    return [[ids[i] for i in sorted(order[f::k])] for f in range(k)]


def require_prepared(prep, corpus, n: int) -> None:
    """InputError when no sentence could be prepared, with the first one's reason (as build_db)."""
    if not prep.sentences:
        first = next(iter(prep.left_out.items()), None)
        why = f" ({first[0]}: {first[1]})" if first else ""
        raise InputError(f"{corpus}: none of the {n} sentences to evaluate could be prepared{why}")


def fold_database(prep, held: set, share: float = 0.99) -> MotionDatabase:
    """The database of every prepared sentence not in `held`, with its own PCA."""
    if prep.marker_source != "mesh":
        raise InputError(
            "--folds needs a corpus tracked from video (marker CSV corpora: build a database "
            "with build_db --exclude and evaluate it with --db)"
        )
    train = [s for i, s in prep.sentences.items() if i not in held]
    if not train:
        raise InputError("a fold leaves no sentences to build its database from")
    return assemble(train, marker_set="mesh", share=share)


def fold_model(db: MotionDatabase, options: list[Options]):
    """The learned model of a fold's database (trained on its sentences only) when an option
    blends it in, else None."""
    return train_model(db) if any(o.generator.w_model > 0 for o in options) else None


def fold_task(fold: tuple[int, list[str]], prep, options: list[Options], share: float = 0.99):
    """One fold on its own (a task of an executor): (fold, its Evaluations, database sentences, PCs)."""
    f, ids = fold
    held = [prep.sentences[i] for i in ids if i in prep.sentences]
    evals = [Evaluation(o) for o in options]
    db = fold_database(prep, set(ids), share)
    evaluate_fold(db, held, evals, fold=f, model=fold_model(db, options))
    return f, evals, db.n_sentences, db.n_pcs


def evaluate_options(
    prep,
    folds: list[list[str]],
    options: list[Options],
    progress: bool = False,
    log=None,
    share: float = 0.99,
    executor=None,
) -> list[Evaluation]:
    """K-fold evaluation of several generator options on the same folds.

    prep: build_db.PreparedCorpus; folds: lists of sentence ids (ids not prepared are ignored).
    Each fold's database is built once and every option runs on it, so the options are
    compared on identical databases and sentences. Returns one Evaluation per option.
    `executor` (a `cluster.Executor`): the folds run as its tasks, the prepared sentences sent
    to each worker once; the rows come out in fold order as without it."""
    evals = [Evaluation(o, folds=len(folds), left_out=dict(prep.left_out)) for o in options]
    n = sum(i in prep.sentences for f in folds for i in f)
    bar = Progress(n, f"evaluating {len(folds)} folds", enabled=None if progress else False)
    if executor is not None:
        todo = [(f, ids) for f, ids in enumerate(folds) if any(i in prep.sentences for i in ids)]
        lean = dataclasses.replace(prep, motions={}, reference=None)  # what the folds need
        parts = {}
        for f, part, n_db, n_pcs in executor.map_unordered(fold_task, todo, prep=lean, options=options, share=share):
            parts[f] = part
            bar.update(len(part[0].curves), f"fold {f + 1}")
            if log:
                log(f"fold {f + 1}/{len(folds)}: database of {n_db} sentences ({n_pcs} PCs) done")
        for f in sorted(parts):
            for ev, part in zip(evals, parts[f]):
                ev.rows += part.rows
                ev.curves.update(part.curves)
                ev.generator = part.generator
                ev.seconds += part.seconds
        bar.close()
        return evals
    for f, ids in enumerate(folds):
        held = [prep.sentences[i] for i in ids if i in prep.sentences]
        if not held:
            continue
        t0 = time.perf_counter()
        db = fold_database(prep, set(ids), share)
        model = fold_model(db, options)
        t1 = time.perf_counter()
        evaluate_fold(db, held, evals, fold=f, bar=bar, model=model)
        if log:
            log(
                f"fold {f + 1}/{len(folds)}: database of {db.n_sentences} sentences ({db.n_pcs} PCs) in "
                f"{t1 - t0:.1f} s, {len(held)} held-out sentences x {len(options)} options in "
                f"{time.perf_counter() - t1:.1f} s"
            )
        del db
    bar.close()
    return evals


def evaluate_with_db(db: MotionDatabase, prep, options: list[Options], progress: bool = False) -> list[Evaluation]:
    """Every prepared sentence synthesised with `db`, which must not contain any of them."""
    inside = sorted(set(prep.sentences) & set(db.sentence_ids))
    if inside:
        raise InputError(
            f"{db.path or 'the database'}: contains {len(inside)} of the sentences to evaluate "
            f"(e.g. {inside[0]}); hold them out"
        )
    evals = [Evaluation(o, database=str(db.path) if db.path else None, left_out=dict(prep.left_out)) for o in options]
    sents = list(prep.sentences.values())
    bar = Progress(len(sents), "evaluating", enabled=None if progress else False)
    evaluate_fold(db, sents, evals, bar=bar)
    bar.close()
    return evals


def run_evaluation(
    corpus,
    ids=None,
    db_path=None,
    folds: int | None = None,
    options=None,
    progress: bool = True,
    jobs: int = 2,
    log=None,
    executor=None,
) -> list[Evaluation]:
    """The command's work: prepare the corpus, then --folds or --db (default: the shipped database).

    options: an Options or a list of them (all run on the same databases); one Evaluation each.
    executor (a `cluster.Executor`): tracking, alignment and the folds run on its cluster."""
    options = [options or Options()] if options is None or isinstance(options, Options) else list(options)
    corpus = Path(corpus)
    ids = corpus_ids(corpus, ids)
    if folds is not None:
        folds_of(ids, folds)  # check K before the (long) preparation
        prep = prepare_corpus(corpus, ids, jobs=jobs, progress=progress, executor=executor)
        require_prepared(prep, corpus, len(ids))
        return evaluate_options(prep, folds_of(list(prep.sentences), folds), options, progress, log, executor=executor)
    db = MotionDatabase.load(db_path)
    assert db.path is not None  # load() records where it read from
    known = set(db.sentence_ids)
    skipped = [i for i in ids if i in known]
    todo = [i for i in ids if i not in known]
    if not todo:
        raise InputError(
            f"{db.path}: the database contains all {len(ids)} sentences to evaluate; evaluate "
            "held-out sentences (--folds K, or a database built with build_db --exclude)"
        )
    if skipped and log:
        log(f"skipping {len(skipped)} sentences that {db.path.name} contains; evaluating {len(todo)}")
    ref = (db.ref_stable, db.meta["mm_per_px"]) if db.ref_stable is not None and "mm_per_px" in db.meta else None
    prep = prepare_corpus(corpus, todo, jobs=jobs, progress=progress, reference=ref, executor=executor)
    require_prepared(prep, corpus, len(todo))
    evs = evaluate_with_db(db, prep, options, progress)
    for ev in evs:
        ev.skipped = skipped
    return evs
