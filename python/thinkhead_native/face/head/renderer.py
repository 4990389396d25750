"""The whole head drawn with a material per part: head vertices (N, 3) a frame -> RGB images.

    head = load_head_asset()
    with HeadRenderer(head, 640, 480) as r:
        img = r.render(vertices)                    # (N, 3) mm, e.g. Retargeter.frame(...).vertices
        img = r.render(vertices, phone="TH")        # the tongue placed for the phone

The C++ renderer (`thinkhead_native._render.HeadRenderer`) draws the parts of the asset with
their own materials: the skin with its texture, each eyeball with sclera, iris, pupil and a
corneal highlight shaded about its centre and gaze axis, the teeth, the tongue, the lashes as
translucent dark cards, a dark oral cavity (a bowl made here, behind the teeth) and a short-hair
cap (made here: the asset has none, MakeHuman's hair helper being a long-hair proxy), the skin
of the scalp above a hairline raised 1.5 mm along its normals and shaded dark brown. Below the
hairline the cap's offset turns negative (0.15 mm per mm), so it sinks under the skin and the
visible hairline is where the two surfaces cross: smooth, though the scalp's triangles are big.

What is never seen is not drawn (llvmpipe pays per triangle, seen or not): the skin's triangles
the cap lies over by HAIR_HIDES_MM or more at every corner (`under_hair`); the far sides of the
closed meshes (the skin, the eyeballs, the tongue: `CULLED`); the cavity is a coarse bowl.
For video the skin is drawn at a level of detail (`lod`, `skin_lod`): its triangles coarsened
where no point moves by more than LOD_PX pixels, over the same vertices, shaded with the full
mesh's normals; the pictures (MSAA) and `lod="full"` draw every triangle.

The jaw: the lower teeth, the tongue and the cavity's lower half turn about the asset's `jaw`
joint (the pivot of MakeHuman's jaw bone) by the angle through which the skin's chin (the
registered chin point) has turned about it; the upper teeth stay with the skull. So the teeth
follow whatever opened the mouth (Face Unit weights or the direct deformation).

The tongue, by phone (`TONGUE_POSES`, mm in the head's frame, applied on top of the jaw):
the tip is the tongue's front (weight 0 behind the joint `tongue_2`, rising linearly to 1 at the
mesh's front-most point toward `tongue_4`), the back its rear (0 in front of `tongue_3`, 1 at the
rear-most point toward `tongue_1`).

| phones | pose | tip moves (y up, z forward) | back moves |
|---|---|---|---|
| T D N L | tip up to the ridge behind the upper teeth | y +14, z -2 | - |
| TH DH | tip forward between the teeth | y +4, z +15 | - |
| K G NG | back raised and drawn back to the soft palate | - | y +8, z -4 |
| any other | at rest on the floor of the mouth | - | - |
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from ... import _render, facemesh
from ...cache import cache_dir, cached_arrays
from ...errors import InputError, ToolError
from ..render.context import choose_backend, make_context
from ..render.renderer import BACKGROUND, GLRenderer
from ..render.window import run_realtime
from .asset import HeadAsset
from .decimate import boundary_vertices, collapse_edges, grow

#: The tongue's pose per phone: (tip dy, tip dz, back dy, back dz), mm.
TONGUE_POSES = {
    **dict.fromkeys(("T", "D", "N", "L"), (14.0, -2.0, 0.0, 0.0)),
    **dict.fromkeys(("TH", "DH"), (4.0, 15.0, 0.0, 0.0)),
    **dict.fromkeys(("K", "G", "NG"), (0.0, 0.0, 8.0, -4.0)),
}
CAVITY_COLOR = (0.10, 0.025, 0.03)
CAVITY_RINGS, CAVITY_SEGMENTS = 5, 10
HAIR_COLOR = (0.16, 0.11, 0.08)
#: The hairline: its height (y, mm) as a function of depth (z, mm) on the skull, from the nape to
#: the forehead; the cap lies HAIR_MM over the skin above it and dips under the skin below it.
HAIRLINE_Z = (-120.0, -80.0, -45.0, 0.0, 30.0, 60.0, 90.0)
HAIRLINE_Y = (-45.0, -30.0, 45.0, 75.0, 80.0, 95.0, 105.0)
HAIR_MM = 1.5
HAIR_HIDES_MM = 0.5  # skin triangles with the cap this far over every corner are not drawn
FOVY_DEG = 24.0
PARTS = ("skin", "eye_left", "eye_right", "teeth_upper", "teeth_lower", "tongue", "lashes")
#: The meshes drawn, in order: the asset's parts, then the two made here.
MESHES = (*PARTS, "cavity", "hair")
#: The meshes drawn on the CPU (`software`): all but the eyes, whose per-pixel shading stays GL's.
SOFTWARE = ("skin", "teeth_upper", "teeth_lower", "tongue", "cavity", "hair")
# Closed meshes wound outward: their far sides are skipped (half the skin's triangles).
CULLED = ("skin", "eye_left", "eye_right", "tongue")
#: The skin's level of detail for video (`lod`): its triangles coarsened where no vertex moves by
#: more than LOD_PX pixels (at the nearest skin point, 640x480 framing) in any pose, but
#: for the vertices that must stay: the holes' rims and a ring (lids, mouth opening, neck cut),
#: the lip contours, the silhouette band at the views drawn, the seams (see `skin_lod`).
LOD_PX = 2.0
LOD_LIP_MM = 3.0  # skin rows this near a registered lip-contour point stay
LOD_SILHOUETTE_COS = 0.15  # rows whose rest normal is this near side-on at a view stay
LOD_YAWS = (0.0, 35.0, -35.0)  # the views whose silhouettes stay (video, the pictures)
LOD_VERSION = "1"  # of the rules above: a change to `skin_lod_kept` or `skin_lod` bumps it
#: The video's skin leaves out the triangles never seen (`skin_seen`): from cameras within
#: SEEN_YAW_DEG / SEEN_PITCH_DEG of the front (a grid SEEN_STEP_DEG apart), at rest, with the jaw
#: open and the lids shut, and from five of them with the tongue's poses and with each Face Unit
#: at weight 1, drawn
#: SEEN_SCALE times larger (an odd factor makes every pixel centre of the video one of the larger
#: image's; 1 and a ring keep all that 3 finds, at a ninth of the cost), and SEEN_RINGS rings of
#: neighbours around what was seen kept too (one within SEEN_EYE_MM of an eyeball's centre).
#: Outside those views the whole skin is drawn.
SEEN_YAW_DEG, SEEN_PITCH_DEG, SEEN_STEP_DEG = 40.0, 20.0, 10.0
SEEN_SCALE, SEEN_RINGS, SEEN_EYE_MM = 1, 2, 25.0
SEEN_VERSION = "4"  # of the rules above and `skin_seen`
#: The video's skin is drawn in an order that uses each vertex again soon (`vertex_cache_order`,
#: for a cache of ORDER_CACHE vertices): llvmpipe shades a draw's vertices batch by batch, and
#: the asset's own order (about 2 vertex shadings a triangle in a 32-entry cache) shaded many twice.
ORDER_CACHE = 24
ORDER_VERSION = "1"  # of `vertex_cache_order`
#: Only the skin: the other meshes have too few vertices to gain (the eyes and the tongue: no
#: change in a frame's instructions), the lashes blend in the order drawn and the hair cap, which
#: overlaps itself at the hairline, then differs in a few pixels by a grey level.
_KIND = {"skin": _render.MaterialKind.skin, "eye": _render.MaterialKind.eye}


def rotation_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def look_at(eye, target, up=(0.0, 1.0, 0.0)) -> np.ndarray:
    eye, target, up = (np.asarray(a, np.float64) for a in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fovy_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / np.tan(np.radians(fovy_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def bowl(centre, radii, rings: int = 10, segments: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """The back half (z <= centre) of an ellipsoid, open toward +z: (vertices, triangles)."""
    theta = np.linspace(0.0, np.pi, rings + 1)  # from the top to the bottom
    phi = np.linspace(np.pi, 2 * np.pi, segments + 1)  # the back half: sin(phi) <= 0
    t, p = np.meshgrid(theta, phi, indexing="ij")
    unit = np.stack([np.sin(t) * np.cos(p), np.cos(t), np.sin(t) * np.sin(p)], axis=-1).reshape(-1, 3)
    verts = np.asarray(centre) + unit * np.asarray(radii)
    tris = []
    for i in range(rings):
        for j in range(segments):
            a, b = i * (segments + 1) + j, (i + 1) * (segments + 1) + j
            tris += [(a, b, a + 1), (a + 1, b, b + 1)]
    return verts.astype(np.float32), np.asarray(tris, np.int32)


def phones_at(phones, bounds, times) -> list:
    """The phone spoken at each time (s): phone i spans [bounds[i], bounds[i + 1]); None outside."""
    b = np.asarray(bounds, np.float64)
    t = np.asarray(times, np.float64)
    i = np.searchsorted(b, t, side="right") - 1
    return [phones[k] if 0 <= k < len(phones) else None for k in i]


def _hair_offset(v: np.ndarray) -> np.ndarray:
    """How far (mm) the hair cap lies over the skin at skin vertices `v` (negative: under it)."""
    line = np.interp(v[:, 2], HAIRLINE_Z, HAIRLINE_Y)
    return np.clip((v[:, 1] - line) * 0.15, -3.0, HAIR_MM)


def under_hair(head: HeadAsset) -> np.ndarray:
    """Mask of the skin's triangles that the hair cap covers wholly (it lies at least
    HAIR_HIDES_MM over each corner): they are never seen, so they are not drawn."""
    p = head.part("skin")
    tri = head.triangles[p.triangle_slice] - p.vertex_start
    offset = _hair_offset(head.vertices[p.vertex_slice].astype(np.float64))
    return (offset[tri] >= HAIR_HIDES_MM).all(axis=1)


def hair_cap(head: HeadAsset) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(skin rows, offsets (rows, 3) mm, triangles over the rows) of the hair cap."""
    p = head.part("skin")
    s = p.vertex_slice
    v = head.vertices[s].astype(np.float64)
    tri = head.triangles[p.triangle_slice] - s.start
    n = _render.vertex_normals(np.ascontiguousarray(v, np.float32), np.ascontiguousarray(tri, np.int32), 1.0)
    # One normal per base-mesh vertex: the rows split at texture seams must not open a crack.
    _, weld = np.unique(head.source_index[s], return_inverse=True)
    acc = np.zeros((weld.max() + 1, 3))
    np.add.at(acc, weld, n)
    n = acc[weld] / np.maximum(np.linalg.norm(acc[weld], axis=1, keepdims=True), 1e-12)
    offset = _hair_offset(v)
    keep = (offset[tri] > -3.0).any(axis=1)  # triangles wholly 3 mm under the skin are left out
    used = np.unique(tri[keep])
    local = -np.ones(len(v), np.int64)
    local[used] = np.arange(len(used))
    return (
        used + s.start,
        (offset[used, None] * n[used]).astype(np.float32),
        np.ascontiguousarray(local[tri[keep]], np.int32),
    )


def _skin_poses(head: HeadAsset) -> np.ndarray:
    """The skin's rows at rest and with each Face Unit at weight 1: (53, rows, 3) float64."""
    p = head.part("skin")
    rest = head.vertices[p.vertex_slice].astype(np.float64)
    poses = np.repeat(rest[None], len(head.face_unit_names) + 1, axis=0)
    off, idx, delta = head.face_unit_offsets, head.face_unit_index, head.face_unit_delta
    for k in range(len(head.face_unit_names)):
        rows, d = idx[off[k] : off[k + 1]], delta[off[k] : off[k + 1]]
        on = (rows >= p.vertex_start) & (rows < p.vertex_stop)
        poses[k + 1, rows[on] - p.vertex_start] += d[on]
    return poses


def skin_lod_kept(head: HeadAsset, tris: np.ndarray) -> np.ndarray:
    """The skin rows the level of detail never removes (local to the skin): the rims of its true
    holes (the eyes' and the mouth's openings, the neck's cut) and one ring in, the rows within
    LOD_LIP_MM of the registered lip contours, and the silhouette band (rest normal within
    LOD_SILHOUETTE_COS of side-on from the cameras at LOD_YAWS) and the skin where the hair cap
    crosses it; the seams (open edges) stay by themselves."""
    p = head.part("skin")
    rest = head.vertices[p.vertex_slice].astype(np.float64)
    keep = grow(boundary_vertices(tris, head.source_index[p.vertex_slice]), tris, 1)
    lips = head.registered_points()[list(facemesh.LIPS)].astype(np.float64)
    keep |= np.linalg.norm(rest[:, None] - lips[None], axis=2).min(axis=1) < LOD_LIP_MM
    n = _render.vertex_normals(np.ascontiguousarray(rest, np.float32), np.ascontiguousarray(tris, np.int32), 1.0)
    _, weld = np.unique(head.source_index[p.vertex_slice], return_inverse=True)
    acc = np.zeros((weld.max() + 1, 3))
    np.add.at(acc, weld, n)
    n = acc[weld] / np.maximum(np.linalg.norm(acc[weld], axis=1, keepdims=True), 1e-12)
    for yaw in LOD_YAWS:
        a = np.radians(yaw)
        keep |= np.abs(n @ np.array([np.sin(a), 0.0, np.cos(a)])) < LOD_SILHOUETTE_COS
    # Where the hair cap crosses the skin (its offset between sinking and lying over): the visible
    # hairline is that crossing, drawn against these triangles.
    offset = _hair_offset(rest)
    return keep | ((offset > -3.0) & (offset < HAIR_MM))


def skin_lod(head: HeadAsset, tris: np.ndarray, mm_error: float) -> np.ndarray:
    """The skin's triangles `tris` (local rows) coarsened: quadric half-edge collapses (decimate.py)
    while no removed row's worst-pose quadric error passes `mm_error` mm (squared), the rows of
    `skin_lod_kept` and the open edges left alone; kept rows keep their positions, texture
    coordinates and Face Unit deltas, so the drawn surface follows every frame's vertices.
    Kept in the user cache (`skin_lod_file`): 1-4 s to make on a busy machine."""

    def build():
        keep = skin_lod_kept(head, tris)
        _, out, _ = collapse_edges(_skin_poses(head), tris, keep, mm_error**2, worst_pose=True)
        return {"triangles": np.ascontiguousarray(out, np.int32)}

    def valid(z):
        t = z["triangles"]
        return t.ndim == 2 and t.shape[1] == 3 and t.dtype == np.int32

    path = skin_lod_file(head, tris, mm_error)
    return cached_arrays(path, build, valid, "simplifying the head's skin for video")["triangles"]


def _seen_views(step: float | None = None) -> list[tuple[float, float]]:
    step = SEEN_STEP_DEG if step is None else step
    yaws = np.arange(-SEEN_YAW_DEG, SEEN_YAW_DEG + 1e-9, step)
    pitches = np.arange(-SEEN_PITCH_DEG, SEEN_PITCH_DEG + 1e-9, step)
    return [(float(y), float(p)) for y in yaws for p in pitches]


def skin_seen(head: HeadAsset, tris: np.ndarray, width: int, height: int, backend: str | None = None) -> np.ndarray:
    """Mask of the skin's triangles `tris` (local rows) ever seen in front of the other parts in a
    width x height video (see SEEN_YAW_DEG): a render of the triangles' numbers (the C++
    renderer's `set_ids`) at each pose, SEEN_SCALE times larger. The far sides (culled anyway)
    are never seen. Kept in the user cache (`skin_seen_file`): a few seconds to make."""
    path = skin_seen_file(head, tris, width, height)

    def valid(z):
        return z["seen"].shape == (len(tris),) and z["seen"].dtype == bool

    build = lambda: {"seen": _skin_seen(head, tris, width, height, backend)}  # noqa: E731
    return cached_arrays(path, build, valid, f"finding the skin a {width}x{height} video never shows")["seen"]


def _skin_seen(head: HeadAsset, tris: np.ndarray, width: int, height: int, backend: str | None) -> np.ndarray:
    """`skin_seen`'s work, without the cache."""
    jaw = [head.deform({"jawOpen": w}) for w in (0.35, 0.7, 1.0)]
    blink = head.deform({"eyeBlinkLeft": 1.0, "eyeBlinkRight": 1.0})
    few = [(0.0, 0.0), (-SEEN_YAW_DEG, 0.0), (SEEN_YAW_DEG, 0.0), (0.0, -SEEN_PITCH_DEG), (0.0, SEEN_PITCH_DEG)]
    poses: list[tuple[np.ndarray, list, str | None]] = [(v, _seen_views(), None) for v in (head.vertices, *jaw, blink)]
    # The tongue moves by phone (it hides and shows the mouth's inside): its poses, the jaw open.
    poses += [(v, few, phone) for v in jaw[1:] for phone in ("T", "TH", "K")]
    poses += [(head.deform({name: 1.0}), few, None) for name in head.face_unit_names]
    seen = np.zeros(len(tris), bool)
    mesh = MESHES.index("skin") + 1
    with HeadRenderer(head, SEEN_SCALE * width, SEEN_SCALE * height, backend, _skin_triangles=tris) as r:
        r.native().set_ids(True)
        for v, views, phone in poses:
            for yaw, pitch in views:
                r._frame(yaw, pitch)  # no texture: the numbers are drawn unlit
                img = r.render(v, phone).reshape(-1, 3)
                on = np.flatnonzero(img[:, 0] == mesh)
                seen[img[on, 1].astype(np.int32) | (img[on, 2].astype(np.int32) << 8)] = True
        r._frame(0.0, 0.0)
        front = r.project(head.vertices[head.part("skin").vertex_slice])[tris]
    # A margin: the neighbours (over the welded rows) of what was seen, SEEN_RINGS rings deep, but
    # one ring by the eyeballs (rigid spheres hide the lids' inside whatever the face does, while
    # elsewhere the face's own folds hide it: the mouth's inside, under the jaw, the nostrils).
    skin = head.part("skin").vertex_slice
    _, weld = np.unique(head.source_index[skin], return_inverse=True)
    centres = head.vertices[skin].astype(np.float64)[tris].mean(axis=1)
    by_eye = np.zeros(len(tris), bool)
    for side in ("left", "right"):
        by_eye |= np.linalg.norm(centres - np.asarray(head.joints[f"eye_{side}"]), axis=1) < SEEN_EYE_MM
    margin = seen.copy()
    for k in range(SEEN_RINGS):
        near = np.zeros(weld.max() + 1, bool)
        near[weld[tris[margin]]] = True
        margin = near[weld[tris]].any(axis=1)
        if k == 0:
            seen = margin.copy()
    seen = np.where(by_eye, seen, margin)
    # Only what faces the front view is left out (hidden behind something: the lids' inside
    # behind the eyeballs): the skin facing away from it (under the jaw, behind the ears) turns
    # toward the camera at a slant, in slivers between the views looked from, and costs little.
    e1, e2 = front[:, 1] - front[:, 0], front[:, 2] - front[:, 0]
    seen |= e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] >= 0  # y down: the front faces turn clockwise
    return seen


def skin_seen_file(head: HeadAsset, tris: np.ndarray, width: int, height: int):
    """The cache entry of `skin_seen`: named by a digest of what it depends on."""
    h = hashlib.sha1(SEEN_VERSION.encode())
    for a in (head.vertices, tris, head.triangles, head.source_index, head.face_unit_index, head.face_unit_delta):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr((width, height, SEEN_YAW_DEG, SEEN_PITCH_DEG, SEEN_STEP_DEG, SEEN_SCALE, SEEN_RINGS)).encode())
    h.update(repr((SEEN_EYE_MM, sorted((k, tuple(v)) for k, v in head.joints.items()))).encode())
    # What else hides skin: the hair cap and the cavity, made here.
    h.update(repr((HAIRLINE_Z, HAIRLINE_Y, HAIR_MM, HAIR_HIDES_MM, CAVITY_RINGS, CAVITY_SEGMENTS, FOVY_DEG)).encode())
    return cache_dir() / "head" / f"seen-{h.hexdigest()[:16]}.npz"


def skin_lod_file(head: HeadAsset, tris: np.ndarray, mm_error: float):
    """The cache entry of a level of detail: named by a digest of what it depends on."""
    h = hashlib.sha1(LOD_VERSION.encode())
    for a in (head.vertices, tris, head.source_index, head.face_unit_index, head.face_unit_delta):
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(repr((mm_error, LOD_LIP_MM, LOD_SILHOUETTE_COS, LOD_YAWS)).encode())
    return cache_dir() / "head" / f"lod-{h.hexdigest()[:16]}.npz"


def vertex_cache_order(tris: np.ndarray, cache: int = ORDER_CACHE) -> np.ndarray:
    """An order (a permutation of range(n)) of triangles `tris` (n, 3) in which their vertices come
    again while still among the last `cache` used: Tipsify (Sander, Nehab and Barczak 2007, "Fast
    triangle reordering for vertex locality and reduced overdraw"). Fans around one vertex at a
    time, then moves to the vertex of the fan that will still be cached when its remaining
    triangles are drawn, else to a recent vertex with triangles left, else to the next one."""
    tl = np.asarray(tris, np.int64).tolist()
    if not tl:
        return np.zeros(0, np.int64)
    n_vertices = 1 + max(max(t) for t in tl)
    around: list[list[int]] = [[] for _ in range(n_vertices)]
    for i, t in enumerate(tl):
        for v in t:
            around[v].append(i)
    left = [len(a) for a in around]  # triangles not yet drawn, per vertex
    when = [-(cache + 1)] * n_vertices  # the time a vertex last entered the cache
    drawn = [False] * len(tl)
    order: list[int] = []
    recent: list[int] = []  # the vertices of the triangles drawn, latest last
    now, cursor, fan = cache + 1, 0, tl[0][0]
    while fan >= 0:
        fanned = []
        for i in around[fan]:
            if drawn[i]:
                continue
            drawn[i] = True
            order.append(i)
            for v in tl[i]:
                recent.append(v)
                fanned.append(v)
                left[v] -= 1
                if now - when[v] > cache:  # a miss: the vertex enters the cache
                    when[v] = now
                    now += 1
        fan, best = -1, -1
        for v in fanned:
            if left[v] > 0:
                # Still cached after its remaining triangles (each may bring two new vertices):
                # prefer the one that entered longest ago; otherwise any with triangles left.
                age = now - when[v]
                score = age if age + 2 * left[v] <= cache else 0
                if score > best:
                    fan, best = v, score
        while fan < 0 and recent:
            v = recent.pop()
            if left[v] > 0:
                fan = v
        if fan < 0:
            while cursor < n_vertices and left[cursor] == 0:
                cursor += 1
            fan = cursor if cursor < n_vertices else -1
    return np.asarray(order, np.int64)


def skin_draw_order(tris: np.ndarray, n_first: int) -> np.ndarray:
    """The order the video draws the skin's triangles `tris` in: the first n_first (the seen
    ones) and the rest each put in `vertex_cache_order`, the first still first; a permutation.
    Kept in the user cache (`head/order-*.npz`; some 25 ms to make)."""
    h = hashlib.sha1(ORDER_VERSION.encode())
    h.update(repr(("skin", n_first, ORDER_CACHE)).encode())
    h.update(np.ascontiguousarray(tris, np.int32).tobytes())
    path = cache_dir() / "head" / f"order-{h.hexdigest()[:16]}.npz"

    def build():
        first, rest = vertex_cache_order(tris[:n_first]), n_first + vertex_cache_order(tris[n_first:])
        return {"skin": np.r_[first, rest].astype(np.int64)}

    def valid(z):
        order = z.get("skin")
        return (
            order is not None
            and np.array_equal(np.sort(order), np.arange(len(tris)))
            and np.array_equal(np.sort(order[:n_first]), np.arange(n_first))
        )

    return cached_arrays(path, build, valid, "ordering the head's skin for the vertex cache")["skin"]


def _weights_along(points: np.ndarray, start: np.ndarray, toward: np.ndarray) -> np.ndarray:
    """0 at `start`, 1 at the point farthest along the direction to `toward`, linear between."""
    axis = (toward - start) / np.linalg.norm(toward - start)
    along = (points - start) @ axis
    return np.clip(along / along.max(), 0.0, 1.0)


class HeadRenderer(GLRenderer):
    """Offscreen renderer of the whole head: `render(vertices)` -> (height, width, 3) uint8 RGB.

    yaw_degrees turns the camera about the head's vertical axis (positive: toward the head's
    own left). backend: 'osmesa' or 'glfw' (default $THINKHEAD_GL or 'osmesa'); new_context as
    for `Renderer`. samples: MSAA samples (0 for none). nearest_texture: sample the skin
    texture's nearest texel instead of a bilinear mix (about 5 % of a frame on llvmpipe; the
    level's texels are about a pixel, so it looks the same but for a grey level or two at the
    lips' edge); None: nearest without MSAA (video), bilinear with it (pictures).
    lod: the skin's level of detail: "video" draws the skin coarsened where that moves no point
    by more than about LOD_PX pixels at this size and framing (`skin_lod`; the vertices given
    each frame are all used as they are, only fewer triangles are drawn, shaded with the full
    mesh's normals), "full" every triangle, or a number: that bound in pixels; None (default):
    "video" without MSAA (video), "full" with it (the pictures). At a level of detail the skin
    never seen (`skin_seen`: behind the eyeballs, under the hair cap, ...) is left out from the
    views it was looked for from; hidden=True draws it too (the same picture, slower: a baseline;
    and what a part hidden with the native `set_visible` covered shows only then).
    software: draw the SOFTWARE meshes (and then the lashes) with the C++ rasteriser into what GL
    drew, on the frames read back without MSAA (`set_software`; docs/rendering.md, "The skin on
    the CPU"); None (default): so without MSAA.
    """

    what = "head renderer"

    def __init__(
        self,
        head: HeadAsset,
        width: int = 640,
        height: int = 480,
        backend: str | None = None,
        *,
        samples: int = 0,
        background=BACKGROUND,
        yaw_degrees: float = 0.0,
        new_context=None,
        nearest_texture: bool | None = None,
        lod: str | float | None = None,
        hidden: bool = False,
        software: bool | None = None,
        _skin_triangles: np.ndarray | None = None,
    ):
        if isinstance(lod, str) and lod not in ("video", "full"):
            raise InputError(f"lod must be 'video', 'full' or a number of pixels, got {lod!r}")
        if lod is not None and not isinstance(lod, str) and not (isinstance(lod, (int, float)) and 0 <= lod <= 100):
            raise InputError(f"lod in pixels must be 0..100, got {lod!r}")
        for name, v in (("width", width), ("height", height)):
            if not isinstance(v, (int, np.integer)) or not 1 <= v <= 8192:
                raise InputError(f"{name} must be an integer 1..8192, got {v!r}")
        if head.registration is None:
            raise InputError("the head asset carries no registration of the 468 face points")
        for name in PARTS:
            head.part(name)
        self.head = head
        self.width, self.height = int(width), int(height)
        self.nearest_texture = int(samples) == 0 if nearest_texture is None else bool(nearest_texture)
        self.n_vertices = head.n_vertices
        j = head.joints
        self._pivot = np.asarray(j["jaw"], np.float64)
        self._rest_chin = self._chin(head.vertices)
        self._slices = [head.part(n).vertex_slice for n in PARTS]
        self._rest = head.vertices.astype(np.float64)
        tongue = self._rest[head.part("tongue").vertex_slice]
        self._tip = _weights_along(tongue, j["tongue_2"], j["tongue_4"])
        self._back = _weights_along(tongue, j["tongue_3"], j["tongue_1"])
        lower = self._rest[head.part("teeth_lower").vertex_slice]
        upper = self._rest[head.part("teeth_upper").vertex_slice]
        teeth = np.concatenate([lower, upper])
        width_x = teeth[:, 0].max() - teeth[:, 0].min()
        mid_y = 0.5 * (upper[:, 1].min() + lower[:, 1].max())
        centre = (0.0, mid_y, teeth[:, 2].min() + 12.0)
        # Coarse: one dark colour, unlit, seen only through the lips (llvmpipe pays per triangle).
        self._cavity, cavity_tris = bowl(centre, (0.46 * width_x, 24.0, 34.0), CAVITY_RINGS, CAVITY_SEGMENTS)
        self._cavity_lower = self._cavity[:, 1] < mid_y
        self._hair_rows, self._hair_offset, hair_tris = hair_cap(head)
        covered = under_hair(head)
        skin = head.part("skin")
        self.full_skin_triangles = np.ascontiguousarray(
            head.triangles[skin.triangle_slice][~covered] - skin.vertex_start, np.int32
        )
        self.skin_triangles = self.full_skin_triangles
        if lod is None:
            lod = "video" if int(samples) == 0 else "full"
        self.lod_px = None if lod == "full" else LOD_PX if lod == "video" else float(lod)
        if _skin_triangles is not None:  # `skin_seen`'s renderer: these triangles, as given
            self.lod_px, self.skin_triangles = None, np.ascontiguousarray(_skin_triangles, np.int32)
        if self.lod_px:  # the scalp under the cap is never seen: coarsened without it
            self.skin_triangles = skin_lod(head, self.skin_triangles, self.lod_px / self.px_per_mm())
        #: How many of `skin_triangles` (the seen ones, first) are drawn within the views
        #: `skin_seen` covers (at a level of detail; else all of them).
        self.n_skin_seen = len(self.skin_triangles)
        if self.lod_px and not hidden:
            seen = skin_seen(head, self.skin_triangles, self.width, self.height, backend)
            self.skin_triangles = np.ascontiguousarray(
                np.concatenate([self.skin_triangles[seen], self.skin_triangles[~seen]]), np.int32
            )
            self.n_skin_seen = int(seen.sum())
        if self.lod_px:  # the video's skin in an order for llvmpipe's vertex cache (the same picture)
            order = skin_draw_order(self.skin_triangles, self.n_skin_seen)
            self.skin_triangles = np.ascontiguousarray(self.skin_triangles[order])
        # The parts that only the jaw angle and the phone move, relative to the pivot, and the last
        # frame's (key, arrays): the same angle and pose give the same arrays again.
        self._teeth_upper = np.ascontiguousarray(self._rest[head.part("teeth_upper").vertex_slice], np.float32)
        self._teeth_upper.flags.writeable = False
        self._teeth_lower_c = self._rest[head.part("teeth_lower").vertex_slice] - self._pivot
        self._tongue_c: dict = {}  # per pose (tip dy, tip dz, back dy, back dz)
        self._cavity_lower_c = self._cavity.astype(np.float64)[self._cavity_lower] - self._pivot
        self._jaw_last: tuple | None = None
        # Each eyeball moves rigidly: its motion from rest is the affine map that takes the rest
        # vertices (with a 1) to the frame's, one small product with this pseudo-inverse.
        self._eye_rest = {}
        for side in ("left", "right"):
            eye_v = self._rest[head.part(f"eye_{side}").vertex_slice]
            centre_e = np.asarray(j[f"eye_{side}"], np.float64)
            gaze = np.asarray(j[f"eye_target_{side}"], np.float64) - centre_e
            self._eye_rest[side] = (
                np.linalg.pinv(np.c_[eye_v, np.ones(len(eye_v))]),
                np.r_[centre_e, 1.0],
                gaze / np.linalg.norm(gaze),
            )
        eye = head.materials["eye"]

        bg = tuple(float(c) / 255.0 for c in background)
        self.context = None
        self._r = None
        self.context = (
            make_context(choose_backend(backend), self.width, self.height)
            if new_context is None
            else new_context(self.width, self.height)
        )
        self.backend = self.context.name
        try:
            self.context.make_current()
            r = _render.HeadRenderer(self.context.proc, self.width, self.height, int(samples), bg)
            r.set_texture(np.ascontiguousarray(head.texture))
            self._mesh = {}
            for name, s in zip(PARTS, self._slices):
                p = head.part(name)
                m = head.materials[p.material]
                tris = self.skin_triangles if name == "skin" else head.triangles[p.triangle_slice] - s.start
                tris = np.ascontiguousarray(tris, np.int32)
                uv = np.ascontiguousarray(head.uvs[s], np.float32) if m.get("texture") else None
                # A material with a texture (the skin; the teeth, whose shade is baked into theirs)
                # is drawn with the skin's textured program.
                kind = (
                    _render.MaterialKind.skin if uv is not None else _KIND.get(p.material, _render.MaterialKind.shaded)
                )
                alpha = 0.85 if p.material == "lashes" else 1.0
                self._mesh[name] = r.add_mesh(
                    tris,
                    s.stop - s.start,
                    uv,
                    kind,
                    tuple(m["color"]),
                    float(m.get("specular", 0.1)),
                    alpha,
                    name in CULLED,
                )
            if self.skin_triangles is not self.full_skin_triangles:  # shaded as the full mesh
                r.set_normal_triangles(self._mesh["skin"], self.full_skin_triangles)
            self._mesh["cavity"] = r.add_mesh(
                cavity_tris, len(self._cavity), None, _render.MaterialKind.unlit, CAVITY_COLOR, 0.0, 1.0
            )
            self._mesh["hair"] = r.add_mesh(
                hair_tris, len(self._hair_rows), None, _render.MaterialKind.shaded, HAIR_COLOR, 0.12, 1.0, True
            )
            self.software = int(samples) == 0 if software is None else bool(software)
            for name in SOFTWARE:
                r.set_software(self._mesh[name], self.software)
            self._eye_last: dict = {}  # per side: the eye's last vertices given to set_eye
            self._eye_params = (
                float(eye["iris_radius_mm"]),
                float(eye["pupil_radius_mm"]),
                tuple(eye["iris_color"]),
                tuple(eye["pupil_color"]),
            )
            self._r = r
            self.set_view(yaw_degrees)
        except RuntimeError as exc:
            self.close()
            raise ToolError(f"OpenGL ({self.backend}) head renderer set-up failed: {exc}") from None
        except BaseException:
            self.close()
            raise

    # -- the camera
    def px_per_mm(self, margin: float = 1.08) -> float:
        """Pixels per mm at the skin's nearest point in the front view (`set_view`'s framing)."""
        skin = self._rest[self.head.part("skin").vertex_slice]
        dist = self._distance(margin)
        return 0.5 * self.height / np.tan(np.radians(FOVY_DEG) / 2) / (dist - skin[:, 2].max())

    def _distance(self, margin: float) -> float:
        skin = self._rest[self.head.part("skin").vertex_slice]
        lo, hi = skin.min(0), skin.max(0)
        lo[1] = self.head.joints["chin"][1] - 45.0
        half_h = 0.5 * (hi[1] - lo[1]) * margin
        half_h = max(half_h, 0.5 * (hi[0] - lo[0]) * margin / (self.width / self.height))
        return float(half_h / np.tan(np.radians(FOVY_DEG) / 2) + hi[2])

    def set_view(self, yaw_degrees: float = 0.0, margin: float = 1.08, pitch_degrees: float = 0.0) -> None:
        """Frame the head from the front turned by `yaw_degrees` about its vertical axis (and the
        camera raised by `pitch_degrees` over its centre)."""
        self._frame(yaw_degrees, pitch_degrees, margin)
        self.native().set_texture_level(self.texture_level(), self.nearest_texture)

    def _frame(self, yaw_degrees: float, pitch_degrees: float = 0.0, margin: float = 1.08) -> None:
        skin = self._rest[self.head.part("skin").vertex_slice]
        lo, hi = skin.min(0), skin.max(0)
        lo[1] = self.head.joints["chin"][1] - 45.0  # the neck's top, not its cut
        target = np.array([0.0, 0.5 * (lo[1] + hi[1]), 0.0])
        half_h = 0.5 * (hi[1] - lo[1]) * margin
        aspect = self.width / self.height
        half_h = max(half_h, 0.5 * (hi[0] - lo[0]) * margin / aspect)
        dist = half_h / np.tan(np.radians(FOVY_DEG) / 2) + hi[2]
        a, b = np.radians(yaw_degrees), np.radians(pitch_degrees)
        eye = target + dist * np.array([np.sin(a) * np.cos(b), np.sin(b), np.cos(a) * np.cos(b)])
        self.view = look_at(eye, target)
        self.projection = perspective(FOVY_DEG, aspect, dist * 0.5, dist * 2.0)
        self._target, self._dist = target, float(dist)
        self._camera(self.view)

    def texture_level(self) -> int:
        """The skin texture's mipmap level whose texels are about a pixel at this view: the median
        over the skin's front triangles of sqrt(texels / pixels), rounded down to a power of two."""
        p = self.head.part("skin")
        tri = self.head.triangles[p.triangle_slice]
        xy = self.project(self._rest)[tri]
        uv = self.head.uvs[tri].astype(np.float64) * np.array(self.head.texture.shape[1::-1], np.float64)

        def area(q):
            return 0.5 * np.abs(
                (q[:, 1, 0] - q[:, 0, 0]) * (q[:, 2, 1] - q[:, 0, 1])
                - (q[:, 2, 0] - q[:, 0, 0]) * (q[:, 1, 1] - q[:, 0, 1])
            )

        px, tx = area(xy), area(uv)
        seen = px > 1e-3
        if not seen.any():
            return 0
        ratio = float(np.median(np.sqrt(tx[seen] / px[seen])))
        return int(np.clip(np.floor(np.log2(max(ratio, 1.0))), 0, 8))

    def project(self, points) -> np.ndarray:
        """Pixel coordinates (x right, y down) of head-frame points (K, 3)."""
        p = np.c_[np.asarray(points, np.float64), np.ones(len(points))]
        c = p @ (self.projection @ self.view).T
        ndc = c[:, :2] / c[:, 3:]
        return np.stack([(ndc[:, 0] + 1) * 0.5 * self.width, (1 - ndc[:, 1]) * 0.5 * self.height], axis=1)

    # -- the parts at a frame
    def _chin(self, vertices) -> np.ndarray:
        reg = self.head.registration
        assert reg is not None  # __init__ refuses a head without one
        corners = np.asarray(vertices, np.float64)[self.head.triangles[reg.triangle[facemesh.CHIN]]]
        return reg.bary[facemesh.CHIN].astype(np.float64) @ corners

    def jaw_angle(self, vertices) -> float:
        """Radians the skin's chin has turned about the jaw pivot from rest (positive: open)."""
        a = self._rest_chin - self._pivot
        b = self._chin(vertices) - self._pivot
        return float(np.arctan2(a[1] * b[2] - a[2] * b[1], a[1] * b[1] + a[2] * b[2]))

    def parts(self, vertices, phone: str | None = None, jaw_angle: float | None = None) -> dict:
        """Each mesh's vertices for this frame of head vertices (N, 3)."""
        v = np.asarray(vertices, np.float32)
        if v.shape != (self.n_vertices, 3):
            raise InputError(f"head vertices must have shape ({self.n_vertices}, 3), got {v.shape}")
        if not np.isfinite(v).all():
            raise InputError("head vertices contain NaN or infinite values")
        angle = self.jaw_angle(v) if jaw_angle is None else float(jaw_angle)
        out: dict[str, np.ndarray] = {name: v[s] for name, s in zip(PARTS, self._slices)}
        out["teeth_upper"] = self._teeth_upper
        out.update(self._jaw_parts(angle, TONGUE_POSES.get((phone or "").upper(), (0.0, 0.0, 0.0, 0.0))))
        out["hair"] = v[self._hair_rows] + self._hair_offset
        return {k: np.ascontiguousarray(x, np.float32) for k, x in out.items()}

    def _jaw_parts(self, angle: float, pose: tuple) -> dict:
        """The lower teeth, the tongue in its pose and the cavity turned by the jaw `angle`
        (read-only arrays, the last frame's again for the same angle and pose)."""
        if self._jaw_last is not None and self._jaw_last[0] == (angle, pose):
            return self._jaw_last[1]
        tongue = self._tongue_c.get(pose)
        if tongue is None:
            tip_dy, tip_dz, back_dy, back_dz = pose
            tongue = self._rest[self.head.part("tongue").vertex_slice].copy()
            tongue[:, 1] += tip_dy * self._tip + back_dy * self._back
            tongue[:, 2] += tip_dz * self._tip + back_dz * self._back
            tongue = self._tongue_c[pose] = tongue - self._pivot
        rot = rotation_x(angle)
        cavity = self._cavity.astype(np.float64)
        cavity[self._cavity_lower] = self._cavity_lower_c @ rot.T + self._pivot
        out = {
            "teeth_lower": self._teeth_lower_c @ rot.T + self._pivot,
            "tongue": tongue @ rot.T + self._pivot,
            "cavity": cavity,
        }
        for k, x in out.items():
            out[k] = np.ascontiguousarray(x, np.float32)
            out[k].flags.writeable = False
        self._jaw_last = ((angle, pose), out)
        return out

    def _set_eyes(self, parts: dict) -> None:
        for side in ("left", "right"):
            v = parts[f"eye_{side}"]
            last = self._eye_last.get(side)
            if last is not None and np.array_equal(last, v):
                continue  # the eye as it was (between gaze shifts): its shape stands
            self._eye_last[side] = v.copy()
            pinv, centre, gaze = self._eye_rest[side]
            # The eyeball's motion from rest (exact for a rigid one): the gaze turns with it.
            m = pinv @ v
            g = gaze @ m[:3]
            g /= np.linalg.norm(g)
            self.native().set_eye(self._mesh[f"eye_{side}"], tuple(centre @ m), tuple(g), *self._eye_params)

    def set_pose(self, model=None) -> None:
        """Place the head in the world by a 4x4 model matrix (its pose, `HeadLife.model_matrix`)
        for the frames that follow; None: at rest."""
        self._camera(self.view if model is None else self.view @ np.asarray(model, np.float64))

    def in_seen_views(self, view) -> bool:
        """Whether a camera (a 4x4 head-to-camera matrix) looks at the head from within the views
        `skin_seen` covers: from SEEN_YAW_DEG and SEEN_PITCH_DEG of the front, about as far."""
        m = np.asarray(view, np.float64)
        # The camera's place in the head's frame (plain floats: this runs every frame).
        x, y, z = (-m[:3, :3].T @ m[:3, 3] - self._target).tolist()
        yaw = math.degrees(math.atan2(x, z))
        pitch = math.degrees(math.atan2(y, math.hypot(x, z)))
        far = math.sqrt(x * x + y * y + z * z) / self._dist
        return abs(yaw) <= SEEN_YAW_DEG and abs(pitch) <= SEEN_PITCH_DEG and 0.9 <= far <= 1.25

    def _camera(self, view) -> None:
        r = self.native()
        r.set_camera(np.asarray(view, np.float32), self.projection.astype(np.float32))
        if self.n_skin_seen < len(self.skin_triangles):  # the hidden skin left out where it is so
            seen = self.in_seen_views(view)
            r.set_draw_count(self._mesh["skin"], self.n_skin_seen if seen else len(self.skin_triangles))

    def render(
        self, vertices, phone: str | None = None, out=None, jaw_angle: float | None = None, pose=None
    ) -> np.ndarray:
        """Draw one frame of head vertices (N, 3) (`phone`: the tongue's pose; `pose`: the head's
        4x4 model matrix, None at rest) -> (H, W, 3) uint8."""
        r = self.native()
        parts = self.parts(vertices, phone, jaw_angle)
        out = self.check_out(out)
        self.open_context()
        self.set_pose(pose)
        self._set_eyes(parts)
        return r.render([parts[n] for n in MESHES], out)


class HeadWindow(HeadRenderer):
    """A visible GLFW window showing the head: `show((vertices, phone))` one frame."""

    def __init__(self, head: HeadAsset, width: int = 640, height: int = 480, *, title: str = "thinkhead", **kw):
        super().__init__(
            head, width, height, new_context=lambda w, h: make_context("glfw", w, h, visible=True, title=title), **kw
        )

    @property
    def should_close(self) -> bool:
        return self.context is None or self.context.should_close

    def show(self, frame) -> None:
        vertices, phone, *pose = frame
        r = self.native()
        parts = self.parts(vertices, phone)
        context = self.open_context()
        self.set_pose(pose[0] if pose else None)
        self._set_eyes(parts)
        r.render_only([parts[n] for n in MESHES])
        r.present(*context.framebuffer_size())
        context.swap_buffers()


def play_head(
    head: HeadAsset,
    vertices,
    phones,
    fps: float,
    audio=None,
    width: int = 640,
    height: int = 480,
    title: str = "thinkhead",
    poses=None,
) -> dict:
    """Play head frames (vertices (N, 3), the phone of each and optionally the head's model
    matrix `poses`) in a window in real time."""
    if not (np.isfinite(fps) and fps > 0):
        raise InputError(f"fps must be positive, got {fps!r}")
    frames = list(zip(vertices, phones)) if poses is None else list(zip(vertices, phones, poses))
    with HeadWindow(head, width, height, title=title) as win:
        return run_realtime(win, frames, fps, audio)
