"""Pictures of the whole head (front and three-quarter; mouth closed, open, an open vowel and TH).

    .venv/bin/python -m thinkhead_native.face.head.pictures -o docs/pictures

Drawn by the multi-mesh head renderer (`renderer.HeadRenderer`, OSMesa, 4x MSAA), each part with
its own material. "closed" is the rest shape; "open" the recorded frame of the held-out
sentences with the lowest chin, retargeted by the combined method (weights, then direct
deformation); "vowel" the Face Unit jawOpen at 0.7 with the tongue at rest (AA); "th" (front
only) jawOpen at 0.35 with the tongue's TH pose, its tip between the teeth.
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
from .asset import HeadAsset, load_head_asset
from .renderer import HeadRenderer
from .retarget import Retargeter, held_out_sentences


def open_frame(head: HeadAsset) -> np.ndarray:
    """The head's vertices at the recorded held-out frame with the lowest chin (combined method)."""

    db = MotionDatabase.load()
    rt = Retargeter(head)
    rest = db.points(db.rest_pcs()[None])[0]
    assert db.pcs is not None and db.offsets is not None  # load() upsamples
    best, best_drop = None, -np.inf
    for s in held_out_sentences(db, 50, seed=0):
        pts = db.points(db.pcs[db.offsets[s] : db.offsets[s + 1]][::10])
        drop = rest[facemesh.CHIN, 1] - pts[:, facemesh.CHIN, 1]
        i = int(np.argmax(drop))
        if drop[i] > best_drop:
            best, best_drop = pts[i], drop[i]
    return rt.frame(rt.displacements(best, rest)[0], "combined").vertices.astype(np.float32)


#: (name, view, state): the front and the three-quarter view of each state; "th" front only.
STATES = ("closed", "open", "vowel", "th")
VIEWS = {"front": 0.0, "three_quarter": 35.0}


def state_vertices(head: HeadAsset) -> dict:
    """(vertices, phone) of each state: the rest shape; the recorded open frame; an open vowel
    (Face Unit jawOpen 0.7, AA); TH (jawOpen 0.35, the tongue's TH pose)."""
    return {
        "closed": (head.vertices, None),
        "open": (open_frame(head), None),
        "vowel": (head.deform({"jawOpen": 0.7}), "AA"),
        "th": (head.deform({"jawOpen": 0.35}), "TH"),
    }


def make_pictures(out_dir: Path, width: int = 640, height: int = 480, backend=None) -> list[Path]:
    head = load_head_asset()
    states = state_vertices(head)
    written = []
    with HeadRenderer(head, width, height, backend=backend, samples=4) as r:
        for view, yaw in VIEWS.items():
            r.set_view(yaw)
            for state in STATES:
                if view != "front" and state == "th":
                    continue
                verts, phone = states[state]
                img = r.render(verts, phone=phone)
                path = Path(out_dir) / f"head_{view}_{state}.png"
                with atomic_output(path) as tmp:
                    write_png(tmp, img)
                written.append(path)
    return written


@main_guard
def main(argv=None) -> int:
    ap = ArgumentParser(
        prog="python -m thinkhead_native.face.head.pictures",
        description="Pictures of the whole head (front and three-quarter, mouth closed and open, "
        "an open vowel and TH).",
    )
    ap.add_argument("-o", "--output", type=Path, default=Path("docs/pictures"), help="output folder")
    ap.add_argument("--size", default="640x480", help="WIDTHxHEIGHT")
    args = ap.parse_args(argv)
    w, h = (int(x) for x in args.size.lower().split("x"))
    for p in make_pictures(args.output, w, h):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
