"""The database build: every sentence of a corpus prepared (tracked or read from markers, aligned),
then PCA, the 300 Hz motion and the segment table assembled into one MotionDatabase.

The stages follow section 2.1 of the original system; `build` runs them and writes the file
with a report of what was used and left out, and why. The command is ``build_db``.
"""

from __future__ import annotations

import datetime
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import facemesh, phones
from ..errors import InputError
from ..motion.database import MotionDatabase
from ..version import __version__
from . import capture
from .alignment import align_corpus
from .corpus import GRID_ATTRIBUTION, audio_path, corpus_ids, marker_path, video_path
from .pca import fit_pca


@dataclass
class SentenceInput:
    """One sentence ready for assembly: face points at `fps` and its timed canonical phones."""

    id: str
    fps: float
    points: np.ndarray  # (F, P, 3) mm, face-local
    valid: np.ndarray   # (F,) frames that were really tracked (PCA is fitted on these)
    phones: list        # [(phone, start_s, end_s)]
    pose: np.ndarray | None = None  # (F, 6) head pose the capture removed (capture.head_pose), or None


@dataclass
class BuildReport:
    used: list = field(default_factory=list)
    left_out: dict = field(default_factory=dict)  # id -> reason
    pcs: int = 0
    variance_explained: list = field(default_factory=list)
    seconds: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        # Group the reasons by their wording: the sentence id and the numbers that stand alone
        # become placeholders; digits inside names (bbas2p.mp4) are left as they are.
        reasons: dict[str, int] = {}
        for sid, r in self.left_out.items():
            key = re.sub(r"(?<![\w.])\d+(\.\d+)?(?![\w.])", "N", r.replace(sid, "ID"))
            reasons[key] = reasons.get(key, 0) + 1
        return {"sentences_used": len(self.used), "sentences_left_out": len(self.left_out),
                "left_out": self.left_out, "left_out_by_reason": reasons, "pcs": self.pcs,
                "variance_explained": self.variance_explained, "seconds": self.seconds}


def tidy_phones(seq, duration: float) -> list[tuple[str, float, float]]:
    """Contiguous phones over [0, duration]: clipped, SIL at both ends, adjacent SILs merged."""
    out: list[list] = []
    for ph, a, b in seq:
        a, b = max(0.0, float(a)), min(float(b), duration)
        if b - a < 1e-4:
            continue
        if out and a > out[-1][2] + 1e-4:  # a gap: silence
            if out[-1][0] == phones.SIL:
                out[-1][2] = a
            else:
                out.append([phones.SIL, out[-1][2], a])
        if out:
            a = out[-1][2]
        if out and ph == phones.SIL and out[-1][0] == phones.SIL:
            out[-1][2] = b
        else:
            out.append([ph, a, b])
    if not out:
        raise InputError("no phones inside the recording")
    if out[0][0] != phones.SIL:
        if out[0][1] > 1e-4:
            out.insert(0, [phones.SIL, 0.0, out[0][1]])
        else:
            raise InputError("the recording starts in speech (no leading silence)")
    out[0][1] = 0.0
    if out[-1][2] < duration - 1e-4:
        if out[-1][0] == phones.SIL:
            out[-1][2] = duration
        else:
            out.append([phones.SIL, out[-1][2], duration])
    if out[-1][0] != phones.SIL:
        raise InputError("the recording ends in speech (no trailing silence)")
    return [tuple(p) for p in out]


def assemble(sentences: list[SentenceInput], marker_set: str = "mesh", share: float = 0.99,
             texture=None, meta: dict | None = None, report: BuildReport | None = None) -> MotionDatabase:
    """PCA, segment table and database object from prepared sentences (no I/O)."""
    if not sentences:
        raise InputError("no usable sentences to build a database from")
    if marker_set != "custom" and marker_set not in facemesh.MARKER_SETS:
        raise InputError(f"unknown marker set {marker_set!r}; choose one of {', '.join(facemesh.MARKER_SETS)}")
    rates = {s.fps for s in sentences}
    if len(rates) != 1:
        raise InputError(f"sentences have different frame rates: {sorted(rates)}")
    fps = rates.pop()
    # "custom": motion-capture markers, used as they are (their own count and order).
    n_points = {s.points.shape[1] for s in sentences}
    if len(n_points) != 1:
        raise InputError(f"sentences have different numbers of points: {sorted(n_points)}")
    sel = np.arange(n_points.pop()) if marker_set == "custom" else np.asarray(facemesh.MARKER_SETS[marker_set])
    flat = [np.ascontiguousarray(s.points[:, sel, :], np.float32).reshape(len(s.points), -1)
            for s in sentences]
    fit_frames = np.concatenate([f[s.valid] for f, s in zip(flat, sentences)])
    model = fit_pca(fit_frames, share=share)
    pcs_src = [model.project(f) for f in flat]
    pid, pst, pen, ph_off = [], [], [], [0]
    for s in sentences:
        tidy = tidy_phones(s.phones, (len(s.points) - 1) / fps)
        pid += [phones.PHONE_ID[p] for p, _, _ in tidy]
        pst += [a for _, a, _ in tidy]
        pen += [b for _, _, b in tidy]
        ph_off.append(len(pid))
    if marker_set == "mesh":
        tris = facemesh.triangles()
    else:
        tris = np.zeros((0, 3), np.int32)
    tex_img, tex_uv = (None, None) if texture is None else texture
    if tex_uv is not None:
        tex_uv = np.asarray(tex_uv, np.float32)[sel]
    meta = dict(meta or {})
    meta.update({"marker_set": marker_set, "total_variance": model.total_variance,
                 "variance_share": share, "builder": f"thinkhead-native {__version__}",
                 "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")})
    if report is not None:
        report.used = [s.id for s in sentences]
        report.pcs = int(model.basis.shape[0])
        report.variance_explained = [round(float(v), 6) for v in model.explained]
        meta["build_report"] = report.as_dict()
    db = MotionDatabase(
        mean=model.mean, basis=model.basis, variance=model.variance,
        triangles=np.asarray(tris, np.int32), point_ids=sel.astype(np.int32),
        pcs_src=np.concatenate(pcs_src), src_offsets=np.concatenate([[0], np.cumsum([len(f) for f in flat])]),
        source_rate=float(fps), phone_id=np.array(pid, np.uint8),
        phone_start=np.array(pst, np.float32), phone_end=np.array(pen, np.float32),
        phone_offsets=np.array(ph_off, np.int64), sentence_ids=[s.id for s in sentences],
        texture=tex_img, uv=tex_uv, meta=meta,
        pose=np.concatenate([s.pose for s in sentences]).astype(np.float32)
        if all(s.pose is not None for s in sentences) else None)
    db.validate()
    db.upsample()
    return db


@dataclass
class PreparedCorpus:
    """Every sentence of a corpus ready for assembly, and those left out with the reason."""

    sentences: dict            # id -> SentenceInput (all points of the marker source)
    left_out: dict             # id -> reason
    reference: capture.SpeakerReference | None = None   # None for marker CSV input
    motions: dict = field(default_factory=dict)  # id -> capture.SentenceMotion (video input)
    marker_source: str = "mesh"  # "mesh" (Face Mesh tracking) or "csv" (markers/<id>.csv)


def _uniform_rate(times: np.ndarray, path) -> float:
    dt = np.diff(times)
    if len(dt) < 2:
        raise InputError(f"{path}: too few marker frames")
    med = float(np.median(dt))
    if np.abs(dt - med).max() > 0.01 * med:
        raise InputError(f"{path}: marker frames are not uniformly spaced in time")
    return round(1.0 / med, 6)


def prepare_corpus(corpus_dir, ids=None, exclude=None, jobs: int = 2, progress: bool = True,
                   reference=None, executor=None) -> PreparedCorpus:
    """Track (or read markers), align and pair up every sentence; cached stages are not redone.

    `reference`: a (stable points, mm per px) pair or capture.SpeakerReference to put the
    faces in the same coordinates as an existing database (evaluation with --db).
    `executor` (a `cluster.Executor`): tracking and alignment run on its cluster, not in `jobs` processes.
    """
    corpus = Path(corpus_dir)
    ids = corpus_ids(corpus, ids, exclude)
    use_csv = (corpus / "markers").is_dir() and any(marker_path(corpus, i).is_file() for i in ids)
    left: dict[str, str] = {}
    motions: dict = {}
    points: dict[str, tuple] = {}
    media = {}
    if use_csv:
        for i in ids:
            f = marker_path(corpus, i)
            sound = [p for p in (audio_path(corpus, i), video_path(corpus, i)) if p.is_file()]
            if not f.is_file():
                left[i] = f"no marker file {f.name}"
                continue
            if not sound:
                left[i] = f"no sound for the markers (audio/{i}.wav or video/{i}.mp4)"
                continue
            media[i] = sound[0]
            times, pts = capture.load_marker_csv(f)
            points[i] = (_uniform_rate(times, f), pts, np.ones(len(pts), bool), None)
    else:
        if reference is not None and not isinstance(reference, capture.SpeakerReference):
            stable, mm = reference
            reference = capture.SpeakerReference(np.asarray(stable, np.float64), float(mm))
        tracked = capture.track_corpus(corpus, ids, jobs=jobs, progress=progress, reference=reference,
                                       executor=executor)
        reference = tracked.reference
        left.update(tracked.left_out)
        motions = tracked.motions
        for i, m in tracked.motions.items():
            if m.ok:
                points[i] = (m.fps, m.points, m.valid, capture.head_pose(m.rotation, m.translation, m.valid))
    todo = [i for i in ids if i in points]
    aligned = align_corpus(corpus, todo, jobs=jobs, progress=progress, media=media, executor=executor)
    for i, reason in aligned.failed.items():
        reason = reason.removeprefix(f"{i}: ")  # the report is keyed by id already
        left[i] = reason if "alignment failed" in reason else f"alignment failed: {reason}"
    sentences = {}
    for i in todo:
        if i not in aligned.phones:
            continue
        fps, pts, valid, pose = points[i]
        try:
            tidy_phones(aligned.phones[i], (len(pts) - 1) / fps)
        except InputError as exc:
            left[i] = f"alignment unusable: {exc}"
            continue
        sentences[i] = SentenceInput(i, fps, pts, valid, aligned.phones[i], pose)
    return PreparedCorpus(sentences, {i: left[i] for i in ids if i in left}, reference, motions,
                          "csv" if use_csv else "mesh")


def texture_from(prep: PreparedCorpus, corpus: Path, margin: float = 0.08):
    """The speaker's face texture: a frontal, mouth-closed frame, cropped to the face.

    Returns (image (H, W, 3) uint8, uv (468, 2) float32, v pointing down the image) or None.
    """
    for sid, m in prep.motions.items():
        if not m.ok:
            continue
        try:
            idx = capture.pick_texture_frame(m)
            img, uv = capture.texture_frame(video_path(corpus, sid), idx)
        except InputError:
            continue
        h, w = img.shape[:2]
        lo = np.clip(uv.min(0) - margin, 0, 1)
        hi = np.clip(uv.max(0) + margin, 0, 1)
        x0, y0 = int(lo[0] * w), int(lo[1] * h)
        x1, y1 = int(np.ceil(hi[0] * w)), int(np.ceil(hi[1] * h))
        crop = np.ascontiguousarray(img[y0:y1, x0:x1])
        uv_c = (uv * [w, h] - [x0, y0]) / [x1 - x0, y1 - y0]
        return crop, uv_c.astype(np.float32), {"sentence": sid, "frame": idx}
    return None


def build(corpus_dir, out, ids=None, exclude=None, marker_set: str = "mesh", share: float = 0.99,
          jobs: int = 2, progress: bool = True, executor=None) -> tuple[MotionDatabase, BuildReport]:
    corpus = Path(corpus_dir)
    report = BuildReport()
    t0 = time.perf_counter()
    prep = prepare_corpus(corpus, ids, exclude, jobs=jobs, progress=progress, executor=executor)
    report.seconds["prepare"] = round(time.perf_counter() - t0, 1)
    report.left_out = dict(prep.left_out)
    if prep.marker_source == "csv":
        if marker_set != "mesh":
            raise InputError("--markers applies to Face Mesh tracking; marker CSV files are used as they are")
        marker_set = "custom"
    t1 = time.perf_counter()
    tex = texture_from(prep, corpus) if marker_set == "mesh" else None
    meta = {"source": f"{corpus.resolve().name}: {len(prep.sentences)} sentences from {corpus.resolve()}",
            "attribution": GRID_ATTRIBUTION if "grid" in corpus.resolve().name.lower() else None,
            "texture_source": tex[2] if tex else None}
    if prep.reference is not None:
        meta["mm_per_px"] = float(prep.reference.mm_per_px)
    sents = [prep.sentences[i] for i in prep.sentences]
    if not sents:
        first = next(iter(prep.left_out.items()), None)
        why = f"; {first[0]}: {first[1]}" if first else ""
        raise InputError(" ".join(f"{corpus}: no usable sentences to build a database from "
                                  f"({len(prep.left_out)} left out{why})".split()))
    db = assemble(sents, marker_set, share, texture=(tex[0], tex[1]) if tex else None, meta=meta,
                  report=report)
    if prep.reference is not None:
        db.ref_stable = np.asarray(prep.reference.stable, np.float32)
    report.seconds["assemble"] = round(time.perf_counter() - t1, 1)
    report.seconds["total"] = round(time.perf_counter() - t0, 1)
    db.meta["build_report"] = report.as_dict()
    db.save(out)
    return db, report
