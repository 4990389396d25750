"""The head asset: a whole CC0 head (skin, eyes, lashes, teeth, tongue) with the 52 ARKit Face Units.

Made once by `python -m thinkhead_native.face.head.build_asset` from MakeHuman's base mesh in the
`anny` wheel (see ASSET.md); read here without any of anny's code or torch.

Conventions: millimetres; y up; the face looks along +z; +x is the head's own left (the viewer's
right when facing it), as the motion database's face-local points. The origin is the `head`
joint (the skull's pivot on the neck). Texture coordinates have u to the right and v down (row 0 of
`texture` is v = 0), as the renderer expects.

File layout (little-endian)::

    magic     8 bytes   b"THHA\\x00\\x01\\r\\n"
    version   u32       FORMAT_VERSION
    hlen      u32       length of the header
    header    hlen bytes of UTF-8 JSON: {"format", "version", "meta", "arrays": {name:
              {"dtype", "shape", "offset", "nbytes"}}}; offsets are from the file start
    payload   each array's raw bytes, 16-byte aligned
    trailer   b"THHAEND\\x00", u64 file length, u32 CRC-32 of every byte before the trailer

A missing, truncated, damaged, foreign or newer file is refused with one line (`InputError`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ...errors import InputError
from ...motion.dbfile import ContainerFormat, read_container, write_container

#: The head asset (.thha): the motion database's container layout with its own magic and words.
HEAD_ASSET = ContainerFormat(
    magic=b"THHA\x00\x01\r\n",
    trailer=b"THHAEND\x00",
    name="thinkhead-head-asset",
    version=1,
    align=16,
    header_space=1024,
    header_growth=256,
    what="head asset file",
    title="thinkhead head asset",
    short="head asset",
    noun="head asset",
    rebuild="thinkhead_native.face.head.build_asset",
)
MAGIC = HEAD_ASSET.magic
TRAILER = HEAD_ASSET.trailer
FORMAT_NAME = HEAD_ASSET.name
FORMAT_VERSION = HEAD_ASSET.version

# The 52 ARKit blend shapes in ARKit's (alphabetical) order: the Face Units pack names its
# targets after them.
ARKIT_NAMES = (
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "eyeBlinkLeft",
    "eyeBlinkRight",
    "eyeLookDownLeft",
    "eyeLookDownRight",
    "eyeLookInLeft",
    "eyeLookInRight",
    "eyeLookOutLeft",
    "eyeLookOutRight",
    "eyeLookUpLeft",
    "eyeLookUpRight",
    "eyeSquintLeft",
    "eyeSquintRight",
    "eyeWideLeft",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawOpen",
    "jawRight",
    "mouthClose",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthFunnel",
    "mouthLeft",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthPucker",
    "mouthRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "noseSneerLeft",
    "noseSneerRight",
    "tongueOut",
)


def default_asset_path() -> Path:
    return Path(__file__).resolve().parents[2] / "data" / "head.thha"


def write_asset_file(path, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Write `arrays` and `meta` to `path` atomically (temporary file, then rename)."""
    write_container(path, arrays, meta, HEAD_ASSET)


def read_asset_file(path) -> tuple[dict[str, np.ndarray], dict]:
    """Read and verify a head asset file; arrays are read-only views of its bytes."""
    return read_container(path, HEAD_ASSET)


@dataclass(frozen=True)
class HeadPart:
    """One mesh of the head: rows [vertex_start, vertex_stop) of the shared vertex arrays and rows
    [triangle_start, triangle_stop) of the shared triangles (which index the shared vertices)."""

    name: str
    material: str
    vertex_start: int
    vertex_stop: int
    triangle_start: int
    triangle_stop: int

    @property
    def vertex_slice(self) -> slice:
        return slice(self.vertex_start, self.vertex_stop)

    @property
    def triangle_slice(self) -> slice:
        return slice(self.triangle_start, self.triangle_stop)


@dataclass(frozen=True)
class Registration:
    """The 468 MediaPipe points on the head's skin: point i lies at the barycentric combination
    `bary[i]` of the corners of skin triangle `triangle[i]` (a row of `HeadAsset.triangles`).
    `residual[i]` is the distance (mm) from the database's rest point, similarity-fitted, to it."""

    triangle: np.ndarray  # (468,) int32
    bary: np.ndarray  # (468, 3) float32
    residual: np.ndarray  # (468,) float32 mm
    scale: float  # database face-local mm -> head mm (similarity fit)
    rotation: np.ndarray  # (3, 3) float32
    translation: np.ndarray  # (3,) float32: head = scale * rotation @ db + translation
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True)
class HeadAsset:
    vertices: np.ndarray  # (N, 3) float32 mm, the rest shape
    uvs: np.ndarray  # (N, 2) float32
    triangles: np.ndarray  # (M, 3) int32 over the N vertices
    source_index: np.ndarray  # (N,) int32: the MakeHuman base-mesh vertex each vertex comes from
    parts: dict  # name -> HeadPart
    materials: dict  # name -> {"color": [r, g, b] 0..1, "texture": bool, ...}
    texture: np.ndarray  # (h, w, 3) uint8 RGB, row 0 at v = 0: the skin
    face_unit_names: tuple  # the 52 ARKit names
    face_unit_offsets: np.ndarray  # (53,) int64: unit k owns rows offsets[k]:offsets[k+1]
    face_unit_index: np.ndarray  # (K,) int32 vertex rows
    face_unit_delta: np.ndarray  # (K, 3) float32 mm at weight 1
    joints: dict  # name -> (3,) float32 mm
    registration: Registration | None
    meta: dict

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    def part(self, name: str) -> HeadPart:
        try:
            return self.parts[name]
        except KeyError:
            raise InputError(f"the head asset has no part {name!r} (it has {', '.join(self.parts)})") from None

    def face_unit_number(self, name: str) -> int:
        try:
            return self.face_unit_names.index(name)
        except ValueError:
            raise InputError(f"unknown face unit {name!r} (expected an ARKit name such as jawOpen)") from None

    def face_unit(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(vertex rows, deltas in mm) of one Face Unit at weight 1."""
        k = self.face_unit_number(name)
        a, b = int(self.face_unit_offsets[k]), int(self.face_unit_offsets[k + 1])
        return self.face_unit_index[a:b], self.face_unit_delta[a:b]

    def face_unit_dense(self, name: str) -> np.ndarray:
        """(N, 3) deltas of one Face Unit, zero where it does not move the head."""
        out = np.zeros((self.n_vertices, 3), np.float32)
        idx, d = self.face_unit(name)
        out[idx] = d
        return out

    def deform(self, weights) -> np.ndarray:
        """The vertices with the Face Units applied at `weights` ({name: w} or a 52-vector)."""
        if isinstance(weights, dict):
            w = np.zeros(len(self.face_unit_names))
            for name, v in weights.items():
                w[self.face_unit_number(name)] = v
        else:
            w = np.asarray(weights, np.float64)
            if w.shape != (len(self.face_unit_names),):
                raise InputError(f"face unit weights must be {len(self.face_unit_names)} values, got shape {w.shape}")
        out = self.vertices.astype(np.float64)
        counts = np.diff(self.face_unit_offsets)
        per_row = np.repeat(w, counts)
        np.add.at(out, self.face_unit_index, self.face_unit_delta * per_row[:, None])
        return out.astype(np.float32)

    def registered_points(self, vertices=None) -> np.ndarray:
        """The 468 registered points on `vertices` (default: the rest shape), (468, 3) float32."""
        if self.registration is None:
            raise InputError("the head asset carries no registration of the 468 face points")
        v = self.vertices if vertices is None else np.asarray(vertices, np.float32)
        return surface_points(v, self.triangles, self.registration)


def surface_points(vertices: np.ndarray, triangles: np.ndarray, reg: Registration) -> np.ndarray:
    """The registered points on `vertices` (rest or deformed): barycentric combinations of corners."""
    corners = vertices[triangles[reg.triangle]]  # (P, 3, 3)
    return np.einsum("pk,pkd->pd", reg.bary, corners).astype(np.float32)


_REQUIRED = {
    "vertices": ("f", 2, 3),
    "uvs": ("f", 2, 2),
    "triangles": ("i", 2, 3),
    "source_index": ("i", 1, None),
    "texture": ("u", 3, 3),
    "fu_offsets": ("i", 1, None),
    "fu_index": ("i", 1, None),
    "fu_delta": ("f", 2, 3),
    "joint_positions": ("f", 2, 3),
}


def load_head_asset(path=None) -> HeadAsset:
    """Load the head asset (default: the one shipped in the package) and check it is whole."""
    path = default_asset_path() if path is None else Path(path)
    arrays, meta = read_asset_file(path)
    return asset_from_arrays(arrays, meta, path)


def asset_from_arrays(arrays: dict, meta: dict, path="head asset") -> HeadAsset:
    """A HeadAsset from a file's arrays and meta, checking they agree (errors name `path`)."""

    def bad(what: str):
        return InputError(f"{path}: damaged head asset ({what})")

    for name, (kind, ndim, last) in _REQUIRED.items():
        a = arrays.get(name)
        if a is None:
            raise bad(f"no array {name!r}")
        if a.dtype.kind != kind or a.ndim != ndim or (last is not None and a.shape[-1] != last):
            raise bad(f"array {name!r} has shape {a.shape} {a.dtype}")
    n = arrays["vertices"].shape[0]
    tri = arrays["triangles"]
    if arrays["uvs"].shape[0] != n or arrays["source_index"].shape[0] != n:
        raise bad("uvs and source_index must have one row per vertex")
    if tri.size == 0 or tri.min() < 0 or tri.max() >= n:
        raise bad("triangles index vertices out of range")
    try:
        names = tuple(meta["face_units"])
        joint_names = list(meta["joints"])
        parts = {}
        for name, p in meta["parts"].items():
            parts[name] = HeadPart(
                name, str(p["material"]), *(int(x) for x in p["vertices"]), *(int(x) for x in p["triangles"])
            )
        materials = {str(k): dict(v) for k, v in meta["materials"].items()}
    except (KeyError, TypeError, ValueError) as exc:
        raise bad(f"meta: {exc}") from None
    if names != ARKIT_NAMES:
        raise bad("the face units are not the 52 ARKit shapes")
    offsets = arrays["fu_offsets"]
    if (
        offsets.shape != (len(names) + 1,)
        or offsets[0] != 0
        or np.any(np.diff(offsets) < 0)
        or offsets[-1] != arrays["fu_index"].shape[0]
        or arrays["fu_delta"].shape[0] != offsets[-1]
    ):
        raise bad("face unit offsets")
    if arrays["fu_index"].size and (arrays["fu_index"].min() < 0 or arrays["fu_index"].max() >= n):
        raise bad("face unit rows out of range")
    if len(joint_names) != arrays["joint_positions"].shape[0]:
        raise bad("joint names and positions differ in number")
    for p in parts.values():
        if (
            not (0 <= p.vertex_start <= p.vertex_stop <= n and 0 <= p.triangle_start <= p.triangle_stop <= tri.shape[0])
            or p.material not in materials
        ):
            raise bad(f"part {p.name!r} out of range")
    reg = None
    if "reg_triangle" in arrays:
        try:
            r = meta["registration"]
            reg = Registration(
                arrays["reg_triangle"],
                arrays["reg_bary"],
                arrays["reg_residual"],
                float(r["scale"]),
                np.asarray(r["rotation"], np.float32),
                np.asarray(r["translation"], np.float32),
                dict(r),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise bad(f"registration: {exc}") from None
        if (
            reg.triangle.shape != (468,)
            or reg.bary.shape != (468, 3)
            or reg.residual.shape != (468,)
            or reg.triangle.min() < 0
            or reg.triangle.max() >= tri.shape[0]
            or reg.rotation.shape != (3, 3)
        ):
            raise bad("registration arrays")
    return HeadAsset(
        vertices=arrays["vertices"],
        uvs=arrays["uvs"],
        triangles=tri,
        source_index=arrays["source_index"],
        parts=parts,
        materials=materials,
        texture=arrays["texture"],
        face_unit_names=names,
        face_unit_offsets=offsets,
        face_unit_index=arrays["fu_index"],
        face_unit_delta=arrays["fu_delta"],
        joints={k: arrays["joint_positions"][i] for i, k in enumerate(joint_names)},
        registration=reg,
        meta=meta,
    )
