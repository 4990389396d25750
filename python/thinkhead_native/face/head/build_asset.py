"""Build the head asset from the `anny` wheel's CC0 MakeHuman files.

    python -m thinkhead_native.face.head.build_asset --wheel anny-0.6.2-py3-none-any.whl \\
        -o python/thinkhead_native/data/head.thha
    python -m thinkhead_native.face.head.build_asset --from-installed -o ...

(`pip download anny --no-deps -d DIR` fetches the wheel; only its files are read, never its code.)

What it does, in order:
1. parses MakeHuman's base mesh (`anny/data/mpfb2/3dobjs/base.obj`, decimetres, y up, facing +z);
2. applies the adult male shape the way anny combines the macrodetails targets (see
   `macro_target_weights`);
3. cuts the head and neck from the body by a horizontal plane below the neck (faces crossing
   the plane are kept and their lower corners moved onto it, so the cut is one flat ring) and
   keeps the helper meshes of both eyes, the eyelashes, the teeth and the tongue;
4. restricts the 52 Face Units (ARKit-named targets by Mika Suominen) to the kept vertices;
5. paints a small skin texture from MPFB's skin region masks (face, lips, eyelids, ears, the inside
   of the mouth) over the base mesh's texture layout, the eyebrows as hair strokes (their
   surroundings' texture coordinates spread for finer texels) and a patch for the teeth that
   bakes in their gum and the mouth's shade (see ASSET.md);
6. writes millimetres, origin at the `head` joint, with the joints as points (see `asset.py`);
7. registers the motion database's rest face (the 468 MediaPipe points) to the skin and stores the
   correspondences (see `registration.py`; `--database` picks the database, default the shipped one).
"""

from __future__ import annotations

import io
import sys
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from ... import _render
from ...cli import ArgumentParser, main_guard
from ...errors import InputError, UsageError
from ...motion.database import MotionDatabase
from .asset import ARKIT_NAMES, FORMAT_VERSION, asset_from_arrays, default_asset_path, write_asset_file
from .decimate import collapse_edges, grow, surface_error
from .registration import register
from .renderer import HAIRLINE_Y, HAIRLINE_Z
from .retarget import REGION_MM
from .source import BASE_MESH, FACE_UNIT_DIR, MACRO_DIR, TEXTURE_DIR, AnnySource, parse_obj, read_target

MM_PER_DM = 100.0
# The cut sits this far below the `neck` joint (the base of the neck), in decimetres as
# MakeHuman measures: low enough to keep the whole neck, above where the trapezius flares.
CUT_BELOW_NECK_DM = 0.10
TEXTURE_SIZE = 768  # 1.2 mm a texel over the brows: 512 drew them as a staircase of texels

# The helper meshes kept, by part name: OBJ groups and the material they get.
HELPER_PARTS = {
    "eye_left": (("helper-l-eye",), "eye"),
    "eye_right": (("helper-r-eye",), "eye"),
    "lashes": (
        ("helper-l-eyelashes-1", "helper-l-eyelashes-2", "helper-r-eyelashes-1", "helper-r-eyelashes-2"),
        "lashes",
    ),
    "teeth_upper": (("helper-upper-teeth",), "teeth"),
    "teeth_lower": (("helper-lower-teeth",), "teeth"),
    "tongue": (("helper-tongue",), "tongue"),
}
# Not kept: `helper-hair` is MakeHuman's long-hair proxy (strands down over the face), not a cap;
# a hair cap, if wanted, is for the renderer to shade on the scalp.

# Joint points kept: our name -> MakeHuman joint cube (its centre is the joint, as MakeHuman's
# rigs place bones: e.g. the `jaw` bone turns about joint-mouth, its tail is near joint-jaw).
JOINTS = {
    "head": "joint-head",
    "head_top": "joint-head-2",
    "neck": "joint-neck",
    "jaw": "joint-mouth",
    "chin": "joint-jaw",
    "eye_left": "joint-l-eye",
    "eye_right": "joint-r-eye",
    "eye_target_left": "joint-l-eye-target",
    "eye_target_right": "joint-r-eye-target",
    "upperlid_left": "joint-l-upperlid",
    "upperlid_right": "joint-r-upperlid",
    "lowerlid_left": "joint-l-lowerlid",
    "lowerlid_right": "joint-r-lowerlid",
    "tongue_1": "joint-tongue-1",
    "tongue_2": "joint-tongue-2",
    "tongue_3": "joint-tongue-3",
    "tongue_4": "joint-tongue-4",
}

# Linear colours 0..1. The skin's own colour comes from the texture; `color` is its mean.
MATERIALS = {
    "skin": {"color": [0.80, 0.60, 0.50], "texture": True, "specular": 0.15, "shininess": 12.0},
    "eye": {
        "color": [0.93, 0.92, 0.90],
        "texture": False,
        "iris_color": [0.30, 0.20, 0.12],
        "pupil_color": [0.02, 0.02, 0.02],
        "iris_radius_mm": 6.0,
        "pupil_radius_mm": 2.2,
        "specular": 0.9,
        "shininess": 80.0,
    },
    "lashes": {"color": [0.06, 0.05, 0.04], "texture": False, "specular": 0.0, "shininess": 1.0},
    # The teeth's colour, gum and shade inside the mouth baked in: a patch of the skin texture (TEETH_PATCH).
    "teeth": {"color": [0.92, 0.89, 0.80], "texture": True, "specular": 0.4, "shininess": 30.0},
    "tongue": {"color": [0.72, 0.33, 0.33], "texture": False, "specular": 0.3, "shininess": 20.0},
}

# Skin colours painted through MPFB's region masks (sRGB 0..255), in this order.
SKIN_BASE = (218, 172, 150)
SKIN_REGIONS = (
    ("face", (222, 170, 148), 0.6),
    ("ears", (220, 160, 142), 0.7),
    ("eyelids", (196, 150, 132), 0.6),
    ("lips", (188, 112, 108), 0.9),
    ("inside-mouth", (96, 36, 38), 1.0),
)


# The eyebrows, painted into the skin texture over the brow ridge (the wheel has no eyebrow mesh):
# a centre line through these points, each (mm from the eye's centre toward the head's side, mm
# above it, the brow's height there in mm), from the inner end by the nose to the tail; mirrored
# for the right brow. Placed where the Face Units browDown*, browInnerUp and browOuterUp* move the
# skin most, so the brows move with them.
BROW_LINE = (
    (-17.0, 13.5, 7.0),
    (-8.0, 15.5, 6.5),
    (2.0, 16.8, 5.8),
    (12.0, 16.5, 4.6),
    (20.0, 13.5, 3.2),
    (26.0, 9.5, 2.2),
)
BROW_COLOR = (52, 36, 27)  # sRGB: the hair cap's dark brown as the texture renders it
BROW_SUBSAMPLES = 4  # per texel side, for each texel's coverage
BROW_FEATHER_MM = 3.0  # the soft edge's width (the texture has about 1.2 mm a texel there)
# Under the hairs, a faint tint of the brow's flat shape (the skin shows between the hairs, a
# little darker than the forehead); the hairs are drawn over it.
BROW_TINT_OPACITY = 0.35
# The hairs: short, thin, slightly curved strokes rooted in the brow, laid along its growth
# direction, which turns along the brow from up and out at the inner end to sideways and down at
# the tail (degrees from the head's side, counter-clockwise seen from the front, at these
# fractions of the centre line's length). Deterministic: one seed per brow.
BROW_HAIRS = 420  # per brow
BROW_HAIR_SEED = 15
BROW_HAIR_ANGLE = ((0.0, 80.0), (0.12, 68.0), (0.3, 35.0), (0.55, 10.0), (0.8, -8.0), (1.0, -22.0))
BROW_HAIR_LENGTH_MM = (3.5, 7.0)  # uniform between
BROW_HAIR_WIDTH_MM = 0.45  # at the root, tapering to a third of it at the tip
BROW_HAIR_BEND = 0.12  # the tip's sideways offset by the length, toward the tail
BROW_HAIR_COLOR = (34, 24, 18)  # sRGB: darker than the tint, as a hair is against its skin
BROW_GRID_MM = 0.1  # the hairs are drawn on a grid this fine (mm, seen from the front)
# The hairs need finer texels than the skin's 1.2 mm there. Without a seam (rows split at a seam
# are lit by one side's triangles each, and showed as lines): the texture coordinates of the skin
# round both brows are spread out in place, a radial warp in an ellipse about the brows' centre
# (in texture space) that magnifies its inner part by BROW_WARP_GAIN and squeezes the ring round
# it (forehead, temples, lids: plain skin) to fit; the skin's colour is moved with them.
BROW_WARP_RADII = (0.03, 0.17)  # (u, v) half axes of the ellipse; the brows run along v
BROW_WARP_INNER = 0.35  # the magnified part, of the radii
BROW_WARP_GAIN = 2.0


# The teeth are drawn from a patch of the skin texture in a corner that the head's skin does not
# use (the body's legs had it): (u0, v0, u1, v1). MakeHuman's teeth are a wedge along the arch, its
# outer (labial) side from the gum up to the biting edge, its inner (lingual) side sloping back
# into the mouth, in one colour; lit as it is, the inner side and the back teeth shone as brightly
# as the incisors' front. Each tooth vertex's place in the patch says where on the wedge it is
# (along u, `teeth_uvs`) and how deep in the mouth (along v); the patch holds the colour there
# (`paint_teeth`): the gum, the tooth, and the inner side falling into the mouth's shade, darker
# toward the back teeth. A vertex's u: 0 at the outer side's bottom, TEETH_U_TOOTH up the outer
# side where the crown begins, TEETH_U_EDGE at the biting edge, 1 at the inner side's bottom.
TEETH_PATCH = (0.125, 0.79, 0.30, 0.875)
TEETH_U_TOOTH, TEETH_U_EDGE = 0.3, 0.34
TEETH_OUTER_MM = (8.0, 17.0)  # the outer side's rows below (above, the upper teeth) the edge
TEETH_INNER_MM = 11.0  # the inner side's bottom row below the edge
# The colour along u (sRGB), knots (u, light) times TEETH_COLOR, the gum's below TEETH_GUM_U.
TEETH_COLOR = (235, 227, 204)  # MATERIALS["teeth"]["color"]
GUM_COLOR = (168, 82, 84)
TEETH_GUM_U = (0.12, 0.19)  # the gum below the first, the tooth above the second, blended between
TEETH_LIGHT = ((0.0, 1.0), (TEETH_U_EDGE, 1.0), (0.4, 0.92), (0.5, 0.42), (1.0, 0.12))
TEETH_BACK_LIGHT = 0.45  # at the back teeth, of the front's
TEETH_SHADE_TINT = (1.0, 0.62, 0.6)  # the colour's factor in full shade, 1 in full light


def teeth_uvs(vertices_mm: np.ndarray, triangles: np.ndarray, upper: bool) -> np.ndarray:
    """Texture coordinates (K, 2) (v down) in TEETH_PATCH for the vertices (K, 3) mm of one teeth
    helper (its triangles index them): u by the vertex's side of the wedge (its normal against
    the arch's outward direction) and its drop below the biting edge there (the highest vertex
    within 12 mm across; the lowest for the upper teeth), v by its depth in the mouth."""
    v = np.asarray(vertices_mm, np.float64)
    n = _render.vertex_normals(np.ascontiguousarray(v, np.float32), np.ascontiguousarray(triangles, np.int32), 1.0)
    z_back, z_front = v[:, 2].min(), v[:, 2].max()
    outward = np.c_[v[:, 0], np.zeros(len(v)), v[:, 2] - z_back]
    outward /= np.maximum(np.linalg.norm(outward, axis=1, keepdims=True), 1e-9)
    labial = (n * outward).sum(1) > 0.3
    across = np.linalg.norm(v[:, None, [0, 2]] - v[None, :, [0, 2]], axis=2) < 12.0
    height = -v[:, 1] if upper else v[:, 1]
    drop = np.where(across, height[None, :], -np.inf).max(axis=1) - height
    u = np.where(
        labial,
        np.interp(drop, [0.0, *TEETH_OUTER_MM], [TEETH_U_EDGE, TEETH_U_TOOTH, 0.0]),
        np.interp(drop, [0.0, TEETH_INNER_MM], [TEETH_U_EDGE, 1.0]),
    )
    depth = (z_front - v[:, 2]) / max(z_front - z_back, 1e-9)
    u0, v0, u1, v1 = TEETH_PATCH
    pu, pv = 0.06 * (u1 - u0), 0.15 * (v1 - v0)  # the patch's rims repeat its edges, for the filtering
    return np.stack([u0 + pu + u * (u1 - u0 - 2 * pu), v0 + pv + depth * (v1 - v0 - 2 * pv)], axis=1).astype(np.float32)


def paint_teeth(texture: np.ndarray) -> np.ndarray:
    """The texture with the teeth's patch (TEETH_PATCH, see `teeth_uvs`) painted in."""
    out = texture.copy()
    size_v, size_u = out.shape[:2]
    u0, v0, u1, v1 = TEETH_PATCH
    c0, c1 = int(np.floor(u0 * size_u)), int(np.ceil(u1 * size_u))
    r0, r1 = int(np.floor(v0 * size_v)), int(np.ceil(v1 * size_v))
    pu, pv = 0.06 * (u1 - u0), 0.15 * (v1 - v0)
    u = np.clip(((np.arange(c0, c1) + 0.5) / size_u - u0 - pu) / (u1 - u0 - 2 * pu), 0.0, 1.0)
    depth = np.clip(((np.arange(r0, r1) + 0.5) / size_v - v0 - pv) / (v1 - v0 - 2 * pv), 0.0, 1.0)
    knots = np.asarray(TEETH_LIGHT)
    gum = np.clip((u - TEETH_GUM_U[0]) / (TEETH_GUM_U[1] - TEETH_GUM_U[0]), 0.0, 1.0)[:, None]
    light = np.interp(u, *knots.T)[:, None]
    # In shade the colour warms toward the mouth's red (the light there is what the mouth reflects).
    tint = light + (1 - light) * np.asarray(TEETH_SHADE_TINT)
    colour = (gum * np.asarray(TEETH_COLOR) + (1 - gum) * np.asarray(GUM_COLOR)) * light * tint
    shade = np.interp(depth, [0.0, 1.0], [1.0, TEETH_BACK_LIGHT])
    out[r0:r1, c0:c1] = np.clip(np.rint(shade[:, None, None] * colour[None]), 0, 255).astype(np.uint8)
    return out


def macro_target_weights(
    gender: float = 0.0,
    age: float = 2 / 3,
    muscle: float = 0.5,
    weight: float = 0.5,
    height: float = 0.5,
    proportions: float = 0.5,
) -> dict[str, float]:
    """The macrodetails targets and their weights for one phenotype, as anny combines them.

    anny (models/phenotype.py, models/full_model.py) interpolates each phenotype value linearly
    between its anchors (age: newborn, baby, child, young, old at -1/3, 0, 1/3, 2/3, 1; the others
    evenly on 0..1), gives the three races 1/3 each, and weights every target by the product of
    its components' coefficients: universal-{gender}-{age}-{muscle}-{weight},
    {race}-{gender}-{age}, height/{gender}-{age}-{muscle}-{weight}-{height},
    proportions/{gender}-{age}-{muscle}-{weight}-{proportions}. The defaults are anny's (0.5)
    except gender 0 (male) and age 2/3 (young adult); the baby and newborn anchors are left out,
    so the age must be at least child (1/3).
    """

    def coeffs(value, names, anchors):
        value = min(max(value, anchors[0]), anchors[-1])
        out = {}
        for i in range(1, len(anchors)):
            if value <= anchors[i] or i == len(anchors) - 1:
                a = (value - anchors[i - 1]) / (anchors[i] - anchors[i - 1])
                out[names[i - 1]] = 1 - a
                out[names[i]] = a
                break
        return {k: v for k, v in out.items() if v > 0}

    if age < 1 / 3:
        raise InputError(f"age {age:.3f}: the head is built for child (1/3) to old (1) only")
    ages = coeffs(age, ["child", "young", "old"], [1 / 3, 2 / 3, 1.0])
    genders = coeffs(gender, ["male", "female"], [0.0, 1.0])
    muscles = coeffs(muscle, ["minmuscle", "averagemuscle", "maxmuscle"], [0.0, 0.5, 1.0])
    weights = coeffs(weight, ["minweight", "averageweight", "maxweight"], [0.0, 0.5, 1.0])
    heights = coeffs(height, ["minheight", "maxheight"], [0.0, 1.0])
    props = coeffs(proportions, ["idealproportions", "uncommonproportions"], [0.0, 1.0])
    out: dict[str, float] = {}
    for g, wg in genders.items():
        for a, wa in ages.items():
            for race in ("african", "asian", "caucasian"):
                out[f"{race}-{g}-{a}"] = out.get(f"{race}-{g}-{a}", 0.0) + wg * wa / 3
            for mu, wm in muscles.items():
                for we, ww in weights.items():
                    base = wg * wa * wm * ww
                    out[f"universal-{g}-{a}-{mu}-{we}"] = base
                    for h, wh in heights.items():
                        out[f"height/{g}-{a}-{mu}-{we}-{h}"] = base * wh
                    for p, wp in props.items():
                        out[f"proportions/{g}-{a}-{mu}-{we}-{p}"] = base * wp
    return out


def _joint(mesh_vertices: np.ndarray, groups: dict, name: str) -> np.ndarray:
    if name not in groups:
        raise InputError(f"{BASE_MESH}: no group {name}")
    return mesh_vertices[np.unique(groups[name][0])].mean(axis=0)


def _vertex_components(faces: np.ndarray, n: int) -> np.ndarray:
    """(n,) a label per vertex, the same for vertices joined through shared faces (union-find)."""
    parent = np.arange(n)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for f in faces:
        roots = {find(int(v)) for v in f}
        r = min(roots)
        for o in roots:
            parent[o] = r
    return np.array([find(i) for i in range(n)])


def _connected_component(faces: np.ndarray, seed_vertex: int) -> np.ndarray:
    """Mask of the faces connected (through shared vertices) to the faces using `seed_vertex`."""
    labels = _vertex_components(faces, int(faces.max()) + 1)
    return labels[faces[:, 0]] == labels[seed_vertex]


def _quads_to_triangles(quads: np.ndarray) -> np.ndarray:
    """Split each quad (a, b, c, d) into (a, b, c), (a, c, d); a repeated corner (a triangle) drops."""
    tri = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    return tri[keep]


def _decode_mask(src: AnnySource, name: str, size: int) -> np.ndarray:
    """One of MPFB's grey region masks, resized to size x size, 0..1 float (row 0 at the top)."""
    from PIL import Image  # only the build needs an image decoder

    with Image.open(io.BytesIO(src.read(f"{TEXTURE_DIR}/mpfb_{name}.jpg"))) as im:
        grey = im.convert("L").resize((size, size), Image.Resampling.BOX)
        return np.asarray(grey, np.float32) / 255.0


def paint_skin_texture(src: AnnySource, size: int = TEXTURE_SIZE) -> np.ndarray:
    tex: np.ndarray = np.empty((size, size, 3), np.float32)
    tex[:] = SKIN_BASE
    for name, color, strength in SKIN_REGIONS:
        m = _decode_mask(src, name, size)[..., None] * strength
        tex = tex * (1 - m) + np.asarray(color, np.float32) * m
    return np.clip(np.rint(tex), 0, 255).astype(np.uint8)


def _brow_line(eye_centre: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The brow's centre line over the eye at `eye_centre` (BROW_LINE, mirrored for the right
    brow), resampled every 0.25 mm of its length: (arc length (K,), points (K, 2) x, y mm, the
    brow's half height (K,))."""
    side = 1.0 if eye_centre[0] > 0 else -1.0
    ctrl = np.asarray(BROW_LINE, np.float64)
    knots = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ctrl[:, :2], axis=0), axis=1))])
    t = np.arange(0.0, knots[-1] + 1e-9, 0.25)
    line = np.stack(
        [eye_centre[0] + side * np.interp(t, knots, ctrl[:, 0]), eye_centre[1] + np.interp(t, knots, ctrl[:, 1])],
        axis=1,
    )
    return t, line, 0.5 * np.interp(t, knots, ctrl[:, 2])


def _brow_density(points: np.ndarray, eye_centre: np.ndarray) -> np.ndarray:
    """How much eyebrow (0..1) each head-frame point (K, 3) mm carries, for the brow over the eye at
    `eye_centre`: by the point's distance, seen from the front, from the brow's centre line."""
    _, line, half = _brow_line(eye_centre)
    d2 = ((points[:, None, :2] - line[None]) ** 2).sum(-1)
    k = np.argmin(d2, axis=1)
    dist = np.sqrt(d2[np.arange(len(points)), k])
    density = np.clip((half[k] - dist) / BROW_FEATHER_MM + 0.5, 0.0, 1.0)
    return density * (points[:, 2] > eye_centre[2])  # the face's front only, not the skull behind


def brow_hairs(eye_centre: np.ndarray, seed: int = BROW_HAIR_SEED) -> list[tuple[np.ndarray, float]]:
    """The hair strokes of the brow over the eye at `eye_centre`: (polyline (12, 2) x, y mm seen
    from the front, from root to tip; opacity) each. Roots fall more often where the brow is tall
    and in its middle third, nearer its centre line than its edges; each hair points along
    BROW_HAIR_ANGLE at its place (the lower hairs a little more upward, the upper ones a little more
    downward, so they meet along the middle as brows do) with a few degrees of scatter, and bends
    toward the tail; hairs near the centre line are darker."""
    side = 1.0 if eye_centre[0] > 0 else -1.0
    rng = np.random.default_rng([seed, int(side > 0)])
    t, line, half = _brow_line(eye_centre)
    tangent = np.gradient(line, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)
    normal *= np.sign(normal[:, 1:2])  # across the line, upward
    frac = t / t[-1]
    weight = half * np.interp(frac, [0.0, 0.1, 0.45, 0.75, 1.0], [0.7, 1.0, 1.15, 0.85, 0.45])
    k = rng.choice(len(t), size=BROW_HAIRS, p=weight / weight.sum())
    across = np.clip(rng.normal(0.0, 0.5, BROW_HAIRS), -1.0, 1.0)  # -1 the lower edge, 1 the upper
    angle_table = np.asarray(BROW_HAIR_ANGLE)
    angle = np.radians(
        np.interp(frac[k], angle_table[:, 0], angle_table[:, 1]) - 12.0 * across + rng.normal(0.0, 7.0, BROW_HAIRS)
    )
    length = rng.uniform(*BROW_HAIR_LENGTH_MM, BROW_HAIRS) * np.interp(frac[k], [0.0, 0.15, 1.0], [0.7, 1.0, 0.9])
    opacity = np.clip(0.55 + 0.4 * (1.0 - np.abs(across)) + rng.normal(0.0, 0.08, BROW_HAIRS), 0.3, 1.0)
    u = np.linspace(0.0, 1.0, 12)[:, None]
    hairs = []
    for i in range(BROW_HAIRS):
        d = np.array([side * np.cos(angle[i]), np.sin(angle[i])])
        bend = np.array([side * np.sin(angle[i]), -np.cos(angle[i])])  # a quarter turn toward the tail
        mid = line[k[i]] + across[i] * half[k[i]] * normal[k[i]]
        root = mid - 0.4 * length[i] * d  # the stroke's body, not its root, at the sampled place
        ctrl = root + 0.5 * length[i] * d
        tip = root + length[i] * d + BROW_HAIR_BEND * length[i] * bend
        curve = (1 - u) ** 2 * root + 2 * (1 - u) * u * ctrl + u**2 * tip  # quadratic Bezier
        hairs.append((curve, float(opacity[i])))
    return hairs


def brow_hair_layer(eye_centre: np.ndarray, step: float = BROW_GRID_MM) -> tuple[np.ndarray, float, np.ndarray]:
    """The brow's hairs (`brow_hairs`) drawn on a fine grid seen from the front: (the grid's lower
    corner x, y mm, its step mm, the hairs' coverage (rows y, cols x) 0..1). Each hair is a stroke
    BROW_HAIR_WIDTH_MM wide at the root tapering to a third at the tip, with a one-cell soft edge;
    overlapping hairs combine as layers of paint (1 - the product of what each lets through)."""
    hairs = brow_hairs(eye_centre)
    pts = np.concatenate([h for h, _ in hairs])
    lo = pts.min(0) - 1.0
    shape = (np.ceil((pts.max(0) + 1.0 - lo) / step).astype(int) + 1)[::-1]
    through = np.ones(shape, np.float64)
    for curve, opacity in hairs:
        c0, r0 = np.floor((curve.min(0) - BROW_HAIR_WIDTH_MM - lo) / step).astype(int)
        c1, r1 = np.ceil((curve.max(0) + BROW_HAIR_WIDTH_MM - lo) / step).astype(int) + 1
        gx, gy = np.meshgrid(lo[0] + step * np.arange(c0, c1), lo[1] + step * np.arange(r0, r1))
        q = np.stack([gx.ravel(), gy.ravel()], axis=1)
        a, b = curve[:-1], curve[1:]
        ab = b - a
        s = np.clip(((q[:, None] - a[None]) * ab[None]).sum(-1) / (ab**2).sum(-1)[None], 0.0, 1.0)
        dist = np.linalg.norm(q[:, None] - (a[None] + s[..., None] * ab[None]), axis=2)
        j = np.argmin(dist, axis=1)
        along = (j + s[np.arange(len(q)), j]) / len(ab)
        half_width = 0.5 * BROW_HAIR_WIDTH_MM * (1.0 - (2.0 / 3.0) * along)
        cover = np.clip((half_width - dist[np.arange(len(q)), j]) / step + 0.5, 0.0, 1.0)
        through[r0:r1, c0:c1] *= 1.0 - opacity * cover.reshape(gx.shape)
    return lo, step, 1.0 - through


def _lookup(layer: tuple[np.ndarray, float, np.ndarray], xy: np.ndarray) -> np.ndarray:
    """The layer's value at points (K, 2) mm (bilinear; 0 outside)."""
    lo, step, grid = layer
    f = (xy - lo) / step
    c0, r0 = np.floor(f[:, 0]).astype(int), np.floor(f[:, 1]).astype(int)
    fx, fy = f[:, 0] - c0, f[:, 1] - r0
    out = np.zeros(len(xy))
    for dr, dc, w in ((0, 0, (1 - fx) * (1 - fy)), (0, 1, fx * (1 - fy)), (1, 0, (1 - fx) * fy), (1, 1, fx * fy)):
        r, c = r0 + dr, c0 + dc
        ok = (r >= 0) & (r < grid.shape[0]) & (c >= 0) & (c < grid.shape[1])
        out[ok] += w[ok] * grid[r[ok], c[ok]]
    return out


def brow_warp(uv: np.ndarray, centre) -> np.ndarray:
    """Texture coordinates (K, 2) spread about the brows' `centre` (see BROW_WARP_RADII): in the
    ellipse's normalised radius x, x -> GAIN x inside INNER, then linearly to 1 -> 1 (outside,
    unchanged). A bijection of the plane, continuous, so no seam."""
    radii = np.asarray(BROW_WARP_RADII, np.float64)
    d = (np.asarray(uv, np.float64) - centre) / radii
    x = np.linalg.norm(d, axis=1)
    x0, k = BROW_WARP_INNER, BROW_WARP_GAIN
    m = (1 - k * x0) / (1 - x0)
    y = np.where(x < x0, k * x, np.where(x < 1, k * x0 + m * (x - x0), x))
    scale = np.where(x > 1e-12, y / np.maximum(x, 1e-12), k)
    return (centre + d * scale[:, None] * radii).astype(np.float32)


def spread_brow_uvs(uvs: np.ndarray, skin_rows: slice, skin_tris: np.ndarray, vertices_mm: np.ndarray, eyes) -> tuple:
    """The skin's texture coordinates with the brows' surroundings spread (`brow_warp`) about the
    mean coordinate of the rows on the brows' bands: (new uvs (N, 2), the centre). Only the rows
    of the face's texture island move (the brows' lower edges that lie on the lids' islands have
    0.7 mm texels there already); no other island's texel may lie in the ellipse."""
    v = np.asarray(vertices_mm, np.float64)
    rows = np.arange(skin_rows.start, skin_rows.stop)
    on_brow = np.zeros(len(uvs), bool)
    for eye in eyes:
        on_brow[rows] |= _brow_density(v[rows], np.asarray(eye, np.float64)) > 0.5
    # The island: rows joined through skin triangles to the brows' rows.
    roots = _vertex_components(skin_tris, len(uvs))
    ids, counts = np.unique(roots[on_brow], return_counts=True)
    island = roots == ids[np.argmax(counts)]  # the face's (the lids' own islands are finer already)
    on_brow &= island
    centre = uvs[on_brow].astype(np.float64).mean(axis=0)
    inside = np.linalg.norm((uvs - centre) / np.asarray(BROW_WARP_RADII), axis=1) < 1.0 + 1e-6
    inside[: skin_rows.start] = inside[skin_rows.stop :] = False  # the skin's texels alone share the texture
    if (inside & ~island).any():
        raise AssertionError("the brows' texture warp would cover texels of another texture island")
    out = uvs.copy()
    out[island] = brow_warp(uvs[island], centre)
    return out, centre


def _sample(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear texture lookup (K, 3) float at texture coordinates (K, 2) (v down)."""
    size_v, size_u = texture.shape[:2]
    x = np.clip(uv[:, 0] * size_u - 0.5, 0, size_u - 1.001)
    y = np.clip(uv[:, 1] * size_v - 0.5, 0, size_v - 1.001)
    x0, y0 = x.astype(int), y.astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    t = texture.astype(np.float64)
    return (
        t[y0, x0] * (1 - fx) * (1 - fy)
        + t[y0, x0 + 1] * fx * (1 - fy)
        + t[y0 + 1, x0] * (1 - fx) * fy
        + t[y0 + 1, x0 + 1] * fx * fy
    )


def paint_eyebrows(
    texture: np.ndarray,
    vertices_mm: np.ndarray,
    uvs: np.ndarray,
    triangles: np.ndarray,
    eye_centres,
    base_uvs: np.ndarray | None = None,
) -> np.ndarray:
    """The skin texture with both eyebrows painted in: every texel of the skin triangles over a
    brow (their rest positions `vertices_mm`, texture coordinates `uvs`, v down) takes a faint
    tint of the brow's flat shape (`_brow_density`, BROW_TINT_OPACITY) and over it the brow's
    hairs (`brow_hair_layer`), each by its coverage of the texel. Where a vertex's `uvs` differ
    from its `base_uvs`, its triangles' texels first take
    the skin's colour at the base coordinates (`spread_brow_uvs`)."""
    size_v, size_u = texture.shape[:2]
    base = texture.astype(np.float64)
    tint = np.zeros((size_v, size_u), np.float64)
    hair = np.zeros((size_v, size_u), np.float64)
    v = np.asarray(vertices_mm, np.float64)
    base_uvs = uvs if base_uvs is None else base_uvs
    moved = np.any(uvs != base_uvs, axis=1)
    remapped = moved[triangles].any(axis=1)
    layers = [brow_hair_layer(np.asarray(eye, np.float64)) for eye in eye_centres]
    corners = v[triangles]  # (T, 3, 3)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    facing = normal[:, 2] > 0.25 * np.linalg.norm(normal, axis=1)  # not the eye socket's inside
    near = np.zeros(len(triangles), bool)
    for eye in eye_centres:
        _, line, half = _brow_line(np.asarray(eye, np.float64))
        lo, hi = line.min(0) - half.max() - 8.0, line.max(0) + half.max() + 8.0
        near |= (
            (corners[:, :, :2].max(1) > lo).all(1)
            & (corners[:, :, :2].min(1) < hi).all(1)
            & (corners[:, :, 2].max(1) > eye[2])
            & facing
        )
    sub = (np.arange(BROW_SUBSAMPLES) + 0.5) / BROW_SUBSAMPLES
    su, sv = (g.ravel() for g in np.meshgrid(sub, sub))
    for tri, is_remapped in zip(triangles[near | remapped], remapped[near | remapped]):
        q = uvs[tri].astype(np.float64) * [size_u, size_v]  # texel units
        c0, r0 = np.floor(q.min(0) - 1).astype(int)
        c1, r1 = np.ceil(q.max(0) + 1).astype(int)
        cols, rows = np.meshgrid(np.arange(max(c0, 0), min(c1, size_u)), np.arange(max(r0, 0), min(r1, size_v)))
        m = np.array([q[1] - q[0], q[2] - q[0]]).T
        if abs(np.linalg.det(m)) < 1e-9 or cols.size == 0:
            continue
        # Each texel's coverage: averaged over SUB x SUB samples in it (a box filter, so the
        # bilinear lookup shows a soft edge, not a staircase of texels).
        pix = np.stack([cols.ravel()[:, None] + su, rows.ravel()[:, None] + sv], -1).reshape(-1, 2)
        b12 = np.linalg.solve(m, (pix - q[0]).T).T
        bary = np.c_[1 - b12.sum(1), b12]
        # Samples up to about a texel outside the triangle too, so filtering finds no skin seam.
        inside = bary.min(1) > -1.0 / max(np.abs(m).max(), 1.0)
        if not inside.any():
            continue
        r, c = rows.ravel(), cols.ravel()
        if is_remapped:
            seen = inside.reshape(-1, len(su)).any(1)
            colour = _sample(texture, bary[inside] @ base_uvs[tri].astype(np.float64))
            acc = np.zeros((len(pix), 3))
            acc[inside] = colour
            n_in = inside.reshape(-1, len(su)).sum(1)
            mean = acc.reshape(-1, len(su), 3).sum(1) / np.maximum(n_in, 1)[:, None]
            base[r[seen], c[seen]] = mean[seen]
        p = bary[inside] @ v[tri]
        for eye, layer in zip(eye_centres, layers):
            eye = np.asarray(eye, np.float64)
            dens, strokes = np.zeros(len(pix)), np.zeros(len(pix))
            dens[inside] = _brow_density(p, eye)
            strokes[inside] = _lookup(layer, p[:, :2]) * (p[:, 2] > eye[2])
            tint[r, c] = np.maximum(tint[r, c], dens.reshape(-1, len(su)).mean(1))
            hair[r, c] = np.maximum(hair[r, c], strokes.reshape(-1, len(su)).mean(1))
    out = base
    for alpha, color in ((BROW_TINT_OPACITY * tint, BROW_COLOR), (hair, BROW_HAIR_COLOR)):
        a = alpha[..., None]
        out = out * (1 - a) + np.asarray(color, np.float64) * a
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


def build_head(
    src: AnnySource, cut_below_neck_dm: float = CUT_BELOW_NECK_DM, texture_size: int = TEXTURE_SIZE, log=print
) -> tuple[dict, dict]:
    """The asset's arrays and meta (see asset.py) from the anny files in `src`."""
    mesh = parse_obj(src.text(BASE_MESH))
    n = len(mesh.vertices)
    shaped = mesh.vertices.copy()
    weights = macro_target_weights()
    for name, w in sorted(weights.items()):
        idx, delta = read_target(src, f"{MACRO_DIR}/{name}.target.gz", n)
        shaped[idx] += w * delta

    joints_dm = {ours: _joint(shaped, mesh.groups, theirs) for ours, theirs in JOINTS.items()}
    cut_y = joints_dm["neck"][1] - cut_below_neck_dm

    # Skin: the body's faces that reach above the cut, in the piece joined to the head.
    body_v, body_t = mesh.groups["body"]
    reach = (shaped[body_v, 1] > cut_y).any(axis=1)
    head_seed = int(body_v[reach][np.argmax(shaped[body_v[reach], 1].max(axis=1)), 0])
    cand = np.flatnonzero(reach)
    cand = cand[_connected_component(body_v[cand], head_seed)]
    part_faces = {"skin": (body_v[cand], body_t[cand], "skin")}
    for part, (groups, material) in HELPER_PARTS.items():
        fv = np.concatenate([mesh.groups[g][0] for g in groups])
        ft = np.concatenate([mesh.groups[g][1] for g in groups])
        keep = (shaped[fv, 1] > cut_y).all(axis=1)
        part_faces[part] = (fv[keep], ft[keep], material)

    # One vertex per (position, texture coordinate) pair, part by part.
    verts, uvs, source, tris = [], [], [], []
    parts: dict[str, dict[str, Any]] = {}  # name -> material, [first, end) vertices and triangles
    nv = nt = 0
    for part, (fv, ft, material) in part_faces.items():
        pairs, inverse = np.unique(np.stack([fv.ravel(), ft.ravel()], axis=1), axis=0, return_inverse=True)
        inverse = inverse.reshape(fv.shape) + nv
        t = _quads_to_triangles(inverse)
        verts.append(shaped[pairs[:, 0]])
        uvs.append(mesh.uvs[pairs[:, 1]])
        source.append(pairs[:, 0])
        tris.append(t)
        parts[part] = {"material": material, "vertices": [nv, nv + len(pairs)], "triangles": [nt, nt + len(t)]}
        nv += len(pairs)
        nt += len(t)
    verts = np.concatenate(verts)
    source = np.concatenate(source)
    uvs = np.concatenate(uvs)
    tris = np.concatenate(tris)
    # The flat cut: skin corners below the plane move onto it.
    skin = slice(*parts["skin"]["vertices"])
    below = verts[skin, 1] < cut_y
    verts[skin][below, 1] = cut_y  # a basic slice: a view, so this writes verts
    log(
        f"shape: {len(weights)} macro targets; cut at y = {(cut_y - joints_dm['head'][1]) * MM_PER_DM:.0f} mm "
        f"({cut_below_neck_dm * MM_PER_DM:.0f} mm below the neck joint), {int(below.sum())} skin vertices moved onto it"
    )

    origin = joints_dm["head"]
    vertices_mm = ((verts - origin) * MM_PER_DM).astype(np.float32)
    joints_mm = {k: ((v - origin) * MM_PER_DM).astype(np.float32) for k, v in joints_dm.items()}
    uvs = np.stack([uvs[:, 0], 1.0 - uvs[:, 1]], axis=1).astype(np.float32)  # v down

    # Face Units, restricted to the kept vertices: rows whose source vertex the unit moves.
    rows_of_source: dict[int, list[int]] = {}
    for row, s in enumerate(source):
        rows_of_source.setdefault(int(s), []).append(row)
    offsets, fu_index, fu_delta, dropped = [0], [], [], 0.0
    for name in ARKIT_NAMES:
        idx, delta = read_target(src, f"{FACE_UNIT_DIR}/{name}.target", n)
        rows, ds = [], []
        for i, d in zip(idx, delta):
            r = rows_of_source.get(int(i))
            if r is None:
                dropped = max(dropped, float(np.linalg.norm(d)))
                continue
            if np.any(d != 0):
                rows.extend(r)
                ds.extend([d] * len(r))
        fu_index.extend(rows)
        fu_delta.extend(ds)
        offsets.append(len(fu_index))
    log(f"face units: 52, {offsets[-1]} vertex deltas; largest delta outside the head {dropped * MM_PER_DM:.2f} mm")

    for name in ("teeth_upper", "teeth_lower"):
        (r0, r1), (t0, t1) = parts[name]["vertices"], parts[name]["triangles"]
        uvs[r0:r1] = teeth_uvs(vertices_mm[r0:r1], tris[t0:t1] - r0, upper=name == "teeth_upper")
    # The teeth's patch must lie where no skin texel is; the brows' surroundings spread out.
    eyes = [joints_mm["eye_left"], joints_mm["eye_right"]]
    skin_rows = slice(*parts["skin"]["vertices"])
    skin_tris = tris[slice(*parts["skin"]["triangles"])]
    u0, v0, u1, v1 = TEETH_PATCH
    margin = 4.0 / texture_size
    su, sv = uvs[skin_rows].T
    if ((su > u0 - margin) & (su < u1 + margin) & (sv > v0 - margin) & (sv < v1 + margin)).any():
        raise AssertionError(f"the teeth's texture patch {TEETH_PATCH} overlaps the skin's texture")
    base_uvs = uvs.copy()
    uvs, _ = spread_brow_uvs(uvs, skin_rows, skin_tris, vertices_mm, eyes)
    texture = paint_teeth(paint_skin_texture(src, texture_size))
    texture = paint_eyebrows(texture, vertices_mm, uvs, skin_tris, eyes, base_uvs)
    arrays = {
        "vertices": vertices_mm,
        "uvs": uvs,
        "triangles": tris.astype(np.int32),
        "source_index": source.astype(np.int32),
        "texture": texture,
        "fu_offsets": np.asarray(offsets, np.int64),
        "fu_index": np.asarray(fu_index, np.int32),
        "fu_delta": (np.asarray(fu_delta, np.float64).reshape(-1, 3) * MM_PER_DM).astype(np.float32),
        "joint_positions": np.stack(list(joints_mm.values())),
    }
    meta = {
        "units": "mm",
        "coordinates": "y up, the face looks along +z, +x is the head's own left (the viewer's right); "
        "origin at the head joint",
        "uv": "u right, v down (row 0 of the texture at v = 0)",
        "source": src.name,
        "source_crc32": {"base.obj": zlib.crc32(src.read(BASE_MESH)) & 0xFFFFFFFF},
        "shape": {
            "phenotype": {"gender": 0.0, "age": 2 / 3, "muscle": 0.5, "weight": 0.5, "height": 0.5, "proportions": 0.5},
            "targets": weights,
        },
        "cut_y_mm": float((cut_y - origin[1]) * MM_PER_DM),
        "parts": parts,
        "materials": MATERIALS,
        "face_units": list(ARKIT_NAMES),
        "joints": list(joints_mm),
        "licence": "CC0 1.0: MakeHuman base mesh, targets and MPFB2 masks (Data Collection AB, Joel "
        "Palmius, Jonas Hauquier); Face Units pack by Mika Suominen. See face/head/ASSET.md.",
    }
    log(
        "parts: "
        + ", ".join(
            f"{k} {v['vertices'][1] - v['vertices'][0]} v / {v['triangles'][1] - v['triangles'][0]} t"
            for k, v in parts.items()
        )
    )
    return arrays, meta


def add_registration(arrays: dict, meta: dict, db, log=print) -> dict:
    """Register the database's rest face (468 points) to the head; adds the reg_* arrays and
    meta["registration"]; returns the fit report."""
    head = asset_from_arrays(arrays, meta)
    rest = db.points(db.rest_pcs()[None])[0]
    reg, report = register(head, rest)
    arrays["reg_triangle"] = reg.triangle
    arrays["reg_bary"] = reg.bary
    arrays["reg_residual"] = reg.residual
    meta["registration"] = {
        "scale": reg.scale,
        "rotation": reg.rotation.tolist(),
        "translation": reg.translation.tolist(),
        "mapping": "head mm = scale * rotation @ database face-local mm + translation",
        "database": {
            "file": db.path.name if db.path else None,
            "sentences": db.n_sentences,
            "rest_crc32": zlib.crc32(np.ascontiguousarray(rest, np.float32).tobytes()) & 0xFFFFFFFF,
        },
        "report": report,
    }
    r = report["residual_mm"]
    log(
        f"registration: scale {reg.scale:.4f}, residual at the 468 points mean {r['mean']:.2f} mm, "
        f"p95 {r['p95']:.2f} mm, max {r['max']:.2f} mm"
    )
    return report


# The skin's decimation (see decimate.py): collapses cheaper than this pose-averaged quadric error
# (mm^2) are made outside the frozen face region.
DECIMATE_MAX_ERROR = 8.0
# Frozen as well: skin this near (mm, in height) the hair cap's hairline, where the cap crosses the
# skin and the crossing's smoothness needs the small triangles.
HAIRLINE_BAND_MM = 10.0


def decimate_skin(arrays: dict, meta: dict, max_error: float = DECIMATE_MAX_ERROR, log=print) -> dict:
    """Fewer skin triangles away from the face (after `add_registration`, whose correspondences
    set the face region): quadric edge collapses of the skin outside the region the retargeting
    deforms (skin within retarget.REGION_MM of a correspondence) grown by one ring of vertices,
    so that every triangle touching the region, the correspondences' triangles and the direct
    deformation's Laplacian stay exactly as they were; the cost is summed over the rest and the
    52 Face Units at full weight. Rewrites the arrays and meta["parts"] in place (rows and
    triangles renumbered, Face Unit deltas of removed rows dropped); returns a report."""
    parts = meta["parts"]
    v0, v1 = parts["skin"]["vertices"]
    t0, t1 = parts["skin"]["triangles"]
    vertices, tris = arrays["vertices"], arrays["triangles"]
    n = len(vertices)
    skin_tris = tris[t0:t1] - v0
    rest = vertices[v0:v1].astype(np.float64)
    # The poses: the rest and each Face Unit at weight 1, over the skin's rows.
    offsets, fu_index, fu_delta = arrays["fu_offsets"], arrays["fu_index"], arrays["fu_delta"]
    poses = np.repeat(rest[None], len(offsets), axis=0)
    for k in range(len(offsets) - 1):
        rows, d = fu_index[offsets[k] : offsets[k + 1]], fu_delta[offsets[k] : offsets[k + 1]]
        on = (rows >= v0) & (rows < v1)
        poses[k + 1, rows[on] - v0] += d[on]
    corr = np.einsum(
        "pk,pkd->pd", arrays["reg_bary"].astype(np.float64), vertices[tris[arrays["reg_triangle"]]].astype(np.float64)
    )
    near = np.min(np.linalg.norm(rest[:, None, :] - corr[None], axis=2), axis=1)
    line = np.interp(rest[:, 2], HAIRLINE_Z, HAIRLINE_Y)
    frozen = grow(near < REGION_MM, skin_tris, 1) | (np.abs(rest[:, 1] - line) < HAIRLINE_BAND_MM)
    kept, new_skin, origin = collapse_edges(poses, skin_tris, frozen, max_error)
    err = surface_error(poses, kept, new_skin)

    # Renumber: the skin's kept rows in their order, then every other part's rows.
    keep_rows = np.ones(n, bool)
    keep_rows[v0:v1] = kept
    row_map = np.cumsum(keep_rows) - 1
    new_tri_index = -np.ones(len(tris), np.int64)
    new_tri_index[t0 + origin] = t0 + np.arange(len(origin))
    shift = (t1 - t0) - len(origin)
    new_tri_index[t1:] = np.arange(t1, len(tris)) - shift
    new_tris = np.concatenate([tris[:t0], new_skin + v0, tris[t1:]])
    reg = arrays["reg_triangle"]
    unchanged = (new_tris[new_tri_index[reg]] == tris[reg]).all() and (new_tri_index[reg] >= 0).all()
    if not unchanged:
        raise AssertionError("the decimation touched a registered triangle")
    arrays["triangles"] = row_map[new_tris].astype(np.int32)
    arrays["reg_triangle"] = new_tri_index[reg].astype(np.int32)
    for name in ("vertices", "uvs", "source_index"):
        arrays[name] = arrays[name][keep_rows]
    on = keep_rows[fu_index]
    counts = [int(on[offsets[k] : offsets[k + 1]].sum()) for k in range(len(offsets) - 1)]
    arrays["fu_offsets"] = np.concatenate([[0], np.cumsum(counts)]).astype(offsets.dtype)
    arrays["fu_index"] = row_map[fu_index[on]].astype(fu_index.dtype)
    arrays["fu_delta"] = fu_delta[on]
    for p in parts.values():
        a, b = p["vertices"]
        p["vertices"] = [int(row_map[a]) if a < n else int(keep_rows.sum()), int(row_map[b - 1]) + 1]
        a, b = p["triangles"]
        p["triangles"] = [int(a - (shift if a >= t1 else 0)), int(b - (shift if b > t0 else 0))]
    report = {
        "max_error_mm2": max_error,
        "skin_vertices": [int(v1 - v0), int(kept.sum())],
        "skin_triangles": [int(t1 - t0), len(new_skin)],
        "frozen_vertices": int(frozen.sum()),
        "face_region_vertices": int((near < REGION_MM).sum()),
        "removed_vertex_to_surface_mm": {
            "rest": {"mean": float(err[0].mean()), "max": float(err[0].max())},
            "any_pose_max": float(err.max()),
        },
    }
    meta["decimation"] = report
    log(
        f"decimation: skin {t1 - t0} -> {len(new_skin)} triangles, {v1 - v0} -> {int(kept.sum())} vertices "
        f"({int(frozen.sum())} frozen); removed vertices lie {err[0].mean():.2f} mm (max {err[0].max():.2f}) "
        f"from the new surface at rest, at most {err.max():.2f} mm in any Face Unit"
    )
    return report


@main_guard
def main(argv=None) -> int:
    ap = ArgumentParser(
        prog="python -m thinkhead_native.face.head.build_asset",
        description="Build the head asset (head and neck, eyes, lashes, teeth, tongue, the 52 ARKit "
        "Face Units) from the anny wheel's CC0 MakeHuman files.",
    )
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--wheel", type=Path, help="anny wheel (pip download anny --no-deps -d DIR)")
    g.add_argument("--from-installed", action="store_true", help="read an installed anny's files")
    ap.add_argument(
        "-o",
        "--output",
        type=Path,
        default=default_asset_path(),
        help="output file (default: the package's data/head.thha)",
    )
    ap.add_argument("--texture-size", type=int, default=TEXTURE_SIZE, help="skin texture side in pixels")
    ap.add_argument(
        "--database",
        type=Path,
        default=None,
        help="motion database whose rest face is registered to the head (default: the shipped one)",
    )
    args = ap.parse_args(argv)
    if not 16 <= args.texture_size <= 4096:
        raise UsageError(f"--texture-size {args.texture_size}: expected 16..4096")
    src = AnnySource(wheel=args.wheel, installed=args.from_installed)
    log = lambda msg: print(msg, file=sys.stderr)  # noqa: E731
    arrays, meta = build_head(src, texture_size=args.texture_size, log=log)
    add_registration(arrays, meta, MotionDatabase.load(args.database), log=log)
    decimate_skin(arrays, meta, log=log)
    write_asset_file(args.output, arrays, meta)
    log(f"wrote {args.output} ({args.output.stat().st_size / 1e6:.2f} MB, format version {FORMAT_VERSION})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
