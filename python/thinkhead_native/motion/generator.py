"""The generator: timed phones -> face motion from the phoneme-to-face-motion database.

    gen = Generator(db)                                  # builds the segment index once (C++)
    gen = Generator(db, GeneratorOptions(selection="dp"))   # or Generator(db, selection="dp")
    motion = gen.generate([("SIL", 0.0, 0.3), ("B", 0.3, 0.38), ...])
    motion.pcs300            # (F, K) float32 PC trajectories at 300 Hz, frame f at t0 + f / 300
    motion.at_fps(25)        # (N, K) at 25 fps, frames at k / 25 s from time 0
    motion.points(25)        # (N, P, 3) face points (inverse PCA)
    motion.coverage          # per phone: level that served it, substitute, entries used

The whole per-utterance pipeline is one C++ call (cpp/generator.h) with the GIL released;
python/thinkhead_native/reference/generator.py is its numpy twin. Its options are one
GeneratorOptions (cpp/generator_options.h, bound as `_core.GeneratorOptions`): the one
definition of every option and of its default; `print(GeneratorOptions())` shows them.
The algorithm, its options and how their defaults were chosen: docs/generator.md.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .. import _core, articulation, phones
from ..errors import InputError
from . import sliding_window
from .phone_input import CONTIGUITY_TOLERANCE_S as CONTIGUITY_TOLERANCE_S
from .phone_input import parse_timing as parse_timing
from .phone_input import phone_id as phone_id
from .resample import spline_at_times

#: The generator's options: the C++ struct, bound once (its fields, defaults and checks are
#: in cpp/generator_options.h; the defaults are those the held-out evaluation chose).
GeneratorOptions = _core.GeneratorOptions
#: (40,) uint8: the viseme class (index into phones.VISEME_CLASSES) of every phone id: the
#: table of the C++ context cost "viseme".
VISEME_TABLE = np.array(phones.VISEME_CLASS_IDS, np.uint8)
#: (40, 40) float32: the graded context cost's table (articulation.CONTEXT_DISTANCE); the C++
#: context cost reads VISEME_TABLE or this one, as GeneratorOptions.context_cost says.
CONTEXT_DISTANCE = articulation.CONTEXT_DISTANCE

#: Query levels, by the code the C++ generator reports.
LEVELS = ("triphone-exact", "triphone", "diphone-exact", "diphone", "monophone-exact", "monophone")
VISEME = "viseme"


# -- input -------------------------------------------------------------------------------------


def units(timing) -> list[tuple[str, tuple[float, ...]]]:
    """The triphones (or the diphone / monophone of a 1-2 phone sequence) of a timing, as
    ("pau-hh+aw"-style name, onset-duration vector) pairs, in order."""
    ids, b = parse_timing(timing)
    names = [phones.PHONES[i] for i in ids]
    n = len(names)
    L = min(3, n)
    out = []
    for u in range(n - L + 1):
        vec = tuple(float(b[u + j] - b[u]) for j in range(1, L)) + (float(b[u + L] - b[u]),)
        if L == 3:
            label = f"{names[u]}-{names[u + 1]}+{names[u + 2]}"
        elif L == 2:
            label = f"{names[u]}-{names[u + 1]}"
        else:
            label = names[u]
        out.append((label, vec))
    return out


# -- index -------------------------------------------------------------------------------------


def _exclude_mask(db, exclude) -> np.ndarray | None:
    if exclude is None:
        return None
    mask = np.zeros(db.n_sentences, np.uint8)
    where = {sid: i for i, sid in enumerate(db.sentence_ids)}
    for s in exclude:
        if isinstance(s, str):
            if s not in where:
                raise InputError(f"exclude: no sentence {s!r} in the database")
            mask[where[s]] = 1
        else:
            s = int(s)
            if not 0 <= s < db.n_sentences:
                raise InputError(f"exclude: sentence index {s} out of range 0..{db.n_sentences - 1}")
            mask[s] = 1
    if mask.all():
        raise InputError("exclude: every sentence of the database is excluded")
    return mask


def build_index(db, exclude=None) -> _core.SegmentIndex:
    """The C++ segment index over `db`'s arrays (no copies); `exclude`: sentence indices or ids."""
    if db.pcs is None or db.offsets is None:
        raise InputError("the database has no 300 Hz motion: call db.upsample() first")
    return _core.SegmentIndex(
        np.ascontiguousarray(db.phone_id, np.uint8),
        np.ascontiguousarray(db.phone_start, np.float32),
        np.ascontiguousarray(db.phone_end, np.float32),
        np.ascontiguousarray(db.phone_offsets, np.int64),
        np.ascontiguousarray(db.seg_level, np.uint8),
        np.ascontiguousarray(db.seg_first, np.int32),
        np.ascontiguousarray(db.seg_vector, np.float32),
        np.ascontiguousarray(db.pcs, np.float32),
        np.ascontiguousarray(db.offsets, np.int64),
        np.ascontiguousarray(db.variance, np.float32),
        float(db.rate),
        _exclude_mask(db, exclude),
    )


def _identity(db) -> tuple:
    return tuple(
        id(getattr(db, k))
        for k in (
            "phone_id",
            "phone_start",
            "phone_end",
            "phone_offsets",
            "seg_level",
            "seg_first",
            "seg_vector",
            "pcs",
            "offsets",
            "variance",
        )
    )


def segment_index(db) -> _core.SegmentIndex:
    """The index of the whole database, built once and kept on the database object."""
    cached = getattr(db, "_generator_index", None)
    if cached is not None and cached[0] == _identity(db):
        return cached[1]
    index = build_index(db)
    db._generator_index = (_identity(db), index)
    return index


def substitute_table(present) -> np.ndarray:
    """(40,) uint8: the query id of every phone id (itself when present, else phones.substitute)."""
    avail = {phones.PHONES[i] for i in np.flatnonzero(present)}
    if not avail:
        raise InputError("the database holds no phones")
    table = np.arange(len(phones.PHONES), dtype=np.uint8)
    for i, p in enumerate(phones.PHONES):
        if p not in avail:
            try:
                table[i] = phones.PHONE_ID[phones.substitute(p, avail)]
            except InputError:
                table[i] = 255  # no stand-in (SIL missing): the C++ check names the phone
    return table


# -- output ------------------------------------------------------------------------------------


@dataclass
class PhoneCoverage:
    phone: str
    start: float
    end: float
    level: str  # one of LEVELS, or "viseme" for a substituted phone
    substitute: str | None  # the phone that stood in for it
    served_by: str  # the query level that served it (for a substitute: its level)
    entries: list[int]  # database entries (seg_* rows) used for it


@dataclass
class Motion:
    pcs300: np.ndarray  # (F, K) float32
    rate: float  # 300
    t0: float  # time of frame 0 (the first phone's start)
    end: float  # the last phone's end (s)
    phones: list[str]
    bounds: np.ndarray  # (N+1,) phone boundaries
    query_phones: list[str]  # after viseme substitution
    raw: dict = field(repr=False, default_factory=dict)
    # PCs (N, K) -> points (N, P, 3): the database's inverse PCA (`MotionDatabase.points`).
    _points_fn: Callable[[np.ndarray], np.ndarray] | None = field(repr=False, default=None)
    _coverage: list | None = field(repr=False, default=None)

    @property
    def duration(self) -> float:
        return self.end - self.t0

    @property
    def coverage(self) -> list[PhoneCoverage]:
        if self._coverage is None:
            used: list[list[int]] = [[] for _ in self.phones]
            r = self.raw
            for p in range(len(r["piece_first"])):
                ents = r["chosen"][r["chosen_offsets"][p] : r["chosen_offsets"][p + 1]].tolist()
                for i in range(r["piece_first"][p], r["piece_first"][p] + r["piece_len"][p]):
                    used[i] += [e for e in ents if e not in used[i]]
            cov = []
            for i, ph in enumerate(self.phones):
                served = LEVELS[int(r["phone_level"][i])]
                sub = self.query_phones[i] if self.query_phones[i] != ph else None
                cov.append(
                    PhoneCoverage(
                        ph,
                        float(self.bounds[i]),
                        float(self.bounds[i + 1]),
                        VISEME if sub else served,
                        sub,
                        served,
                        used[i],
                    )
                )
            self._coverage = cov
        return self._coverage

    def level_share(self, level: str) -> float:
        """Share of phones served at `level`; "triphone" includes "triphone-exact" (and so on)."""
        cov = self.coverage
        return sum(c.level == level or c.level.startswith(level + "-") for c in cov) / len(cov)

    def level_counts(self) -> dict[str, int]:
        out = {k: 0 for k in (*LEVELS, VISEME)}
        for c in self.coverage:
            out[c.level] += 1
        return out

    def n_frames(self, fps: float) -> int:
        """Frames at `fps` covering time 0 to the end: max(1, ceil(end * fps - 1e-6))."""
        fps = check_fps(fps)
        return max(1, int(math.ceil(self.end * fps - 1e-6)))

    def frame_times(self, fps: float) -> np.ndarray:
        return np.arange(self.n_frames(fps)) / check_fps(fps)

    def at_fps(self, fps: float) -> np.ndarray:
        """(N, K) float32 PC trajectories at frames k / fps (spline of the 300 Hz output)."""
        y = self.pcs300
        if len(y) < 3:
            y = np.concatenate([y, np.repeat(y[-1:], 3 - len(y), 0)])
        return spline_at_times(y, self.rate, self.frame_times(fps) - self.t0)

    def points(self, fps: float) -> np.ndarray:
        """(N, P, 3) face points at `fps` (the database's inverse PCA)."""
        assert self._points_fn is not None, "a Motion made by MotionGenerator knows its database"
        return self._points_fn(self.at_fps(fps))


def check_fps(fps) -> float:
    """`fps` as a float, or an InputError unless it is a positive finite number."""
    fps = float(fps)
    if not math.isfinite(fps) or fps <= 0:
        raise InputError(f"fps must be a positive number, got {fps}")
    return fps


# -- options -----------------------------------------------------------------------------------


def options_from(options: GeneratorOptions | None = None, rate: float | None = None, **changes) -> GeneratorOptions:
    """The options a caller means, validated: a copy of `options` (default: GeneratorOptions())
    with `changes` (GeneratorOptions fields) applied; a change of None leaves its field as it is
    (an absent command-line flag). With `rate` (the database's, Hz) smoothing is checked against
    it too. An unknown field or a bad value: InputError, one line naming the field."""
    if options is None:
        options = GeneratorOptions()
    elif not isinstance(options, GeneratorOptions):
        raise InputError(f"options must be a GeneratorOptions, got {type(options).__name__}")
    try:
        out = options.replace(**{k: v for k, v in changes.items() if v is not None})
        out.validate(rate)
    except (TypeError, ValueError) as exc:
        raise InputError(str(exc)) from None
    return out


#: The command-line flag of each option: --FIELD with dashes, but --smooth for smooth_hz.
_FLAGS = {"smooth_hz": "--smooth"}


def _flag_parser(name: str, kind: type):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected {'an integer' if kind is int else 'a number'}, got {text!r}"
            ) from None
        try:
            GeneratorOptions().replace(**{name: value}).validate()
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
        return value

    parse.__name__ = name
    return parse


def add_option_flags(parser, fields=None) -> None:
    """A flag for each GeneratorOptions field (those in `fields`, default all) on an argparse
    parser: its help is the field's documentation and default, both read from GeneratorOptions;
    a value out of range is refused while parsing with GeneratorOptions.validate's message.
    An absent flag parses to None (the field keeps its default: options_from_flags)."""
    defaults = GeneratorOptions()
    for name, default in defaults.to_dict().items():
        if fields is not None and name not in fields:
            continue
        flag = _FLAGS.get(name, "--" + name.replace("_", "-"))
        doc = getattr(GeneratorOptions, name).__doc__
        if isinstance(default, str):  # an enum: its names
            parser.add_argument(
                flag,
                dest=name,
                choices=list(type(getattr(defaults, name)).__members__),
                help=f"{doc} (default {default})",
            )
        else:
            parser.add_argument(
                flag, dest=name, type=_flag_parser(name, type(default)), help=f"{doc} (default {default:g})"
            )


def options_from_flags(args, options: GeneratorOptions | None = None) -> GeneratorOptions:
    """`options` (default GeneratorOptions()) with the flags of add_option_flags that were given."""
    return options_from(options, **{name: getattr(args, name, None) for name in GeneratorOptions().to_dict()})


# -- the generator ------------------------------------------------------------------------------


class Generator:
    """Synthesises face motion for timed phones from a MotionDatabase.

    options: a GeneratorOptions (default: GeneratorOptions(), the evaluated defaults); keyword
    `changes` (GeneratorOptions fields: selection="dp", k=5, smooth_hz=12, ...) are applied to it
    (options_from). exclude: sentence indices or ids to leave out of the index (held-out
    evaluation). Bad options raise InputError.

    model: the learned sliding-window model (sliding_window.MLPModel) blended in at
    options.w_model, raised by options.model_gate where the database serves a phone by a
    monophone or a stand-in (sliding_window.gate_phone_weights); "auto" (the default) is the
    model file beside the database file (sliding_window.model_for: grid-s1.thdb -> grid-s1.swm)
    or none, and none when `exclude` is given (the shipped model saw every sentence: a held-out
    evaluation passes its fold's model); None: unit selection alone.
    """

    def __init__(self, db, options: GeneratorOptions | None = None, *, exclude=None, model="auto", **changes):
        self.db = db
        self.options = options_from(options, rate=float(db.rate), **changes)
        self.index = segment_index(db) if exclude is None else build_index(db, exclude)
        self.present = self.index.present()
        self.substitute = substitute_table(self.present)
        if isinstance(model, str) and model == "auto":
            model = sliding_window.model_for(db) if exclude is None else None
        if model is not None and model.n_pcs != db.n_pcs:
            raise InputError(f"the sliding-window model predicts {model.n_pcs} PCs, the database has {db.n_pcs}")
        self.model = model

    @property
    def model_weight(self) -> float:
        """The learned model's weight in the output: options.w_model with a model, else 0."""
        return float(self.options.w_model) if self.model is not None else 0.0

    @property
    def phones_present(self) -> set[str]:
        return {phones.PHONES[i] for i in np.flatnonzero(self.present)}

    def generate(self, timing) -> Motion:
        """Motion for [(phone, start_s, end_s), ...] (contiguous canonical phones)."""
        ids, bounds = parse_timing(timing)
        return self.generate_arrays(ids, bounds)

    def generate_arrays(self, ids, bounds, *, restriction=None, query_ids=None) -> Motion:
        """Motion for phone ids (N,) and boundaries (N+1,) already validated.

        For the coverage-matched evaluation (evaluate/covmatch.py): restriction, (N,) uint8
        per-phone flags of what the database is treated as lacking (cpp/generator.h
        RestrictFlag), and query_ids, (N,) phone ids to look up instead of `ids` (a stand-in
        phone per phone); the learned model still reads `ids`."""
        ids = np.ascontiguousarray(ids, np.uint8)
        bounds = np.ascontiguousarray(bounds, np.float64)
        qids = ids if query_ids is None else np.ascontiguousarray(query_ids, np.uint8)
        if qids.shape != ids.shape:
            raise InputError(f"query_ids: {len(qids)} phones for {len(ids)}")
        sub = self.substitute
        for i in np.flatnonzero(sub[qids] == 255):
            raise InputError(f"phone {i} ({phones.PHONES[qids[i]]}): the database has no phone to stand in for it")
        if restriction is not None:
            restriction = np.ascontiguousarray(restriction, np.uint8)
        raw = self.index.generate(
            qids, bounds, sub, self.options, viseme=VISEME_TABLE, distance=CONTEXT_DISTANCE, restriction=restriction
        )
        pcs = raw.pop("pcs")
        w = self.model_weight
        if w > 0:
            raw["unit_pcs"] = pcs.copy()
            gate = float(self.options.model_gate)
            if gate > 0:  # the coverage gate: per-phone weights from the level that served each phone
                pw = sliding_window.gate_phone_weights(raw["phone_level"], sub[qids] != ids, w, gate)
                self.model.native().blend(
                    ids,
                    bounds,
                    float(self.db.rate),
                    1.0,
                    out=pcs,
                    silence_ramp=sliding_window.SILENCE_RAMP_S,
                    phone_weights=pw,
                    crossfade=sliding_window.GATE_CROSSFADE_S,
                )
            else:
                self.model.native().blend(
                    ids, bounds, float(self.db.rate), w, out=pcs, silence_ramp=sliding_window.SILENCE_RAMP_S
                )
        return Motion(
            pcs300=pcs,
            rate=float(self.db.rate),
            t0=float(bounds[0]),
            end=float(bounds[-1]),
            phones=[phones.PHONES[i] for i in ids],
            bounds=bounds,
            query_phones=[phones.PHONES[i] for i in sub[qids]],
            raw=raw,
            _points_fn=self.db.points,
        )


def generate(db, timing, options: GeneratorOptions | None = None, **changes) -> Motion:
    """One-shot: Generator(db, options, **changes).generate(timing)."""
    return Generator(db, options, **changes).generate(timing)
