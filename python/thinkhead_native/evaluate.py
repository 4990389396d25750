"""Evaluation against recorded motion: held-out sentences, metrics, a baseline, pictures.

    python -m thinkhead_native.evaluate --corpus DIR [--ids FILE] [--db DB | --folds K]
        [--json OUT] [--plots DIR] [--plot-ids ID ...]
        [--selection dp|original|kbest] [--warp c0|c1] [--smooth HZ] [--k K] [--cap N]
        [--tau S] [--exact-tol S] [--w-cont W] [--w-join W] [--max-level 1|2|3] [--w-context W]
        [--compare-options]

Every sentence is synthesised from its own forced-aligned phone timing with a database that
does not contain it, and compared with its own tracked motion projected onto that database's
PCA basis (section 3 of the original, which held out sentences and reported R = 0.84 on PC1).

- ``--folds K``: K-fold cross-validation over the sentences of DIR (or of FILE): K databases,
  each built, with its own PCA, from the other folds. K = the number of sentences is
  leave-one-out (one database build per sentence: slow).
- ``--db DB``: every sentence is synthesised with DB. Sentences that DB contains (by id) are
  skipped and listed as such (they would be found exactly); if none is left, it is an error.
  The natural held-out check is a DB built with ``build_db --exclude TEST`` and evaluated on
  the full corpus (only TEST is evaluated) or with ``--ids TEST``.
- neither: the shipped default database, with the same rule. It contains all GRID s1
  sentences, so this mode is for corpora of new recordings of the same speaker; for GRID s1
  itself use ``--folds``.

The recorded faces are put into the database's coordinates with its speaker reference
(``--db``); in ``--folds`` one reference is made from all sentences of DIR (it fixes only the
stable upper-face points and the mm scale, not the mouth).

Metrics per sentence: Pearson R of PC1..PC5, of the lip aperture (inner-lip distance,
points 13-14) and of the mouth width (corners 61-291), each over the whole sentence and over
its speech alone (the frames from the first to the last phone that is not silence; keys
``*_speech``); RMSE (mm) of the lip points and of all points against the tracked points
themselves (so the PCA truncation counts); the share of triphones found with their exact
onset-duration vector within 10 ms, the original's tolerance (``triphone_exact_share``), and
with any vector (``triphone_share``), in the database used (whatever the options); the shares
of phones that the generator served by a triphone, a diphone and a monophone entry
(``served_triphone``, ``served_diphone``, ``served_monophone``: these do follow the options,
e.g. ``--max-level 2`` serves none by triphones);
and ``jerk_ratio``, the RMS jerk (third derivative, mm/s^3, in the PCA space) of the
synthesised motion over that of the recorded one, both at the recording's frame rate.
Frames the tracker did not see (gap-filled) are left out of R and RMSE.

A baseline is measured in the same run: each phone's mean pose (the middle third of all its
instances in the same database), interpolated linearly between phone centres.

The summary gives the mean and median over sentences of every metric (``<metric>_mean``,
``<metric>_median``) for the method and the baseline; the JSON holds it and every sentence's
row: {"summary": {"method": {...}, "baseline": {...}}, "sentences": [...], ...}.
Pictures (--plots): PC1 synthesised against recorded with the phones, for --plot-ids (by
default the sentences of median, best and worst PC1 R), and the distribution of R.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import facemesh, phones
from .cli import Progress, atomic_output, main_guard
from .database import MotionDatabase
from .errors import InputError
from .generator import Generator, GeneratorOptions, add_option_flags, options_from, options_from_flags, parse_timing

ORIGINAL_PC1_R = 0.84
N_PC_METRICS = 5
#: "Exact" triphone for the coverage report: every vector component within 10 ms (the original's).
EXACT_TRIPHONE_TOL_S = 0.010
#: Rows of the printed table, in order.
TABLE_KEYS = ("pc1_r", "pc1_r_speech", "pc2_r", "pc2_r_speech", "pc3_r", "pc3_r_speech",
              "pc4_r", "pc5_r", "lip_aperture_r", "lip_aperture_r_speech", "mouth_width_r",
              "mouth_width_r_speech", "lip_rmse_mm", "all_rmse_mm", "jerk_ratio")
SERVED_KEYS = ("served_triphone", "served_diphone", "served_monophone")
_DISTANCES = {"lip_aperture": (facemesh.UPPER_LIP_INNER, facemesh.LOWER_LIP_INNER),
              "mouth_width": (facemesh.MOUTH_CORNER_RIGHT, facemesh.MOUTH_CORNER_LEFT)}


# -- metrics -------------------------------------------------------------------------------------

def pearson(a, b) -> float:
    """Pearson correlation of two 1-D signals; NaN when either is constant."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    a = a - a.mean()
    b = b - b.mean()
    den = np.sqrt((a * a).sum() * (b * b).sum())
    return float((a * b).sum() / den) if den > 1e-12 else float("nan")


def jerk_rms(x, fps: float) -> float:
    """RMS over frames of the norm of the third derivative (finite differences) of x (F, C)."""
    x = np.asarray(x, np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if len(x) < 4:
        return float("nan")
    d3 = np.diff(x, 3, axis=0) * fps**3
    return float(np.sqrt(np.mean(np.sum(d3 * d3, axis=1))))


def speech_span(timing, n_frames: int, fps: float) -> slice:
    """The frames k (at k / fps) from the first non-silence phone's start to the last one's end."""
    speech = [(a, b) for p, a, b in timing if p != phones.SIL]
    if not speech:
        return slice(0, n_frames)
    a = int(np.ceil(speech[0][0] * fps - 1e-6))
    b = int(np.floor(speech[-1][1] * fps + 1e-6)) + 1
    return slice(min(max(a, 0), n_frames), min(b, n_frames))


def distances(points: np.ndarray, point_ids) -> dict[str, np.ndarray]:
    """Lip aperture and mouth width (mm, per frame) of points (F, P, 3) with MediaPipe ids."""
    where = {int(p): i for i, p in enumerate(point_ids)}
    out = {}
    for name, (i, j) in _DISTANCES.items():
        if i in where and j in where:
            out[name] = np.linalg.norm(points[:, where[i]] - points[:, where[j]], axis=1)
    return out


@dataclass
class Recording:
    """The recorded side of one held-out sentence in one database's coordinates and basis."""

    id: str
    fps: float
    timing: list           # tidy phones [(phone, start, end)] over [0, (F - 1) / fps]
    points: np.ndarray     # (F, P, 3) tracked points of the database's marker set
    pcs: np.ndarray        # (F, K) projected onto the database's basis
    valid: np.ndarray      # (F,) frames the tracker saw
    speech: slice
    dist: dict             # name -> (F,)
    jerk: float

    @property
    def n_frames(self) -> int:
        return len(self.points)


def recording(db: MotionDatabase, sentence) -> Recording:
    """`sentence` (build_db.SentenceInput) against database `db`.

    Its points are either all the tracked points (the database's are picked by their ids,
    e.g. the 18 markers of a marker-set database) or already the database's points."""
    from .build_db import tidy_phones

    n = len(sentence.points)
    timing = tidy_phones(sentence.phones, (n - 1) / sentence.fps)
    pts = np.asarray(sentence.points, np.float32)
    if pts.shape[1] != db.n_points:
        pts = pts[:, np.asarray(db.point_ids)]
    pcs = db.project(pts)
    return Recording(sentence.id, float(sentence.fps), timing, pts, pcs, np.asarray(sentence.valid, bool),
                     speech_span(timing, n, sentence.fps), distances(pts, db.point_ids),
                     jerk_rms(pcs, sentence.fps))


def compare(db: MotionDatabase, synth_pcs: np.ndarray, rec: Recording) -> dict:
    """Metrics of a synthesised PC trajectory (F, K) at the recording's frames against it."""
    synth_pcs = np.asarray(synth_pcs, np.float32)
    if synth_pcs.shape != rec.pcs.shape:
        raise ValueError(f"synthesised {synth_pcs.shape} and recorded {rec.pcs.shape} differ in shape")
    v = rec.valid
    sp = np.zeros(rec.n_frames, bool)
    sp[rec.speech] = True
    sp &= v
    out = {}
    for k in range(min(N_PC_METRICS, db.n_pcs)):
        out[f"pc{k + 1}_r"] = pearson(synth_pcs[v, k], rec.pcs[v, k])
        out[f"pc{k + 1}_r_speech"] = pearson(synth_pcs[sp, k], rec.pcs[sp, k])
    pts = db.points(synth_pcs)
    for name, d in distances(pts, db.point_ids).items():
        out[f"{name}_r"] = pearson(d[v], rec.dist[name][v])
        out[f"{name}_r_speech"] = pearson(d[sp], rec.dist[name][sp])
    err2 = np.sum((pts[v] - rec.points[v]) ** 2, axis=2)
    lips = [i for i, p in enumerate(db.point_ids) if int(p) in facemesh.LIPS]
    if lips:
        out["lip_rmse_mm"] = float(np.sqrt(err2[:, lips].mean()))
    out["all_rmse_mm"] = float(np.sqrt(err2.mean()))
    jerk = jerk_rms(synth_pcs, rec.fps)
    out["jerk_ratio"] = jerk / rec.jerk if rec.jerk > 0 else float("nan")
    return out


# -- the baseline --------------------------------------------------------------------------------

def phone_mean_poses(db: MotionDatabase) -> np.ndarray:
    """(len(PHONES), K) mean PC vector of each phone over the middle third of its instances.

    Phones the database lacks take their viseme substitute's pose (as the generator does)."""
    start, end = db.phone_frames()
    third = (end - start) // 3
    a = start + third
    b = np.maximum(end - third, a + 1)
    cs = np.concatenate([np.zeros((1, db.n_pcs)), np.cumsum(db.pcs, axis=0, dtype=np.float64)])
    n_ph = len(phones.PHONES)
    sums = np.zeros((n_ph, db.n_pcs))
    np.add.at(sums, db.phone_id, cs[b] - cs[a])
    counts = np.bincount(db.phone_id, weights=(b - a), minlength=n_ph)
    means = sums / np.maximum(counts, 1)[:, None]
    present = db.phones_present
    for i, p in enumerate(phones.PHONES):
        if counts[i] == 0:
            means[i] = means[phones.PHONE_ID[phones.substitute(p, present)]]
    return means.astype(np.float32)


def baseline_trajectory(means: np.ndarray, timing, times) -> np.ndarray:
    """Each phone's mean pose at its centre, linearly interpolated in between, held at the ends."""
    centres = np.array([(a + b) / 2 for _, a, b in timing])
    poses = means[[phones.PHONE_ID[p] for p, _, _ in timing]]
    times = np.asarray(times, np.float64)
    return np.stack([np.interp(times, centres, poses[:, k]) for k in range(means.shape[1])],
                    1).astype(np.float32)


# -- generator options ------------------------------------------------------------------------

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
    + [Options(selection=s, warp=w, exact_tol=e) for s in ("original", "dp") for w in ("c0", "c1")
       for e in (0.010, 0.0) if (s, w, e) != ("original", "c0", 0.010)]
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


def generator_for(db: MotionDatabase, opts: Options):
    return Generator(db, opts.generator)


def resolved_options(gen) -> dict:
    """The options a Generator really runs with ({field: value}, the enums by name)."""
    return gen.options.to_dict()


def synthesise(gen, rec: Recording):
    """(synthesised PCs at the recording's frame times (F, K), the generator's Motion)."""
    from .resample import spline_at_times

    motion = gen.generate(rec.timing)
    y = motion.pcs300
    if len(y) < 3:
        y = np.concatenate([y, np.repeat(y[-1:], 3 - len(y), 0)])
    times = np.arange(rec.n_frames) / rec.fps - motion.t0
    return spline_at_times(y, motion.rate, times), motion


def served_shares(motion) -> dict:
    """Shares of the phones served (by their own unit) at the triphone, diphone and monophone
    levels (exact or not; a viseme substitute counts at the level that served it)."""
    lev = np.asarray(motion.raw["phone_level"]) // 2  # LEVELS codes: 0-1 tri, 2-3 di, 4-5 mono
    return {f"served_{name}": float(np.mean(lev == i)) for i, name in enumerate(("triphone", "diphone", "monophone"))}


def triphone_coverage(gen, timing, tol: float = EXACT_TRIPHONE_TOL_S) -> tuple[float, float]:
    """Shares of the sentence's triphones that `gen`'s database holds with an onset-duration
    vector within `tol` in every component ("exact", the original's 10 ms), and with any vector.

    A property of the database and the timing, not of the options (a generator with
    exact_tol = 0 still finds these triphones; it just does not prefer the close ones)."""
    ids, b = parse_timing(timing)
    q = gen.substitute[ids]
    n_units = len(ids) - 2
    if n_units < 1:
        return float("nan"), float("nan")
    exact = anyv = 0
    for u in range(n_units):
        key = np.ascontiguousarray(q[u:u + 3])
        if len(gen.index.lookup(3, key)):
            anyv += 1
            vec = np.array([b[u + 1] - b[u], b[u + 2] - b[u], b[u + 3] - b[u]])
            exact += len(gen.index.within(3, key, vec, tol)) > 0
    return exact / n_units, anyv / n_units


# -- running ----------------------------------------------------------------------------------

@dataclass
class Evaluation:
    """Per-sentence rows of one option (and the baseline), and PC1 curves for the pictures."""

    options: Options
    rows: list = field(default_factory=list)
    curves: dict = field(default_factory=dict)  # id -> {"synth", "rec", "base"} PC1 (F,), "timing", "fps"
    generator: dict = field(default_factory=dict)  # the resolved generator options
    left_out: dict = field(default_factory=dict)   # id -> why it could not be evaluated
    skipped: list = field(default_factory=list)    # ids the database contains
    folds: int | None = None
    database: str | None = None
    seconds: float = 0.0

    def summary(self) -> dict:
        return {"method": summarise(self.rows, "method"), "baseline": summarise(self.rows, "baseline")}

    def to_json(self) -> dict:
        """The JSON document (NaN, e.g. R of a constant signal, becomes null)."""
        return _finite({"summary": self.summary(), "sentences": self.rows, "options": self.generator,
                        "folds": self.folds, "database": self.database, "left_out": self.left_out,
                        "skipped": self.skipped, "seconds": round(self.seconds, 1)})


def _finite(x):
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def evaluate_fold(db: MotionDatabase, sentences, evaluations: list[Evaluation], fold: int | None = None,
                  bar: Progress | None = None) -> None:
    """Synthesise each of `sentences` (held out of `db`) with every evaluation's options; append rows."""
    t0 = time.perf_counter()
    gens = [generator_for(db, ev.options) for ev in evaluations]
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
            row = {"id": rec.id, "frames": rec.n_frames, "phones": len(rec.timing),
                   "speech_frames": rec.speech.stop - rec.speech.start, "method": m, "baseline": base_metrics}
            if fold is not None:
                row["fold"] = fold
            ev.rows.append(row)
            ev.curves[rec.id] = {"synth": synth[:, 0], "rec": rec.pcs[:, 0], "base": base[:, 0],
                                 "timing": rec.timing, "fps": rec.fps}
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


def fold_database(prep, held: set, share: float = 0.99) -> MotionDatabase:
    """The database of every prepared sentence not in `held`, with its own PCA."""
    from .build_db import assemble

    if prep.marker_source != "mesh":
        raise InputError("--folds needs a corpus tracked from video (marker CSV corpora: build a database "
                         "with build_db --exclude and evaluate it with --db)")
    train = [s for i, s in prep.sentences.items() if i not in held]
    if not train:
        raise InputError("a fold leaves no sentences to build its database from")
    return assemble(train, marker_set="mesh", share=share)


def evaluate_options(prep, folds: list[list[str]], options: list[Options], progress: bool = False,
                     log=None, share: float = 0.99) -> list[Evaluation]:
    """K-fold evaluation of several generator options on the same folds.

    prep: build_db.PreparedCorpus; folds: lists of sentence ids (ids not prepared are ignored).
    Each fold's database is built once and every option runs on it, so the options are
    compared on identical databases and sentences. Returns one Evaluation per option."""
    evals = [Evaluation(o, folds=len(folds), left_out=dict(prep.left_out)) for o in options]
    n = sum(i in prep.sentences for f in folds for i in f)
    bar = Progress(n, f"evaluating {len(folds)} folds", enabled=None if progress else False)
    for f, ids in enumerate(folds):
        held = [prep.sentences[i] for i in ids if i in prep.sentences]
        if not held:
            continue
        t0 = time.perf_counter()
        db = fold_database(prep, set(ids), share)
        t1 = time.perf_counter()
        evaluate_fold(db, held, evals, fold=f, bar=bar)
        if log:
            log(f"fold {f + 1}/{len(folds)}: database of {db.n_sentences} sentences ({db.n_pcs} PCs) in "
                f"{t1 - t0:.1f} s, {len(held)} held-out sentences x {len(options)} options in "
                f"{time.perf_counter() - t1:.1f} s")
        del db
    bar.close()
    return evals


def evaluate_with_db(db: MotionDatabase, prep, options: list[Options], progress: bool = False) -> list[Evaluation]:
    """Every prepared sentence synthesised with `db`, which must not contain any of them."""
    inside = sorted(set(prep.sentences) & set(db.sentence_ids))
    if inside:
        raise InputError(f"{db.path or 'the database'}: contains {len(inside)} of the sentences to evaluate "
                         f"(e.g. {inside[0]}); hold them out")
    evals = [Evaluation(o, database=str(db.path) if db.path else None, left_out=dict(prep.left_out))
             for o in options]
    sents = list(prep.sentences.values())
    bar = Progress(len(sents), "evaluating", enabled=None if progress else False)
    evaluate_fold(db, sents, evals, bar=bar)
    bar.close()
    return evals


def run_evaluation(corpus, ids=None, db_path=None, folds: int | None = None, options=None,
                   progress: bool = True, jobs: int = 2, log=None) -> list[Evaluation]:
    """The command's work: prepare the corpus, then --folds or --db (default: the shipped database).

    options: an Options or a list of them (all run on the same databases); one Evaluation each."""
    from .build_db import corpus_ids, prepare_corpus

    options = [options or Options()] if options is None or isinstance(options, Options) else list(options)
    corpus = Path(corpus)
    ids = corpus_ids(corpus, ids)
    if folds is not None:
        folds_of(ids, folds)  # check K before the (long) preparation
        prep = prepare_corpus(corpus, ids, jobs=jobs, progress=progress)
        return evaluate_options(prep, folds_of(list(prep.sentences), folds), options, progress, log)
    db = MotionDatabase.load(db_path)
    known = set(db.sentence_ids)
    skipped = [i for i in ids if i in known]
    todo = [i for i in ids if i not in known]
    if not todo:
        raise InputError(f"{db.path}: the database contains all {len(ids)} sentences to evaluate; evaluate "
                         "held-out sentences (--folds K, or a database built with build_db --exclude)")
    if skipped and log:
        log(f"skipping {len(skipped)} sentences that {db.path.name} contains; evaluating {len(todo)}")
    ref = (db.ref_stable, db.meta["mm_per_px"]) if db.ref_stable is not None and "mm_per_px" in db.meta else None
    prep = prepare_corpus(corpus, todo, jobs=jobs, progress=progress, reference=ref)
    if not prep.sentences:
        raise InputError(f"{corpus}: none of the {len(todo)} sentences to evaluate could be prepared")
    evs = evaluate_with_db(db, prep, options, progress)
    for ev in evs:
        ev.skipped = skipped
    return evs


# -- reporting --------------------------------------------------------------------------------

def summarise(rows: list[dict], which: str) -> dict:
    """Mean and median over sentences of every metric of `which` ("method" or "baseline")."""
    out: dict = {"sentences": len(rows)}
    keys = list(dict.fromkeys(k for r in rows for k in r[which]))
    for k in keys:
        v = np.array([r[which].get(k, np.nan) for r in rows], np.float64)
        v = v[np.isfinite(v)]
        if len(v):
            out[f"{k}_mean"] = round(float(v.mean()), 4)
            out[f"{k}_median"] = round(float(np.median(v)), 4)
    out["triphone_exact_share"] = out.get("triphone_exact_share_mean", 0.0)
    if "pc1_r_mean" in out:
        v = np.array([r[which]["pc1_r"] for r in rows], np.float64)
        out["pc1_r_share_above_original"] = round(float(np.mean(v[np.isfinite(v)] >= ORIGINAL_PC1_R)), 4)
    return out


def format_table(summary: dict) -> str:
    """Method against baseline, mean and median over sentences, one metric a line."""
    m, b = summary["method"], summary["baseline"]

    def cell(d, k):
        x = d.get(k)
        return f"{x:>9.3f}" if isinstance(x, (int, float)) else f"{'-':>9}"

    lines = [f"{'metric':<24}{'method':>19}{'baseline':>19}",
             f"{'':<24}{'mean':>9} {'median':>9}{'mean':>9} {'median':>9}"]
    for k in (*TABLE_KEYS, "triphone_exact_share", "triphone_share", *SERVED_KEYS):
        if f"{k}_mean" in m:
            bm = ((cell(b, f"{k}_mean"), cell(b, f"{k}_median")) if not k.startswith(("triphone", "served"))
                  else ("-".rjust(9),) * 2)
            lines.append(f"{k:<24}{cell(m, f'{k}_mean')} {cell(m, f'{k}_median')}{bm[0]} {bm[1]}")
    lines.append(f"share of sentences with PC1 R >= {ORIGINAL_PC1_R}: "
                 f"method {m.get('pc1_r_share_above_original', 0):.3f}, "
                 f"baseline {b.get('pc1_r_share_above_original', 0):.3f}")
    lines.append(f"sentences: {m['sentences']}")
    return "\n".join(lines)


OPTION_COLUMNS = (("pc1_r", "PC1 R"), ("pc1_r_speech", "PC1 R sp"), ("lip_aperture_r", "aper R"),
                  ("lip_aperture_r_speech", "aper R sp"), ("mouth_width_r_speech", "width R sp"),
                  ("lip_rmse_mm", "lip mm"), ("all_rmse_mm", "all mm"), ("jerk_ratio", "jerk"))


def format_options_table(evals: list[Evaluation], markdown: bool = False) -> str:
    """One line per option (means over sentences), the baseline last."""
    head = ["options", *[h for _, h in OPTION_COLUMNS], f"R>={ORIGINAL_PC1_R}"]

    def cells(s):
        return [*[f"{s.get(k + '_mean', float('nan')):.3f}" for k, _ in OPTION_COLUMNS],
                f"{s.get('pc1_r_share_above_original', float('nan')):.3f}"]

    rows = [[ev.options.label, *cells(ev.summary()["method"])] for ev in evals]
    if evals:
        rows.append(["baseline (phone means)", *cells(evals[0].summary()["baseline"])])
    if markdown:
        out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        out += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(out)
    w0 = max(len(head[0]), *(len(r[0]) for r in rows))
    fmt = lambda r: f"{r[0]:<{w0}}" + "".join(f"{c:>11}" for c in r[1:])  # noqa: E731
    return "\n".join([fmt(head), *map(fmt, rows)])


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_sentence(ev: Evaluation, sid: str, path) -> None:
    """PC1 synthesised, recorded and baseline of one sentence, with the phone boundaries and labels."""
    plt = _pyplot()
    c = ev.curves[sid]
    row = next(r for r in ev.rows if r["id"] == sid)
    t = np.arange(len(c["rec"])) / c["fps"]
    fig, ax = plt.subplots(figsize=(12, 4.2), dpi=100)
    lo = float(min(c["rec"].min(), c["synth"].min(), c["base"].min()))
    hi = float(max(c["rec"].max(), c["synth"].max(), c["base"].max()))
    pad = 0.08 * (hi - lo)
    top = hi + 3.2 * pad
    for j, (p, a, b) in enumerate(c["timing"]):
        if p == phones.SIL:
            ax.axvspan(a, b, color="0.93", zorder=0)
        else:
            ax.axvline(a, color="0.75", lw=0.7, zorder=0)
            ax.axvline(b, color="0.75", lw=0.7, zorder=0)
        y = top - (pad * 1.1 if j % 2 else 0)
        ax.text((a + b) / 2, y, p.lower() if p != phones.SIL else "sil", ha="center", va="top", fontsize=9,
                color="0.45" if p == phones.SIL else "black")
    m, b = row["method"], row["baseline"]
    ax.plot(t, c["rec"], color="black", lw=2.0, label="recorded (tracked, projected)")
    ax.plot(t, c["synth"], color="tab:red", lw=1.8,
            label=f"synthesised: R = {m['pc1_r']:.2f} (speech {m['pc1_r_speech']:.2f})")
    ax.plot(t, c["base"], color="tab:blue", lw=1.1, ls="--",
            label=f"baseline: R = {b['pc1_r']:.2f} (speech {b['pc1_r_speech']:.2f})")
    ax.set_ylim(lo - pad, top + 0.2 * pad)
    ax.set_xlim(0, t[-1])
    ax.set_xlabel("time (s)")
    ax.set_ylabel("PC1 (mm)")
    ax.set_title(f"sentence {sid}, held out: PC1 synthesised from its own phone timing", fontsize=11)
    ax.legend(loc="lower left", fontsize=9, framealpha=0.9)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def plot_distribution(ev: Evaluation, path) -> None:
    """Histograms over sentences of PC1 R (whole, speech) and lip-aperture R (speech)."""
    plt = _pyplot()
    panels = (("pc1_r", "PC1 R, whole sentence"), ("pc1_r_speech", "PC1 R, speech only"),
              ("lip_aperture_r_speech", "lip aperture R, speech only"))
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8), dpi=100, sharey=True)
    bins = np.linspace(-0.2, 1, 49)
    for ax, (key, title) in zip(axes, panels):
        for which, color in (("method", "tab:red"), ("baseline", "tab:blue")):
            v = np.array([r[which].get(key, np.nan) for r in ev.rows], np.float64)
            v = v[np.isfinite(v)]
            if len(v):
                ax.hist(np.clip(v, bins[0], bins[-1]), bins=bins, alpha=0.5, color=color,
                        label=f"{which}: mean {v.mean():.3f}, median {np.median(v):.3f}")
        if key == "pc1_r":
            ax.axvline(ORIGINAL_PC1_R, color="black", ls=":", lw=1.2, label=f"original system {ORIGINAL_PC1_R}")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("Pearson R per sentence")
        ax.legend(fontsize=8, loc="upper left")
    axes[0].set_ylabel("sentences")
    fig.suptitle(f"{len(ev.rows)} held-out sentences", fontsize=10)
    fig.tight_layout()
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def typical_ids(ev: Evaluation) -> list[str]:
    """The sentences of median, best and worst PC1 R (in that order)."""
    ranked = sorted((r for r in ev.rows if np.isfinite(r["method"]["pc1_r"])), key=lambda r: r["method"]["pc1_r"])
    if not ranked:
        return []
    return list(dict.fromkeys([ranked[len(ranked) // 2]["id"], ranked[-1]["id"], ranked[0]["id"]]))


def write_plots(ev: Evaluation, out, ids=None) -> list[Path]:
    out = Path(out)
    written = []
    for sid in ids or typical_ids(ev):
        if sid not in ev.curves:
            print(f"warning: sentence {sid} was not evaluated; no picture", file=sys.stderr)
            continue
        written.append(out / f"pc1_{sid}.png")
        plot_sentence(ev, sid, written[-1])
    written.append(out / "r_distribution.png")
    plot_distribution(ev, written[-1])
    return written


# -- command line -----------------------------------------------------------------------------

def _read_ids(path) -> list[str]:
    from .build_db import _read_ids_file

    return _read_ids_file(Path(path))


def _positive(kind):
    def parse(s):
        try:
            v = kind(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {s!r}") from None
        if not v > 0:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {s!r}")
        return v
    return parse


class _Parser(argparse.ArgumentParser):
    """argparse with the tools' one-line error convention (exit 2)."""

    def error(self, message):
        raise InputError(f"{self.prog}: {message}")


@main_guard
def main(argv=None):
    ap = _Parser(prog="python -m thinkhead_native.evaluate", description=__doc__,
                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--corpus", required=True, help="corpus directory (GRID layout: video/, align/, ids.txt)")
    ap.add_argument("--ids", help="file of sentence ids to evaluate (default: the corpus's ids.txt)")
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--db", help="database to synthesise with (sentences it contains are skipped); "
                                "default: the shipped database")
    g.add_argument("--folds", type=int, help="K-fold cross-validation over the corpus (K databases)")
    ap.add_argument("--json", help="write the summary and the per-sentence rows here")
    ap.add_argument("--plots", help="directory for the PNG figures")
    ap.add_argument("--plot-ids", nargs="+", metavar="ID",
                    help="sentences to draw (default: those of median, best and worst PC1 R)")
    add_option_flags(ap.add_argument_group("generator options"), EVALUATE_OPTIONS)
    ap.add_argument("--compare-options", action="store_true",
                    help="also run the option comparison of docs/evaluation.md (OPTION_GRID) on the same "
                         "databases and print its table (and put it in the JSON under \"comparison\")")
    ap.add_argument("--jobs", type=_positive(int), default=2, help="processes for tracking and alignment")
    args = ap.parse_args(argv)
    ids = _read_ids(args.ids) if args.ids else None
    if args.plot_ids and not args.plots:
        raise InputError("--plot-ids needs --plots DIR")
    opts = Options(options_from_flags(args))

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    grid = [opts, *OPTION_GRID[1:]] if args.compare_options else [opts]
    evs = run_evaluation(args.corpus, ids, args.db, args.folds, grid, progress=True, jobs=args.jobs, log=log)
    ev = evs[0]
    where = f"{args.folds}-fold cross-validation" if args.folds else f"database {ev.database}"
    print(f"{len(ev.rows)} sentences, {where}; options: "
          + ", ".join(f"{k}={v}" for k, v in ev.generator.items()))
    print(format_table(ev.summary()))
    if ev.left_out:
        print(f"left out {len(ev.left_out)} sentences (tracking/alignment): {', '.join(sorted(ev.left_out)[:8])}"
              + (" ..." if len(ev.left_out) > 8 else ""))
    if ev.skipped:
        print(f"skipped {len(ev.skipped)} sentences that the database contains")
    if args.compare_options:
        print("\noption comparison (means over sentences; the first line is the options above):")
        print(format_options_table(evs))
    if args.plots:
        files = write_plots(ev, args.plots, args.plot_ids)
        print(f"pictures: {', '.join(str(f) for f in files)}")
    if args.json:
        doc = ev.to_json()
        if args.compare_options:
            doc["comparison"] = _finite([{"label": e.options.label, "options": e.generator,
                                          "summary": e.summary()["method"]} for e in evs])
        with atomic_output(args.json) as tmp:
            Path(tmp).write_text(json.dumps(doc, indent=1, allow_nan=False))
        print(f"JSON written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
