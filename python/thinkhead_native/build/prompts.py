"""A recording script chosen for coverage: how much of English's diphones and triphones a set of
sentences holds, and a greedy choice of sentences from a pool that holds the most.

English's units and their weights: the `ENGLISH_WORDS` most frequent English words (`wordfreq`,
which ships its frequency tables), pronounced by the CMU lexicon (`speech.lexicon`), each
word's diphones and triphones counted with the word's frequency. Across word boundaries a
word's neighbours are not known, so the phone before a word's first phone (after its last) is
drawn from the frequency-weighted distribution of English words' last (first) phones: one
boundary diphone per word, and every phone is the centre of one triphone. Speech phones only
(a pause at a sentence's edge is not a unit a speaker needs to be asked for).

A script covers a unit when one of its sentences, pronounced with the same lexicon and its words
joined without pauses, contains it; its coverage is the covered units' share of the weight.
`greedy_select` is the usual TTS corpus design (Black and Lenzo's, CMU ARCTIC's): repeatedly take
the sentence that adds the most uncovered weight, diphones and triphones counted equally.
"""

from __future__ import annotations

import heapq
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import phones as ph
from ..errors import InputError, ToolError
from ..files import atomic_output
from ..speech import lexicon
from .corpus import corpus_ids, read_grid_align, text_path, transcript

#: How many of wordfreq's most frequent English words make the weights.
ENGLISH_WORDS = 50000
#: The speech phones (SIL is not a unit of a script).
SPEECH = tuple(p for p in ph.PHONES if p != ph.SIL)
_INDEX = {p: i for i, p in enumerate(SPEECH)}
#: The pool shipped with the package: CMU ARCTIC's prompts (see its header).
POOL_FILE = Path(__file__).resolve().parent.parent / "data" / "arctic_prompts.txt"
#: The script shipped with the package: greedily chosen from the pool (see docs/recording.md).
SCRIPT_FILE = Path(__file__).resolve().parent.parent / "data" / "recording_script.txt"

_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")


@dataclass(frozen=True)
class EnglishUnits:
    """Weights of English's diphones (39, 39) and triphones (39, 39, 39) over `SPEECH`, each
    summing to 1, and the share of the words' frequency the lexicon could pronounce."""

    diphones: np.ndarray
    triphones: np.ndarray
    words: int
    pronounced_share: float


def wordfreq():
    try:
        import wordfreq
    except ImportError:
        raise ToolError("wordfreq is not installed: pip install 'thinkhead-native[script]'") from None
    return wordfreq


@lru_cache(maxsize=2)
def english_units(n_words: int = ENGLISH_WORDS) -> EnglishUnits:
    """English's diphone and triphone weights (module docstring), from wordfreq and the lexicon."""
    wf = wordfreq()
    lex = lexicon.lexicon()
    prons, freqs, total = [], [], 0.0
    for w in wf.top_n_list("en", n_words):
        f = wf.word_frequency(w, "en")
        total += f
        try:
            phones = [_INDEX[p] for p in lexicon.pronounce(w, lex)]
        except InputError:
            continue  # not an English word the lexicon knows ("ok", "nbsp", ...)
        prons.append(phones)
        freqs.append(f)
    if not prons:
        raise ToolError("wordfreq gave no English word the lexicon can pronounce")
    di, tri = unit_weights(prons, freqs)
    return EnglishUnits(di, tri, len(prons), float(sum(freqs) / total))


def unit_weights(prons, freqs) -> tuple[np.ndarray, np.ndarray]:
    """(diphones (39, 39), triphones (39, 39, 39)) weights, each summing to 1, of words with
    phones `prons` (lists of indices into `SPEECH`) occurring with frequencies `freqs`: each
    word's own units, and across its boundaries the neighbours drawn from the frequency-weighted
    distributions of words' first and last phones (module docstring)."""
    n = len(SPEECH)
    first, last = np.zeros(n), np.zeros(n)
    for p, f in zip(prons, freqs):
        first[p[0]] += f
        last[p[-1]] += f
    first /= first.sum()
    last /= last.sum()
    di, tri = np.zeros((n, n)), np.zeros((n, n, n))
    opening = np.zeros((n, n))  # [centre, right]: a word's first phone, its left from `last`
    closing = np.zeros((n, n))  # [left, centre]: a word's last phone, its right from `first`
    single = np.zeros(n)  # one-phone words: both sides drawn
    for p, f in zip(prons, freqs):
        for a, b in zip(p, p[1:]):
            di[a, b] += f
        for a, b, c in zip(p, p[1:], p[2:]):
            tri[a, b, c] += f
        if len(p) == 1:
            single[p[0]] += f
        else:
            opening[p[0], p[1]] += f
            closing[p[-2], p[-1]] += f
    di += sum(freqs) * np.outer(last, first)  # one boundary after every word
    tri += last[:, None, None] * opening[None, :, :]
    tri += closing[:, :, None] * first[None, None, :]
    tri += last[:, None, None] * single[None, :, None] * first[None, None, :]
    return di / di.sum(), tri / tri.sum()


# -- scripts -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Prompt:
    """One sentence of a script: its id (a file name in the corpus), its text, its phones."""

    id: str
    text: str
    where: str = ""


def read_script(path) -> list[Prompt]:
    """A script file: UTF-8, one prompt a line, ``ID<tab>text`` or the text alone (ids
    ``p0001``, ... by position); blank lines and lines starting with # are skipped."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such script file")
    try:
        content = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    out: list[Prompt] = []
    seen: set[str] = set()
    for lineno, line in enumerate(content.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        where = f"{path}:{lineno}"
        if "\t" in line:
            sid, text = (s.strip() for s in line.split("\t", 1))
            if not _ID.fullmatch(sid):
                raise InputError(f"{where}: id {sid!r} must be letters, digits, '_', '-' or '.'")
        else:
            sid, text = f"p{len(out) + 1:04d}", line.strip()
        if not text:
            raise InputError(f"{where}: no text after the id {sid!r}")
        if sid in seen:
            raise InputError(f"{where}: the id {sid!r} is used twice")
        seen.add(sid)
        out.append(Prompt(sid, text, where))
    if not out:
        raise InputError(f"{path}: no prompts (every line is blank or a # comment)")
    return out


def write_script(path, prompts, header: str = "") -> None:
    """Write `prompts` as a script file (``ID<tab>text`` lines under a # header)."""
    lines = [f"# {h}".rstrip() for h in header.splitlines()] if header else []
    lines += [f"{p.id}\t{p.text}" for p in prompts]
    with atomic_output(path) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n", encoding="utf-8")


def sentence_phones(text: str, lex=None, letters: dict | None = None) -> list[str]:
    """The speech phones of a sentence, its words pronounced by the lexicon (`letters`: spoken
    forms of single letters that override it, e.g. GRID's)."""
    out: list[str] = []
    for w in lexicon.words(text):
        if letters and w in letters:
            out += letters[w].split()
        else:
            out += lexicon.pronounce(w, lex)
    return out


def corpus_sentences(corpus) -> list[Prompt]:
    """The transcripts of a corpus directory: ``text/<id>.txt``, else GRID's ``align/<id>.align``."""
    corpus = Path(corpus)
    out = []
    for sid in corpus_ids(corpus):
        t = text_path(corpus, sid)
        if t.is_file():
            out.append(Prompt(sid, t.read_text(encoding="utf-8", errors="replace").strip(), str(t)))
        else:
            a = corpus / "align" / f"{sid}.align"
            out.append(Prompt(sid, " ".join(transcript(read_grid_align(a))), str(a)))
    return out


def units_of(phones_list) -> tuple[set, set]:
    """(diphones, triphones) as sets of index tuples over `SPEECH`, of one phone sequence."""
    idx = [_INDEX[p] for p in phones_list if p != ph.SIL]
    return set(zip(idx, idx[1:])), set(zip(idx, idx[1:], idx[2:]))


@dataclass(frozen=True)
class Coverage:
    sentences: int
    words: int
    phones: int  # distinct speech phones
    diphone_types: int
    triphone_types: int
    diphone_share: float  # of English's diphone occurrences
    triphone_share: float

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def pronounced(prompts, letters: dict | None = None, strict: bool = True):
    """([(prompt, phones)], [why each prompt left out]) of `prompts`; strict: an InputError naming
    the prompt's line and the word it cannot pronounce, else such prompts are left out."""
    lex = lexicon.lexicon()
    out, dropped = [], []
    for p in prompts:
        try:
            out.append((p, sentence_phones(p.text, lex, letters)))
        except InputError as exc:
            if strict:
                raise InputError(f"{p.where or p.id}: {exc}") from None
            dropped.append(f"{p.where or p.id}: {exc}")
    return out, dropped


def coverage(items, units: EnglishUnits | None = None) -> Coverage:
    """The coverage of [(prompt, phones)] (from `pronounced`) against English's units."""
    units = english_units() if units is None else units
    di, tri = set(), set()
    words = 0
    for p, phones in items:
        d, t = units_of(phones)
        di |= d
        tri |= t
        words += len(lexicon.words(p.text))
    distinct = {q for _, phones in items for q in phones}
    return Coverage(
        len(items),
        words,
        len(distinct),
        len(di),
        len(tri),
        float(sum(units.diphones[u] for u in di)),
        float(sum(units.triphones[u] for u in tri)),
    )


def token_shares(items, text_items) -> tuple[float, float]:
    """(diphone, triphone) share of the unit occurrences of `text_items` (a text to be spoken,
    [(prompt, phones)]) whose unit `items` (a script or a corpus) holds: how much of that text
    a database recorded from the script could serve from the same units."""
    held_di: set = set()
    held_tri: set = set()
    for _, phones in items:
        d, t = units_of(phones)
        held_di |= d
        held_tri |= t
    di = tri = n_di = n_tri = 0
    for _, phones in text_items:
        idx = [_INDEX[p] for p in phones if p != ph.SIL]
        pairs = list(zip(idx, idx[1:]))
        triples = list(zip(idx, idx[1:], idx[2:]))
        n_di += len(pairs)
        n_tri += len(triples)
        di += sum(u in held_di for u in pairs)
        tri += sum(u in held_tri for u in triples)
    return (di / n_di if n_di else 0.0), (tri / n_tri if n_tri else 0.0)


def greedy_select(items, n: int, units: EnglishUnits | None = None) -> list:
    """The greedy choice of `n` of [(prompt, phones)]: each step the sentence adding the most
    uncovered diphone plus triphone weight (each set of weights summing to 1), ties to the
    earlier sentence. Lazy evaluation: a sentence's gain only falls as the cover grows."""
    units = english_units() if units is None else units
    sets = [units_of(phones) for _, phones in items]
    di_done: set = set()
    tri_done: set = set()

    def gain(k: int) -> float:
        d, t = sets[k]
        return sum(units.diphones[u] for u in d - di_done) + sum(units.triphones[u] for u in t - tri_done)

    heap = [(-gain(k), k) for k in range(len(items))]
    heapq.heapify(heap)
    chosen: list = []
    while heap and len(chosen) < n:
        neg, k = heapq.heappop(heap)
        g = gain(k)
        if heap and g < -heap[0][0] - 1e-15:
            heapq.heappush(heap, (-g, k))  # stale: put back with its true gain
            continue
        chosen.append(items[k])
        di_done |= sets[k][0]
        tri_done |= sets[k][1]
    return chosen
