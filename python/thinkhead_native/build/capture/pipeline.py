"""The capture of a whole corpus: every sentence tracked (in parallel, cached), one speaker
reference, and each sentence's face-local motion."""

from __future__ import annotations

import multiprocessing as mp_
from dataclasses import dataclass
from pathlib import Path

from ...cli import Progress
from ...errors import InputError, ToolError
from ..corpus import align_path, corpus_ids, video_path, word_span
from .cleaning import motion_from_tracking
from .rigid import SpeakerReference, speaker_reference
from .tracking import track_video, tracking_cache_path


def _track_worker(path: str):
    try:
        return path, track_video(path), None
    except (InputError, ToolError) as exc:
        return path, None, str(exc)


@dataclass
class CorpusMotion:
    """Result of `track_corpus`: usable sentences, left-out ones with reasons, the reference."""

    motions: dict  # id -> SentenceMotion (all, including left-out ones)
    left_out: dict  # id -> reason
    reference: SpeakerReference

    @property
    def usable(self) -> list:
        return [m for m in self.motions.values() if m.ok]


def track_corpus(corpus_dir, ids=None, jobs: int = 2, progress: bool = True,
                 reference: SpeakerReference | None = None, executor=None) -> CorpusMotion:
    """Track (or read from the cache) every sentence and turn it into face-local motion.

    corpus_dir holds ``video/<id>.mp4`` and (optionally) ``align/<id>.align``; ids default to
    ``ids.txt``. Tracking runs in `jobs` processes (spawn; each makes its own FaceMesh), so a
    script calling this needs the ``if __name__ == "__main__":`` guard unless all is cached.
    One `SpeakerReference` is built from all the sentences given unless one is passed.
    `executor` (a `cluster.Executor`): the sentences not cached are tracked on its cluster instead.
    """
    corpus = Path(corpus_dir)
    ids = corpus_ids(corpus) if ids is None else list(ids)
    paths = [str(video_path(corpus, i)) for i in ids]
    bar = Progress(len(ids), "tracking", enabled=None if progress else False)
    trackings, errors = {}, {}
    todo = []
    for i, p in zip(ids, paths):
        c = tracking_cache_path(p) if Path(p).is_file() else None
        if c is not None and c.is_file():
            trackings[i] = track_video(p)
            bar.update(1, i)
        else:
            todo.append((i, p))
    if todo:
        by_path = {p: i for i, p in todo}
        if executor is not None:
            for p, tr, err in executor.map_unordered(_track_worker, [p for _, p in todo]):
                trackings[by_path[p]], errors[by_path[p]] = tr, err
                bar.update(1, by_path[p])
        elif jobs > 1 and len(todo) > 1:
            ctx = mp_.get_context("spawn")
            with ctx.Pool(min(jobs, len(todo))) as pool:
                for p, tr, err in pool.imap_unordered(_track_worker, [p for _, p in todo]):
                    trackings[by_path[p]], errors[by_path[p]] = tr, err
                    bar.update(1, by_path[p])
        else:
            for _, p in todo:
                p, tr, err = _track_worker(p)
                trackings[by_path[p]], errors[by_path[p]] = tr, err
                bar.update(1, by_path[p])
    bar.close()
    if reference is None:
        try:
            reference = speaker_reference([trackings.get(i) for i in ids])
        except InputError as exc:
            raise InputError(f"{corpus}: {exc} ({len(ids)} sentence{'s' if len(ids) != 1 else ''} "
                             f"tried{'; ' + next(iter(errors.values())) if any(errors.values()) else ''})") from None
    motions, left = {}, {}
    for i in ids:
        tr = trackings.get(i)
        if tr is None:
            left[i] = errors.get(i) or "not tracked"
            continue
        try:
            speech = word_span(align_path(corpus, i))
        except InputError as exc:
            left[i] = str(exc)
            continue
        m = motion_from_tracking(tr, reference, speech, sentence_id=i)
        motions[i] = m
        if not m.ok:
            left[i] = m.left_out_reason
    return CorpusMotion(motions, left, reference)
