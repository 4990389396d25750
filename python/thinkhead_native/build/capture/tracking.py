"""Face capture for the database builder: video -> 468 face points a frame, head motion removed, in mm.

Pipeline of one sentence
------------------------
1. `track_video`: every frame of the video, decoded with OpenCV, goes through MediaPipe Face Mesh
   (legacy ``mp.solutions.face_mesh.FaceMesh``, tracking mode, 468 points, no iris refinement).
   Landmarks are converted to pixels: ``(x*W, y*H, z*W)`` (image axes: x right, y down, z away from
   the camera, the MediaPipe convention; x and z are multiplied by the file's sample aspect ratio
   when it declares non-square pixels: GRID's declare 1:1). A frame without a face is flagged and holds NaN.
   The raw tracking is cached (see *Cache*): a rebuild never tracks again.
2. `speaker_reference`: ONE reference for a speaker (a whole corpus): the mean shape of the
   `facemesh.STABLE` points (forehead, nose bridge, eye corners, temples: points speech does not
   move) over the good sentences given (up to 200), by generalised Procrustes, scaled so that its
   outer eye corners (`facemesh.EYE_OUTER_RIGHT/LEFT`, exocanthion to exocanthion) are
   `facemesh.BIOCULAR_WIDTH_MM` (90 mm, a typical adult value) apart. The mean over many
   sentences is used rather than one sentence's frame because it is sharper (tracking noise
   averages out) and does not depend on which sentence comes first.
   Scale: each sentence gets ONE factor (mm per pixel, `sentence_scale`): the similarity-Procrustes
   scale that best fits the sentence's median stable shape onto the reference, i.e. the
   sentence's mean face is the reference's size and its biocular width about 90 mm. One factor
   per speaker is not enough: in GRID s1, 27 sentences were filmed closer (biocular width
   75 px instead of 66 px), and a single factor leaves them 13% too big (6-7 mm rms misfit of
   the stable points instead of 1 mm). Within a sentence the scale is fixed.
3. `motion_from_tracking`: per frame a rigid fit (Kabsch: rotation + translation, no scale) of the
   frame's scaled STABLE points onto the reference; the fitted transform is applied to all 468
   points, which removes head motion.

Face-local coordinates (the output)
-----------------------------------
Millimetres (approximate, through the biocular scale above), right-handed:
x to the speaker's LEFT as seen by the viewer, i.e. image right (along the line from the speaker's
right outer eye corner to the left one), y UP (the camera's up direction made orthogonal to x),
z = x cross y, TOWARD the viewer. Origin: the centroid of the reference's STABLE points (about
the nose bridge, between the eyes). So a frontal face looks at +z, as in OpenGL.

Missing and damaged frames
--------------------------
A frame is a *gap* when Face Mesh found no face or the frame is judged garbage: its stable-point
fit residual is far above the sentence's usual value (median + max(6 robust std, 1.5 mm); in GRID
s1 these are the first frames after grey ones, while the face fades in) or its mouth points jump
away from both neighbours by more than 5 mm on average (more than any real speech movement at
25 fps in GRID s1: bilabial closures reach 3-4 mm). Interior gaps of at most `MAX_INTERIOR_GAP`
(6) frames are linearly interpolated between the tracked frames on either side; a longer one
leaves the sentence out. A leading (trailing) gap is filled by holding the first (last) tracked
frame when it ends before the first word starts (begins after the last word ends), by the GRID
``.align`` word times when given (without them: when it is at most 6 frames); otherwise the
sentence is *left out* with a reason string (`SentenceMotion.left_out_reason`). A sentence whose
median stable-point residual is above 2 mm is left out too: smeared video (GRID s1's pbio7a) still
yields a "face", but a wrong one (its residual is 3.1 mm; every other sentence's is below 1.6 mm).

Cache
-----
Directory ``$THINKHEAD_CACHE`` (default ``~/.cache/thinkhead-native``), subdirectory ``capture/``:
one ``<stem>-<key>.npz`` per video, key = sha1 of (absolute path, size, mtime_ns,
`CAPTURE_VERSION`, mediapipe version). It holds the raw tracking (``points`` float32 (F,468,3)
pixels, NaN where no face; ``found`` bool (F,); ``fps``, ``width``, ``height``). Written atomically.

Motion-capture markers enter with `load_marker_csv`.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp_
import os
import sys
import tempfile
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from ... import facemesh
from ...cache import cache_file, cache_key
from ...cli import Progress
from ...files import atomic_output
from ...errors import InputError, ToolError
from ..corpus import align_path, corpus_ids, video_path, word_span

CAPTURE_VERSION = 1

#: Interior gaps up to this many frames are linearly interpolated.
MAX_INTERIOR_GAP = 6
#: Garbage detection (values from GRID s1, see the module docstring): a frame is garbage when
#: its stable-point rms residual exceeds the sentence's median by more than max(K * robust std,
#: RESIDUAL_JUMP_MM), or its mouth points jump away from both neighbours by more than
#: max(median + K * robust std, MOUTH_SPIKE_MM) on average; a sentence whose median residual
#: exceeds RESIDUAL_SENTENCE_MM is left out (a damaged video: smeared frames still give a "face").
OUTLIER_K = 6.0
RESIDUAL_JUMP_MM = 1.5
MOUTH_SPIKE_MM = 5.0
RESIDUAL_SENTENCE_MM = 2.0


# ----------------------------------------------------------------------------------------------
# cache


def mediapipe_version() -> str:
    """The installed mediapipe's version ("none" without it): part of the tracking cache key."""
    try:
        return version("mediapipe")
    except PackageNotFoundError:  # pragma: no cover - not installed
        return "none"


def tracking_cache_path(path) -> Path:
    """The cache entry of one video's raw tracking."""
    key = cache_key(path, "capture", CAPTURE_VERSION, mediapipe_version())
    return cache_file("capture", path, key, ".npz")


# ----------------------------------------------------------------------------------------------
# tracking


@dataclass
class Tracking:
    """Raw Face Mesh tracking of one video, in image pixels (x right, y down, z away, z*W)."""

    path: str
    fps: float
    width: int
    height: int
    found: np.ndarray  # (F,) bool: a face was found
    points: np.ndarray  # (F, 468, 3) float32 pixels, NaN where not found

    @property
    def n_frames(self) -> int:
        return int(self.found.shape[0])


def _open_video(path):
    try:
        import cv2
    except ImportError:  # pragma: no cover
        raise ToolError("opencv (cv2) is not installed: pip install 'thinkhead-native[build]'") from None
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such video file")
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise InputError(f"{path}: cannot decode the video (not a video file?)")
    return cv2, cap


@contextlib.contextmanager
def _native_stderr_quiet():
    """Send what native code writes to file descriptor 2 (mediapipe's TFLite and absl log lines:
    "INFO: Created TensorFlow Lite XNNPACK delegate", "W0000 ...") to a scratch file, so that a
    command's error stays the one line on stderr."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with tempfile.TemporaryFile() as log:
            os.dup2(log.fileno(), 2)
            try:
                yield
            finally:
                sys.stderr.flush()
                os.dup2(saved, 2)
    finally:
        os.close(saved)


@contextlib.contextmanager
def _face_mesh(static: bool):
    try:
        import mediapipe as mp
    except ImportError:  # pragma: no cover
        raise ToolError("mediapipe is not installed: pip install 'thinkhead-native[build]'") from None
    with _native_stderr_quiet(), mp.solutions.face_mesh.FaceMesh(
            static_image_mode=static, max_num_faces=1, refine_landmarks=False,
            min_detection_confidence=0.5, min_tracking_confidence=0.5) as fm:
        yield fm


def _track_uncached(path) -> Tracking:
    cv2, cap = _open_video(path)
    fps = float(cap.get(cv2.CAP_PROP_FPS)) or 25.0
    # non-square pixels (a sample aspect ratio in the file): x (and z, which is in x's units)
    # are stretched by it so that the points have true proportions
    num, den = cap.get(cv2.CAP_PROP_SAR_NUM), cap.get(cv2.CAP_PROP_SAR_DEN)
    sar = num / den if num > 0 and den > 0 else 1.0
    pts, found = [], []
    w = h = 0
    with _face_mesh(static=False) as fm:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            h, w = frame.shape[:2]
            res = fm.process(cv2.cvtColor(frame, cv2.COLOR_BGR2RGB))
            if res.multi_face_landmarks:
                lm = res.multi_face_landmarks[0].landmark
                a = np.array([(q.x * w * sar, q.y * h, q.z * w * sar) for q in lm], dtype=np.float32)
                pts.append(a[: facemesh.N_POINTS])
                found.append(True)
            else:
                pts.append(np.full((facemesh.N_POINTS, 3), np.nan, np.float32))
                found.append(False)
    cap.release()
    if not pts:
        raise InputError(f"{path}: the video has no frames that can be decoded")
    return Tracking(str(path), fps, int(w), int(h), np.array(found, bool), np.stack(pts))


def track_video(path, use_cache: bool = True) -> Tracking:
    """Track every frame of `path` with MediaPipe Face Mesh (cached; see the module docstring)."""
    if not Path(path).is_file():
        raise InputError(f"{path}: no such video file")
    cpath = tracking_cache_path(path)
    if use_cache and cpath.is_file():
        try:
            with np.load(cpath) as z:
                return Tracking(str(path), float(z["fps"]), int(z["width"]), int(z["height"]),
                                z["found"].astype(bool), z["points"].astype(np.float32))
        except Exception:  # damaged cache entry: track again and overwrite it
            pass
    tr = _track_uncached(path)
    if use_cache:
        with atomic_output(cpath) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, fps=tr.fps, width=tr.width, height=tr.height, found=tr.found,
                         points=tr.points)
    return tr


# ----------------------------------------------------------------------------------------------
# rigid fit


def kabsch(src: np.ndarray, dst: np.ndarray):
    """Rotation R and translation t minimising sum |R @ src_i + t - dst_i|^2 (no scale).

    src, dst: (N, 3). Returns (R (3,3), t (3,)). A reflection is never returned.
    """
    src = np.asarray(src, np.float64)
    dst = np.asarray(dst, np.float64)
    cs, cd = src.mean(0), dst.mean(0)
    hmat = (src - cs).T @ (dst - cd)
    u, _, vt = np.linalg.svd(hmat)
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rot, cd - rot @ cs


def _to_y_up(pix: np.ndarray) -> np.ndarray:
    """Image pixels (x right, y down, z away) -> (x right, y up, z toward the viewer): a proper rotation."""
    out = np.array(pix, np.float64, copy=True)
    out[..., 1] *= -1.0
    out[..., 2] *= -1.0
    return out


@dataclass
class SpeakerReference:
    """One speaker's reference: STABLE points' mean shape (mm, face-local) and the mm-per-pixel scale."""

    stable: np.ndarray  # (len(STABLE), 3) float64, mm, face-local, centroid at the origin
    mm_per_px: float
    n_sentences: int = 0

    def save(self, path) -> None:
        with atomic_output(path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, stable=self.stable, mm_per_px=self.mm_per_px, n_sentences=self.n_sentences)

    @classmethod
    def load(cls, path) -> "SpeakerReference":
        with np.load(path) as z:
            return cls(z["stable"].astype(np.float64), float(z["mm_per_px"]), int(z["n_sentences"]))


_STABLE = np.array(facemesh.STABLE)
_S_EYE_R = facemesh.STABLE.index(facemesh.EYE_OUTER_RIGHT)
_S_EYE_L = facemesh.STABLE.index(facemesh.EYE_OUTER_LEFT)


def _orient(shape: np.ndarray) -> np.ndarray:
    """Put a stable-point shape into face-local axes: origin at its centroid, x along the eye corners."""
    s = shape - shape.mean(0)
    x = s[_S_EYE_L] - s[_S_EYE_R]
    x /= np.linalg.norm(x)
    y = np.array([0.0, 1.0, 0.0]) - x[1] * x
    y /= np.linalg.norm(y)
    z = np.cross(x, y)
    return s @ np.stack([x, y, z], axis=1)


def _procrustes_mean(shapes: np.ndarray, iterations: int = 5) -> np.ndarray:
    """Generalised Procrustes mean (rotation + translation) of (K, S, 3) shapes."""
    mean = _orient(shapes[0])
    for _ in range(iterations):
        fitted = []
        for sh in shapes:
            rot, t = kabsch(sh, mean)
            fitted.append(sh @ rot.T + t)
        mean = _orient(np.mean(fitted, axis=0))
    return mean


def _sentence_stable_shape(tr: Tracking) -> np.ndarray:
    """A sentence's stable-point shape (y-up pixels): per-frame rigid alignment, then the
    per-point median over the frames with a face (robust to a few bad frames)."""
    sp = _to_y_up(tr.points[tr.found][:, _STABLE])
    base = _orient(np.median(sp, axis=0))
    al = []
    for fr in sp:
        rot, t = kabsch(fr, base)
        al.append(fr @ rot.T + t)
    return np.median(np.array(al), axis=0)


def similarity_scale(src: np.ndarray, dst: np.ndarray) -> float:
    """The scale s of the best similarity fit s*R@src+t ~ dst (least squares)."""
    rot, _ = kabsch(src, dst)
    a = (np.asarray(src, np.float64) - np.mean(src, 0)) @ rot.T
    b = np.asarray(dst, np.float64) - np.mean(dst, 0)
    return float(np.sum(a * b) / np.sum(a * a))


def _biocular(shape: np.ndarray) -> float:
    return float(np.linalg.norm(shape[_S_EYE_L] - shape[_S_EYE_R]))


def speaker_reference(trackings, max_sentences: int = 200, min_found: float = 0.9) -> SpeakerReference:
    """ONE reference shape for a speaker from its sentences' trackings (see module docstring).

    Each sentence (up to `max_sentences` with a face in at least `min_found` of their frames)
    gives its median stable shape, scaled to the biocular width; the reference is their
    Procrustes mean, scaled so its outer eye corners are BIOCULAR_WIDTH_MM apart.
    `mm_per_px` is the median of the sentences' own scales (for information: each sentence is
    scaled on its own, `sentence_scale`).
    """
    shapes, scales = [], []
    for tr in trackings:
        if tr is None or tr.found.sum() < 2 or tr.found.mean() < min_found:
            continue
        sh = _sentence_stable_shape(tr)
        k = facemesh.BIOCULAR_WIDTH_MM / _biocular(sh)
        shapes.append(sh * k)
        scales.append(k)
        if len(shapes) >= max_sentences:
            break
    if not shapes:
        raise InputError(f"no sentence has a face tracked in at least {min_found:.0%} of its "
                         "frames: cannot build the speaker reference")
    mean = _procrustes_mean(np.array(shapes))
    mean *= facemesh.BIOCULAR_WIDTH_MM / _biocular(mean)
    return SpeakerReference(mean, float(np.median(scales)), len(shapes))


def sentence_scale(tr: Tracking, reference: SpeakerReference) -> float:
    """Millimetres per pixel for one sentence: the scale that best fits its median stable shape
    onto the reference (similarity Procrustes over all STABLE points)."""
    return similarity_scale(_sentence_stable_shape(tr), reference.stable)


# ----------------------------------------------------------------------------------------------
# sentence motion


@dataclass
class SentenceMotion:
    """Face motion of one sentence, ready for the database builder.

    points: (F, 468, 3) float32, mm, face-local (x right, y up, z toward the viewer, origin at the
    reference's stable-point centroid), gaps filled; valid: (F,) bool, True where the frame was
    tracked and accepted (False = interpolated or held); n_interpolated = number of filled frames;
    left_out_reason: None when usable, else one line why the builder must skip it (its points may
    then hold NaN). Frame i is at time i / fps (GRID: 25 fps; a few videos have 74 frames, so
    use n_frames, not the audio length).
    """

    id: str
    fps: float
    points: np.ndarray
    valid: np.ndarray
    n_interpolated: int
    left_out_reason: str | None = None
    residual_mm: np.ndarray = field(default=None, repr=False)  # (F,) rms stable-point fit residual
    rotation: np.ndarray = field(default=None, repr=False)  # (F,3,3) head rotation removed
    translation: np.ndarray = field(default=None, repr=False)  # (F,3) mm
    video: str | None = None
    mm_per_px: float = float("nan")  # the sentence's scale (see `sentence_scale`)

    @property
    def n_frames(self) -> int:
        return int(self.valid.shape[0])

    @property
    def times(self) -> np.ndarray:
        """Frame times in seconds (frame i at i / fps)."""
        return np.arange(self.n_frames) / self.fps

    @property
    def ok(self) -> bool:
        return self.left_out_reason is None


def rigid_remove(points_mm: np.ndarray, reference_stable: np.ndarray, present=None):
    """Remove head motion: fit each frame's STABLE points onto `reference_stable` (Kabsch).

    points_mm: (F, 468, 3) in y-up axes, already scaled to mm. Returns (local (F,468,3) float64,
    R (F,3,3), t (F,3), residual (F,) rms mm); frames not `present` are NaN.
    """
    f = points_mm.shape[0]
    present = np.ones(f, bool) if present is None else np.asarray(present, bool)
    out = np.full(points_mm.shape, np.nan)
    rots = np.full((f, 3, 3), np.nan)
    trans = np.full((f, 3), np.nan)
    res = np.full(f, np.nan)
    for i in np.flatnonzero(present):
        rot, t = kabsch(points_mm[i, _STABLE], reference_stable)
        out[i] = points_mm[i] @ rot.T + t
        rots[i], trans[i] = rot, t
        res[i] = np.sqrt(np.mean(np.sum((out[i, _STABLE] - reference_stable) ** 2, axis=1)))
    return out, rots, trans, res


def _robust_outliers(x: np.ndarray, floor: float, k: float = OUTLIER_K, relative: bool = False):
    """x > max(median + k*robust std, floor); with `relative`, x > median + max(k*std, floor)."""
    ok = np.isfinite(x)
    if ok.sum() < 5:
        return np.zeros(x.shape, bool)
    med = np.median(x[ok])
    sigma = 1.4826 * np.median(np.abs(x[ok] - med))
    thr = med + max(k * sigma, floor) if relative else max(med + k * sigma, floor)
    return ok & (x > thr)


def garbage_frames(local: np.ndarray, residual: np.ndarray) -> np.ndarray:
    """Frames judged smeared/garbage: fit residual outliers and mouth spikes (see module docstring)."""
    bad = _robust_outliers(residual, RESIDUAL_JUMP_MM, relative=True)
    lips = local[:, list(facemesh.LIPS)]
    f = local.shape[0]
    # spike: the mouth jumps away from BOTH neighbours (an isolated wrong frame)
    jump = np.full(f, np.nan)
    for i in range(1, f - 1):
        a, b, c = lips[i - 1], lips[i], lips[i + 1]
        if np.isfinite(a).all() and np.isfinite(b).all() and np.isfinite(c).all():
            mid = 0.5 * (a + c)
            jump[i] = float(np.mean(np.linalg.norm(b - mid, axis=1)))
    spike = _robust_outliers(jump, MOUTH_SPIKE_MM)
    # a spike also makes its neighbours look half as bad: keep only the local maxima
    j = np.nan_to_num(jump, nan=0.0)
    left = np.concatenate([[0.0], j[:-1]])
    right = np.concatenate([j[1:], [0.0]])
    return bad | (spike & (j >= left) & (j >= right))


def _runs(mask: np.ndarray):
    """(start, stop) of the runs of True in a bool array."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def fill_gaps(points: np.ndarray, valid: np.ndarray, fps: float, speech=None,
              max_gap: int = MAX_INTERIOR_GAP):
    """Fill the frames where `valid` is False; returns (filled points, n_filled, reason or None).

    Interior gaps <= `max_gap` frames: linear interpolation. Leading/trailing gaps: hold the nearest
    valid frame if `speech` = (first word start s, last word end s) shows they lie in silence
    (a frame i covers [i/fps, (i+1)/fps)); without `speech`, they are held only up to `max_gap`.
    """
    out = np.array(points, copy=True)
    valid = np.asarray(valid, bool)
    f = valid.shape[0]
    idx = np.flatnonzero(valid)
    if idx.size < 2:
        return out, 0, f"face tracked in only {idx.size} of {f} frames"
    n = 0
    for a, b in _runs(~valid):
        if a == 0:  # leading gap: frames [0, b)
            if speech is not None:
                fits = b / fps <= speech[0] + 1e-9
            else:
                fits = b <= max_gap
            if not fits:
                where = f"first word starts at {speech[0]:.2f} s" if speech is not None else \
                    f"more than {max_gap} frames"
                return out, n, f"no face in the first {b} frames ({b / fps:.2f} s; {where})"
            out[:b] = out[b]
        elif b == f:  # trailing gap: frames [a, f)
            if speech is not None:
                fits = a / fps >= speech[1] - 1e-9
            else:
                fits = f - a <= max_gap
            if not fits:
                where = f"last word ends at {speech[1]:.2f} s" if speech is not None else \
                    f"more than {max_gap} frames"
                return out, n, f"no face in the last {f - a} frames (from {a / fps:.2f} s; {where})"
            out[a:] = out[a - 1]
        else:
            if b - a > max_gap:
                return out, n, (f"gap of {b - a} frames without a usable face at frames {a}-{b - 1} "
                                f"({a / fps:.2f}-{b / fps:.2f} s; at most {max_gap} are interpolated)")
            w = (np.arange(a, b) - (a - 1)) / (b - (a - 1))
            out[a:b] = (1 - w)[:, None, None] * out[a - 1] + w[:, None, None] * out[b]
        n += b - a
    return out, n, None


def motion_from_tracking(tr: Tracking, reference: SpeakerReference | None = None, speech=None,
                         sentence_id: str | None = None) -> SentenceMotion:
    """Head-motion removal, mm scale, garbage detection and gap filling for one tracked sentence.

    `reference`: the speaker's (`speaker_reference`); None builds one from this sentence alone.
    `speech`: (first word start, last word end) in seconds, to decide whether leading/trailing
    gaps lie in silence (see `fill_gaps`).
    """
    sid = sentence_id or Path(tr.path).stem
    f = tr.n_frames
    empty = SentenceMotion(sid, tr.fps, np.full((f, facemesh.N_POINTS, 3), np.nan, np.float32),
                           np.zeros(f, bool), 0, None, np.full(f, np.nan), None, None, tr.path)
    if tr.found.sum() < 2:
        empty.left_out_reason = f"no face found in {f - int(tr.found.sum())} of {f} frames"
        return empty
    if reference is None:
        reference = speaker_reference([tr], min_found=0.0)
    scale = sentence_scale(tr, reference)
    pts = _to_y_up(tr.points) * scale
    local, rots, trans, res = rigid_remove(pts, reference.stable, tr.found)
    bad = garbage_frames(local, res)
    valid = tr.found & ~bad
    filled, n, reason = fill_gaps(local, valid, tr.fps, speech)
    med = float(np.nanmedian(res))
    if reason is None and med > RESIDUAL_SENTENCE_MM:
        reason = (f"the stable points fit badly (median rms residual {med:.1f} mm > "
                  f"{RESIDUAL_SENTENCE_MM} mm): smeared or damaged video")
    return SentenceMotion(sid, tr.fps, filled.astype(np.float32), valid, n, reason,
                          res.astype(np.float32), rots.astype(np.float32), trans.astype(np.float32),
                          tr.path, scale)


# ----------------------------------------------------------------------------------------------
# texture


def texture_frame(video_path, frame_index: int):
    """(image RGB uint8 (H,W,3), uv (468,2) float64 in [0,1]) of one frame, for the renderer's texture.

    uv are the frame's normalised Face Mesh image coordinates (u = x/W right, v = y/H DOWN, as in
    the image; flip v for OpenGL's bottom-left origin). Pick the frame with `pick_texture_frame`.
    """
    cv2, cap = _open_video(video_path)
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    frame = None
    for i in range(int(frame_index) + 1):  # decode sequentially: seeking in H.264 is inexact
        ok, frame = cap.read()
        if not ok:
            cap.release()
            raise InputError(f"{video_path}: frame {frame_index} does not exist "
                             f"(the video has {i if i else n} frames)")
    cap.release()
    if frame_index < 0:
        raise InputError(f"{video_path}: frame index {frame_index} is negative")
    rgb = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    with _face_mesh(static=True) as fm:
        res = fm.process(rgb)
    if not res.multi_face_landmarks:
        raise InputError(f"{video_path}: no face found in frame {frame_index} for the texture")
    lm = res.multi_face_landmarks[0].landmark
    uv = np.array([(q.x, q.y) for q in lm[: facemesh.N_POINTS]], np.float64)
    return rgb, np.clip(uv, 0.0, 1.0)


def pick_texture_frame(motion: SentenceMotion, max_angle_deg: float = 5.0) -> int:
    """The frame to texture with: tracked, near frontal (head rotation small), mouth most closed.

    The mouth opening is the inner-lip gap (13-14) plus a little of the lip width to prefer a
    neutral (unspread) mouth. Raises InputError when no frame qualifies.
    """
    ok = motion.valid.copy()
    if motion.rotation is not None:
        cosang = np.clip((np.trace(motion.rotation, axis1=1, axis2=2) - 1) / 2, -1, 1)
        ang = np.degrees(np.arccos(np.nan_to_num(cosang, nan=-1.0)))
        frontal = ok & (ang <= max_angle_deg)
        if frontal.any():
            ok = frontal
    if not ok.any():
        raise InputError(f"{motion.id}: no tracked frame to take the texture from")
    p = motion.points
    gap = np.linalg.norm(p[:, facemesh.UPPER_LIP_INNER] - p[:, facemesh.LOWER_LIP_INNER], axis=1)
    score = np.where(ok, gap, np.inf)
    return int(np.argmin(score))


# ----------------------------------------------------------------------------------------------
# motion-capture CSV


def load_marker_csv(path):
    """Read motion-capture markers: ``time,x0,y0,z0,x1,y1,z1,...`` -> (times (F,), points (F,M,3)).

    One row a frame; time in seconds, strictly increasing; coordinates in millimetres in
    face-local axes (x right, y up, z toward the viewer; head motion already removed).
    An optional first row of column names (any non-numeric first field) is skipped; blank lines
    and lines starting with ``#`` are ignored. Bad rows raise InputError naming file:line.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise InputError(f"{path}: cannot read the marker file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text (CSV) file") from None
    rows, ncol, first = [], None, True
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = [x.strip() for x in s.split(",")]
        if first:
            first = False
            try:
                float(fields[0])
            except ValueError:  # header row
                if len(fields) < 4 or (len(fields) - 1) % 3:
                    raise InputError(f"{path}:{lineno}: header has {len(fields)} columns; expected "
                                     "time then x,y,z per marker (1 + 3*M columns)") from None
                ncol = len(fields)
                continue
        if ncol is None:
            if len(fields) < 4 or (len(fields) - 1) % 3:
                raise InputError(f"{path}:{lineno}: {len(fields)} columns; expected time then "
                                 "x,y,z per marker (1 + 3*M columns)")
            ncol = len(fields)
        if len(fields) != ncol:
            raise InputError(f"{path}:{lineno}: {len(fields)} columns; expected {ncol} like the "
                             "first row")
        try:
            vals = [float(x) for x in fields]
        except ValueError:
            bad = next(x for x in fields if not _is_float(x))
            raise InputError(f"{path}:{lineno}: {bad!r} is not a number") from None
        if not np.isfinite(vals).all():
            raise InputError(f"{path}:{lineno}: non-finite value (nan/inf)")
        if rows and vals[0] <= rows[-1][0]:
            raise InputError(f"{path}:{lineno}: time {vals[0]:g} s is not after the previous row's "
                             f"{rows[-1][0]:g} s (times must increase)")
        rows.append(vals)
    if not rows:
        raise InputError(f"{path}: no marker rows")
    a = np.array(rows, np.float64)
    return a[:, 0].copy(), a[:, 1:].reshape(len(rows), -1, 3).astype(np.float32)


def _is_float(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False


# ----------------------------------------------------------------------------------------------
# corpus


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
                 reference: SpeakerReference | None = None) -> CorpusMotion:
    """Track (or read from the cache) every sentence and turn it into face-local motion.

    corpus_dir holds ``video/<id>.mp4`` and (optionally) ``align/<id>.align``; ids default to
    ``ids.txt``. Tracking runs in `jobs` processes (spawn; each makes its own FaceMesh), so a
    script calling this needs the ``if __name__ == "__main__":`` guard unless all is cached.
    One `SpeakerReference` is built from all the sentences given unless one is passed.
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
        if jobs > 1 and len(todo) > 1:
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
