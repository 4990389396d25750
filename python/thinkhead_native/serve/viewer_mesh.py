"""The browser's head: the whole head asset as one binary, with the face motion as GPU morph targets.

The retargeter's direct deformation (face/head/retarget.py, method "direct") is linear in the
468 points' displacements, and the points are linear in the PCs, so each PC's basis displacement
carried to the head vertices is one morph target: a frame is then just K PC weights
(`pcs - rest_pcs`), plus the two ARKit eyeBlink Face Units driven by the blinks. The browser adds
the morphs in its vertex shader (viewer.js), turns the lower teeth, the tongue and the lower
half of the mouth's cavity about the jaw joint by the chin's angle, and poses the tongue for the
phone being spoken (TONGUE_POSES), as the C++ head renderer does.

File (`/mesh.bin`, little-endian): b"THVM", u32 header length, 8 zero bytes, the header (UTF-8
JSON: meshes, materials, camera, joints, the arrays' dtype, shape and offset; padded with spaces
to 16 bytes), then the arrays, each 16-byte aligned; offsets are from the end of the header.
"""

from __future__ import annotations

import json
import struct

import numpy as np

from .. import _render, facemesh
from ..face.head.asset import HeadAsset
from ..face.head.renderer import (
    CAVITY_COLOR,
    CULLED,
    FOVY_DEG,
    HAIR_COLOR,
    PARTS,
    TONGUE_POSES,
    bowl,
    hair_cap,
    look_at,
)
from ..face.head.retarget import Retargeter
from ..motion.database import MotionDatabase

MAGIC = b"THVM"
BLINK_UNITS = ("eyeBlinkLeft", "eyeBlinkRight")
# What turns with the jaw, and the kind of shading, per mesh.
JAW_MESHES = ("teeth_lower", "tongue")


def camera(head: HeadAsset, margin: float = 1.08, aspect: float = 4 / 3) -> dict:
    """The head renderer's front view (renderer.HeadRenderer.set_view, yaw 0) as plain numbers."""
    skin = head.vertices[head.part("skin").vertex_slice].astype(np.float64)
    lo, hi = skin.min(0), skin.max(0)
    lo[1] = head.joints["chin"][1] - 45.0
    target = np.array([0.0, 0.5 * (lo[1] + hi[1]), 0.0])
    half_h = max(0.5 * (hi[1] - lo[1]) * margin, 0.5 * (hi[0] - lo[0]) * margin / aspect)
    dist = half_h / np.tan(np.radians(FOVY_DEG) / 2) + hi[2]
    eye = target + np.array([0.0, 0.0, dist])
    return {
        "eye": eye.tolist(),
        "target": target.tolist(),
        "view": look_at(eye, target).T.ravel().tolist(),  # column-major, as WebGL takes it
        "fovy_deg": FOVY_DEG,
        "near": dist * 0.5,
        "far": dist * 2.0,
    }


def _along(points: np.ndarray, start, toward) -> np.ndarray:
    """0 at `start`, 1 at the point farthest toward `toward` (the C++ head renderer's tongue rule)."""
    start = np.asarray(start, np.float64)
    axis = np.asarray(toward, np.float64) - start
    along = (points - start) @ (axis / np.linalg.norm(axis))
    return np.clip(along / along.max(), 0.0, 1.0)


def _normals(v: np.ndarray, tri: np.ndarray) -> np.ndarray:
    return _render.vertex_normals(np.ascontiguousarray(v, np.float32), np.ascontiguousarray(tri, np.int32), 1.0)


def build_viewer_mesh(head: HeadAsset, db: MotionDatabase, retargeter: Retargeter | None = None) -> bytes:
    """The binary the page loads: meshes, materials, the texture and the morph targets."""
    rt = retargeter or Retargeter(head)
    k = db.n_pcs
    # Morph targets over the head's vertices: PC k's displacement of the points, carried across.
    basis = db.basis.reshape(k, -1, 3).astype(np.float64)
    morphs = [rt.direct(rt.scale * b @ rt.rotation.T) for b in basis]
    morphs += [head.face_unit_dense(name).astype(np.float64) for name in BLINK_UNITS]
    morph_head = np.stack(morphs)  # (K + 2, N, 3)

    positions: list[np.ndarray] = []
    normals: list[np.ndarray] = []
    uvs: list[np.ndarray] = []
    jaw: list[np.ndarray] = []
    morph_rows: list[np.ndarray] = []
    index_parts: list[np.ndarray] = []
    meshes: list[dict] = []
    count = 0

    def add(name, v, tri, uv, morph, kind, color, specular, alpha, cull, jaw_weight):
        nonlocal count
        v = np.asarray(v, np.float32)
        positions.append(v)
        normals.append(_normals(v, tri))
        uvs.append(np.zeros((len(v), 2), np.float32) if uv is None else np.asarray(uv, np.float32))
        jaw.append(np.broadcast_to(np.asarray(jaw_weight, np.float32), (len(v),)).copy())
        morph_rows.append(np.zeros((len(morph_head), len(v), 3)) if morph is None else morph)
        start = sum(len(t) for t in index_parts) * 3
        index_parts.append(np.asarray(tri, np.int64) + count)
        meshes.append(
            {
                "name": name,
                "kind": kind,
                "color": [float(c) for c in color],
                "specular": float(specular),
                "alpha": float(alpha),
                "cull": bool(cull),
                "first_index": int(start),
                "index_count": int(tri.size),
                "first_vertex": int(count),
                "vertex_count": int(len(v)),
            }
        )
        count += len(v)

    # Opaque parts first, then the cavity and the hair, the translucent lashes last.
    order = [p for p in PARTS if p != "lashes"]
    for name in order:
        p = head.part(name)
        s = p.vertex_slice
        m = head.materials[p.material]
        tri = head.triangles[p.triangle_slice] - s.start
        # A textured material (the skin; the teeth, their shade baked into the skin's texture) is
        # drawn as skin, as the video renderer does.
        kind = "skin" if m.get("texture") else {"eye": "eye"}.get(p.material, "shaded")
        add(
            name,
            head.vertices[s],
            tri,
            head.uvs[s] if m.get("texture") else None,
            morph_head[:, s],
            kind,
            m["color"],
            m.get("specular", 0.1),
            1.0,
            name in CULLED,
            1.0 if name in JAW_MESHES else 0.0,
        )
    teeth_lower = head.vertices[head.part("teeth_lower").vertex_slice]
    teeth_upper = head.vertices[head.part("teeth_upper").vertex_slice]
    teeth = np.concatenate([teeth_lower, teeth_upper]).astype(np.float64)
    width_x = teeth[:, 0].max() - teeth[:, 0].min()
    mid_y = 0.5 * (teeth_upper[:, 1].min() + teeth_lower[:, 1].max())
    cavity, cavity_tris = bowl((0.0, mid_y, teeth[:, 2].min() + 12.0), (0.46 * width_x, 24.0, 34.0))
    add("cavity", cavity, cavity_tris, None, None, "unlit", CAVITY_COLOR, 0.0, 1.0, False, cavity[:, 1] < mid_y)
    rows, offset, hair_tris = hair_cap(head)
    add(
        "hair",
        head.vertices[rows] + offset,
        hair_tris,
        None,
        morph_head[:, rows],
        "shaded",
        HAIR_COLOR,
        0.12,
        1.0,
        True,
        0.0,
    )
    p = head.part("lashes")
    s = p.vertex_slice
    add(
        "lashes",
        head.vertices[s],
        head.triangles[p.triangle_slice] - s.start,
        None,
        morph_head[:, s],
        "shaded",
        head.materials["lashes"]["color"],
        0.0,
        0.85,
        False,
        0.0,
    )

    morph = np.concatenate(morph_rows, axis=1).astype(np.float32)  # (K + 2, V, 3)
    # The tongue's tip and back weights per vertex: the page moves them by the phone's pose.
    tongue_mesh = next(m for m in meshes if m["name"] == "tongue")
    tongue_rows = slice(tongue_mesh["first_vertex"], tongue_mesh["first_vertex"] + tongue_mesh["vertex_count"])
    tongue_v = head.vertices[head.part("tongue").vertex_slice].astype(np.float64)
    j = head.joints
    tongue_weights = np.zeros((count, 2), np.float32)
    tongue_weights[tongue_rows, 0] = _along(tongue_v, j["tongue_2"], j["tongue_4"])
    tongue_weights[tongue_rows, 1] = _along(tongue_v, j["tongue_3"], j["tongue_1"])
    arrays = {
        "position": np.concatenate(positions),
        "normal": np.concatenate(normals),
        "uv": np.concatenate(uvs),
        "jaw": np.concatenate(jaw),
        "tongue": tongue_weights,
        "index": np.concatenate(index_parts).astype(np.uint32).ravel(),
        "morph": morph,
        "texture": np.ascontiguousarray(head.texture, np.uint8),
    }
    reg = head.registration
    assert reg is not None  # Retargeter refuses a head without one
    corners = head.triangles[reg.triangle[facemesh.CHIN]]
    bary = reg.bary[facemesh.CHIN].astype(np.float64)
    chin_rest = bary @ head.vertices[corners].astype(np.float64)
    chin_morph = np.einsum("c,mcd->md", bary, morph_head[:, corners])
    lips = head.registered_points()[[facemesh.UPPER_LIP_INNER, facemesh.LOWER_LIP_INNER]]
    eyes = {}
    for side in ("left", "right"):
        centre = np.asarray(head.joints[f"eye_{side}"], np.float64)
        gaze = np.asarray(head.joints[f"eye_target_{side}"], np.float64) - centre
        eyes[side] = {"centre": centre.tolist(), "gaze": (gaze / np.linalg.norm(gaze)).tolist()}
    eye_m = head.materials["eye"]
    header: dict = {
        "format": "thinkhead-viewer-mesh",
        "version": 1,
        "vertices": int(count),
        "morphs": int(len(morph)),
        "pcs": int(k),
        "rest_pcs": db.rest_pcs().astype(float).tolist(),
        "blink_morphs": [k, k + 1],
        "meshes": meshes,
        "camera": camera(head),
        "tongue_poses": {k: list(v) for k, v in TONGUE_POSES.items()},
        "jaw_pivot": np.asarray(head.joints["jaw"], float).tolist(),
        "chin_rest": chin_rest.tolist(),
        "chin_morph": chin_morph.tolist(),
        "mouth": lips.mean(0).astype(float).tolist(),
        "eyes": eyes,
        "iris": {
            "radius_mm": float(eye_m["iris_radius_mm"]),
            "pupil_radius_mm": float(eye_m["pupil_radius_mm"]),
            "iris_color": list(eye_m["iris_color"]),
            "pupil_color": list(eye_m["pupil_color"]),
        },
        "texture_size": [int(head.texture.shape[1]), int(head.texture.shape[0])],
        "arrays": {},
    }
    blob = bytearray()
    for name, a in arrays.items():
        while len(blob) % 16:
            blob.append(0)
        header["arrays"][name] = {"dtype": str(a.dtype), "shape": list(a.shape), "offset": len(blob)}
        blob += a.tobytes()
    head_bytes = json.dumps(header, separators=(",", ":")).encode("utf-8")
    head_bytes += b" " * (-len(head_bytes) % 16)
    return MAGIC + struct.pack("<I", len(head_bytes)) + b"\0" * 8 + head_bytes + bytes(blob)


def read_viewer_mesh(data: bytes) -> tuple[dict, dict[str, np.ndarray]]:
    """The header and arrays of `build_viewer_mesh`'s bytes (for tests and other clients)."""
    if data[:4] != MAGIC:
        raise ValueError("not a thinkhead viewer mesh")
    (n,) = struct.unpack("<I", data[4:8])
    header = json.loads(data[16 : 16 + n])
    base = 16 + n
    out = {}
    for name, spec in header["arrays"].items():
        dt = np.dtype(spec["dtype"])
        size = int(np.prod(spec["shape"])) * dt.itemsize
        start = base + spec["offset"]
        out[name] = np.frombuffer(data[start : start + size], dt).reshape(spec["shape"])
    return header, out
