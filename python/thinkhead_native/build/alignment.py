"""Phone labels of a corpus's sentences: each sentence's sound force-aligned with its transcript, cached.

The aligner is `speech.align.force_align`; the transcript is the sentence's GRID ``.align``
words, or without one its plain ``text/<id>.txt`` pronounced by the CMU lexicon
(`speech.lexicon`; `check_transcripts` names the first word it cannot pronounce, before any
work). Results are cached (`cache`): ``$THINKHEAD_CACHE/align/<id>-<key>.json``, key over the
video's and the .align's path, size and mtime and `ALIGN_VERSION`, holding
``{"phones": [[phone, start_s, end_s], ...]}`` or ``{"error": reason}`` (a failure is
remembered too, so a rebuild does not try again).
"""

from __future__ import annotations

import json
import multiprocessing as mp_
from dataclasses import dataclass
from pathlib import Path

from ..audio import decode_audio
from ..cache import cache_file, cache_key
from ..cli import Progress
from ..errors import InputError, ToolError
from ..files import atomic_output
from ..speech import align, lexicon
from .corpus import align_path, corpus_ids, read_grid_align, text_path, transcript, video_path

ALIGN_VERSION = 1


def cache_path(video, align_file) -> Path:
    """The cache entry of one sentence's alignment."""
    key = cache_key(video, "align", ALIGN_VERSION, cache_key(align_file))
    return cache_file("align", video, key, ".json")


def align_sentence(video, align_file, use_cache: bool = True):
    """Phones of one corpus sentence: its audio aligned with its .align transcript (cached)."""
    cpath = cache_path(video, align_file)
    if use_cache and cpath.is_file():
        try:
            d = json.loads(cpath.read_text())
            if "error" in d:
                raise InputError(d["error"])
            return [(str(p), float(s), float(e)) for p, s, e in d["phones"]]
        except (ValueError, KeyError, TypeError) as exc:
            if isinstance(exc, InputError):
                raise
    try:
        if Path(align_file).suffix == ".txt":
            words = plain_transcript(align_file)
            segs = align.force_align(decode_audio(video, align.RATE), align.RATE, [w for w, _ in words],
                                     pronounce=dict(words).__getitem__)
        else:
            segs = align.force_align(decode_audio(video, align.RATE), align.RATE,
                                     transcript(read_grid_align(align_file)))
        d = {"phones": [list(x) for x in segs]}
    except InputError as exc:
        segs, d = None, {"error": f"{Path(video).stem}: {exc}"}
    if use_cache:
        with atomic_output(cpath) as tmp:
            tmp.write_text(json.dumps(d))
    if segs is None:
        raise InputError(d["error"])
    return segs


def plain_transcript(path) -> list:
    """[(word, phones)] of a plain transcript file; an InputError naming the file and the first
    word the lexicon cannot pronounce."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{path}: no such transcript") from None
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not UTF-8 text (byte {exc.start})") from None
    try:
        words = lexicon.transcript_phones(text)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    if not words:
        raise InputError(f"{path}: the transcript has no words")
    return words


def transcript_path(corpus, sid: str) -> Path:
    """A sentence's transcript: its GRID ``.align`` if there is one, else ``text/<id>.txt``."""
    grid = align_path(corpus, sid)
    return grid if grid.is_file() or not text_path(corpus, sid).is_file() else text_path(corpus, sid)


def check_transcripts(corpus, ids) -> int:
    """Pronounce every plain transcript of `ids` (InputError naming the file and the word it
    cannot pronounce); returns how many there are."""
    plain = [t for t in (transcript_path(corpus, i) for i in ids) if t.suffix == ".txt"]
    for t in plain:
        plain_transcript(t)
    return len(plain)


def _align_worker(args):
    sid, video, al = args
    try:
        return sid, align_sentence(video, al), None
    except (InputError, ToolError) as exc:
        return sid, None, str(exc)


@dataclass
class CorpusAlignment:
    """Result of `align_corpus`: id -> phones for the aligned sentences, id -> reason for failures."""

    phones: dict
    failed: dict


def align_corpus(corpus_dir, ids=None, jobs: int = 2, progress: bool = True, media=None, executor=None) -> CorpusAlignment:
    """Align (or read from the cache) every sentence of a corpus, in `jobs` processes: GRID's
    layout, or plain transcripts (an InputError, before any alignment, for a word they hold that
    the lexicon cannot pronounce).

    The sound of sentence `id` is ``video/<id>.mp4``, or ``media[id]`` (any file ffmpeg reads,
    e.g. ``audio/<id>.wav`` beside motion-capture markers) when `media` maps it.

    The processes are started with "spawn": a script that calls this needs the usual
    ``if __name__ == "__main__":`` guard (not needed when everything is cached or jobs=1).
    `executor` (a `cluster.Executor`): the sentences not cached are aligned on its cluster instead.
    """
    corpus = Path(corpus_dir)
    ids = corpus_ids(corpus) if ids is None else list(ids)
    media = media or {}
    check_transcripts(corpus, ids)
    tasks = [(i, str(media.get(i, video_path(corpus, i))), str(transcript_path(corpus, i))) for i in ids]
    bar = Progress(len(tasks), "aligning", enabled=None if progress else False)
    got: dict[str, list] = {}  # id -> aligned phones
    failed: dict[str, str] = {}  # id -> why not
    todo = []
    for t in tasks:  # cached results are read here, without starting processes
        if Path(t[1]).is_file() and Path(t[2]).is_file() and cache_path(t[1], t[2]).is_file():
            sid, segs, err = _align_worker(t)
            (got.__setitem__(sid, segs) if err is None else failed.__setitem__(sid, err))
            bar.update(1, sid)
        else:
            todo.append(t)
    tasks = todo
    if executor is not None:
        for sid, segs, err in executor.map_unordered(_align_worker, tasks):
            (got.__setitem__(sid, segs) if err is None else failed.__setitem__(sid, err))
            bar.update(1, sid)
    elif jobs > 1 and len(tasks) > 1:
        with mp_.get_context("spawn").Pool(min(jobs, len(tasks))) as pool:
            results = pool.imap_unordered(_align_worker, tasks)
            for sid, segs, err in results:
                (got.__setitem__(sid, segs) if err is None else failed.__setitem__(sid, err))
                bar.update(1, sid)
    else:
        for t in tasks:
            sid, segs, err = _align_worker(t)
            (got.__setitem__(sid, segs) if err is None else failed.__setitem__(sid, err))
            bar.update(1, sid)
    bar.close()
    ordered = {i: got[i] for i in ids if i in got}
    return CorpusAlignment(ordered, {i: failed[i] for i in ids if i in failed})
