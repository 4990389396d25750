"""The layout of a corpus of recordings of one speaker (the GRID corpus's) and its word alignments.

A corpus directory holds, for every sentence id listed in ``ids.txt``:

- ``video/<id>.mp4``: video with sound (face tracking, and the sound to align);
- ``align/<id>.align``: GRID's word alignment, ``start end word`` a line in 1/25000 s; its
  words without ``sil`` and ``sp`` are the sentence's transcript;
- or ``text/<id>.txt``: a plain transcript, any English words (pronounced by the CMU lexicon,
  `speech.lexicon`); without ``ids.txt`` the ids are those of the ``text/`` files;
- or, for motion capture, ``markers/<id>.csv`` (see `capture.markers.load_marker_csv`) with the
  sound in ``audio/<id>.wav`` or the video.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from ..files import read_text_input

#: GRID's .align time unit.
GRID_UNITS_PER_S = 25000.0
#: Words of a GRID alignment that are not speech.
NON_WORDS = ("sil", "sp")

GRID_ATTRIBUTION = (
    "Built from the GRID audiovisual sentence corpus (Cooke, Barker, Cunningham and Shao, 2006, "
    "'An audio-visual corpus for speech perception and automatic speech recognition', "
    "J. Acoust. Soc. Am. 120(5), 2421-2424), licensed CC BY 4.0.")


# -- sentence ids --------------------------------------------------------------------------------

def read_ids_file(path) -> list[str]:
    """Sentence ids, separated by white space, from a file (``ids.txt``, an --ids or --exclude list)."""
    ids = [s.strip() for s in read_text_input(path, "id list").split() if s.strip()]
    if not ids:
        raise InputError(f"{path}: the id list is empty")
    return ids


def corpus_ids(corpus, ids=None, exclude=None) -> list[str]:
    """The ids to use: `ids` (default: the corpus's ``ids.txt``, or without one the names of its
    ``text/*.txt`` transcripts) less those in `exclude`."""
    corpus = Path(corpus)
    if not corpus.is_dir():
        raise InputError(f"{corpus}: no such corpus directory")
    if ids is None and not (corpus / "ids.txt").is_file() and (corpus / "text").is_dir():
        ids = sorted(p.stem for p in (corpus / "text").glob("*.txt"))
    ids = list(ids) if ids is not None else read_ids_file(corpus / "ids.txt")
    if exclude:
        drop = set(exclude)
        ids = [i for i in ids if i not in drop]
    if not ids:
        raise InputError(f"{corpus}: no sentences left to use")
    return ids


# -- where a sentence's files are ------------------------------------------------------------------

def video_path(corpus, sid: str) -> Path:
    return Path(corpus) / "video" / f"{sid}.mp4"


def align_path(corpus, sid: str) -> Path:
    return Path(corpus) / "align" / f"{sid}.align"


def text_path(corpus, sid: str) -> Path:
    """A sentence's plain transcript (used when it has no GRID ``.align``)."""
    return Path(corpus) / "text" / f"{sid}.txt"


def marker_path(corpus, sid: str) -> Path:
    return Path(corpus) / "markers" / f"{sid}.csv"


def audio_path(corpus, sid: str) -> Path:
    return Path(corpus) / "audio" / f"{sid}.wav"


# -- GRID word alignments ------------------------------------------------------------------------

def read_grid_align(path):
    """A GRID word alignment (``start end word`` a line, 1/25000 s) -> [(start_s, end_s, word)]."""
    p = Path(path)
    try:
        text = p.read_text()
    except FileNotFoundError:
        raise InputError(f"{path}: no such alignment file") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file") from None
    out = []
    for lineno, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        f = line.split()
        if len(f) != 3:
            raise InputError(f"{path}:{lineno}: expected 'start end word', got {line.strip()!r}")
        try:
            s, e = int(f[0]), int(f[1])
        except ValueError:
            raise InputError(f"{path}:{lineno}: start and end must be integers (1/25000 s), "
                             f"got {f[0]!r} {f[1]!r}") from None
        if s < 0 or e < s:
            raise InputError(f"{path}:{lineno}: end {e} before start {s} (or negative time)")
        if out and s < round(out[-1][1] * GRID_UNITS_PER_S):
            raise InputError(f"{path}:{lineno}: starts at {s}, before the previous word ends")
        out.append((s / GRID_UNITS_PER_S, e / GRID_UNITS_PER_S, f[2]))
    if not out:
        raise InputError(f"{path}: no words")
    return out


def transcript(words_align) -> list:
    """The words of a GRID alignment without ``sil`` and ``sp``."""
    return [w for _, _, w in words_align if w not in NON_WORDS]


def word_span(path):
    """(first word start, last word end) in seconds from a GRID .align file, or None (no file,
    or no words)."""
    path = Path(path)
    if not path.is_file():
        return None
    words = [w for w in read_grid_align(path) if w[2] not in NON_WORDS]
    if not words:
        return None
    return words[0][0], words[-1][1]
