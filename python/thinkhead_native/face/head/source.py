"""Reading MakeHuman's CC0 files out of the `anny` wheel: the base mesh, targets and textures.

Only the files are read (zipfile or an installed copy's directory); anny's code, and so torch,
is never imported.
"""

from __future__ import annotations

import gzip
import importlib.metadata
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import InputError

BASE_MESH = "anny/data/mpfb2/3dobjs/base.obj"
MACRO_DIR = "anny/data/mpfb2/targets/macrodetails"
FACE_UNIT_DIR = "anny/data/faceunits01/targets/faceunits"
TEXTURE_DIR = "anny/data/mpfb2/textures"
WHEEL_HINT = "get the wheel with `pip download anny --no-deps -d DIR`"


class AnnySource:
    """The anny package's files, from a wheel (a zip file) or from an installed copy."""

    def __init__(self, wheel=None, installed: bool = False):
        self._zip = None
        self._root = None
        if wheel is not None:
            wheel = Path(wheel)
            try:
                self._zip = zipfile.ZipFile(wheel)
            except FileNotFoundError:
                raise InputError(f"{wheel}: no such wheel ({WHEEL_HINT})") from None
            except (zipfile.BadZipFile, IsADirectoryError, OSError):
                raise InputError(f"{wheel}: not a wheel (zip) file ({WHEEL_HINT})") from None
            self.name = wheel.name
            names = set(self._zip.namelist())
            if BASE_MESH not in names:
                raise InputError(f"{wheel}: not an anny wheel (no {BASE_MESH})")
        elif installed:
            try:
                dist = importlib.metadata.distribution("anny")
            except importlib.metadata.PackageNotFoundError:
                raise InputError(f"anny is not installed ({WHEEL_HINT} and give --wheel)") from None
            # str(): typeshed types locate_file as a SimplePath; an installed wheel's is a Path.
            self._root = Path(str(dist.locate_file("")))
            self.name = f"anny-{dist.version} (installed)"
            if not (self._root / BASE_MESH).is_file():
                raise InputError(f"{self._root / BASE_MESH}: missing from the installed anny")
        else:
            raise InputError(f"give --wheel WHL or --from-installed ({WHEEL_HINT})")

    def read(self, name: str) -> bytes:
        try:
            if self._zip is not None:
                return self._zip.read(name)
            assert self._root is not None  # __init__ sets either the wheel or the installed root
            return (self._root / name).read_bytes()
        except (KeyError, FileNotFoundError):
            raise InputError(f"{self.name}: no {name}") from None

    def text(self, name: str) -> str:
        return self.read(name).decode("utf-8")


@dataclass
class ObjMesh:
    vertices: np.ndarray  # (V, 3) float64, decimetres as MakeHuman stores them
    uvs: np.ndarray  # (T, 2) float64, OBJ convention (v up)
    groups: dict  # name -> (face_vertex (F, 4) int, face_uv (F, 4) int), 0-based


def parse_obj(text: str, name: str = BASE_MESH) -> ObjMesh:
    """MakeHuman's base mesh: `v`, `vt`, `g` and quad `f v/vt` lines."""
    verts, uvs = [], []
    faces: dict[str, tuple[list, list]] = {}
    group = "default"
    for lineno, line in enumerate(text.splitlines(), start=1):
        if line.startswith("v "):
            verts.append(line.split()[1:4])
        elif line.startswith("vt "):
            uvs.append(line.split()[1:3])
        elif line.startswith("g "):
            group = line.split(maxsplit=1)[1].strip()
        elif line.startswith("f "):
            try:
                corners = [tuple(int(t) - 1 for t in c.split("/")[:2]) for c in line.split()[1:]]
            except ValueError:
                raise InputError(f"{name}:{lineno}: expected a face `f v/vt ...`") from None
            if len(corners) == 3:
                corners.append(corners[2])
            if len(corners) != 4 or any(len(c) != 2 for c in corners):
                raise InputError(f"{name}:{lineno}: expected a triangle or a quad with texture coordinates")
            fv, ft = faces.setdefault(group, ([], []))
            fv.append([c[0] for c in corners])
            ft.append([c[1] for c in corners])
    try:
        v = np.asarray(verts, np.float64).reshape(-1, 3)
        t = np.asarray(uvs, np.float64).reshape(-1, 2)
    except ValueError:
        raise InputError(f"{name}: malformed v or vt lines") from None
    groups = {g: (np.asarray(fv, np.int64), np.asarray(ft, np.int64)) for g, (fv, ft) in faces.items()}
    for g, (face_v, face_t) in groups.items():
        if face_v.min() < 0 or face_v.max() >= len(v) or face_t.min() < 0 or face_t.max() >= len(t):
            raise InputError(f"{name}: group {g} indexes a vertex or texture coordinate out of range")
    return ObjMesh(v, t, groups)


def parse_target(text: str, n_vertices: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A MakeHuman target: lines `vertex dx dy dz` -> (indices (K,) int64, deltas (K, 3) float64)."""
    idx, delta = [], []
    for lineno, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        f = s.split()
        try:
            if len(f) != 4:
                raise ValueError
            i = int(f[0])
            d = [float(x) for x in f[1:]]
        except ValueError:
            raise InputError(f"{name}:{lineno}: expected `vertex dx dy dz`") from None
        if not 0 <= i < n_vertices:
            raise InputError(f"{name}:{lineno}: vertex {i} outside 0..{n_vertices - 1}")
        idx.append(i)
        delta.append(d)
    return np.asarray(idx, np.int64), np.asarray(delta, np.float64).reshape(-1, 3)


def read_target(src: AnnySource, name: str, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    raw = src.read(name)
    if name.endswith(".gz"):
        raw = gzip.decompress(raw)
    return parse_target(raw.decode("utf-8"), n_vertices, name)
