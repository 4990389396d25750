"""glTF 2.0 binary (.glb) of the whole head: its meshes, materials, skin texture and UVs, the 52
ARKit-named morph targets (the head's Face Units) animated with the fitted weights, and the head's
rotation and translation (from the motion's life track) as node animation.

Layout:

- scene 0 = node 0 "thinkhead" (scale 0.001: the asset is in mm, glTF in m) with one child,
  node 1 "head": the mesh, its origin the head joint (the skull's pivot on the neck), so that
  the node's rotation turns the head about it. glTF's axes are the head's own (y up, the face
  looking along +z).
- mesh 0: one primitive a part (skin, eyes, lashes, teeth, tongue), each its own vertices
  (POSITION, NORMAL, TEXCOORD_0 with v down as glTF has it) and material; every primitive has
  the same 52 targets in ARKit order, named in mesh.extras.targetNames (the names Blender,
  three.js and Babylon give the shape keys / morph targets); optionally more after them (the
  residual's correctives, `arkit.residual_correctives`).
- animation 0 "speech": LINEAR samplers over frame times k / fps: the 52 weights of node 1 (all
  in [0, 1]); with a life track also its rotation (unit quaternions) and translation (mm).
- fps and frame range: asset.extras and scene.extras (`fps`, `frame_start` 0, `frame_end`
  F - 1, `frames`); Blender's importer turns scene extras into the scene's custom properties.
  Blender 3.4 itself keys the animation by time at the scene's own frame rate (docs/exports.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ...errors import InputError
from ..head.asset import ARKIT_NAMES, HeadAsset
from ..render.pictures import png_bytes
from .gltf import (
    ARRAY_BUFFER,
    ELEMENT_ARRAY_BUFFER,
    FLOAT,
    UINT16,
    UINT32,
    BufferBuilder,
    vertex_normals,
    write_glb_file,
)

SCALE = 0.001  # mm -> m
COPYRIGHT = "head: MakeHuman/MPFB2 base mesh and skin (CC0 1.0); ARKit Face Units by Mika Suominen (CC0 1.0)"


def head_quaternions(rotation: np.ndarray) -> np.ndarray:
    """(F, 3) [yaw, pitch, roll] rad (motion.life conventions) -> (F, 4) glTF quaternions [x, y, z, w].

    yaw turns the face toward +x (about +y), pitch > 0 lifts it (about -x), roll > 0 tips the top
    of the head toward +x (about -z); applied as R = R_yaw R_pitch R_roll.
    """
    r = np.asarray(rotation, np.float64).reshape(-1, 3)

    def axis_angle(axis, angle):
        q = np.zeros((len(angle), 4))
        q[:, axis] = np.sin(angle / 2)
        q[:, 3] = np.cos(angle / 2)
        return q

    def mul(a, b):  # Hamilton product of [x, y, z, w] quaternions
        ax, ay, az, aw = a.T
        bx, by, bz, bw = b.T
        return np.stack(
            [
                aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw,
                aw * bw - ax * bx - ay * by - az * bz,
            ],
            axis=1,
        )

    q = mul(mul(axis_angle(1, r[:, 0]), axis_angle(0, -r[:, 1])), axis_angle(2, -r[:, 2]))
    q *= np.where(q[:, 3:4] < 0, -1.0, 1.0)  # one hemisphere: no sign flips between frames
    return q


def quaternion_matrix(q: np.ndarray) -> np.ndarray:
    """(4,) [x, y, z, w] unit quaternion -> (3, 3) rotation matrix."""
    x, y, z, w = np.asarray(q, np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def write_head_glb(
    path, head: HeadAsset, weights: np.ndarray, fps: float, life=None, name: str = "thinkhead", extra=None
):
    """Write the whole head's .glb; `weights` (F, 52) in [0, 1] in ARKit order, `life` a LifeTrack
    or None. `extra`: more morph targets after the 52, (names, targets (C, N, 3) mm, weights
    (F, C) in [0, 1]) (e.g. `arkit.Correctives`), or None."""
    w = np.asarray(weights, np.float32)
    if w.ndim != 2 or w.shape[1] != len(ARKIT_NAMES) or len(w) < 1:
        raise InputError(f"head glTF weights must be (frames, {len(ARKIT_NAMES)}), got {w.shape}")
    if tuple(head.face_unit_names) != ARKIT_NAMES:
        raise InputError("the head asset's face units are not the 52 ARKit shapes")
    target_names = list(ARKIT_NAMES)
    dense = np.stack([head.face_unit_dense(n) for n in ARKIT_NAMES])  # (52, N, 3) mm
    if extra is not None:
        extra_names, extra_targets, extra_weights = extra
        extra_targets = np.asarray(extra_targets, np.float32)
        extra_weights = np.asarray(extra_weights, np.float32)
        c = len(extra_names)
        if extra_targets.shape != (c, head.n_vertices, 3) or extra_weights.shape != (len(w), c):
            raise InputError(
                f"extra morph targets must be ({c}, {head.n_vertices}, 3) with weights ({len(w)}, {c}), "
                f"got {extra_targets.shape} and {extra_weights.shape}"
            )
        if set(extra_names) & set(ARKIT_NAMES) or len(set(extra_names)) != c:
            raise InputError("extra morph targets need names of their own")
        target_names += list(extra_names)
        dense = np.concatenate([dense, extra_targets])
        w = np.concatenate([w, extra_weights], axis=1)
    if (w < 0).any() or (w > 1).any() or not np.isfinite(w).all():
        raise InputError("head glTF weights must be in [0, 1]")
    n_frames = len(w)
    b = BufferBuilder()
    doc: dict[str, Any] = {"materials": [], "textures": [], "images": [], "samplers": []}
    material_index = {}
    for mname, m in head.materials.items():
        colour = [float(c) for c in m.get("color", [0.8, 0.8, 0.8])][:3]
        pbr: dict[str, Any] = {"baseColorFactor": colour + [1.0], "metallicFactor": 0.0, "roughnessFactor": 0.6}
        if m.get("texture") and head.texture is not None and head.texture.size:
            if not doc["images"]:
                view = b.add_bytes(png_bytes(head.texture))
                doc["images"].append({"bufferView": view, "mimeType": "image/png", "name": "skin"})
                doc["samplers"].append({"magFilter": 9729, "minFilter": 9987, "wrapS": 33071, "wrapT": 33071})
                doc["textures"].append({"source": 0, "sampler": 0})
            pbr["baseColorTexture"] = {"index": 0, "texCoord": 0}
            pbr["baseColorFactor"] = [1.0, 1.0, 1.0, 1.0]
        material_index[mname] = len(doc["materials"])
        doc["materials"].append({"name": mname, "pbrMetallicRoughness": pbr, "doubleSided": mname != "skin"})
    if not doc["images"]:
        for key in ("images", "textures", "samplers"):
            del doc[key]

    primitives = []
    for part in head.parts.values():
        rows = part.vertex_slice
        tri = np.asarray(head.triangles[part.triangle_slice], np.int64) - part.vertex_start
        if len(tri) == 0:
            continue
        if tri.min() < 0 or tri.max() >= part.vertex_stop - part.vertex_start:
            raise InputError(f"head part {part.name!r}: its triangles use vertices of another part")
        verts = head.vertices[rows].astype(np.float32)
        itype, icomp = (np.uint16, UINT16) if len(verts) < 65535 else (np.uint32, UINT32)
        attrs = {
            "POSITION": b.add(verts, "VEC3", FLOAT, ARRAY_BUFFER, minmax=True),
            "NORMAL": b.add(vertex_normals(verts, tri), "VEC3", FLOAT, ARRAY_BUFFER),
            "TEXCOORD_0": b.add(head.uvs[rows].astype(np.float32), "VEC2", FLOAT, ARRAY_BUFFER),
        }
        targets = [
            {"POSITION": b.add(np.ascontiguousarray(d[rows]), "VEC3", FLOAT, ARRAY_BUFFER, minmax=True)} for d in dense
        ]
        primitives.append(
            {
                "attributes": attrs,
                "indices": b.add(tri.astype(itype).reshape(-1), "SCALAR", icomp, ELEMENT_ARRAY_BUFFER),
                "material": material_index[part.material],
                "mode": 4,
                "targets": targets,
                "extras": {"part": part.name},
            }
        )

    fps = float(fps)
    times = (np.arange(n_frames, dtype=np.float64) / fps).astype(np.float32)
    t_acc = b.add(times, "SCALAR", FLOAT, minmax=True)
    samplers = [{"input": t_acc, "output": b.add(w.reshape(-1), "SCALAR", FLOAT), "interpolation": "LINEAR"}]
    channels = [{"sampler": 0, "target": {"node": 1, "path": "weights"}}]
    if life is not None:
        track = life.fitted(n_frames)
        quats = head_quaternions(track.head_rotation).astype(np.float32)
        samplers.append({"input": t_acc, "output": b.add(quats, "VEC4", FLOAT), "interpolation": "LINEAR"})
        channels.append({"sampler": 1, "target": {"node": 1, "path": "rotation"}})
        moves = np.asarray(track.head_translation, np.float32)
        samplers.append({"input": t_acc, "output": b.add(moves, "VEC3", FLOAT), "interpolation": "LINEAR"})
        channels.append({"sampler": 2, "target": {"node": 1, "path": "translation"}})

    timing = {"fps": fps, "frame_start": 0, "frame_end": n_frames - 1, "frames": n_frames}
    doc.update(
        {
            "asset": {
                "version": "2.0",
                "generator": "thinkhead-native",
                "copyright": COPYRIGHT,
                "extras": {
                    **timing,
                    "units": "mm (node 0 scale 0.001 -> m)",
                    "morph_targets": "the 52 ARKit blendshapes (the head's Face Units), weights in [0, 1]"
                    + (f", then {len(target_names) - 52} correctives" if len(target_names) > 52 else ""),
                    "head_animation": "node 1 rotation and translation" if life is not None else "none",
                },
            },
            "scene": 0,
            "scenes": [{"name": name, "nodes": [0], "extras": timing}],
            "nodes": [
                {"name": name, "children": [1], "scale": [SCALE, SCALE, SCALE]},
                {"name": "head", "mesh": 0},
            ],
            "meshes": [
                {
                    "name": "head",
                    "primitives": primitives,
                    "weights": [0.0] * len(target_names),
                    "extras": {"targetNames": target_names},
                }
            ],
            "animations": [{"name": "speech", "samplers": samplers, "channels": channels}],
        }
    )
    return write_glb_file(path, doc, b)
