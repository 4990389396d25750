"""How well a motion database covers a text: `python -m thinkhead_native.coverage TEXT_OR_FILE
[--db DB] [--json OUT] [--voice kal] [--summary] [--exclude IDS_FILE]`.

TEXT_OR_FILE is the text itself or a UTF-8 file of it (an existing path is read as a file, "-"
as standard input; blank lines and lines starting with # are skipped, every other line is
synthesised sentence by sentence). Festival gives each sentence's phone timing, the generator (its default options)
makes the motion, and for every phone this reports:

- level: what served it, from the generator's own report (`Motion.coverage`): "triphone",
  "diphone" or "monophone" (the query level of the phone's own unit, the triphone centred on
  it), or "viseme" when the database lacks the phone and a phone of its viseme class stood in.
- context: whether the motion chosen for it came from recordings where the phone had the same
  neighbours, as the eye sees them: on the left (right) side, the viseme class
  (phones.VISEME_OF) of the target's previous (next) phone is compared with that of the
  previous (next) phone of each chosen candidate's source sentence in the database (SIL beyond
  either edge of a sentence, the target's or the source's). A side is matched when more than
  half of the candidates that make that edge of the phone match it (see `context_shares`);
  the phone's context is "both", "one" or "none".
- distance: the same comparison graded, the mean articulatory distance (articulation.DISTANCE,
  0 for the same phone, about 0.03 for B against P, 0.5 for B against AA) between the target's
  neighbour and the candidates' source neighbours, per side.

Totals per level, per context class and their cross table are given for the speech phones (SIL
left out: silences are not what a viewer watches) and for all phones, with "sides matched": the
mean over phones of the share of candidates matching on a side (1 = every candidate of both
edges came from the same viseme context). The target's phones are compared as spoken, not their
stand-ins, so a substituted neighbour whose class the database lacks counts as a mismatch.

Reading the classes: a triphone-served phone has its neighbours inside its piece, so it matches
on both sides; a phone served by the two diphones of a split triphone matches on both sides too
(its left edge comes from the diphone with its left neighbour, its right edge from the one with
its right); the classes tell monophones and stand-ins apart, where the context cost
(GeneratorOptions.w_context) can only prefer what the database holds.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import phones
from .articulation import DISTANCE as ARTICULATORY_DISTANCE
from .cli import ArgumentParser, Progress, main_guard
from .errors import InputError, UsageError
from .files import atomic_output, read_text_input
from .motion.database import MotionDatabase
from .motion.generator import VISEME_TABLE, Generator
from .speech.tts import FESTIVAL_VOICES, Festival, clean_text

#: Coverage levels, best first ("viseme": a stand-in phone of the same viseme class).
LEVELS = ("triphone", "diphone", "monophone", "viseme")
#: Context classes: sides on which the chosen candidates' neighbours match the target's.
MATCHES = ("both", "one", "none")
#: A side is matched when more than this share of its candidates match it.
MATCH_SHARE = 0.5

_SIL_ID = phones.PHONE_ID[phones.SIL]


# -- the context match --------------------------------------------------------------------------


def source_neighbours(phone_id, phone_offsets) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) phone ids (G,) of every database phone's neighbours within its sentence,
    SIL beyond the sentence's first or last phone."""
    phone_id = np.asarray(phone_id, np.uint8)
    offsets = np.asarray(phone_offsets, np.int64)
    left = np.full(len(phone_id), _SIL_ID, np.uint8)
    right = np.full(len(phone_id), _SIL_ID, np.uint8)
    left[1:] = phone_id[:-1]
    right[:-1] = phone_id[1:]
    starts, ends = offsets[:-1], offsets[1:] - 1
    left[starts[starts < len(phone_id)]] = _SIL_ID
    right[ends[ends >= 0]] = _SIL_ID
    return left, right


def own_unit(i: int, n: int) -> int:
    """The unit (the triphone centred on phone i, clamped at the edges) whose level the generator
    reports for phone i of n; 0 when there are fewer than 3 phones (one unit)."""
    return min(max(i - 1, 0), n - 3) if n >= 3 else 0


def edge_pieces(i: int, n: int, piece_first, piece_len, piece_unit) -> tuple[list[int], list[int]]:
    """The pieces that make the left and the right edge of phone i.

    Among the pieces of phone i's own unit that cover it: for the left edge those that also
    cover phone i-1 (a triphone, or the left diphone of a split one), else the first that covers
    i (a monophone: the blend windows give the left edge to the earlier piece); for the right
    edge those that also cover i+1, else the last that covers i."""
    u = own_unit(i, n)
    cover = [
        p for p in range(len(piece_first)) if piece_unit[p] == u and piece_first[p] <= i < piece_first[p] + piece_len[p]
    ]
    if not cover:
        raise ValueError(f"phone {i}: no piece of its unit {u} covers it")
    left = [p for p in cover if piece_first[p] <= i - 1] or [cover[0]]
    right = [p for p in cover if piece_first[p] + piece_len[p] - 1 >= i + 1] or [cover[-1]]
    return left, right


def edge_neighbours(target_ids, raw: dict, db_phone_id, db_phone_offsets) -> list[tuple]:
    """Per target phone: (the target's left neighbour id, the left source neighbours (ids, one per
    candidate making the phone's left edge, `edge_pieces`), the same two for the right side, the
    number of distinct candidates making the phone).

    target_ids: (N,) phone ids as spoken; raw: the generator's report (`Motion.raw`: piece_first,
    piece_len, piece_unit, chosen, chosen_offsets; `chosen` holds database entries, seg_* rows,
    whose first phone is raw["seg_first"]); db_phone_id, db_phone_offsets: the database's phones
    and sentence offsets. A candidate's phone for target phone i is seg_first[entry] + (i - the
    piece's first phone). SIL beyond the edges of the target and of every source sentence."""
    target = np.asarray(target_ids, np.uint8)
    n = len(target)
    src_left, src_right = source_neighbours(db_phone_id, db_phone_offsets)
    seg_first = np.asarray(raw["seg_first"], np.int64)
    first, length, unit = raw["piece_first"], raw["piece_len"], raw["piece_unit"]
    chosen, off = np.asarray(raw["chosen"], np.int64), raw["chosen_offsets"]

    def sources(pieces, i, src) -> np.ndarray:
        return src[np.concatenate([seg_first[chosen[off[p] : off[p + 1]]] + (i - first[p]) for p in pieces])]

    out = []
    for i in range(n):
        lp, rp = edge_pieces(i, n, first, length, unit)
        count = len({(p, e) for p in set(lp) | set(rp) for e in chosen[off[p] : off[p + 1]].tolist()})
        out.append(
            (
                int(target[i - 1]) if i > 0 else _SIL_ID,
                sources(lp, i, src_left),
                int(target[i + 1]) if i + 1 < n else _SIL_ID,
                sources(rp, i, src_right),
                count,
            )
        )
    return out


def context_shares(
    target_ids, raw: dict, db_phone_id, db_phone_offsets, viseme=VISEME_TABLE
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(left, right, candidates): per target phone, the share of the candidates making its left
    (right) edge whose source neighbour on that side has the viseme class of the target's
    neighbour, and how many candidates make the phone (arguments: `edge_neighbours`)."""
    return _shares(edge_neighbours(target_ids, raw, db_phone_id, db_phone_offsets), viseme)


def _shares(rows, viseme=VISEME_TABLE):
    viseme = np.asarray(viseme)

    def share(src, tgt) -> float:
        return float(np.mean(viseme[src] == viseme[tgt])) if len(src) else 0.0

    left = np.array([share(ls, lt) for lt, ls, _, _, _ in rows])
    right = np.array([share(rs, rt) for _, _, rt, rs, _ in rows])
    return left, right, np.array([r[4] for r in rows], np.int64)


def context_distances(
    target_ids, raw: dict, db_phone_id, db_phone_offsets, table=None
) -> tuple[np.ndarray, np.ndarray]:
    """(left, right): per target phone, the mean graded articulatory distance
    (articulation.DISTANCE, or `table`) between the target's neighbour on that side and the
    source neighbours of the candidates making that edge (0: the very same phones)."""
    return _distances(edge_neighbours(target_ids, raw, db_phone_id, db_phone_offsets), table)


def _distances(rows, table=None):
    table = ARTICULATORY_DISTANCE if table is None else table

    def mean(src, tgt) -> float:
        return float(np.mean(table[tgt, src])) if len(src) else float("nan")

    return (np.array([mean(ls, lt) for lt, ls, _, _, _ in rows]), np.array([mean(rs, rt) for _, _, rt, rs, _ in rows]))


def match_class(left_share: float, right_share: float) -> str:
    sides = int(left_share > MATCH_SHARE) + int(right_share > MATCH_SHARE)
    return MATCHES[2 - sides]


# -- per phone, per sentence, per text ----------------------------------------------------------


@dataclass
class PhoneReport:
    phone: str
    start: float
    end: float
    level: str  # one of LEVELS
    query_level: str  # the generator's level name (e.g. "triphone", "monophone-exact")
    substitute: str | None  # the phone that stood in for it
    left: float  # share of the left edge's candidates whose left neighbour matches
    right: float
    match: str  # one of MATCHES
    candidates: int
    left_distance: float  # mean articulatory distance of the left edge's source neighbours
    right_distance: float


def collapse_level(level: str) -> str:
    """The generator's level name ("triphone-exact", ..., "viseme") -> one of LEVELS."""
    base = level.split("-")[0]
    if base not in LEVELS:
        raise ValueError(f"unknown coverage level {level!r}")
    return base


def phone_reports(motion, db) -> list[PhoneReport]:
    """The coverage and context match of every phone of a generated `Motion`."""
    raw = dict(motion.raw, seg_first=db.seg_first)
    target = np.array([phones.PHONE_ID[p] for p in motion.phones], np.uint8)
    rows = edge_neighbours(target, raw, db.phone_id, db.phone_offsets)
    left, right, count = _shares(rows)
    left_d, right_d = _distances(rows)
    out = []
    for i, c in enumerate(motion.coverage):
        out.append(
            PhoneReport(
                c.phone,
                round(c.start, 4),
                round(c.end, 4),
                collapse_level(c.level),
                c.served_by,
                c.substitute,
                round(float(left[i]), 3),
                round(float(right[i]), 3),
                match_class(left[i], right[i]),
                int(count[i]),
                round(float(left_d[i]), 4),
                round(float(right_d[i]), 4),
            )
        )
    return out


def totals(reports, speech_only: bool = True) -> dict:
    """Counts per level, per context class and per (level, class) over the phones of `reports`
    (SIL left out when speech_only)."""
    rows = [r for r in reports if not (speech_only and r.phone == phones.SIL)]
    levels = Counter(r.level for r in rows)
    matches = Counter(r.match for r in rows)
    cross = Counter((r.level, r.match) for r in rows)
    n = len(rows)
    edge = {lv: [(r.left + r.right) / 2 for r in rows if r.level == lv] for lv in LEVELS}
    every_edge = [e for es in edge.values() for e in es]
    dist = {lv: [(r.left_distance + r.right_distance) / 2 for r in rows if r.level == lv] for lv in LEVELS}
    every_dist = [d for ds in dist.values() for d in ds]
    return {
        "phones": n,
        "levels": {k: levels[k] for k in LEVELS},
        "matches": {k: matches[k] for k in MATCHES},
        "level_match": {lv: {m: cross[lv, m] for m in MATCHES} for lv in LEVELS},
        "level_share": {k: round(levels[k] / n, 4) if n else 0.0 for k in LEVELS},
        "match_share": {k: round(matches[k] / n, 4) if n else 0.0 for k in MATCHES},
        # The mean over phones of the share of candidates matching on a side (both sides averaged).
        "edge_match": round(float(np.mean(every_edge)), 4) if n else 0.0,
        "level_edge_match": {lv: round(float(np.mean(edge[lv])), 4) if edge[lv] else None for lv in LEVELS},
        # The mean articulatory distance between the target's and the sources' neighbours.
        "neighbour_distance": round(float(np.mean(every_dist)), 4) if n else 0.0,
        "level_neighbour_distance": {lv: round(float(np.mean(dist[lv])), 4) if dist[lv] else None for lv in LEVELS},
    }


def per_phone_levels(reports) -> dict:
    """For every canonical phone spoken (SIL left out): how often each level served it."""
    out: dict[str, Counter] = {}
    for r in reports:
        if r.phone != phones.SIL:
            out.setdefault(r.phone, Counter())[r.level] += 1
    return {p: {k: out[p][k] for k in LEVELS} for p in phones.PHONES if p in out}


# -- reading the text ---------------------------------------------------------------------------

_PATHLIKE = re.compile(r"\S*/\S*|\S+\.[A-Za-z]{2,5}")


def read_lines(arg: str) -> tuple[list[tuple[str, str]], str | None]:
    """TEXT_OR_FILE -> ([(where, text), ...], the file's path, "stdin" or None).

    An existing file, or standard input for "-", is read (UTF-8; blank and # lines skipped, one
    sentence or more a line); a single word that looks like a path (has a / or ends in an
    extension like .txt) but names no file is an error; anything else is the text itself."""
    if not arg.strip():
        raise InputError("empty text: nothing to say (expected the text or a text file)")
    if arg == "-":
        return _file_lines(sys.stdin.read(), "stdin"), "stdin"
    path = Path(arg)
    if path.is_dir():
        raise InputError(f"{arg}: is a directory (expected a text file or the text itself)")
    if path.is_file():
        try:
            content = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as exc:
            raise InputError(f"{arg}: not UTF-8 text (byte {exc.start})") from None
        except OSError as exc:
            raise InputError(f"{arg}: cannot read it ({exc.strerror})") from None
        return _file_lines(content, arg), str(path)
    if _PATHLIKE.fullmatch(arg.strip()):
        raise InputError(f"{arg}: no such file (give an existing text file, or text with spaces)")
    _require_speakable(arg, f"text {arg[:40]!r}")
    return [("text", arg)], None


def _file_lines(content: str, name: str) -> list[tuple[str, str]]:
    lines = [
        (f"{name}:{n}", line.strip())
        for n, line in enumerate(content.splitlines(), 1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise InputError(f"{name}: no text (every line is blank or a # comment)")
    for where, line in lines:
        _require_speakable(line, where)
    return lines


def _require_speakable(text: str, where: str) -> None:
    # Festival is given only text with something to say (it crashes on "?!").
    if not re.search(r"[A-Za-z0-9]", clean_text(text)):
        raise InputError(f"{where}: nothing to say (expected at least one letter or digit)")


# -- the command --------------------------------------------------------------------------------


def read_ids(path) -> list[str]:
    """Sentence ids, separated by white space, from a file (the held-out list of --exclude)."""
    ids = read_text_input(path, "id list").split()
    if not ids:
        raise InputError(f"{path}: the id list is empty")
    return ids


def generated_sentences(lines, generator, voice: str = "kal", progress: bool | None = None, title: str = "coverage"):
    """(where, speech, motion) for every sentence of `lines` (read_lines) spoken by Festival and
    generated by `generator`, with a progress bar; an error names its line."""
    bar = Progress(len(lines), title, enabled=progress)
    with Festival(voice) as tts:
        for where, text in lines:
            try:
                for speech in tts.synthesize_sentences(text):
                    yield where, speech, generator.generate(speech.timing)
            except InputError as exc:
                raise InputError(f"{where}: {exc}") from None
            bar.update(1, where)
    bar.close()


def coverage_of_text(
    arg: str, db=None, voice: str = "kal", progress: bool | None = None, exclude=None, generator=None
) -> dict:
    """The whole report of TEXT_OR_FILE `arg` as a dict (what --json writes).

    db: a MotionDatabase, a path or None (the shipped one); exclude: ids of database sentences
    to leave out of the index (to measure text the database holds, held out); generator: a
    ready `Generator` to use instead of one with the default options (for ablations; db is then
    its own, and exclude, if given, only reported: build the generator with it)."""

    lines, source = read_lines(arg)
    if generator is not None:
        db, options = generator.db, "given"
    else:
        db = db if isinstance(db, MotionDatabase) else MotionDatabase.load(db)
        generator = Generator(db) if exclude is None else Generator(db, exclude=list(exclude))
        options = "default options"
    sentences = [
        {"where": where, "text": speech.text, "phones": phone_reports(motion, db)}
        for where, speech, motion in generated_sentences(lines, generator, voice, progress)
    ]
    every = [r for s in sentences for r in s["phones"]]
    return {
        "source": source or "text",
        "database": str(db.path) if db.path else None,
        "voice": voice,
        "generator": options,
        "excluded_sentences": len(exclude or ()),
        "lines": len(lines),
        "sentences": len(sentences),
        "match_rule": f"a side matches when more than {MATCH_SHARE:g} of its candidates' source "
        "neighbours have the target neighbour's viseme class",
        "speech": totals(every, True),
        "all": totals(every, False),
        "by_phone": per_phone_levels(every),
        "per_sentence": [
            {"where": s["where"], "text": s["text"], "phones": [asdict(r) for r in s["phones"]]} for s in sentences
        ],
    }


def format_totals(t: dict, title: str) -> list[str]:
    n = t["phones"]
    pct = (lambda c: f"{100 * c / n:5.1f}%") if n else (lambda c: "    -")

    def edge(v):
        return "    -" if v is None else f"{v:5.2f}"

    lines = [
        f"{title}: {n} phones",
        f"  {'level':<10} {'phones':>7} {'share':>6}   "
        + "  ".join(f"{m:>11}" for m in MATCHES)
        + "   sides matched  distance",
    ]
    for lv in LEVELS:
        c = t["levels"][lv]
        lines.append(
            f"  {lv:<10} {c:7d} {pct(c)}   "
            + "  ".join(f"{t['level_match'][lv][m]:5d} {pct(t['level_match'][lv][m])}" for m in MATCHES)
            + f"   {edge(t['level_edge_match'][lv])}           {edge(t['level_neighbour_distance'][lv])}"
        )
    lines.append(
        f"  {'total':<10} {n:7d} {pct(n)}   "
        + "  ".join(f"{t['matches'][m]:5d} {pct(t['matches'][m])}" for m in MATCHES)
        + f"   {edge(t['edge_match'] if n else None)}           "
        f"{edge(t['neighbour_distance'] if n else None)}"
    )
    return lines


def format_report(rep: dict, summary: bool = False) -> str:
    held = f" ({rep['excluded_sentences']} sentences left out)" if rep["excluded_sentences"] else ""
    out = [
        f"text       {rep['source']}: {rep['lines']} line(s), {rep['sentences']} sentence(s)",
        f"database   {rep['database']}{held}",
        f"voice      {rep['voice']} (Festival); generator: {rep['generator']}",
        f"context    {rep['match_rule']}",
        "",
    ]
    if not summary:
        for s in rep["per_sentence"]:
            out.append(f"{s['where']}: {s['text']}")
            out.append(
                f"  {'phone':<5} {'start':>7} {'end':>7}  {'level':<10} {'stand-in':<8} "
                f"{'left':>5} {'right':>5}  {'context':<7} distance"
            )
            for r in s["phones"]:
                out.append(
                    f"  {r['phone']:<5} {r['start']:7.3f} {r['end']:7.3f}  {r['level']:<10} "
                    f"{r['substitute'] or '-':<8} {r['left']:5.2f} {r['right']:5.2f}  {r['match']:<7} "
                    f"{r['left_distance']:.2f} {r['right_distance']:.2f}"
                )
            out.append("")
    out += format_totals(rep["speech"], "speech phones (SIL left out)")
    out += [""] + format_totals(rep["all"], "all phones")
    out += [
        "",
        "levels by phone (speech): "
        + "  ".join(f"{p} " + "/".join(str(c[lv]) for lv in LEVELS) for p, c in rep["by_phone"].items()),
        f"  (counts {'/'.join(LEVELS)})",
    ]
    return "\n".join(out)


@main_guard
def main(argv=None):
    ap = ArgumentParser(
        prog="python -m thinkhead_native.coverage",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "text", metavar="TEXT_OR_FILE", help="the text, or a text file (one sentence a line; '-': standard input)"
    )
    ap.add_argument("--db", help="motion database (default: the shipped one)")
    ap.add_argument("--json", metavar="OUT", help="write the full report as JSON to OUT ('-': standard output)")
    ap.add_argument("--voice", default="kal", help="Festival voice: kal (default) or slt")
    ap.add_argument("--summary", action="store_true", help="print the totals only, not every phone")
    ap.add_argument(
        "--exclude",
        metavar="IDS_FILE",
        help="leave these database sentences (ids separated by white space) out of the index",
    )
    args = ap.parse_args(argv)

    if args.voice not in FESTIVAL_VOICES:
        raise UsageError(f"unknown voice {args.voice!r}; choose one of {', '.join(FESTIVAL_VOICES)}")
    exclude = None
    if args.exclude:
        exclude = read_ids(args.exclude)
    try:
        rep = coverage_of_text(args.text, args.db, args.voice, exclude=exclude)
    except InputError as exc:
        if exclude is not None and str(exc).startswith("exclude:"):
            raise InputError(f"{args.exclude}: {str(exc)[len('exclude: ') :]}") from None
        raise
    if args.json == "-":
        print(json.dumps(rep, indent=1))
        return 0
    if args.json:
        with atomic_output(args.json) as tmp:
            tmp.write_text(json.dumps(rep, indent=1) + "\n")
    print(format_report(rep, args.summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
