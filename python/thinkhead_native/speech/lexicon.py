"""English pronunciations from Festival's CMU lexicon (Debian's festlex-cmu), read as a file.

The lexicon is ``cmudict-0.4.out`` (about 106,000 words in Festival's radio phone set, one entry
a line: ``("word" pos (((syllable phones) stress) ...))``) with the addenda of ``cmulex.scm``
(contractions such as "don't" and "i'm", which the compiled file lacks), mapped to the canonical
phone set (`phones.canonical`: ``ax`` -> AH, ...). A word's first entry is its pronunciation.

`words` splits a plain transcript into the words to pronounce (case and punctuation dropped,
hyphenated words split); `pronounce` gives one word's canonical phones or an InputError naming
the word. The same pronunciations serve the recording script's coverage (`build.prompts`), the
recorder's check of a take and the database build from plain transcripts (`build.alignment`).
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

from .. import phones as ph
from ..errors import InputError, ToolError

#: Where Debian's festlex-cmu puts the lexicon and its addenda.
LEXICON_DIR = Path("/usr/share/festival/dicts/cmu")
LEXICON_FILE = "cmudict-0.4.out"
ADDENDA_FILE = "cmulex.scm"

_ENTRY = re.compile(r'\("([^"]+)"\s+\S+\s+(\(.*)')
# (lex.add.entry '("word" pos (((syllable) stress) ...))), possibly over two lines
_ADDENDUM = re.compile(r"lex\.add\.entry\s+'\(\"([^\"]+)\"\s+(?:\(\)|\S+)\s+(\(\(\(.*?\d\s*\)\))", re.DOTALL)
_STRESS = re.compile(r"^[0-9]+$")
# a word: letters with inner apostrophes ("don't", "o'clock"); hyphens and dashes split words
_WORD = re.compile(r"[a-z]+(?:'[a-z]+)*'?")
_SPLIT = re.compile(r"[\s\-\u2010-\u2015/]+")
_EDGE_PUNCTUATION = "\"'`.,;:!?()[]{}<>«»\u2018\u2019\u201c\u201d\u2026*_"


def _entry_phones(rest: str) -> tuple[str, ...]:
    tokens = rest.replace("(", " ").replace(")", " ").split()
    return tuple(ph.canonical(t) for t in tokens if not _STRESS.match(t))


def read_lexicon_file(path, addenda: bool = False) -> dict[str, tuple[str, ...]]:
    """word (lower case) -> canonical phones of its first entry, from one lexicon file.

    addenda: the file is Scheme with ``(lex.add.entry '("word" pos (...)))`` forms among others
    (cmulex.scm); only those are read."""
    path = Path(path)
    try:
        text = path.read_text(encoding="latin-1")
    except FileNotFoundError:
        raise ToolError(f"{path}: no such lexicon (install Debian's festlex-cmu)") from None
    out: dict[str, tuple[str, ...]] = {}
    if addenda:
        entries = [(text.count("\n", 0, m.start()) + 1, m.group(1), m.group(2)) for m in _ADDENDUM.finditer(text)]
    else:
        entries = []
        for lineno, line in enumerate(text.splitlines(), 1):
            if not line.startswith("("):
                continue  # the "MNCL" header
            m = _ENTRY.match(line)
            if m is None:
                raise InputError(f"{path}:{lineno}: expected a lexicon entry, got {line[:60]!r}")
            entries.append((lineno, m.group(1), m.group(2)))
    for lineno, word, rest in entries:
        word = word.lower()
        if word in out:
            continue  # the first entry (part of speech) wins
        try:
            pron = _entry_phones(rest)
        except InputError as exc:
            raise InputError(f"{path}:{lineno}: {exc}") from None
        if pron:
            out[word] = pron
    return out


@lru_cache(maxsize=2)
def lexicon(directory: str | None = None) -> dict[str, tuple[str, ...]]:
    """The whole lexicon: cmudict-0.4.out, overridden by the cmulex.scm addenda (cached)."""
    d = Path(directory) if directory else LEXICON_DIR
    words = read_lexicon_file(d / LEXICON_FILE)
    if (d / ADDENDA_FILE).is_file():
        words.update(read_lexicon_file(d / ADDENDA_FILE, addenda=True))
    return words


def words(text: str) -> list[str]:
    """The words of a plain transcript, lower case, without punctuation; hyphenated words split.

    Raises InputError naming the first token that is not a word (digits, symbols: numbers must be
    spelt out in a transcript, so that the words are the ones spoken)."""
    out = []
    for token in _SPLIT.split(text.replace("\u2019", "'").lower()):
        token = token.strip(_EDGE_PUNCTUATION)
        if not token:
            continue
        if not _WORD.fullmatch(token):
            raise InputError(f"cannot pronounce {token!r}: expected words of letters (spell numbers and symbols out)")
        out.append(token.rstrip("'"))
    return out


def pronounce(word: str, lex: dict | None = None) -> tuple[str, ...]:
    """Canonical phones of one word (lower case, as `words` gives it).

    The lexicon's entry; else, for a word with an apostrophe, its entry without the apostrophe
    ("philip's" -> "philips"), then a possessive "'s" after a known word (/IH Z/ after a
    sibilant, /S/ after a voiceless phone, /Z/ otherwise). Raises InputError naming the word."""
    lex = lexicon() if lex is None else lex
    w = word.lower()
    pron = lex.get(w)
    if pron is None and "'" in w:
        pron = lex.get(w.replace("'", ""))
        if pron is None and w.endswith("'s") and w[:-2] in lex:
            base = lex[w[:-2]]
            pron = base + _possessive(base[-1])
    if pron is None:
        raise InputError(f"cannot pronounce {word!r}: not in the CMU lexicon (festlex-cmu)")
    return pron


_SIBILANTS = frozenset("S Z SH ZH CH JH".split())
_VOICELESS = frozenset("P T K F TH".split())


def _possessive(last: str) -> tuple[str, ...]:
    if last in _SIBILANTS:
        return ("IH", "Z")
    return ("S",) if last in _VOICELESS else ("Z",)


def transcript_phones(text: str, lex: dict | None = None) -> list[tuple[str, tuple[str, ...]]]:
    """[(word, phones)] of a plain transcript; InputError naming the first word it cannot pronounce."""
    lex = lexicon() if lex is None else lex
    return [(w, pronounce(w, lex)) for w in words(text)]
