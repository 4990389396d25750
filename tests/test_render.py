"""The face renderer on OSMesa (exact pixels of simple scenes, a real tracked face) and GLFW (Xvfb)."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from thinkhead_native import facemesh
from thinkhead_native.errors import InputError, ToolError
from thinkhead_native.face import render

DATA = Path(__file__).parent / "data"
BG = render.BACKGROUND


@pytest.fixture(scope="module")
def tri():
    return facemesh.triangles()


@pytest.fixture(scope="module")
def faces():
    """Frames tracked from GRID s1 bbaf2n (see tests/data/make_face_points.py)."""
    return {name: np.load(DATA / f"face_bbaf2n_{name}.npy") for name in ("closed", "open", "f30")}


@pytest.fixture(autouse=True)
def _default_backend(monkeypatch):
    monkeypatch.delenv(render.ENV_VAR, raising=False)


def project(r: render.Renderer, pts: np.ndarray) -> np.ndarray:
    """Pixel coordinates (x right, y down; pixel centres at +0.5) of points, by the renderer's camera."""
    m = r.native().projection @ r.native().view
    h = np.c_[pts, np.ones(len(pts))] @ m.T
    ndc = h[:, :3] / h[:, 3:]
    return np.c_[(ndc[:, 0] + 1) / 2 * r.width, (1 - ndc[:, 1]) / 2 * r.height]


def at(img, xy):
    return img[int(xy[1]), int(xy[0])].astype(int)


# ------------------------------------------------------------------ import, backend selection


def test_import_needs_no_display_nor_gl():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", render.ENV_VAR)}
    code = (
        "import sys, thinkhead_native, thinkhead_native.face.render, thinkhead_native.face.video;"
        "bad = [m for m in ('glfw', 'OpenGL') if m in sys.modules];"
        "assert not bad, bad"
    )
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_backend_choice(monkeypatch):
    assert render.choose_backend() == "osmesa"
    monkeypatch.setenv(render.ENV_VAR, " GLFW ")
    assert render.choose_backend() == "glfw"
    assert render.choose_backend("osmesa") == "osmesa"  # the argument wins
    monkeypatch.setenv(render.ENV_VAR, "")
    assert render.choose_backend() == "osmesa"


def test_bad_backend_env_var(monkeypatch, tri):
    monkeypatch.setenv(render.ENV_VAR, "egl")
    with pytest.raises(InputError, match=r"THINKHEAD_GL='egl'.*osmesa, glfw"):
        render.choose_backend()
    with pytest.raises(InputError, match=r"osmesa, glfw"):
        render.Renderer(tri, 32, 32)
    with pytest.raises(InputError, match=r"backend='vulkan'"):
        render.Renderer(tri, 32, 32, backend="vulkan")


def test_missing_osmesa_names_the_debian_package(monkeypatch, tri):
    from thinkhead_native import _render

    monkeypatch.setattr(_render, "osmesa_load_error", lambda: "libOSMesa.so.8: cannot open shared object file")
    with pytest.raises(ToolError, match="libosmesa6"):
        render.Renderer(tri, 32, 32)


def test_glfw_without_display_is_a_tool_error(monkeypatch, tri):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ToolError, match="no display"):
        render.Renderer(tri, 32, 32, backend="glfw")


# ------------------------------------------------------------------ exact pixels of simple scenes


def flat_renderer(w=40, h=30, background=BG):
    # One triangle over 3 points: enough for a renderer; the debug scene ignores the mesh.
    return render.Renderer(np.array([[0, 1, 2]]), w, h, samples=0, background=background)


def test_cleared_colour_everywhere():
    with flat_renderer(background=(10, 200, 31)) as r:
        assert r.gl_version.startswith(("3.", "4."))
        img = r.draw_flat(np.zeros((0, 3, 2)), (0, 0, 0))
    assert img.shape == (30, 40, 3) and img.dtype == np.uint8
    assert (img == (10, 200, 31)).all()


def test_flat_triangle_covers_exactly_the_pixels_whose_centres_are_inside():
    w, h = 40, 30
    tri_xy = np.array([[[3.2, 2.7], [35.1, 5.3], [10.4, 26.6]]])
    # Expected coverage: pixel centres strictly inside (none lies within 1e-3 of an edge).
    ys, xs = np.mgrid[0:h, 0:w] + 0.5
    inside = np.ones((h, w), bool)
    a, b, c = tri_xy[0]
    # the triangle's winding (np.cross of 2-D vectors is deprecated in numpy 2)
    (ux, uy), (vx, vy) = b - a, c - a
    counter_clockwise = ux * vy - uy * vx > 0
    for p, q in ((a, b), (b, c), (c, a)):
        e = (q[0] - p[0]) * (ys - p[1]) - (q[1] - p[1]) * (xs - p[0])
        assert np.abs(e).min() / np.hypot(*(q - p)) > 1e-3
        inside &= e > 0 if counter_clockwise else e < 0
    expected = np.where(inside[..., None], np.array([250, 20, 90], np.uint8), np.array(BG, np.uint8))
    with flat_renderer(w, h) as r:
        img = r.draw_flat(tri_xy, (250, 20, 90))
    np.testing.assert_array_equal(img, expected)
    # Image rows run top down: the triangle's top vertex (y = 2.7) is near row 0.
    assert inside[3].any() and not inside[28].any()


def test_rectangle_on_pixel_boundaries_and_out_buffer():
    with flat_renderer() as r:
        quad = np.array([[[5, 3], [17, 3], [17, 11]], [[5, 3], [17, 11], [5, 11]]], np.float32)
        out = np.zeros((30, 40, 3), np.uint8)
        res = r.draw_flat(quad, (1, 2, 3), out=out)
    assert res is out
    expected = np.empty_like(out)
    expected[:] = BG
    expected[3:11, 5:17] = (1, 2, 3)
    np.testing.assert_array_equal(out, expected)


@pytest.mark.parametrize("w,h", [(37, 23), (41, 7), (16, 1), (3, 5)])
def test_read_back_of_sizes_not_a_multiple_of_sixteen_pixels(w, h):
    # The read-back packs RGBA to RGB sixteen pixels at a time, then the rest one by one: a
    # rectangle in two colours reaching the last pixel checks both.
    x0, y0 = w // 3, h // 2
    quad = np.array([[[x0, y0], [w, y0], [w, h]], [[x0, y0], [w, h], [x0, h]]], np.float32)
    expected = np.empty((h, w, 3), np.uint8)
    expected[:] = BG
    expected[y0:, x0:] = (201, 7, 66)
    with flat_renderer(w, h) as r:
        np.testing.assert_array_equal(r.draw_flat(quad, (201, 7, 66)), expected)


# ------------------------------------------------------------------ the face


def test_vertex_normals_match_numpy(tri, faces):
    from thinkhead_native import _render

    p = faces["open"].astype(np.float32)
    a, b, c = (p[tri[:, k]] for k in range(3))
    fn = np.cross(b - a, c - a)
    n = np.zeros_like(p)
    for k in range(3):
        np.add.at(n, tri[:, k], fn)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    np.testing.assert_allclose(_render.vertex_normals(p, tri), n, atol=1e-5)
    np.testing.assert_allclose(_render.vertex_normals(p, tri, -1.0), -n, atol=1e-5)


def test_mouth_hole_is_the_inner_lip_loop(tri):
    caps = render.face_caps(tri)
    mouth = [c for c in caps if c[1] == 1]
    assert len(mouth) == 1 and len([c for c in caps if c[1] == 2]) == 2
    loop = mouth[0][0].tolist()
    inner = [78, 95, 88, 178, 87, 14, 317, 402, 318, 324, 308, 415, 310, 311, 312, 13, 82, 81, 80, 191]
    assert sorted(loop) == sorted(inner)
    i = loop.index(78)  # the same cycle, in one direction or the other
    rolled = loop[i:] + loop[:i]
    assert rolled in (inner, [78] + inner[:0:-1])


@pytest.fixture(scope="module")
def face_images(tri, faces):
    mean = (faces["closed"] + faces["open"]) / 2
    with render.Renderer(tri, 320, 240, mean_points=mean) as r:
        imgs = {k: r.render(faces[k]).copy() for k in ("closed", "open")}
        xy = {k: project(r, faces[k]) for k in ("closed", "open")}
        again = r.render(faces["open"], out=np.empty((240, 320, 3), np.uint8))
    return imgs, xy, again


def is_skin(px) -> bool:
    r, g, b = px
    return r > 90 and r > g > b and r - b > 30


def test_face_pixels_where_the_face_is_background_elsewhere(face_images):
    imgs, xy, again = face_images
    img, p = imgs["closed"], xy["closed"]
    np.testing.assert_array_equal(again, imgs["open"])  # out= gives the same pixels
    # The camera frames the face: every point inside the image, the face over most of its height.
    assert (p[:, 0] > 0).all() and (p[:, 0] < 320).all() and (p[:, 1] > 0).all() and (p[:, 1] < 240).all()
    assert np.ptp(p[:, 1]) > 0.7 * 240
    for idx in (facemesh.NOSE_TIP, 151, 205, 425, 199):  # nose, forehead, cheeks, chin
        assert is_skin(at(img, p[idx])), (idx, at(img, p[idx]))
    # Outside the face's outline: exactly the background.
    for corner in (img[0, 0], img[0, -1], img[-1, 0], img[-1, -1], img[120, 5], img[120, 314]):
        assert tuple(corner) == BG
    face = (img != BG).any(axis=2)
    assert 0.25 < face.mean() < 0.75


def test_lit_from_the_front(face_images):
    imgs, xy, _ = face_images
    img, p = imgs["closed"], xy["closed"]
    lum = lambda idx: at(img, p[idx]).sum()  # noqa: E731
    # Surfaces facing the camera are brighter than those turned away near the outline.
    assert lum(151) > lum(234) + 60 and lum(151) > lum(454) + 60
    # Not inside-out: the nose tip hides the face behind it (its pixel shows the nose).
    assert is_skin(at(img, p[facemesh.NOSE_TIP]))


def test_open_mouth_is_dark_between_the_lips_closed_mouth_is_not(face_images):
    imgs, xy, _ = face_images
    dark_near_mouth = {}
    for state in ("open", "closed"):
        p = xy[state]
        mid = (p[facemesh.UPPER_LIP_INNER] + p[facemesh.LOWER_LIP_INNER]) / 2
        x, y = int(mid[0]), int(mid[1])
        dark_near_mouth[state] = int((imgs[state][y - 10 : y + 11, x - 15 : x + 16].max(axis=2) < 60).sum())
        if state == "open":
            assert at(imgs[state], mid).max() < 60, at(imgs[state], mid)
    # Open: a dark mouth of a few hundred pixels; closed: at most a thin lip line.
    assert dark_near_mouth["open"] > 100 and dark_near_mouth["closed"] <= 3, dark_near_mouth
    # Dark in the open mouth, skin with the mouth closed: the mouth, in the lower half of the
    # picture (the image is not upside down). Inside the face only: the anti-aliased outline
    # (two pixels wide) blends skin into the background.
    face = (imgs["open"] != BG).any(axis=2)
    inside = face.copy()
    for dy in (-2, 0, 2):
        for dx in (-2, 0, 2):
            inside &= np.roll(face, (dy, dx), axis=(0, 1))
    dark = (imgs["open"].max(axis=2) < 50) & (imgs["closed"].max(axis=2) > 120) & inside
    rows = np.nonzero(dark)[0]
    assert rows.size > 50 and (rows > 140).mean() > 0.9


def test_texture_is_mapped_by_uv(tri, faces):
    p = faces["closed"]
    lo, hi = p.min(axis=0), p.max(axis=0)
    uv = np.c_[(p[:, 0] - lo[0]) / (hi[0] - lo[0]), 1 - (p[:, 1] - lo[1]) / (hi[1] - lo[1])]
    tex = np.zeros((64, 64, 3), np.uint8)
    tex[:, :32] = (255, 0, 0)  # u < 0.5: red
    tex[:, 32:] = (0, 0, 255)  # u > 0.5: blue
    tex[:8, :] = (0, 255, 0)  # v < 0.125 (the top of the face): green
    with render.Renderer(tri, 320, 240, texture=tex, uv=uv, mean_points=p) as r:
        img = r.render(p)
        xy = project(r, p)
    left, right, top = at(img, xy[205]), at(img, xy[425]), at(img, xy[10] + (0, 3))
    # 205 is the speaker's right cheek: on the viewer's left, small x, small u.
    assert left[0] > 3 * max(left[1], left[2], 1) and right[2] > 3 * max(right[0], right[1], 1)
    assert top[1] > 3 * max(top[0], top[2], 1)


def test_edge_aa_is_about_as_good_as_msaa_at_the_edges(tri, faces):
    """Against a 64-sample reference (4x4 supersampled 4x MSAA), at the pixels where aliasing
    shows: the default edge anti-aliasing is far better than none and close to 4x MSAA, and
    leaves the rest of the picture alone."""
    mean, pts = faces["closed"], faces["open"]
    imgs = {}
    for name, kw, size in (
        ("none", dict(edge_aa=False), 1),
        ("edge", {}, 1),
        ("msaa", dict(samples=4), 1),
        ("ref", dict(samples=4, edge_aa=False), 4),
    ):
        with render.Renderer(tri, 320 * size, 240 * size, mean_points=mean, **kw) as r:
            imgs[name] = r.render(pts).astype(float)
            if name == "edge":
                assert r.edge_aa and r.samples == 0
            if name == "msaa":
                assert not r.edge_aa
    ref = imgs.pop("ref").reshape(240, 4, 320, 4, 3).mean(axis=(1, 3))
    band = np.abs(imgs["none"] - ref).max(axis=2) > 8  # the aliased pixels of the plain drawing
    assert band.sum() > 200
    err = {k: np.abs(v - ref).mean(axis=2)[band].mean() for k, v in imgs.items()}
    assert err["edge"] < 0.5 * err["none"] and err["edge"] < 1.25 * err["msaa"], err
    # The rest of the picture is left alone: pixels change (much) only next to an aliased one
    # (the fringe is a pixel or two wide).
    diff = np.abs(imgs["edge"] - imgs["none"]).max(axis=2)
    near = band.copy()
    for dy in (-2, -1, 0, 1, 2):
        for dx in (-2, -1, 0, 1, 2):
            near |= np.roll(band, (dy, dx), axis=(0, 1))
    assert (diff > 1).sum() > 200 and (diff[~near] > 1).mean() < 0.002 and diff[~near].max() < 16
    for k in ("edge", "msaa"):  # outside the face's box: exactly the background
        assert (imgs[k][:, :3] == BG).all() and (imgs[k][:, -3:] == BG).all()


def _flat_frames(n, h=48, w=64):
    return [np.full((h, w, 3), 20 + 9 * k, np.uint8) for k in range(n)]


def test_write_rendered_overlaps_drawing_and_writing_in_order(tmp_path):
    from thinkhead_native.face import video

    if not shutil.which("ffmpeg"):
        pytest.skip("needs ffmpeg")
    want = _flat_frames(24)
    seen = []

    def draw(k, out):
        seen.append(out.__array_interface__["data"][0])
        out[:] = want[k]

    with video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25) as vw:
        assert vw.write_rendered(draw, range(24)) == 24
    assert len(set(seen)) == video.WRITE_AHEAD  # the buffers take turns
    res = subprocess.run(
        ["ffmpeg", "-v", "error", "-i", str(tmp_path / "v.mp4"), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
        capture_output=True,
        check=True,
    )
    got = np.frombuffer(res.stdout, np.uint8).reshape(-1, 48, 64, 3).astype(int)
    assert len(got) == 24
    for k, g in enumerate(got):  # each frame whole (no half-overwritten buffer) and in its place
        assert abs(g.mean() - want[k].mean()) < 2.5 and g.std() < 2.0, (k, g.mean(), g.std())


def test_write_rendered_raises_the_drawing_error_and_leaves_no_file(tmp_path):
    from thinkhead_native.face import video

    if not shutil.which("ffmpeg"):
        pytest.skip("needs ffmpeg")

    def draw(k, out):
        if k == 5:
            raise InputError("frame 5 is bad")
        out[:] = 100

    with pytest.raises(InputError, match="frame 5"):
        with video.VideoWriter(tmp_path / "v.mp4", 64, 48, fps=25) as vw:
            vw.write_rendered(draw, range(10))
    assert list(tmp_path.iterdir()) == []


def test_talking_head_video_frames_match_the_renderer(tmp_path):
    """write_video (drawing overlapped with the pipe) gives the frames `frames` gives."""
    from thinkhead_native.head import TalkingHead

    if not shutil.which("ffmpeg"):
        pytest.skip("needs ffmpeg")
    try:
        head = TalkingHead()
    except Exception as exc:
        pytest.skip(f"no default database: {exc}")
    with head:
        utt = head.from_timing([("SIL", 0.0, 0.1), ("B", 0.1, 0.2), ("AA", 0.2, 0.45), ("SIL", 0.45, 0.6)])
        size = (160, 120)
        frames = np.stack([f.copy() for f in head.frames(utt, size=size)])
        out = head.write_video(utt, tmp_path / "u.mp4", size=size)
        res = subprocess.run(
            ["ffmpeg", "-v", "error", "-i", str(out), "-f", "rawvideo", "-pix_fmt", "rgb24", "-"],
            capture_output=True,
            check=True,
        )
    got = np.frombuffer(res.stdout, np.uint8).reshape(-1, 120, 160, 3).astype(float)
    assert len(got) == len(frames)
    err = np.abs(got - frames).mean(axis=(1, 2, 3))
    assert err.max() < 3.0, err  # H.264 at CRF 18; a frame out of place would be far off
    assert np.abs(frames[1:] - frames[:-1]).mean() > 0  # the face moves


def test_bad_inputs(tri, faces):
    with pytest.raises(InputError, match="triangles"):
        render.Renderer(np.zeros((3, 2), int))
    with pytest.raises(InputError, match="width"):
        render.Renderer(tri, 0, 10)
    with pytest.raises(InputError, match="texture and uv"):
        render.Renderer(tri, 10, 10, texture=np.zeros((4, 4, 3), np.uint8))
    with render.Renderer(tri, 32, 24) as r:
        with pytest.raises(InputError, match=r"\(468, 3\)"):
            r.render(faces["open"][:100])
        bad = faces["open"].copy()
        bad[3, 1] = np.nan
        with pytest.raises(InputError, match="NaN"):
            r.render(bad)
        with pytest.raises(InputError, match=r"\(24, 32, 3\)"):
            r.render(faces["open"], out=np.zeros((32, 24, 3), np.uint8))
        with pytest.raises(InputError, match="C-contiguous"):
            r.render(faces["open"], out=np.zeros((24, 64, 3), np.uint8)[:, ::2])
    with pytest.raises(InputError, match="closed"):
        r.render(faces["open"])


def test_two_renderers_interleaved_keep_their_own_context(tri, faces):
    with render.Renderer(tri, 64, 48) as a, render.Renderer(tri, 80, 60, background=(0, 0, 0)) as b:
        a0, b0 = a.render(faces["open"]).copy(), b.render(faces["closed"]).copy()
        for _ in range(2):
            np.testing.assert_array_equal(a.render(faces["open"]), a0)
            np.testing.assert_array_equal(b.render(faces["closed"]), b0)
    assert tuple(b0[0, 0]) == (0, 0, 0) and tuple(a0[0, 0]) == BG


def test_pictures_command(tmp_path):
    from PIL import Image

    from thinkhead_native.render import main

    assert main(["--pictures", str(tmp_path), "--size", "160x120"]) == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["face_closed.png", "face_open.png", "face_textured_closed.png", "face_textured_open.png"]
    closed = np.asarray(Image.open(tmp_path / "face_closed.png").convert("RGB"))
    opened = np.asarray(Image.open(tmp_path / "face_open.png").convert("RGB"))
    assert closed.shape == (120, 160, 3) and tuple(closed[0, 0]) == BG
    # The open mouth of the shipped database shows its dark interior; the rest pose barely does.
    dark = lambda img: int((img[40:110, 50:110].max(axis=2) < 50).sum())  # noqa: E731
    assert dark(opened) > dark(closed) + 10


# ------------------------------------------------------------------ GLFW window under Xvfb


def test_glfw_backend_matches_osmesa(display, tri, faces):
    p = faces["open"]
    with render.Renderer(tri, 160, 120, mean_points=p) as off:
        ref = off.render(p).copy()
    with render.Renderer(tri, 160, 120, backend="glfw", mean_points=p) as hidden:
        img = hidden.render(p)
    assert np.abs(img.astype(int) - ref).max() <= 2


def test_window_show_and_play(display, tri, faces):
    frames = np.stack([faces["closed"], faces["open"]] * 3)
    with render.Window(tri, 160, 120, mean_points=frames.mean(axis=0)) as win:
        out = np.zeros((120, 160, 3), np.uint8)
        win.show(frames[1], out=out)
        assert not win.should_close
        stats = win.play(frames, fps=50.0)
    assert stats["shown"] + stats["dropped"] == len(frames) and stats["shown"] >= 1
    with render.Renderer(tri, 160, 120, mean_points=frames.mean(axis=0)) as off:
        assert np.abs(off.render(frames[1]).astype(int) - out).max() <= 2


def test_window_play_with_sound(display, tri, faces, tmp_path):
    import wave

    if not (shutil.which("ffplay") or shutil.which("aplay")):
        pytest.skip("no ffplay/aplay")
    wav = tmp_path / "s.wav"
    with wave.open(str(wav), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes(np.zeros(1600, "<i2").tobytes())
    frames = np.stack([faces["closed"], faces["open"]] * 2)
    with pytest.raises(InputError, match="no such audio"):
        render.play(tri, frames, 40.0, audio=tmp_path / "missing.wav", width=64, height=48)
    stats = render.play(tri, frames, 40.0, audio=wav, width=64, height=48)
    assert stats["audio"] and stats["shown"] + stats["dropped"] == len(frames)


def test_the_gl_warm_up_on_another_thread_leaves_a_working_renderer(tri, faces):
    # run's start-up opens libOSMesa and makes a throwaway context on a thread, beside the
    # imports; the renderer made afterwards on this thread draws as always.
    import threading

    from thinkhead_native import _render

    t = threading.Thread(target=_render.osmesa_warm_up)
    t.start()
    t.join()
    _render.osmesa_warm_up()  # twice, and on this thread: harmless
    with render.Renderer(tri, 64, 48, mean_points=faces["closed"]) as r:
        img = r.render(faces["closed"])
    assert (img != BG).any(axis=-1).mean() > 0.1  # the face covers part of the picture
    assert tuple(img[0, 0]) == BG
