"""Make the tracked-face test data from the GRID corpus (run once; the outputs are committed).

    .venv/bin/python tests/data/make_face_points.py [CORPUS_DIR]

Tracks video/bbaf2n.mp4 of speaker s1 with MediaPipe Face Mesh (468 points) and writes
face-local points (x right, y up, z toward the viewer, millimetres, biocular width 90 mm,
centred on the nose bridge, roll removed) of two frames:

- face_bbaf2n_f30.npy     frame 30 (mouth nearly closed; its uv goes with the frame as a texture)
- face_bbaf2n_closed.npy  the frame of the sentence with the smallest inner-lip gap
- face_bbaf2n_open.npy    the frame with the largest inner-lip gap
- face_bbaf2n_uv.npy      uv (468, 2) of frame 30 in the video image (u right, v down, 0..1)

Derived from the GRID corpus (Cooke, Barker, Cunningham and Shao 2006), CC BY 4.0.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np


def face_local(lm: np.ndarray, w: int, h: int) -> np.ndarray:
    """MediaPipe normalised landmarks (468, 3) -> face-local millimetres."""
    p = np.empty_like(lm, dtype=np.float64)
    p[:, 0] = lm[:, 0] * w
    p[:, 1] = -lm[:, 1] * h  # y up
    p[:, 2] = -lm[:, 2] * w  # MediaPipe z grows away from the camera
    eye_r, eye_l = p[33], p[263]  # the speaker's right / left outer eye corners
    d = eye_l - eye_r
    roll = np.arctan2(d[1], d[0])
    c, s = np.cos(-roll), np.sin(-roll)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    p = (p - p[168]) @ rot.T
    p *= 90.0 / np.linalg.norm(d)
    return p.astype(np.float32)


def main() -> None:
    import cv2
    import mediapipe as mp

    corpus = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[3] / "shared/corpus/grid-s1"
    cap = cv2.VideoCapture(str(corpus / "video/bbaf2n.mp4"))
    frames = []
    with mp.solutions.face_mesh.FaceMesh(static_image_mode=False, max_num_faces=1, refine_landmarks=False) as fm:
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            h, w = bgr.shape[:2]
            res = fm.process(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
            if not res.multi_face_landmarks:
                frames.append(None)
                continue
            lm = np.array([[q.x, q.y, q.z] for q in res.multi_face_landmarks[0].landmark])
            frames.append((lm, w, h))
    out = Path(__file__).resolve().parent
    local = {i: face_local(lm, w, h) for i, f in enumerate(frames) if f is not None for lm, w, h in [f]}
    gap = {i: float(p[13, 1] - p[14, 1]) for i, p in local.items()}
    closed, opened = min(gap, key=gap.get), max(gap, key=gap.get)
    print(
        f"{len(local)} frames tracked; gap f30 {gap[30]:.1f} mm, closed f{closed} {gap[closed]:.1f} mm,"
        f" open f{opened} {gap[opened]:.1f} mm"
    )
    np.save(out / "face_bbaf2n_f30.npy", local[30])
    np.save(out / "face_bbaf2n_closed.npy", local[closed])
    np.save(out / "face_bbaf2n_open.npy", local[opened])
    np.save(out / "face_bbaf2n_uv.npy", frames[30][0][:, :2].astype(np.float32))


if __name__ == "__main__":
    main()
