"""Pictures of the head with today's one-mesh renderer (front and three-quarter, mouth closed and open).

    .venv/bin/python -m thinkhead_native.face.head.pictures -o docs/pictures

The renderer draws one triangle mesh with one texture, so every part is drawn through one atlas:
the skin texture on top, below it a strip of patches: an eye (sclera, iris, pupil, mapped onto
each eyeball along its gaze axis) and one flat colour per other material. This is a stopgap until
the renderer draws parts and materials of their own; it shows the asset and the retargeting.
"Open" is the recorded frame of the held-out sentences with the lowest chin, retargeted by the
combined method (weights, then direct deformation); "jaw_open" (front only) is the Face Unit
jawOpen at 0.7, which shows the lower teeth, the tongue and the inside of the mouth.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ... import facemesh
from ...cli import ArgumentParser, main_guard
from ...files import atomic_output
from ...motion.database import MotionDatabase
from ..render.pictures import write_png
from ..render.renderer import Renderer
from .asset import HeadAsset, load_head_asset
from .retarget import Retargeter, held_out_sentences

PATCH = 128  # pixels of the eye patch; the flat patches share the strip


def _byte(color) -> np.ndarray:
    return np.clip(np.rint(np.asarray(color, np.float64) * 255), 0, 255).astype(np.uint8)


def atlas(head: HeadAsset) -> tuple[np.ndarray, np.ndarray]:
    """(texture, uvs) drawing every part through one image: the skin texture above a strip of patches."""
    skin = head.texture
    h, w = skin.shape[:2]
    tex = np.zeros((h + PATCH, w, 3), np.uint8)
    tex[:h] = skin
    uvs = head.uvs.astype(np.float64).copy()
    total = h + PATCH
    # The eye patch: sclera, iris and pupil as discs about the patch centre.
    eye = head.materials["eye"]
    yy, xx = np.mgrid[0:PATCH, 0:PATCH]
    rr = np.hypot(xx - PATCH / 2 + 0.5, yy - PATCH / 2 + 0.5) / (PATCH / 2)
    patch = np.empty((PATCH, PATCH, 3), np.uint8)
    patch[:] = _byte(eye["color"])
    eye_radius = {}
    for side in ("left", "right"):
        p = head.part(f"eye_{side}")
        v = head.vertices[p.vertex_slice].astype(np.float64)
        eye_radius[side] = np.linalg.norm(v - v.mean(0), axis=1).max()
    r_eye = float(np.mean(list(eye_radius.values())))
    iris, pupil = eye["iris_radius_mm"] / r_eye, eye["pupil_radius_mm"] / r_eye
    patch[rr < iris] = _byte(eye["iris_color"])
    patch[rr < pupil] = _byte(eye["pupil_color"])
    tex[h:, :PATCH] = patch
    flat = [m for m in head.materials if m not in ("skin", "eye")]
    width = (w - PATCH) // max(len(flat), 1)
    centre = {}
    for k, m in enumerate(flat):
        x0 = PATCH + k * width
        tex[h:, x0:x0 + width] = _byte(head.materials[m]["color"])
        centre[m] = ((x0 + width / 2) / w, (h + PATCH / 2) / total)
    for name, p in head.parts.items():
        s = p.vertex_slice
        if p.material == "skin":
            uvs[s, 1] = uvs[s, 1] * h / total
        elif p.material == "eye":
            v = head.vertices[s].astype(np.float64)
            c = v.mean(0)
            side = name.split("_")[-1]
            gaze = head.joints[f"eye_target_{side}"] - head.joints[f"eye_{side}"]
            gaze = gaze / np.linalg.norm(gaze)
            e1 = np.cross([0.0, 1.0, 0.0], gaze)
            e1 /= np.linalg.norm(e1)
            e2 = np.cross(gaze, e1)
            d = (v - c) / eye_radius[side]
            front = d @ gaze > 0
            u = np.where(front, d @ e1, 0.99)      # the back of the eye: sclera
            t = np.where(front, -(d @ e2), 0.0)
            uvs[s, 0] = (0.5 + 0.5 * u) * PATCH / w
            uvs[s, 1] = (h + (0.5 + 0.5 * t) * PATCH) / total
        else:
            uvs[s] = centre[p.material]
    return tex, np.clip(uvs, 0, 1).astype(np.float32)


def _turn(vertices: np.ndarray, degrees: float, pivot: np.ndarray) -> np.ndarray:
    a = np.radians(degrees)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    return ((vertices - pivot) @ rot.T + pivot).astype(np.float32)


def open_frame(head: HeadAsset) -> np.ndarray:
    """The head's vertices at the recorded held-out frame with the lowest chin (combined method)."""

    db = MotionDatabase.load()
    rt = Retargeter(head)
    rest = db.points(db.rest_pcs()[None])[0]
    best, best_drop = None, -np.inf
    for s in held_out_sentences(db, 50, seed=0):
        pts = db.points(db.pcs[db.offsets[s]:db.offsets[s + 1]][::10])
        drop = rest[facemesh.CHIN, 1] - pts[:, facemesh.CHIN, 1]
        i = int(np.argmax(drop))
        if drop[i] > best_drop:
            best, best_drop = pts[i], drop[i]
    return rt.frame(rt.displacements(best, rest)[0], "combined").vertices.astype(np.float32)


def make_pictures(out_dir: Path, width: int = 640, height: int = 480, backend=None) -> list[Path]:
    head = load_head_asset()
    tex, uvs = atlas(head)
    rest = head.vertices.astype(np.float32)
    opened = open_frame(head)
    pivot = head.joints["head"] + np.array([0.0, 0.0, 40.0], np.float32)
    written = []
    for view, degrees in (("front", 0.0), ("three_quarter", -35.0)):
        frame_of = _turn(rest, degrees, pivot)
        with Renderer(head.triangles, width, height, backend=backend, texture=tex, uv=uvs,
                      mean_points=frame_of, caps=None, samples=4) as r:
            states = [("closed", rest), ("open", opened)]
            if view == "front":   # the asset's own jawOpen shape: the teeth, tongue and mouth inside
                states.append(("jaw_open", head.deform({"jawOpen": 0.7})))
            for state, verts in states:
                img = r.render(_turn(verts, degrees, pivot))
                path = out_dir / f"head_{view}_{state}.png"
                with atomic_output(path) as tmp:
                    write_png(tmp, img)
                written.append(path)
    return written


@main_guard
def main(argv=None) -> int:
    ap = ArgumentParser(prog="python -m thinkhead_native.face.head.pictures",
                                 description="Pictures of the head asset (front and three-quarter, mouth closed and open).")
    ap.add_argument("-o", "--output", type=Path, default=Path("docs/pictures"), help="output folder")
    ap.add_argument("--size", default="640x480", help="WIDTHxHEIGHT")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.lower().split("x"))
    for p in make_pictures(args.output, w, h):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
