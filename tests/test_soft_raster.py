"""The head renderer's CPU rasteriser (`set_software`, cpp/renderer/soft_raster.cpp) against GL
drawing the same meshes: coverage and the fill rule, facing, the depth test against what GL drew,
the lit and textured colour, blending; and the whole head's frames both ways."""

import numpy as np
import pytest

from thinkhead_native import _render
from thinkhead_native.face.head.renderer import HeadRenderer
from thinkhead_native.face.render.context import choose_backend, make_context

W, H = 96, 80
K = _render.MaterialKind
BG = (26, 51, 76)  # (0.1, 0.2, 0.3) in 8 bits, as llvmpipe rounds it


@pytest.fixture(scope="module")
def context():
    c = make_context(choose_backend(None), W, H)
    c.make_current()
    yield c
    c.free()


def _ortho(near=-10.0, far=10.0):
    """A projection taking (x right, y down, in pixels; z toward the eye) to the image's pixels:
    window x = x, the image's row = y; depth from near to far."""
    p = np.zeros((4, 4), np.float32)
    p[0, 0], p[0, 3] = 2.0 / W, -1.0
    p[1, 1], p[1, 3] = -2.0 / H, 1.0
    p[2, 2], p[2, 3] = -2.0 / (far - near), -(far + near) / (far - near)
    p[3, 3] = 1.0
    return p


def _perspective(fovy=40.0, near=1.0, far=50.0):
    f = 1.0 / np.tan(np.radians(fovy) / 2)
    p = np.zeros((4, 4), np.float32)
    p[0, 0], p[1, 1] = f * H / W, f
    p[2, 2], p[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    p[3, 2] = -1.0
    return p


def _both(context, meshes, view=None, proj=None, texture=None, level=0, nearest=True, ids=False):
    """The frame of `meshes` (a list of dicts: tris, vertices, kind, color, ...; soft=True: on the
    CPU) drawn by GL alone and with the CPU rasteriser."""
    out = []
    for software in (False, True):
        context.make_current()
        r = _render.HeadRenderer(context.proc, W, H, 0, (0.1, 0.2, 0.3))
        try:
            if texture is not None:
                r.set_texture(texture)
                r.set_texture_level(level, nearest)
            for m in meshes:
                i = r.add_mesh(
                    np.asarray(m["tris"], np.int32),
                    len(m["vertices"]),
                    m.get("uv"),
                    m.get("kind", K.unlit),
                    m.get("color", (0.9, 0.5, 0.2)),
                    m.get("specular", 0.1),
                    m.get("alpha", 1.0),
                    m.get("cull", False),
                )
                if m.get("alpha", 1.0) == 1.0:  # the translucent ones follow (on the CPU if any is)
                    r.set_software(i, software and m.get("soft", True))
                    assert r.software(i) == (software and m.get("soft", True))
            r.set_camera(np.eye(4, dtype=np.float32) if view is None else view, _ortho() if proj is None else proj)
            r.set_ids(ids)
            out.append(r.render([np.asarray(m["vertices"], np.float32) for m in meshes]).astype(int))
        finally:
            r.release()
    return out


def _grid(n=6, size=(W, H), jitter=0.0, seed=0, z=0.0):
    """An n x n grid of quads over the image (two triangles each, wound clockwise on screen) with
    vertices on pixel centres' corners (jitter 0: the edges run through pixel centres)."""
    rng = np.random.default_rng(seed)
    xs, ys = np.linspace(-3.0, size[0] + 3.0, n + 1), np.linspace(-3.0, size[1] + 3.0, n + 1)
    v = np.array([(x, y, z) for y in ys for x in xs], np.float64)
    v[:, :2] = np.round(v[:, :2]) + 0.5
    v[:, :2] += rng.uniform(-jitter, jitter, (len(v), 2))
    tris = []
    for j in range(n):
        for i in range(n):
            a, b, c, d = j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i, (j + 1) * (n + 1) + i + 1
            tris += [(a, b, d), (a, d, c)]
    return v, np.array(tris)


@pytest.mark.parametrize("jitter", [0.0, 0.37, 2.0])
def test_coverage_and_the_fill_rule_are_gls(context, jitter):
    # Triangles of two colours in a checker: each pixel goes to the triangle GL gives it, and
    # edges through pixel centres (jitter 0, horizontal and vertical ones among them) give each
    # such pixel to one triangle.
    v, tris = _grid(jitter=jitter, seed=3)
    meshes = [
        {"tris": tris[0::2], "vertices": v, "color": (1.0, 0.0, 0.0)},
        {"tris": tris[1::2], "vertices": v, "color": (0.0, 1.0, 0.0)},
    ]
    gl, cpu = _both(context, meshes)
    assert np.array_equal(gl, cpu), np.argwhere(np.any(gl != cpu, axis=2))[:10]
    # Both colours drawn, nothing left of the background inside the grid.
    assert (cpu[..., 0] == 255).sum() > 1000 and (cpu[..., 1] == 255).sum() > 1000
    assert not np.any(np.all(cpu[3:-3, 3:-3] == BG, axis=2))


def test_a_fan_through_pixel_centres_draws_each_pixel_once(context):
    # A fan about a pixel centre, its spokes at many slopes, translucent so that a pixel drawn twice
    # (or never) shows: the CPU's picture is GL's.
    c = np.array([W / 2 + 0.5, H / 2 + 0.5, 0.0])
    ang = np.linspace(0, 2 * np.pi, 23, endpoint=False)
    ring = np.c_[c[0] + 30 * np.cos(ang), c[1] + 30 * np.sin(ang), np.zeros_like(ang)]
    ring[:, :2] = np.round(ring[:, :2] * 2) / 2  # on pixel centres and their corners
    v = np.r_[c[None], ring]
    tris = [(0, 1 + k, 1 + (k + 1) % 23) for k in range(23)]
    under = {"tris": [(0, 1, 2), (0, 2, 3)], "vertices": [(0, 0, -1), (W, 0, -1), (W, H, -1), (0, H, -1)]}
    meshes = [under, {"tris": tris, "vertices": v, "color": (0.2, 0.9, 0.4), "alpha": 0.5}]
    gl, cpu = _both(context, meshes)
    assert np.abs(gl - cpu).max() <= 1
    inside = np.abs(cpu - gl).max(axis=2) <= 1
    assert inside.all()
    assert len(np.unique(cpu.reshape(-1, 3), axis=0)) == 2  # one blend, no pixel blended twice


def test_culling_keeps_the_clockwise_front_as_gl_does(context):
    v = np.array([(10.5, 10.5, 0), (60.5, 12.5, 0), (30.5, 60.5, 0)])
    for tri in ([0, 1, 2], [0, 2, 1]):
        gl, cpu = _both(context, [{"tris": [tri], "vertices": v, "cull": True}])
        assert np.array_equal(gl, cpu)
    drawn = [
        (_both(context, [{"tris": [t], "vertices": v, "cull": True}])[1] != BG).any(axis=2).sum()
        for t in ([0, 1, 2], [0, 2, 1])
    ]
    assert sorted(drawn)[0] == 0 and sorted(drawn)[1] > 500  # one way round only
    both = _both(context, [{"tris": [[0, 1, 2], [0, 2, 1]], "vertices": v, "cull": False}])
    assert (both[1] != BG).any(axis=2).sum() == max(drawn)


def test_the_depth_test_is_against_what_gl_drew(context):
    # A plane GL draws, tilted in depth, crossed by one the CPU draws: each pixel shows the nearer,
    # as GL alone shows it (but on the line where they cross, where the depths tie to a bit).
    v1, t1 = _grid(n=4, seed=1)
    v2, t2 = v1.copy(), t1
    v1[:, 2] = (v1[:, 0] - W / 2) * 0.1  # nearer on the right
    v2[:, 2] = -(v2[:, 0] - W / 2) * 0.1 + 0.5 * (v2[:, 1] - H / 2) * 0.05
    meshes = [
        {"tris": t1, "vertices": v1, "color": (1.0, 0.0, 0.0), "soft": False},
        {"tris": t2, "vertices": v2, "color": (0.0, 0.0, 1.0)},
    ]
    gl, cpu = _both(context, meshes)
    differ = np.any(gl != cpu, axis=2)
    assert differ.sum() <= H // 4, differ.sum()
    red, blue = (cpu[..., 0] == 255).sum(), (cpu[..., 2] == 255).sum()
    assert red > 0.3 * W * H and blue > 0.3 * W * H
    # The CPU's own mesh is tested against itself too: drawn second over the first, farther.
    meshes = [
        {"tris": t1, "vertices": v1, "color": (1.0, 0.0, 0.0)},
        {"tris": t2, "vertices": v2, "color": (0.0, 0.0, 1.0)},
    ]
    gl2, cpu2 = _both(context, meshes)
    assert np.any(gl2 != cpu2, axis=2).sum() <= H // 4
    # Beyond the far plane: not drawn.
    far = {"tris": t1, "vertices": np.c_[v1[:, :2], np.full(len(v1), -20.0)]}
    gl3, cpu3 = _both(context, [far])
    assert np.array_equal(gl3, cpu3) and np.all(cpu3 == BG)


def _spheres():
    """A textured sphere (KIND 0), a shaded one (KIND 2) and a translucent shell over it; the view
    and the texture."""
    rng = np.random.default_rng(7)
    tex = (rng.uniform(0, 1, (64, 64, 3)) ** 2 * 255).astype(np.uint8)
    tex = np.ascontiguousarray(np.repeat(np.repeat(tex[::4, ::4], 4, 0), 4, 1))  # smooth at level 1
    lat, lon = np.meshgrid(np.linspace(0, np.pi, 17), np.linspace(0, 2 * np.pi, 25), indexing="ij")
    unit = np.stack([np.sin(lat) * np.cos(lon), np.cos(lat), np.sin(lat) * np.sin(lon)], -1).reshape(-1, 3)
    uv = np.stack([lon / (2 * np.pi), lat / np.pi], -1).reshape(-1, 2).astype(np.float32)
    tris = []
    for i in range(16):
        for j in range(24):
            a, b, c, d = i * 25 + j, i * 25 + j + 1, (i + 1) * 25 + j, (i + 1) * 25 + j + 1
            tris += [(a, c, b), (b, c, d)]  # outward counter-clockwise
    eye = np.eye(4, dtype=np.float32)
    eye[2, 3] = -12.0
    meshes = [
        {"tris": tris, "vertices": unit * 3 + (-1.8, 0, 0), "uv": uv, "kind": K.skin, "cull": True, "specular": 0.3},
        {"tris": tris, "vertices": unit * 2 + (2.5, 0.5, 0), "kind": K.shaded, "cull": True, "color": (0.7, 0.6, 0.5)},
        {"tris": tris, "vertices": unit * 2.2 + (2.5, 0.5, 0), "kind": K.shaded, "alpha": 0.85, "soft": False},
    ]
    return meshes, eye, tex


@pytest.mark.parametrize("nearest", [True, False])
def test_the_lit_textured_colour_is_the_gl_programs(context, nearest):
    # Lit per vertex and textured at a mip level, lit with a colour, and blended: the colours within
    # a level or two of GL's.
    meshes, eye, tex = _spheres()
    gl, cpu = _both(context, meshes, view=eye, proj=_perspective(), texture=tex, level=1, nearest=nearest)
    d = np.abs(gl - cpu).max(axis=2)
    assert (cpu != BG).any(axis=2).sum() > 0.25 * W * H
    assert d.mean() < 0.5 and np.percentile(d, 99) <= 6, (d.mean(), np.percentile(d, 99))
    # Unlit on the CPU: the wrong lighting (or texel, or level) would move every pixel.
    flat = [{**meshes[0], "kind": K.unlit}]
    _, unlit = _both(context, flat, view=eye, proj=_perspective(), texture=tex, level=1, nearest=nearest)
    assert np.abs(unlit - cpu).max(axis=2).mean() > 10


def test_set_software_refuses_what_it_cannot_draw(context):
    v, tris = _grid(n=3)
    r = _render.HeadRenderer(context.proc, W, H, 0, (0.1, 0.2, 0.3))
    try:
        i = r.add_mesh(np.asarray(tris, np.int32), len(v), None, K.eye, (1, 1, 1))
        with pytest.raises(ValueError, match="opaque skin, shaded or unlit"):
            r.set_software(i, True)
        j = r.add_mesh(np.asarray(tris, np.int32), len(v), None, K.unlit, (1, 1, 1), 0.1, 0.5)
        with pytest.raises(ValueError, match="opaque"):
            r.set_software(j, True)
        with pytest.raises(ValueError, match="no mesh"):
            r.set_software(7, True)
    finally:
        r.release()


def test_ids_and_a_trilinear_texture_keep_gl(context):
    # What the CPU does not draw: the triangle numbers, and a texture sampled over all its levels.
    # The same frames as GL's alone, byte for byte (the CPU's differ from GL's by a level here and
    # there, so its taking over would show).
    meshes, eye, tex = _spheres()
    gl, cpu = _both(context, meshes, view=eye, proj=_perspective(), texture=tex, level=1)
    assert np.any(gl != cpu)
    for kw in ({"level": -1}, {"level": 1, "ids": True}):
        gl, cpu = _both(context, meshes, view=eye, proj=_perspective(), texture=tex, **kw)
        assert np.array_equal(gl, cpu)


@pytest.fixture(scope="module")
def head():
    from thinkhead_native.face.head import load_head_asset

    return load_head_asset()


def test_the_video_renderer_draws_on_the_cpu_and_msaa_on_gl(head):
    with HeadRenderer(head, 64, 48) as r:
        assert r.software
    with HeadRenderer(head, 64, 48, samples=4) as r:
        assert not r.software


@pytest.mark.parametrize("yaw", [0.0, 30.0])
def test_the_heads_frames_are_gls_within_a_level(head, yaw):
    # The video's renderer, all-GL and with all but the eyes on the CPU: at rest and with the mouth
    # open on TH (the tongue between the teeth), from the front and turned.
    opened = head.deform({"jawOpen": 0.6})
    frames = {}
    for software in (False, True):
        with HeadRenderer(head, 640, 480, yaw_degrees=yaw, software=software) as r:
            assert r.software == software
            frames[software] = [r.render(head.vertices).astype(int), r.render(opened, phone="TH").astype(int)]
    for gl, cpu in zip(frames[False], frames[True]):
        assert np.any(gl != cpu)  # drawn on the CPU indeed
        d = np.abs(gl - cpu).max(axis=2)
        assert d.mean() < 1.0 and np.percentile(d, 99) < 8, (d.mean(), np.percentile(d, 99))
