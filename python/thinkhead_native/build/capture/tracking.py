"""Face tracking of a video with MediaPipe Face Mesh, cached.

Every frame of the video, decoded with OpenCV, goes through MediaPipe Face Mesh (legacy
``mp.solutions.face_mesh.FaceMesh``, tracking mode, 468 points, no iris refinement); see
docs/capture.md for the conventions. The raw tracking is cached: a rebuild never tracks again.
OpenCV and mediapipe (the ``build`` extra) are imported only when a video is read.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from ... import facemesh
from ...cache import cache_file, cache_key
from ...errors import InputError, ToolError
from ...files import atomic_output, one_line_reason

CAPTURE_VERSION = 1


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


def open_video(path):
    try:
        import cv2
    except ImportError:  # pragma: no cover
        raise ToolError("opencv (cv2) is not installed: pip install 'thinkhead-native[build]'") from None
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{path}: no such video file")
    with _native_stderr_quiet() as log:  # libav's own lines ("[mov,mp4 @ 0x...] moov atom not found")
        cap = cv2.VideoCapture(str(p))
        opened = cap.isOpened()
    if not opened:
        said = log_text(log)
        why = f": {one_line_reason(said)}" if said.strip() else ""
        raise InputError(f"{path}: cannot decode the video (not a video file?){why}")
    return cv2, cap


def log_text(log) -> str:
    """What native code wrote to a `_native_stderr_quiet` scratch file."""
    try:
        log.seek(0)
        return log.read().decode(errors="replace")
    except (OSError, ValueError):
        return ""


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
                yield log
            finally:
                sys.stderr.flush()
                os.dup2(saved, 2)
    finally:
        os.close(saved)


@contextlib.contextmanager
def face_mesh(static: bool):
    try:
        import mediapipe as mp
    except ImportError:  # pragma: no cover
        raise ToolError("mediapipe is not installed: pip install 'thinkhead-native[build]'") from None
    with _native_stderr_quiet(), mp.solutions.face_mesh.FaceMesh(
            static_image_mode=static, max_num_faces=1, refine_landmarks=False,
            min_detection_confidence=0.5, min_tracking_confidence=0.5) as fm:
        yield fm


def track_uncached(path) -> Tracking:
    cv2, cap = open_video(path)
    fps = float(cap.get(cv2.CAP_PROP_FPS)) or 25.0
    # non-square pixels (a sample aspect ratio in the file): x (and z, which is in x's units)
    # are stretched by it so that the points have true proportions
    num, den = cap.get(cv2.CAP_PROP_SAR_NUM), cap.get(cv2.CAP_PROP_SAR_DEN)
    sar = num / den if num > 0 and den > 0 else 1.0
    pts, found = [], []
    w = h = 0
    with face_mesh(static=False) as fm:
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
    """Track every frame of `path` with MediaPipe Face Mesh (cached; docs/capture.md)."""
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
    tr = track_uncached(path)
    if use_cache:
        with atomic_output(cpath) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, fps=tr.fps, width=tr.width, height=tr.height, found=tr.found,
                         points=tr.points)
    return tr


def texture_frame(video_path, frame_index: int):
    """(image RGB uint8 (H,W,3), uv (468,2) float64 in [0,1]) of one frame, for the renderer's texture.

    uv are the frame's normalised Face Mesh image coordinates (u = x/W right, v = y/H DOWN, as in
    the image; flip v for OpenGL's bottom-left origin). Pick the frame with `pick_texture_frame`.
    """
    cv2, cap = open_video(video_path)
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    frame = None
    for i in range(int(frame_index) + 1):  # decode sequentially: seeking in H.264 is inexact
        with _native_stderr_quiet():
            ok, frame = cap.read()
        if not ok:
            cap.release()
            raise InputError(f"{video_path}: frame {frame_index} does not exist "
                             f"(the video has {i if i else n} frames)")
    cap.release()
    if frame_index < 0:
        raise InputError(f"{video_path}: frame index {frame_index} is negative")
    rgb = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    with face_mesh(static=True) as fm:
        res = fm.process(rgb)
    if not res.multi_face_landmarks:
        raise InputError(f"{video_path}: no face found in frame {frame_index} for the texture")
    lm = res.multi_face_landmarks[0].landmark
    uv = np.array([(q.x, q.y) for q in lm[: facemesh.N_POINTS]], np.float64)
    return rgb, np.clip(uv, 0.0, 1.0)
