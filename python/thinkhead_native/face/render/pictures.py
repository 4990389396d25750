"""Pictures of the rendered face (mouth closed and open) and a small PNG writer."""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from ... import facemesh
from ...errors import InputError
from ...files import atomic_output
from ...motion.database import MotionDatabase
from .renderer import Renderer, as_points


def write_png(path, image: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 RGB image as a PNG (zlib only), atomically."""
    png = png_bytes(image)
    with atomic_output(path) as tmp:
        Path(tmp).write_bytes(png)


def png_bytes(image: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 RGB image, row 0 at the top, as the bytes of an 8-bit PNG."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"a PNG image must be (H, W, 3) uint8, got {img.shape}")
    h, w = img.shape[:2]
    raw = np.concatenate([np.zeros((h, 1), np.uint8), img.reshape(h, w * 3)], axis=1).tobytes()

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    return (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw, 9))
        + chunk(b"IEND", b"")
    )


def database_faces(db) -> tuple[np.ndarray, np.ndarray]:
    """A closed-mouth and an open-mouth face (P, 3) of a motion database: its rest pose (the
    mean of its silences) and the frame at the 99.5th percentile of lip aperture."""
    pts = db.points(db.pcs_src)
    ids = {int(p): i for i, p in enumerate(db.point_ids)}
    gap = np.linalg.norm(pts[:, ids[facemesh.UPPER_LIP_INNER]] - pts[:, ids[facemesh.LOWER_LIP_INNER]], axis=1)
    target = np.percentile(gap, 99.5)
    return db.rest_points(), pts[int(np.argmin(np.abs(gap - target)))]


def render_pictures(
    out_dir, width: int = 640, height: int = 480, db=None, closed=None, opened=None, backend: str | None = None
) -> list[Path]:
    """Render the face with the mouth closed and open: face_closed.png, face_open.png, and,
    where the database carries the speaker's texture, face_textured_closed/open.png.

    db: a MotionDatabase or its path (default: the shipped one). closed/opened: (P, 3)
    points (or .npy paths) to draw instead of the database's rest and open-mouth faces.
    """
    if not isinstance(db, MotionDatabase):
        db = MotionDatabase.load(db)
    if len(db.triangles) == 0:
        raise InputError(f"{db.path}: this database has no face mesh to render")
    d_closed, d_open = database_faces(db)

    def load(p, default, what):
        if p is None:
            return default
        return as_points(np.load(p) if isinstance(p, (str, Path)) else p, db.n_points, what)

    closed = load(closed, d_closed, "closed-mouth points")
    opened = load(opened, d_open, "open-mouth points")
    mean = db.mean.reshape(-1, 3)
    out_dir = Path(out_dir)
    written = []
    looks = [("face", None, None)]
    if db.texture is not None:
        looks.append(("face_textured", db.texture, db.uv))
    for stem, tex, uv in looks:
        with Renderer(db.triangles, width, height, backend=backend, texture=tex, uv=uv, mean_points=mean) as r:
            for name, pts in ((f"{stem}_closed.png", closed), (f"{stem}_open.png", opened)):
                write_png(out_dir / name, r.render(pts))
                written.append(out_dir / name)
    return written
