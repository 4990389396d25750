"""glTF 2.0 binary (.glb): the face mesh, morph targets and a morph-weight animation.

Written with the standard library and numpy. The scene has one node with one mesh:

- base POSITION: the mean face (morphs="pcs") or the neutral face (morphs="shapes"), mm;
  NORMAL: area-weighted vertex normals of the base; indices: the mesh triangles wound
  counter-clockwise seen from the front (glTF's front face). Without triangles (a marker set)
  the primitive is drawn as POINTS.
- morphs="pcs" (exact): one target per PC, target_k = basis_k * s_k and weight_k = pc_k / s_k,
  with s_k = sqrt(variance_k) (the database's PC variance, or the variance of pc_k over the
  motion when the motion has none): weights are in standard deviations, mostly within +-3,
  and base + sum_k weight_k target_k = mean + pcs @ basis = the face points.
- morphs="shapes": one target per named shape of the face description, weights from
  `solve_blendshape_weights` (an approximation of the motion).
- one animation, one channel (path "weights"), sampler LINEAR: input = frame times in s from 0
  at the motion's fps, output = the weights of every target per frame.

Mesh units are millimetres; the node has scale 0.001 so that a viewer shows metres (glTF's
unit). asset.extras records fps, units and the morph-weight convention; mesh.extras.targetNames
names the targets.
"""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np

from ...errors import InputError
from ...files import atomic_output
from .blendshapes import shape_matrix, solve_blendshape_weights
from .description import as_description

FLOAT, UINT16, UINT32 = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


class BufferBuilder:
    """The binary chunk of a .glb, its buffer views and accessors, built up array by array."""

    def __init__(self):
        self.blob = bytearray()
        self.views, self.accessors = [], []

    def add(self, arr: np.ndarray, type_: str, component: int, target: int | None = None, minmax: bool = False) -> int:
        while len(self.blob) % 4:
            self.blob.append(0)
        data = np.ascontiguousarray(arr).tobytes()
        view = {"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        self.blob += data
        ncomp = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[type_]
        acc = {
            "bufferView": len(self.views) - 1,
            "componentType": component,
            "count": int(arr.size // ncomp),
            "type": type_,
        }
        if minmax:
            a = np.asarray(arr, dtype=np.float64).reshape(-1, ncomp)
            acc["min"] = [float(v) for v in a.min(axis=0)]
            acc["max"] = [float(v) for v in a.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1

    def add_bytes(self, data: bytes) -> int:
        """Raw bytes (an image) as a buffer view; returns the view's index."""
        while len(self.blob) % 4:
            self.blob.append(0)
        self.views.append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": len(data)})
        self.blob += data
        return len(self.views) - 1


def front_facing(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """The triangles wound counter-clockwise seen from +z (the viewer), flipped if needed."""
    tri = np.asarray(triangles, dtype=np.int64)
    p = points[tri]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    return tri if n[:, 2].sum() >= 0 else tri[:, [0, 2, 1]]


def vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals (N, 3) for counter-clockwise triangles."""
    p = points.astype(np.float64)
    fn = np.cross(p[triangles[:, 1]] - p[triangles[:, 0]], p[triangles[:, 2]] - p[triangles[:, 0]])
    vn = np.zeros_like(p)
    for c in range(3):
        np.add.at(vn, triangles[:, c], fn)
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    vn = np.where(norm > 1e-12, vn / np.maximum(norm, 1e-12), np.array([0.0, 0.0, 1.0]))
    return vn.astype(np.float32)


def pc_scales(motion) -> np.ndarray:
    """s_k = sqrt(variance_k) (database variance, or the motion's own; 1 for a constant PC)."""
    var = motion.variance if motion.variance is not None else motion.pcs.astype(np.float64).var(axis=0)
    s = np.sqrt(np.maximum(var, 0.0))
    return np.where(s > 1e-9, s, 1.0)


def write_glb(path, motion, morphs: str = "pcs", description=None, weights=None):
    """Write the .glb; returns the path. `morphs`: "pcs" (exact) or "shapes" (named shapes)."""
    n = motion.n_points
    if morphs == "pcs":
        base = motion.mean_points.astype(np.float32)
        s = pc_scales(motion)
        targets = (motion.basis.astype(np.float64) * s[:, None]).reshape(-1, n, 3).astype(np.float32)
        w = (motion.pcs.astype(np.float64) / s).astype(np.float32)
        names = [f"pc{j + 1}" for j in range(len(targets))]
        convention = "weight_k = pc_k / s_k, target_k = basis_k * s_k, s_k = sqrt(PC variance)"
    elif morphs == "shapes":
        desc = as_description(description)
        fields, rest = shape_matrix(motion, desc)
        base = rest.astype(np.float32)
        targets = fields.astype(np.float32)
        w = np.asarray(solve_blendshape_weights(motion, desc) if weights is None else weights, np.float32)
        names = desc.shape_names
        convention = f"named shapes of {desc.path}; weights by non-negative least squares"
    else:
        raise InputError(f"glTF morphs must be 'pcs' or 'shapes', got {morphs!r}")
    if w.shape != (motion.n_frames, len(targets)):
        raise InputError(f"glTF weights must be ({motion.n_frames}, {len(targets)}), got {w.shape}")

    b = BufferBuilder()
    attrs = {"POSITION": b.add(base, "VEC3", FLOAT, ARRAY_BUFFER, minmax=True)}
    prim: dict[str, Any] = {"attributes": attrs}
    tri = motion.triangles
    if tri is not None and len(tri):
        tri = front_facing(tri, base)
        attrs["NORMAL"] = b.add(vertex_normals(base, tri), "VEC3", FLOAT, ARRAY_BUFFER)
        itype, icomp = (np.uint16, UINT16) if n < 65535 else (np.uint32, UINT32)
        prim["indices"] = b.add(tri.astype(itype).reshape(-1), "SCALAR", icomp, ELEMENT_ARRAY_BUFFER)
        prim["mode"] = 4
    else:
        prim["mode"] = 0
    prim["targets"] = [{"POSITION": b.add(t, "VEC3", FLOAT, ARRAY_BUFFER, minmax=True)} for t in targets]
    times = (np.arange(motion.n_frames, dtype=np.float64) / motion.fps).astype(np.float32)
    t_acc = b.add(times, "SCALAR", FLOAT, minmax=True)
    w_acc = b.add(w.reshape(-1), "SCALAR", FLOAT)

    doc = {
        "asset": {
            "version": "2.0",
            "generator": "thinkhead-native",
            "extras": {
                "fps": motion.fps,
                "frames": motion.n_frames,
                "units": "mm (node scale 0.001 -> m)",
                "coordinates": "face-local: x right, y up, z toward the viewer",
                "morph_targets": morphs,
                "morph_weights": convention,
            },
        },
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": motion.name, "mesh": 0, "scale": [0.001, 0.001, 0.001]}],
        "meshes": [
            {
                "name": f"{motion.name}_face",
                "primitives": [prim],
                "weights": [0.0] * len(targets),
                "extras": {"targetNames": names},
            }
        ],
        "animations": [
            {
                "name": "speech",
                "samplers": [{"input": t_acc, "output": w_acc, "interpolation": "LINEAR"}],
                "channels": [{"sampler": 0, "target": {"node": 0, "path": "weights"}}],
            }
        ],
    }
    return write_glb_file(path, doc, b)


def write_glb_file(path, doc: dict, b: BufferBuilder):
    """The .glb container (JSON chunk, then the binary chunk of `b`), written atomically."""
    while len(b.blob) % 4:
        b.blob.append(0)
    doc["buffers"] = [{"byteLength": len(b.blob)}]
    doc["bufferViews"], doc["accessors"] = b.views, b.accessors
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * (-len(js) % 4)
    total = 12 + 8 + len(js) + 8 + len(b.blob)
    with atomic_output(path) as tmp, open(tmp, "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, total))
        f.write(struct.pack("<I4s", len(js), b"JSON") + js)
        f.write(struct.pack("<I4s", len(b.blob), b"BIN\x00") + bytes(b.blob))
    return path
