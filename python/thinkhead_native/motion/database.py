"""The phoneme-to-face-motion database: PCA face model, PC trajectories, timed phones, segments.

What one database holds (all sentences of one speaker, concatenated):

- the PCA face model: ``mean`` (D,) and ``basis`` (K, D) with D = 3 x points, in mm,
  face-local (x right, y up, z toward the viewer); ``variance`` (K,) of each PC;
  points = mean + pcs @ basis.
- the mesh: ``triangles`` (T, 3) over the points (empty for marker sets without a mesh),
  ``point_ids`` (P,) the MediaPipe landmark of each point, and optionally the speaker's
  ``texture`` (H, W, 3) uint8 with per-point ``uv`` (P, 2).
- the capture reference: ``ref_stable`` (the stable points' mean shape, mm) and
  ``meta["mm_per_px"]``, so that new recordings of the speaker land in the same coordinates.
- the motion: ``pcs_src`` (frames, K), each sentence's PC trajectory at the tracked rate
  (``source_rate``, 25 Hz for GRID), sentence s in rows ``src_offsets[s]:src_offsets[s+1]``.
  Loading upsamples it with the C++ second-order spline kernel to ``rate`` (300 Hz):
  ``pcs`` (frames300, K), sentence s in rows ``offsets[s]:offsets[s+1]``. The file keeps
  the tracked rate because the 300 Hz samples add no information and would make the
  shipped file twelve times larger.
- the timed phones: ``phone_id`` (Q,) canonical ids (phones.PHONES), ``phone_start`` and
  ``phone_end`` (Q,) seconds from the start of their sentence, sentence s owning phones
  ``phone_offsets[s]:phone_offsets[s+1]``; every sentence starts and ends with SIL.
- the segments, as the original defines them: every run of 1, 2 or 3 consecutive phones
  of one sentence is a monophone, diphone or triphone entry: ``seg_level`` (E,) 1..3,
  ``seg_first`` (E,) the global index of its first phone, and ``seg_vector`` (E, 3) its
  onset-duration vector (seconds, unused components 0):
  monophone (duration); diphone (onset of the 2nd phone, duration);
  triphone (onset of the 2nd phone, onset of the 3rd phone, duration), onsets measured from
  the segment's start.
- optionally the head pose the capture removed, one row per ``pcs_src`` frame: ``pose``
  (frames, 6) float32, [yaw, pitch, roll] radians (motion.life conventions) and the head
  centre's position in the camera's y-up axes, mm. A versioned section
  (``meta["sections"]["pose"]``, POSE_VERSION); files without it load with ``pose`` None.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .. import _core, phones
from ..cache import cache_file, cache_key
from ..errors import InputError
from ..files import atomic_output
from . import dbfile

DEFAULT_RATE = 300.0
#: Tracked and upsampled rates outside 1..MAX_RATE Hz, or upsampling by more than
#: MAX_UPSAMPLING times, are refused as damage.
MAX_RATE = 10000.0
MAX_UPSAMPLING = 100.0
#: Bound of the stored coordinates and PCs (mm; a face is about 200 mm across).
MAX_MM = 1e5
UPSAMPLED_VERSION = "1"  # of the spline kernel's output kept in the cache (upsample_cached)
DEFAULT_NAME = "grid-s1.thdb"
#: Version of the optional pose section (its channels and units, above).
POSE_VERSION = 1
POSE_CHANNELS = ("yaw", "pitch", "roll", "x", "y", "z")


def default_database_path() -> Path:
    return Path(str(resources.files("thinkhead_native").joinpath("data", DEFAULT_NAME)))


def segment_table(phone_id: np.ndarray, phone_start: np.ndarray, phone_end: np.ndarray, phone_offsets: np.ndarray):
    """All mono-, di- and triphone entries of the given sentences: (level, first, vector)."""
    levels, firsts, vectors = [], [], []
    for level in (1, 2, 3):
        for s in range(len(phone_offsets) - 1):
            a, b = int(phone_offsets[s]), int(phone_offsets[s + 1])
            n = b - a - level + 1
            if n <= 0:
                continue
            first = np.arange(a, a + n)
            t0 = phone_start[first]
            vec = np.zeros((n, 3), np.float32)
            for j in range(1, level):
                vec[:, j - 1] = phone_start[first + j] - t0
            vec[:, level - 1] = phone_end[first + level - 1] - t0
            levels.append(np.full(n, level, np.uint8))
            firsts.append(first.astype(np.int32))
            vectors.append(vec)
    if not levels:
        return np.zeros(0, np.uint8), np.zeros(0, np.int32), np.zeros((0, 3), np.float32)
    return np.concatenate(levels), np.concatenate(firsts), np.concatenate(vectors)


_REQUIRED = {
    "mean": "f4",
    "basis": "f4",
    "variance": "f4",
    "triangles": "i4",
    "point_ids": "i4",
    "pcs_src": "f4",
    "src_offsets": "i8",
    "phone_id": "u1",
    "phone_start": "f4",
    "phone_end": "f4",
    "phone_offsets": "i8",
    "seg_level": "u1",
    "seg_first": "i4",
    "seg_vector": "f4",
}
_OPTIONAL = {"texture": "u1", "uv": "f4", "ref_stable": "f4", "pose": "f4"}


@dataclass
class MotionDatabase:
    mean: np.ndarray
    basis: np.ndarray
    variance: np.ndarray
    triangles: np.ndarray
    point_ids: np.ndarray
    pcs_src: np.ndarray
    src_offsets: np.ndarray
    source_rate: float
    phone_id: np.ndarray
    phone_start: np.ndarray
    phone_end: np.ndarray
    phone_offsets: np.ndarray
    sentence_ids: list[str]
    seg_level: np.ndarray | None = None
    seg_first: np.ndarray | None = None
    seg_vector: np.ndarray | None = None
    texture: np.ndarray | None = None
    uv: np.ndarray | None = None
    # The speaker reference of the capture (stable points, mm): new recordings of the same
    # speaker are put into this database's coordinates with it (and meta["mm_per_px"]).
    ref_stable: np.ndarray | None = None
    meta: dict = field(default_factory=dict)
    # The recorded head pose, one row per pcs_src frame (module docstring), or None.
    pose: np.ndarray | None = None
    rate: float = DEFAULT_RATE
    path: Path | None = None
    # Filled by `upsample()` (called by load and by the builder).
    pcs: np.ndarray | None = None
    offsets: np.ndarray | None = None

    def __post_init__(self):
        if self.seg_level is None:
            self.seg_level, self.seg_first, self.seg_vector = segment_table(
                self.phone_id, self.phone_start, self.phone_end, self.phone_offsets
            )

    # -- derived sizes ---------------------------------------------------------------
    @property
    def n_pcs(self) -> int:
        return int(self.basis.shape[0])

    @property
    def n_points(self) -> int:
        return int(self.mean.shape[0] // 3)

    @property
    def n_sentences(self) -> int:
        return len(self.sentence_ids)

    @property
    def phones_present(self) -> set[str]:
        return {phones.PHONES[i] for i in np.unique(self.phone_id)}

    def segments(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(seg_level, seg_first, seg_vector): the segment table, which __post_init__ fills
        when it is not given."""
        assert self.seg_level is not None and self.seg_first is not None and self.seg_vector is not None
        return self.seg_level, self.seg_first, self.seg_vector

    def level_counts(self) -> dict[str, int]:
        names = {1: "monophones", 2: "diphones", 3: "triphones"}
        seg_level = self.segments()[0]
        return {names[k]: int((seg_level == k).sum()) for k in (1, 2, 3)}

    def phone_sentence(self) -> np.ndarray:
        """(Q,) sentence index of every phone."""
        return np.repeat(np.arange(self.n_sentences), np.diff(self.phone_offsets))

    def phone_frames(self) -> tuple[np.ndarray, np.ndarray]:
        """(Q,) first and one-past-last row in `pcs` (300 Hz) of every phone."""
        assert self.offsets is not None, "call upsample() first"
        base = self.offsets[:-1][self.phone_sentence()]
        last = self.offsets[1:][self.phone_sentence()]
        start = base + np.rint(self.phone_start * self.rate).astype(np.int64)
        end = base + np.rint(self.phone_end * self.rate).astype(np.int64)
        return np.minimum(start, last - 1), np.minimum(end, last)

    def rest_pcs(self) -> np.ndarray:
        """The rest face in PCs (K,): the mean of the middle thirds of the silences (cached)."""
        if getattr(self, "_rest_pcs", None) is None:
            start, end = self.phone_frames()
            assert self.pcs is not None, "call upsample() first"
            sil = self.phone_id == phones.PHONE_ID[phones.SIL]
            rows = [self.pcs[a + (b - a) // 3 : b - (b - a) // 3] for a, b in zip(start[sil], end[sil]) if b - a >= 3]
            rest = np.concatenate(rows).mean(0) if rows else np.zeros(self.n_pcs)
            self._rest_pcs = rest.astype(np.float32)
        return self._rest_pcs

    def rest_points(self) -> np.ndarray:
        """The rest face (P, 3) in mm: the points of `rest_pcs`, the mean pose of the silences."""
        return self.points(self.rest_pcs()[None])[0]

    def points(self, pcs: np.ndarray) -> np.ndarray:
        """Face points (frames, P, 3) from PC trajectories (frames, K): the inverse PCA."""
        pcs = np.asarray(pcs, np.float32)
        return (self.mean + pcs @ self.basis).reshape(pcs.shape[0], self.n_points, 3)

    def project(self, points: np.ndarray) -> np.ndarray:
        """PC trajectories (frames, K) of face points (frames, P, 3)."""
        flat = np.asarray(points, np.float32).reshape(len(points), -1)
        return (flat - self.mean) @ self.basis.T

    # -- 300 Hz motion -----------------------------------------------------------------
    def _set_offsets(self) -> np.ndarray:
        self._rest_pcs = None
        n_src = np.diff(self.src_offsets)
        ratio = self.rate / self.source_rate
        # resampled_length() of every sentence (the same rule as the kernel's).
        lens = np.floor((n_src - 1) * ratio + 1e-9).astype(np.int64) + 1
        self.offsets = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
        return self.offsets

    def upsample(self) -> None:
        """Upsample every sentence's PC trajectory to `rate` with the C++ spline kernel."""
        offsets = self._set_offsets()
        pcs = np.empty((int(offsets[-1]), self.n_pcs), np.float32)
        _core.spline_resample_batch(self.pcs_src, self.src_offsets, self.source_rate, self.rate, pcs, offsets)
        self.pcs = pcs

    def upsample_cached(self, source) -> None:
        """`upsample`, kept in the user cache under a key of the database file (path, size,
        mtime) and the kernel's version: a new process then maps the 300 Hz motion read-only
        (pages are read as the generator touches them) instead of computing all of it into new
        memory, most of a fresh load's time. A missing or damaged entry is made again."""
        entry = cache_file("motion300", source, cache_key(source, UPSAMPLED_VERSION, self.rate), ".npy")
        try:
            pcs = np.load(entry, mmap_mode="r", allow_pickle=False)
        except (OSError, ValueError, EOFError):
            pcs = None
        offsets = self._set_offsets()
        if pcs is not None and pcs.dtype == np.float32 and pcs.shape == (int(offsets[-1]), self.n_pcs):
            self.pcs = pcs.view(np.ndarray)  # a plain array over the mapped file
            return
        self.upsample()
        with contextlib.suppress(OSError):  # an unwritable cache costs only the time
            with atomic_output(entry, suffix=".npy") as tmp:
                np.save(tmp, np.asarray(self.pcs), allow_pickle=False)

    # -- file I/O ------------------------------------------------------------------------
    def save(self, path) -> None:
        arrays = {k: getattr(self, k) for k in _REQUIRED}
        for k in _OPTIONAL:
            if getattr(self, k) is not None:
                arrays[k] = getattr(self, k)
        arrays = {k: np.asarray(v).astype(_REQUIRED.get(k) or _OPTIONAL[k], copy=False) for k, v in arrays.items()}
        meta = dict(self.meta)
        meta.update(
            {
                "source_rate": float(self.source_rate),
                "rate": float(self.rate),
                "sentence_ids": list(self.sentence_ids),
                "phone_set": list(phones.PHONES),
            }
        )
        sections = dict(meta.get("sections") or {})
        sections.pop("pose", None)
        if self.pose is not None:
            sections["pose"] = {"version": POSE_VERSION, "channels": list(POSE_CHANNELS)}
        if sections:
            meta["sections"] = sections
        else:
            meta.pop("sections", None)
        dbfile.write_container(path, arrays, meta)

    @classmethod
    def load(cls, path=None) -> MotionDatabase:
        """Load and check a database file (the shipped default when `path` is None)."""
        path = Path(path) if path is not None else default_database_path()
        if not path.exists() and path == default_database_path():
            raise InputError(
                f"the default database {path} is not built yet: run "
                f"`python -m thinkhead_native.build_db CORPUS -o {path}`"
            )
        arrays, meta = dbfile.read_container(path)
        missing = [k for k in _REQUIRED if k not in arrays]
        if missing:
            raise InputError(f"{path}: not a motion database (missing {', '.join(missing)})")
        for k, a in arrays.items():
            want = _REQUIRED.get(k) or _OPTIONAL.get(k)
            if want is not None and a.dtype != np.dtype(want):
                raise InputError(f"{path}: inconsistent database (array {k} is {a.dtype}, expected {np.dtype(want)})")
        try:
            if list(meta["phone_set"]) != list(phones.PHONES):
                raise ValueError("its phone set differs from this version's")
            pose = arrays.get("pose")
            if pose is not None:
                section = (meta.get("sections") or {}).get("pose") or {}
                if section.get("version") != POSE_VERSION:
                    raise ValueError(
                        f"pose section version {section.get('version')!r}; this version reads {POSE_VERSION}"
                    )
            db = cls(
                **{k: arrays[k] for k in _REQUIRED},
                texture=arrays.get("texture"),
                uv=arrays.get("uv"),
                ref_stable=arrays.get("ref_stable"),
                pose=pose,
                source_rate=float(meta["source_rate"]),
                rate=float(meta["rate"]),
                sentence_ids=list(meta["sentence_ids"]),
                meta=meta,
                path=path,
            )
            db.validate()
        except (ValueError, KeyError, TypeError, IndexError, OverflowError) as exc:
            raise InputError(f"{path}: inconsistent database ({exc})") from None
        db.upsample_cached(path)
        return db

    def validate(self) -> None:
        """Check that the arrays agree with each other; raises ValueError saying what does not."""
        K, D = self.basis.shape
        S = len(self.sentence_ids)
        seg_level, seg_first, seg_vector = self.segments()
        checks = [
            (self.mean.shape == (D,) and D % 3 == 0, "mean/basis sizes"),
            (self.variance.shape == (K,), "variance size"),
            (self.point_ids.shape == (D // 3,), "point_ids size"),
            (  # indices into the tracker's points, each once
                self.point_ids.size == 0
                or (0 <= self.point_ids.min() and len(np.unique(self.point_ids)) == self.point_ids.size),
                "point ids",
            ),
            (self.triangles.ndim == 2 and self.triangles.shape[1] == 3, "triangles shape"),
            (
                self.triangles.size == 0 or (0 <= self.triangles.min() and self.triangles.max() < D // 3),
                "triangle indices",
            ),
            (self.pcs_src.ndim == 2 and self.pcs_src.shape[1] == K, "pcs_src shape"),
            (
                self.src_offsets.shape == (S + 1,)
                and self.src_offsets[0] == 0
                and self.src_offsets[-1] == len(self.pcs_src)
                and (np.diff(self.src_offsets) >= 3).all(),
                "src_offsets",
            ),
            (
                self.phone_offsets.shape == (S + 1,)
                and self.phone_offsets[0] == 0
                and self.phone_offsets[-1] == len(self.phone_id)
                and (np.diff(self.phone_offsets) >= 1).all(),
                "phone_offsets",
            ),
            (self.phone_id.size == 0 or int(self.phone_id.max()) < len(phones.PHONES), "phone ids"),
            (self.phone_start.shape == self.phone_end.shape == self.phone_id.shape, "phone times"),
            (
                self.phone_start.shape != self.phone_end.shape or bool((self.phone_end > self.phone_start).all()),
                "phone durations",
            ),
            (seg_level.shape == seg_first.shape == (len(seg_vector),), "segment table"),
            (seg_first.size == 0 or (0 <= seg_first.min() and seg_first.max() < len(self.phone_id)), "segment phones"),
            (bool(np.isin(seg_level, (1, 2, 3)).all()), "segment levels"),
            (
                1 <= self.source_rate <= MAX_RATE
                and 1 <= self.rate <= MAX_RATE
                and self.rate <= MAX_UPSAMPLING * self.source_rate,
                "rates",
            ),
        ]
        for arr in (self.mean, self.basis, self.variance, self.pcs_src, self.phone_start, self.phone_end, seg_vector):
            checks.append((bool(np.isfinite(arr).all()), "non-finite values"))
        if (self.texture is None) != (self.uv is None):
            checks.append((False, "texture without uv or uv without texture"))
        if self.uv is not None:
            checks.append((self.uv.shape == (D // 3, 2), "uv size"))
        if self.pose is not None:
            checks.append((self.pose.shape == (len(self.pcs_src), len(POSE_CHANNELS)), "pose size"))
            checks.append((bool(np.isfinite(self.pose).all()), "non-finite pose"))
        for extra in (self.uv, self.ref_stable):
            if extra is not None:
                checks.append((bool(np.isfinite(extra).all()), "non-finite values"))
        if self.texture is not None:
            checks.append((self.texture.ndim == 3 and self.texture.shape[2] in (3, 4), "texture shape"))
        for ok, what in checks:
            if not ok:
                raise ValueError(what)
        # Every segment's phones lie inside one sentence (the checks above make this safe to index).
        last = seg_first.astype(np.int64) + seg_level.astype(np.int64) - 1
        if last.size and last.max() >= len(self.phone_id):
            raise ValueError("segment phones")
        sent = self.phone_sentence()
        if not (sent[seg_first] == sent[last]).all():
            raise ValueError("segments cross sentences")
        self._check_speakable()

    def _check_speakable(self) -> None:
        """What a file that agrees in its sizes may still get wrong so that it loads but cannot
        speak (or speaks garbage): the PCA, the phone table against the motion, the segments."""
        K = self.n_pcs
        if K == 0:
            raise ValueError("no principal components")
        gram = self.basis.astype(np.float64) @ self.basis.T.astype(np.float64)
        if np.abs(gram - np.eye(K)).max() > 1e-3:
            raise ValueError("the PCA basis is not orthonormal")
        if (self.variance < 0).any():
            raise ValueError("negative PCA variance")
        if len(self.phone_id) and self.phone_start.min() < 0:
            raise ValueError("phone times before the start of their sentence")
        sent = self.phone_sentence()
        same = sent[1:] == sent[:-1]
        if (np.diff(self.phone_start)[same] < 0).any():
            raise ValueError("phone times out of order within a sentence")
        # Each sentence's phones lie within its tracked frames (half a frame of rounding).
        seconds = (np.diff(self.src_offsets) - 1) / self.source_rate
        late = self.phone_end > seconds[sent] + 0.5 / self.source_rate
        if late.any():
            i = int(np.argmax(late))
            raise ValueError(
                f"phone {i} of sentence {self.sentence_ids[sent[i]]!r} ends at {self.phone_end[i]:.2f} s, "
                f"after the sentence's motion ({seconds[sent[i]]:.2f} s)"
            )
        # Finite is not enough: values of 1e38 overflow in the inverse PCA (NaN faces).
        for name, arr, bound in (
            ("mean", self.mean, MAX_MM),
            ("pcs_src", self.pcs_src, MAX_MM),
            ("variance", self.variance, MAX_MM**2),
            ("ref_stable", self.ref_stable, MAX_MM),
            ("pose", self.pose, MAX_MM),
            ("uv", self.uv, 10.0),
        ):
            if arr is not None and arr.size and float(np.abs(arr).max()) > bound:
                raise ValueError(f"{name} values beyond {bound:g}")
        seg_level, seg_first, seg_vector = self.segments()
        if len(seg_level) == 0:
            raise ValueError("no segments: no phone can be spoken")
        # The segments' duration vectors are the phone table's (segment_table): recomputed here.
        first, level = seg_first.astype(np.int64), seg_level.astype(np.int64)
        start = self.phone_start[first]
        want = np.zeros((len(first), 3), np.float64)
        for j in (1, 2):
            rows = level > j
            want[rows, j - 1] = self.phone_start[first[rows] + j] - start[rows]
        want[np.arange(len(first)), level - 1] = self.phone_end[first + level - 1] - start
        if seg_vector.shape != want.shape or np.abs(seg_vector - want).max() > 1e-3:
            raise ValueError("segment durations differ from the phone table")
        # Any text can be spoken when silence and at least one speech phone have a monophone
        # (every speech phone falls back to any other, silence only to its own class).
        present = {phones.PHONES[i] for i in np.unique(self.phone_id[first[level == 1]])}
        for who, phone in (("silence", phones.SIL), ("any speech phone", "AA")):
            try:
                phones.substitute(phone, present)
            except InputError:
                raise ValueError(f"no monophone segment of {who}: it cannot be spoken") from None

    def pose_summary(self) -> dict | None:
        """The pose section at a glance (None without one): channels, frames and the spread of
        each channel about its sentence's median (degrees for the angles, mm for the position)."""
        return _pose_summary(self)

    def summary(self) -> dict:
        var = np.asarray(self.variance, np.float64)
        total = float(self.meta.get("total_variance", var.sum()))
        dur = float(sum(self.phone_end[self.phone_offsets[s + 1] - 1] for s in range(self.n_sentences)))
        return {
            "path": str(self.path) if self.path else None,
            "sentences": self.n_sentences,
            "duration_s": round(dur, 2),
            "points": self.n_points,
            "marker_set": self.meta.get("marker_set"),
            "triangles": int(len(self.triangles)),
            "pcs": self.n_pcs,
            "variance_explained": [round(float(v / total), 5) for v in var],
            "variance_explained_total": round(float(var.sum() / total), 5),
            "source_rate_hz": self.source_rate,
            "rate_hz": self.rate,
            "entries": self.level_counts(),
            "distinct": {
                "monophones": int(len(np.unique(self.phone_id))),
                "diphones": _distinct(self, 2),
                "triphones": _distinct(self, 3),
            },
            "phones_covered": sorted(self.phones_present),
            "phones_missing": sorted(set(phones.PHONES) - self.phones_present),
            "texture": None if self.texture is None else list(self.texture.shape),
            "pose": self.pose_summary(),
            "source": self.meta.get("source"),
            "attribution": self.meta.get("attribution"),
        }


def _pose_summary(db: MotionDatabase) -> dict | None:
    if db.pose is None:
        return None
    sd = []
    for s in range(db.n_sentences):
        p = np.asarray(db.pose[db.src_offsets[s] : db.src_offsets[s + 1]], np.float64)
        sd.append(p - np.median(p, axis=0))
    dev = np.concatenate(sd)
    spread = np.std(dev, axis=0)
    return {
        "version": POSE_VERSION,
        "channels": list(POSE_CHANNELS),
        "frames": int(len(db.pose)),
        "sd_within_sentence": [round(float(np.degrees(v)), 3) for v in spread[:3]]
        + [round(float(v), 3) for v in spread[3:]],
    }


def _distinct(db: MotionDatabase, level: int) -> int:
    seg_level, seg_first, _ = db.segments()
    sel = seg_first[seg_level == level]
    keys = np.zeros(len(sel), np.int64)
    for j in range(level):
        keys = keys * 64 + db.phone_id[sel + j]
    return int(len(np.unique(keys)))


def format_summary(s: dict, load_ms: float | None = None) -> str:
    """A `MotionDatabase.summary` as the lines `db_info` and `build_db` print."""
    lines = [
        f"database     {s['path']}",
        f"source       {s['source'] or '-'}",
        f"sentences    {s['sentences']}  ({s['duration_s'] / 60:.1f} min of speech and pauses)",
        f"points       {s['points']} ({s['marker_set']}), {s['triangles']} triangles"
        + (f", texture {s['texture'][1]}x{s['texture'][0]}" if s["texture"] else ""),
        f"rates        tracked {s['source_rate_hz']:g} Hz, upsampled to {s['rate_hz']:g} Hz",
        f"PCs          {s['pcs']} kept, {100 * s['variance_explained_total']:.2f}% of the variance",
        "             "
        + " ".join(f"PC{i + 1} {100 * v:.1f}%" for i, v in enumerate(s["variance_explained"][:8]))
        + (" ..." if s["pcs"] > 8 else ""),
        "entries      " + ", ".join(f"{v} {k}" for k, v in s["entries"].items()),
        "distinct     " + ", ".join(f"{v} {k}" for k, v in s["distinct"].items()),
        f"phones       {len(s['phones_covered'])} covered: {' '.join(s['phones_covered'])}",
        f"missing      {' '.join(s['phones_missing']) or 'none'} (served by their viseme class)",
    ]
    if s.get("pose"):
        p = s["pose"]
        sd = p["sd_within_sentence"]
        lines.append(
            f"head pose    section v{p['version']}, {p['frames']} frames; sd within a sentence: yaw {sd[0]:.2f}, "
            f"pitch {sd[1]:.2f}, roll {sd[2]:.2f} deg; x {sd[3]:.2f}, y {sd[4]:.2f}, z {sd[5]:.2f} mm"
        )
    elif "pose" in s:
        lines.append("head pose    none (a database built before the pose section, or from markers)")
    if load_ms is not None:
        lines.append(f"load time    {load_ms:.1f} ms")
    if s.get("attribution"):
        lines.append(f"attribution  {s['attribution']}")
    return "\n".join(lines)


def timed_load(path=None) -> tuple[MotionDatabase, float]:
    """`MotionDatabase.load` and the seconds it took."""
    t0 = time.perf_counter()
    db = MotionDatabase.load(path)
    return db, time.perf_counter() - t0
