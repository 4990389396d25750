"""Exports of the generated face motion for other animation systems.

- `write_head_glb`: glTF 2.0 binary of the whole head (meshes, materials, texture, UVs) with its
  52 ARKit morph targets animated, and the head's rotation from the life track;
- `write_glb`: glTF 2.0 binary of the database's face mesh with one morph target per PC (exact)
  or per named shape of a face description;
- `fit_arkit`, `write_arkit_csv` / `write_arkit_json`: the 52 ARKit blendshape weights a frame,
  in [0, 1], by bounded regularised least squares on the head's Face Units;
- `write_fap`: MPEG-4 facial animation parameters, classic ASCII .fap (FAP 1 visemes, FAP 2 expression);
- `write_blendshapes_csv` / `write_blendshapes_json`: per-frame weights of the named shapes of
  your own face description (a rig of yours), solved by non-negative least squares;
- `write_points_csv` / `write_pcs_csv`: the face points and the PC trajectories as CSV;
- `speech`: the sound (WAV), phones and words (JSON, TextGrid), Oculus visemes (TalkingHead).

`export_all(motion, targets, description=None)` writes any of them in one call (for the CLI).
Every file states its frame rate and units; every file is written atomically.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ... import facemesh as fm
from ...errors import InputError
from ...motion.life import LifeTrack
from ...motion.resample import spline_at_times
from ...phones import SIL
from ..head.asset import load_head_asset
from .arkit import (
    ArkitWeights,
    arkit_retargeter,
    fit_arkit,
    residual_correctives,
    write_arkit_csv,
    write_arkit_json,
)
from .blendshapes import nnls, nnls_gram, solve_blendshape_weights, write_blendshapes_csv, write_blendshapes_json
from .csvout import write_pcs_csv, write_points_csv
from .description import FaceDescription, as_description, load_description
from .fap import fap_values, fapu_mm, write_fap
from .gltf import write_glb
from .headglb import write_head_glb
from .speech import viseme_intervals, write_speech_json, write_speech_wav, write_textgrid

__all__ = [
    "FaceMotion",
    "export_all",
    "load_description",
    "FaceDescription",
    "EXPORT_KINDS",
    "write_glb",
    "write_head_glb",
    "fit_arkit",
    "ArkitWeights",
    "write_arkit_csv",
    "write_arkit_json",
    "SpeechTrack",
    "rest_in_silence",
    "silence_weights",
    "write_fap",
    "write_blendshapes_csv",
    "write_blendshapes_json",
    "write_points_csv",
    "write_pcs_csv",
    "solve_blendshape_weights",
    "nnls",
    "nnls_gram",
    "resample_motion",
    "fap_values",
    "fapu_mm",
]


@dataclass
class FaceMotion:
    """Face motion as the generator produces it.

    pcs:       (F, K) PC trajectories at `fps` Hz, frame 0 at time 0
    fps:       frames per second of `pcs`
    mean:      (N*3,) mean face, mm, point-major (x0 y0 z0 x1 ...)
    basis:     (K, N*3) PCA basis rows; points = mean + pcs @ basis
    triangles: (T, 3) int triangles over the N points (None/empty: no surface, e.g. markers)
    point_ids: (N,) indices of the points in the 468-point MediaPipe mesh (None: 0..N-1)
    variance:  (K,) variance of each PC over the database (None: measured on `pcs`); scales the
               glTF morph targets so that weights are in units of standard deviations
    neutral:   (N, 3) rest face in mm that FAPs and blendshape weights are measured from
               (None: the mean face)
    points:    (F, N, 3) face points, mm (None: computed from the PCA)
    life:      motion.life.LifeTrack (blinks, gaze, head pose) at `fps`, or None: none exported
    """

    pcs: np.ndarray
    fps: float
    mean: np.ndarray
    basis: np.ndarray
    triangles: np.ndarray | None = None
    point_ids: np.ndarray | None = None
    variance: np.ndarray | None = None
    neutral: np.ndarray | None = None
    points: np.ndarray | None = None
    name: str = "thinkhead"
    life: LifeTrack | None = None

    def __post_init__(self):
        self.pcs = np.ascontiguousarray(self.pcs, dtype=np.float32)
        if self.pcs.ndim != 2 or self.pcs.shape[0] < 1 or self.pcs.shape[1] < 1:
            raise InputError(f"motion pcs must be (frames, K) with at least one frame and PC, got {self.pcs.shape}")
        self.fps = float(self.fps)
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise InputError(f"motion fps must be positive, got {self.fps}")
        k = self.pcs.shape[1]
        self.basis = np.ascontiguousarray(self.basis, dtype=np.float32)
        self.mean = np.ascontiguousarray(self.mean, dtype=np.float32).reshape(-1)
        if self.basis.ndim != 2 or self.basis.shape[0] != k:
            raise InputError(f"motion basis must be ({k}, N*3) for {k} PCs, got {self.basis.shape}")
        if self.mean.size != self.basis.shape[1] or self.mean.size % 3:
            raise InputError(f"motion mean has {self.mean.size} values, basis rows {self.basis.shape[1]} (need N*3)")
        n = self.n_points
        if self.point_ids is None:
            self.point_ids = np.arange(n)
        self.point_ids = np.asarray(self.point_ids, dtype=np.int64).reshape(-1)
        if self.point_ids.size != n:
            raise InputError(f"motion point_ids has {self.point_ids.size} entries for {n} points")
        if self.triangles is not None:
            self.triangles = np.asarray(self.triangles, dtype=np.int64).reshape(-1, 3)
            if self.triangles.size and (self.triangles.min() < 0 or self.triangles.max() >= n):
                raise InputError(f"motion triangles index points outside 0..{n - 1}")
        if self.variance is not None:
            self.variance = np.asarray(self.variance, dtype=np.float64).reshape(-1)
            if self.variance.size != k:
                raise InputError(f"motion variance has {self.variance.size} entries for {k} PCs")
        if self.neutral is not None:
            self.neutral = np.asarray(self.neutral, dtype=np.float64).reshape(n, 3)
        if self.points is None:
            self.points = (self.mean + self.pcs @ self.basis).reshape(-1, n, 3)
        self.points = np.ascontiguousarray(self.points, dtype=np.float32)
        if self.points.shape != (self.n_frames, n, 3):
            raise InputError(f"motion points must be ({self.n_frames}, {n}, 3), got {self.points.shape}")

    @property
    def n_frames(self) -> int:
        return self.pcs.shape[0]

    @property
    def n_points(self) -> int:
        return self.mean.size // 3

    @property
    def times(self) -> np.ndarray:
        return np.arange(self.n_frames, dtype=np.float64) / self.fps

    @property
    def mean_points(self) -> np.ndarray:
        return self.mean.reshape(-1, 3)

    @property
    def rest(self) -> np.ndarray:
        """The neutral face (N, 3) mm: `neutral` if given, else the mean."""
        return self.mean_points.astype(np.float64) if self.neutral is None else self.neutral

    def mesh_points(self, arr: np.ndarray, fill: np.ndarray | None = None) -> np.ndarray:
        """Scatter (..., N, 3) motion points onto the 468-point mesh (missing points from `fill` or 0)."""
        out = np.zeros(arr.shape[:-2] + (fm.N_POINTS, 3), dtype=np.float64)
        if fill is not None:
            out[...] = fill
        out[..., self.point_ids, :] = arr
        return out


@dataclass
class SpeechTrack:
    """What the speech exports need: phone timing, words (word, start, end) and the sound."""

    timing: object
    words: tuple = ()
    samples: np.ndarray | None = None
    rate: int | None = None

    @property
    def duration(self) -> float:
        audio = len(self.samples) / self.rate if self.samples is not None and self.rate else 0.0
        end = max((float(e) for _, _, e in self.timing), default=0.0)  # type: ignore[attr-defined]
        return max(audio, end)


def life_at(life: LifeTrack, fps: float, n_frames: int) -> LifeTrack:
    """The life track at `fps` for `n_frames` frames (linear in time; its last frame held)."""
    if abs(life.fps - fps) < 1e-9:
        return life.fitted(n_frames)
    src = np.arange(life.n_frames) / life.fps
    t = np.arange(n_frames) / fps

    def at(a):
        a = np.asarray(a, np.float64)
        if len(a) == 0:
            return np.zeros((n_frames, a.shape[1]))
        return np.stack([np.interp(t, src, a[:, j]) for j in range(a.shape[1])], axis=1)

    return LifeTrack(
        float(fps),
        at(life.head_rotation),
        at(life.head_translation),
        np.clip(at(life.blink), 0.0, 1.0),
        at(life.gaze),
    )


def resample_motion(motion: FaceMotion, fps: float) -> FaceMotion:
    """The same motion at `fps` Hz (quadratic spline through the PCs, linear if < 3 frames).

    Frame 0 stays at time 0; the last output frame is the last one at or before the input's end.
    """
    fps = float(fps)
    if not np.isfinite(fps) or fps <= 0:
        raise InputError(f"export frame rate must be positive, got {fps}")
    if abs(fps - motion.fps) < 1e-9:
        return motion
    duration = (motion.n_frames - 1) / motion.fps
    times = np.arange(int(np.floor(duration * fps + 1e-6)) + 1) / fps
    if motion.n_frames >= 3:
        pcs = spline_at_times(motion.pcs, motion.fps, times)
    else:
        src = motion.times
        pcs = np.stack([np.interp(times, src, motion.pcs[:, j]) for j in range(motion.pcs.shape[1])], axis=1)
    life = None if motion.life is None else life_at(motion.life, fps, len(times))
    return replace(motion, pcs=pcs, fps=fps, points=None, life=life)


#: In a silence the exported face relaxes to its rest over this time (s), as the live head does.
REST_RAMP_S = 0.2


def silence_weights(timing, times: np.ndarray) -> np.ndarray:
    """(F,) 0..1: how far the face at each time is relaxed to rest. Inside a silence (SIL phones)
    min((t - its start) / REST_RAMP_S, (its end - t) / REST_RAMP_S), clipped to [0, 1], with the
    utterance's own start and end counting as infinitely far; 0 while speaking."""
    segs = [(str(p), float(a), float(b)) for p, a, b in timing]
    out = np.zeros(len(times))
    if not segs:
        return out
    first, last = segs[0][1], segs[-1][2]
    for p, a, b in segs:
        if p != SIL:
            continue
        inside = (times >= a) & ((times <= b) if b >= last else (times < b))
        lead = np.full(len(times), np.inf) if a <= first else times - a
        tail = np.full(len(times), np.inf) if b >= last else b - times
        out[inside] = np.clip(np.minimum(lead, tail) / REST_RAMP_S, 0.0, 1.0)[inside]
    return out


def rest_in_silence(motion: FaceMotion, timing) -> FaceMotion:
    """The motion blended toward its rest face (`motion.rest`) in the silences of `timing`."""
    w = silence_weights(timing, motion.times)
    if not w.any():
        return motion
    rest = motion.rest.astype(np.float64)
    rest_pcs = np.linalg.lstsq(motion.basis.astype(np.float64).T, (rest.reshape(-1) - motion.mean), rcond=None)[0]
    pcs = motion.pcs.astype(np.float64) * (1 - w[:, None]) + rest_pcs * w[:, None]
    assert motion.points is not None  # FaceMotion always computes them
    points = motion.points.astype(np.float64) * (1 - w[:, None, None]) + rest * w[:, None, None]
    return replace(motion, pcs=pcs, points=points)


# Target keys export_all understands -> what is written there.
EXPORT_KINDS = {
    "glb": "glTF 2.0 binary of the whole head: meshes, materials, texture, 52 ARKit morph targets, head rotation",
    "glb_pcs": "glTF 2.0 binary of the database's face mesh: one morph target per PC (exact)",
    "glb_shapes": "glTF 2.0 binary with one morph target per named shape of the description",
    "fap": "MPEG-4 FAP (ASCII .fap), FAP 1 visemes when the speech is known, FAP 2 expression",
    "blendshapes": "ARKit blendshape weights per frame (or your description's shapes); .json: JSON, else CSV",
    "blendshapes_csv": "blendshape weights per frame, CSV",
    "blendshapes_json": "blendshape weights per frame, JSON",
    "wav": "the speech, 16-bit PCM WAV",
    "timing_json": "phones, words and Oculus visemes with times, and TalkingHead's speakAudio fields (JSON)",
    "textgrid": "phones and words as a Praat TextGrid",
    "csv": "face points CSV; the PC trajectories beside it as <stem>.pcs.csv",
    "points_csv": "face points CSV",
    "pcs_csv": "PC trajectories CSV",
}


SPEECH_KINDS = ("wav", "timing_json", "textgrid")


def export_all(
    motion: FaceMotion,
    targets: dict,
    description=None,
    fps: float | None = None,
    speech: SpeechTrack | None = None,
    relax_silence: bool = True,
    fap_expression=None,
    glb_correctives: int = 0,
) -> dict:
    """Write every export named in `targets` ({kind: path}, kinds in EXPORT_KINDS; None paths skipped).

    `description`: a face description (path, dict, FaceDescription or None for the default). The
    blendshape exports are the 52 ARKit weights unless a description is given (then its shapes).
    `fps`: export frame rate; None = the description's `fps`, or the motion's own rate if that
    is null. `speech`: the phone timing, words and sound (for the speech kinds and FAP 1); with it
    the face relaxes to rest in the silences (`rest_in_silence`) unless relax_silence=False.
    `fap_expression`: the FAP file's FAP 2 (`fap.expression_fap`; None: the neutral face).
    `glb_correctives`: n > 0 adds 2n morph targets to the head .glb after the 52 ARKit ones, what
    the weights leave of the motion (`arkit.residual_correctives`); 0 (default): none.
    Returns {kind: Path written} (the "csv" kind also adds "pcs_csv").
    """
    targets = {k: v for k, v in targets.items() if v is not None}
    unknown = sorted(set(targets) - set(EXPORT_KINDS))
    if unknown:
        raise InputError(f"unknown export kind(s) {', '.join(unknown)}; known: {', '.join(EXPORT_KINDS)}")
    if speech is None and any(k in SPEECH_KINDS for k in targets):
        raise InputError(f"the exports {', '.join(k for k in targets if k in SPEECH_KINDS)} need the speech")
    own_shapes = description is not None
    desc = as_description(description)
    rate = fps if fps is not None else desc.fps
    m = resample_motion(motion, rate) if rate is not None else motion
    if m.life is not None and (abs(m.life.fps - m.fps) > 1e-9 or m.life.n_frames != m.n_frames):
        m = replace(m, life=life_at(m.life, m.fps, m.n_frames))  # one life frame per exported frame
    if speech is not None and relax_silence:
        m = rest_in_silence(m, speech.timing)
    written = {}
    cache: dict = {}

    def blend_weights():
        if "nnls" not in cache:
            cache["nnls"] = solve_blendshape_weights(m, desc)
        return cache["nnls"]

    def arkit_fit():
        if "arkit" not in cache:
            cache["rt"] = arkit_retargeter()
            cache["arkit"] = fit_arkit(m, retargeter=cache["rt"])
        return cache["arkit"]

    for kind, path in targets.items():
        path = Path(path)
        if kind == "glb":
            fit = arkit_fit()
            extra = None
            if glb_correctives:
                cor = residual_correctives(m, fit, cache["rt"], glb_correctives)
                extra = (cor.names, cor.targets, cor.weights)
            write_head_glb(path, load_head_asset(), fit.weights, m.fps, life=m.life, name=m.name, extra=extra)
        elif kind == "glb_pcs":
            write_glb(path, m)
        elif kind == "glb_shapes":
            write_glb(path, m, morphs="shapes", description=desc, weights=blend_weights())
        elif kind == "fap":
            vis = viseme_intervals(speech.timing) if speech is not None else None
            write_fap(path, m, desc, visemes=vis, expression=fap_expression)
        elif kind in ("blendshapes", "blendshapes_csv", "blendshapes_json"):
            as_json = kind == "blendshapes_json" or (kind == "blendshapes" and path.suffix.lower() == ".json")
            if own_shapes:
                (write_blendshapes_json if as_json else write_blendshapes_csv)(path, m, desc, blend_weights())
            else:
                (write_arkit_json if as_json else write_arkit_csv)(path, m, arkit_fit())
        elif kind in ("csv", "points_csv"):
            write_points_csv(path, m)
            if kind == "csv":
                pcs_path = path.with_name(path.stem + ".pcs.csv")
                write_pcs_csv(pcs_path, m)
                written["pcs_csv"] = pcs_path
        elif kind == "pcs_csv":
            write_pcs_csv(path, m)
        elif kind == "wav":
            assert speech is not None
            if speech.samples is None or speech.rate is None:
                raise InputError("this utterance has no sound to write as WAV (give --audio with --timing)")
            write_speech_wav(path, speech.samples, speech.rate)
        elif kind == "timing_json":
            assert speech is not None
            write_speech_json(path, speech.timing, speech.words, speech.duration, speech.rate)
        elif kind == "textgrid":
            assert speech is not None
            write_textgrid(path, speech.timing, speech.words, speech.duration)
        written[kind] = path
    return written
