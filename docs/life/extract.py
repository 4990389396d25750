"""Per-frame life features of a corpus: eyelid apertures, head pose, speech energy and pitch.

    .venv/bin/python docs/life/extract.py /work/shared/corpus/grid-s1 -o life-features.npz

Tracking goes through the project's own capture (`build.capture.track_corpus`), so the
MediaPipe results are cached (~/.cache/thinkhead-native/capture) and reused by build_db.
What is kept, per usable sentence, at the video rate (25 fps):

- aperture (F, 2): upper-to-lower eyelid distance, mm, face-local, [left, right] eye
  (mean of three lid point pairs per eye), NaN on frames that were not really tracked;
- pose (F, 6): the head pose the rigid fit removed (`build.capture.head_pose`);
- energy (F,): speech RMS in dB per frame; f0 (F,): pitch in Hz, 0 when unvoiced;
- speech (F,) bool: inside a GRID word (not sil/sp).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from thinkhead_native.audio import decode_audio
from thinkhead_native.build.capture import head_pose, track_corpus
from thinkhead_native.build.corpus import NON_WORDS, align_path, read_grid_align, video_path
from thinkhead_native.cli import Progress

# Face Mesh eyelid pairs (upper, lower): the subject's left eye (image right) and right eye.
LIDS_LEFT = ((385, 380), (386, 374), (387, 373))
LIDS_RIGHT = ((158, 153), (159, 145), (160, 144))
AUDIO_RATE = 16000


def aperture(points: np.ndarray) -> np.ndarray:
    """(F, 2) mean lid distance of [left, right] eye from (F, 468, 3) face-local points."""
    out = []
    for pairs in (LIDS_LEFT, LIDS_RIGHT):
        d = [np.linalg.norm(points[:, u] - points[:, lo], axis=1) for u, lo in pairs]
        out.append(np.mean(d, axis=0))
    return np.stack(out, axis=1)


def frame_pitch(frame: np.ndarray, rate: int, fmin: float = 70.0, fmax: float = 300.0) -> float:
    """Autocorrelation pitch of one frame (Hz), 0 when the peak is weak (unvoiced or silent)."""
    x = frame - frame.mean()
    if not np.any(x):
        return 0.0
    ac = np.correlate(x, x, "full")[len(x) - 1 :]
    lo, hi = int(rate / fmax), int(rate / fmin)
    if hi >= len(ac):
        return 0.0
    lag = lo + int(np.argmax(ac[lo:hi]))
    return rate / lag if ac[lag] > 0.45 * ac[0] else 0.0


def prosody(samples: np.ndarray, rate: int, fps: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(energy dB, f0 Hz) per video frame, from 40 ms windows centred on the frames."""
    x = samples.astype(np.float64) / 32768.0
    half = int(0.02 * rate)
    energy, f0 = np.zeros(n), np.zeros(n)
    for i in range(n):
        c = int(round((i + 0.5) / fps * rate))
        w = x[max(c - half, 0) : c + half]
        if len(w) < half:
            energy[i] = -100.0
            continue
        energy[i] = 10 * np.log10(np.mean(w * w) + 1e-10)
        f0[i] = frame_pitch(w, rate) if energy[i] > -45 else 0.0
    return energy, f0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("corpus")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--limit", type=int, default=0, help="only the first N sentences (0: all)")
    a = ap.parse_args(argv)
    from thinkhead_native.build.corpus import corpus_ids

    ids = corpus_ids(a.corpus)
    if a.limit:
        ids = ids[: a.limit]
    cm = track_corpus(a.corpus, ids, jobs=a.jobs)
    keep = [m for m in cm.usable]
    out: dict[str, list] = {k: [] for k in ("aperture", "pose", "energy", "f0", "speech", "valid")}
    lengths, names = [], []
    bar = Progress(len(keep), "features")
    for m in keep:
        n = m.n_frames
        ap_ = aperture(m.points.astype(np.float64))
        ap_[~m.valid] = np.nan
        pose = head_pose(m.rotation, m.translation, m.valid)
        e, f0 = prosody(decode_audio(video_path(a.corpus, m.id), AUDIO_RATE), AUDIO_RATE, m.fps, n)
        t = (np.arange(n) + 0.5) / m.fps
        speech = np.zeros(n, bool)
        for s, e_, w in read_grid_align(align_path(a.corpus, m.id)):
            if w not in NON_WORDS:
                speech |= (t >= s) & (t < e_)
        for k, v in (
            ("aperture", ap_),
            ("pose", pose),
            ("energy", e),
            ("f0", f0),
            ("speech", speech),
            ("valid", m.valid),
        ):
            out[k].append(v)
        lengths.append(n)
        names.append(m.id)
        bar.update(1, m.id)
    bar.close()
    np.savez_compressed(
        a.output,
        ids=np.array(names),
        offsets=np.concatenate([[0], np.cumsum(lengths)]),
        fps=keep[0].fps,
        **{k: np.concatenate(v) for k, v in out.items()},
    )
    print(f"{len(keep)} sentences ({len(cm.left_out)} left out) -> {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
