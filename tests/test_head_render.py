"""The whole head drawn by the multi-mesh renderer (OSMesa): where the eyes, teeth and tongue land."""

import dataclasses

import numpy as np
import pytest
from conftest import have, render_with_hidden

from thinkhead_native.errors import InputError
from thinkhead_native.face.head import load_head_asset
from thinkhead_native.face.head.renderer import PARTS, TONGUE_POSES, HeadRenderer, phones_at
from thinkhead_native.face.render.renderer import BACKGROUND
from thinkhead_native.run import main

W, H = 320, 240


@pytest.fixture(scope="module")
def opened(head):
    return head.deform({"jawOpen": 0.7})


def _pixel(img, xy):
    x, y = (int(round(c)) for c in xy)
    return img[y, x].astype(int)


def test_the_head_fills_the_middle_over_the_background(renderer, head):
    img = renderer.render(head.vertices)
    assert img.shape == (H, W, 3)
    assert np.all(img[:, :5] == BACKGROUND)
    nose = _pixel(img, renderer.project([head.joints["head"] + [0, 10, 130]])[0])
    assert nose[0] > nose[2] + 30  # skin: red over blue


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_iris_colour_is_at_the_projected_eye_centre(renderer, head, side):
    img = renderer.render(head.vertices)
    centre = head.joints[f"eye_{side}"]
    gaze = head.joints[f"eye_target_{side}"] - centre
    gaze = gaze / np.linalg.norm(gaze)
    radius = np.linalg.norm(head.vertices[head.part(f"eye_{side}").vertex_slice] - centre, axis=1).max()
    iris_r = head.materials["eye"]["iris_radius_mm"]
    # Between the pupil and the iris's rim, beside the gaze axis (away from the highlight and the lids).
    front = centre + gaze * radius * 0.97
    across = np.cross([0, 1, 0], gaze)
    iris_px = _pixel(img, renderer.project([front + across / np.linalg.norm(across) * 0.6 * iris_r])[0])
    sclera_px = _pixel(
        img,
        renderer.project([centre + (front - centre) * 0.8 + np.sign(centre[0]) * np.array([0.45 * radius, 0, 0])])[0],
    )
    r, g, b = iris_px
    assert r > g > b and r - b > 12, iris_px  # brown
    assert iris_px.sum() < sclera_px.sum() - 150, (iris_px, sclera_px)
    assert sclera_px.min() > 110 and sclera_px.max() - sclera_px.min() < 60  # white-ish, unsaturated


def test_the_lower_teeth_show_with_the_jaw_open_and_not_closed(renderer, head, opened):
    closed_with = renderer.render(head.vertices).copy()
    closed_seen = np.any(closed_with != render_with_hidden(renderer, "teeth_lower", head.vertices), axis=2).sum()
    open_with = renderer.render(opened).copy()
    open_without = render_with_hidden(renderer, "teeth_lower", opened)
    changed = np.any(open_with != open_without, axis=2)
    # Closed, the lips hide them but for a glint in the rest shape's slit between the lips (6 px).
    assert changed.sum() > 40 and closed_seen < 0.1 * changed.sum(), (closed_seen, changed.sum())
    teeth = open_with[changed].astype(int)
    bright = (teeth.min(axis=1) > 120) & (teeth.max(axis=1) - teeth.min(axis=1) < 70)
    assert bright.mean() > 0.5  # white teeth, not skin


def test_the_tongue_is_seen_inside_an_open_mouth(renderer, head, opened):
    closed = renderer.render(head.vertices).copy()
    np.testing.assert_array_equal(closed, render_with_hidden(renderer, "tongue", head.vertices))
    with_tongue = renderer.render(opened).copy()
    changed = np.any(with_tongue != render_with_hidden(renderer, "tongue", opened), axis=2)
    assert changed.sum() > 40
    px = with_tongue[changed].astype(int)
    assert np.mean(px[:, 0] > px[:, 1] + 30) > 0.7  # red
    # Inside the mouth: between the mouth corners and below the nose.
    ys, xs = np.nonzero(changed)
    corners = renderer.project([[-25, -35, 115], [25, -35, 115]])
    assert corners[0, 0] < xs.mean() < corners[1, 0]


def test_the_lower_teeth_turn_with_the_chin_and_the_upper_stay(renderer, head, opened):
    assert renderer.jaw_angle(head.vertices) == pytest.approx(0.0, abs=1e-6)
    angle = renderer.jaw_angle(opened)
    assert np.radians(3) < angle < np.radians(30)
    rest, now = renderer.parts(head.vertices), renderer.parts(opened)
    np.testing.assert_allclose(now["teeth_upper"], rest["teeth_upper"])
    assert now["teeth_lower"][:, 1].min() < rest["teeth_lower"][:, 1].min() - 3
    # A rigid turn: the distances to the pivot are kept.
    pivot = head.joints["jaw"]
    np.testing.assert_allclose(
        np.linalg.norm(now["teeth_lower"] - pivot, axis=1),
        np.linalg.norm(rest["teeth_lower"] - pivot, axis=1),
        rtol=1e-5,
    )


def test_the_tongue_poses_follow_the_table(renderer, head):
    rest = renderer.parts(head.vertices)["tongue"]
    tip = np.argmax(rest[:, 2])
    back = np.argmin(rest[:, 2])
    for phone, (tip_dy, tip_dz, back_dy, back_dz) in TONGUE_POSES.items():
        now = renderer.parts(head.vertices, phone)["tongue"]
        np.testing.assert_allclose(now[tip] - rest[tip], [0, tip_dy, tip_dz], atol=1e-3)
        moved_back = now[back] - rest[back]
        np.testing.assert_allclose(moved_back, [0, back_dy, back_dz], atol=1e-3)
    np.testing.assert_allclose(renderer.parts(head.vertices, "AA")["tongue"], rest)
    np.testing.assert_allclose(renderer.parts(head.vertices, None)["tongue"], rest)


def test_th_shows_more_tongue_than_an_open_vowel(renderer, opened):
    def tongue_pixels(phone):
        img = renderer.render(opened, phone=phone).copy()
        r = renderer.native()
        r.set_visible(PARTS.index("tongue"), False)
        try:
            without = renderer.render(opened, phone=phone)
        finally:
            r.set_visible(PARTS.index("tongue"), True)
        return int(np.any(img != without, axis=2).sum())

    assert tongue_pixels("TH") > tongue_pixels("AA")


def test_phones_at_frame_times():
    phones = ["SIL", "B", "IH"]
    assert phones_at(phones, [0.0, 0.3, 0.4, 0.6], [0.0, 0.29, 0.3, 0.5, 0.6, -0.1]) == [
        "SIL",
        "SIL",
        "B",
        "IH",
        None,
        None,
    ]


def test_bad_vertices_and_missing_parts_are_one_line_errors(renderer, head, tmp_path):
    with pytest.raises(InputError, match=r"head vertices must have shape"):
        renderer.render(head.vertices[:10])
    bad = head.vertices.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        renderer.render(bad)
    no_tongue = dataclasses.replace(head, parts={k: v for k, v in head.parts.items() if k != "tongue"})
    with pytest.raises(InputError, match="no part 'tongue'") as e:
        HeadRenderer(no_tongue, 32, 32)
    assert "\n" not in str(e.value)
    with pytest.raises(InputError, match="no such head asset file") as e:
        load_head_asset(tmp_path / "missing.thha")
    assert "\n" not in str(e.value)
    broken = tmp_path / "broken.thha"
    broken.write_bytes(b"not a head asset at all, just some bytes")
    with pytest.raises(InputError, match="not a thinkhead head asset") as e:
        load_head_asset(broken)
    assert "\n" not in str(e.value)


def test_the_c_renderer_checks_its_arguments(renderer, head):
    r = renderer.native()
    with pytest.raises(ValueError, match="one array"):
        r.render([None])
    with pytest.raises(ValueError, match="vertices of mesh 0"):
        r.render([np.zeros((3, 3), np.float32)] + [None] * (r.n_meshes - 1))
    from thinkhead_native import _render

    with pytest.raises(ValueError, match="out of range"):
        r.add_mesh(np.array([[0, 1, 5]], np.int32), 3, None, _render.MaterialKind.shaded, (1, 1, 1))


@pytest.mark.skipif(not (have("ffmpeg") and have("ffprobe")), reason="needs ffmpeg")
@pytest.mark.parametrize("face", ["head", "mask"])
def test_the_run_command_writes_a_video_of_either_face(tmp_path, face, capsys):
    import json
    import subprocess
    import wave

    seg = tmp_path / "utt.seg"
    seg.write_text("#\n0.30 100 pau\n0.38 100 th\n0.45 100 ih\n0.52 100 n\n0.80 100 aa\n1.00 100 pau\n")
    wav = tmp_path / "utt.wav"
    with wave.open(str(wav), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes((np.sin(np.arange(16000) / 8) * 2000).astype("<i2").tobytes())
    out = tmp_path / f"{face}.mp4"
    assert (
        main(["--timing", str(seg), "--audio", str(wav), "-o", str(out), "--size", "160x120", "--face", face, "-q"])
        == 0
    )
    r = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-count_frames",
            "-show_entries",
            "stream=nb_read_frames,width,height",
            "-of",
            "json",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    s = json.loads(r.stdout)["streams"][0]
    assert (s["width"], s["height"]) == (160, 120)
    assert int(s["nb_read_frames"]) == 25  # 1.0 s of speech at 25 fps


def test_the_hair_cap_covers_the_crown_not_the_face(renderer, head):
    img = renderer.render(head.vertices)
    top = head.joints["head_top"]
    crown = _pixel(img, renderer.project([top + [0, -8, 30]])[0])
    forehead = _pixel(img, renderer.project([[0, 75, 125]])[0])
    assert crown.max() < 90 and crown[0] >= crown[2], crown  # dark brown
    assert forehead[0] > forehead[2] + 30 and forehead.sum() > crown.sum() + 150, forehead  # skin


def test_the_fast_retargeting_draws_the_head_as_the_frame_by_frame_oracle(head, renderer):
    """The combined method through the C++ weights and the precomputed maps (the video path)
    against `Retargeter.frame` a frame at a time: the same pictures to one grey level at a few
    edge pixels (the vertices agree to 2e-4 mm)."""
    from thinkhead_native.face.head.retarget import Retargeter
    from thinkhead_native.motion.database import MotionDatabase

    rt = Retargeter(head)
    db = MotionDatabase.load()
    rest = db.points(db.rest_pcs()[None])[0]
    deltas = rt.displacements(db.points(db.pcs[db.offsets[5] : db.offsets[6]][::40]), rest)
    _, fast = rt.combined_frames(deltas)
    differing = 0
    for d, v in zip(deltas, fast):
        slow = renderer.render(rt.frame(d, "combined").vertices.astype(np.float32)).astype(int)
        diff = np.abs(renderer.render(v).astype(int) - slow)
        assert diff.max() <= 2
        differing += int((diff.max(axis=2) > 0).sum())
    assert differing <= 1e-3 * len(deltas) * W * H


@pytest.mark.parametrize("yaw", [0.0, 90.0, 180.0])
def test_what_is_left_out_of_the_drawing_was_never_seen(head, opened, monkeypatch, yaw):
    """The skin under the hair cap and the tongue's far side, left out for speed, change no pixel
    but a few at depth ties: drawn in full (monkeypatched), the head looks the same from the
    front, the side and the back."""
    from thinkhead_native.face.head import renderer as head_renderer

    with HeadRenderer(head, W, H, yaw_degrees=yaw) as r:
        fast = [r.render(v, phone="TH").copy() for v in (head.vertices, opened)]
    monkeypatch.setattr(head_renderer, "HAIR_HIDES_MM", np.inf)
    monkeypatch.setattr(head_renderer, "CULLED", ("skin", "eye_left", "eye_right"))
    with HeadRenderer(head, W, H, yaw_degrees=yaw) as r:
        assert r.native().n_meshes == len(head_renderer.MESHES)
        full = [r.render(v, phone="TH").copy() for v in (head.vertices, opened)]
    for a, b in zip(fast, full):
        differ = np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 8
        assert differ.sum() < 0.001 * W * H, differ.sum()


def test_a_frame_draws_the_same_whatever_came_before(head, opened):
    """Meshes whose vertices did not change since the last frame keep their normals and buffers,
    and the jaw's parts are reused for the same jaw angle: a sequence of frames (the jaw opening
    and closing, an eye turning and turning back) draws each frame exactly as a fresh renderer
    does."""
    rest = head.vertices.astype(np.float32)
    turned = rest.copy()
    s = head.part("eye_left").vertex_slice
    centre = head.joints["eye_left"]
    a = np.radians(20.0)
    rot = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    turned[s] = (rest[s] - centre) @ rot.T + centre
    frames = [rest, opened, opened, rest, turned, turned, rest, opened]
    with HeadRenderer(head, W, H) as r:
        seen = [r.render(v).copy() for v in frames]
    fresh = {}
    for k, v in enumerate(frames):
        key = id(v)
        if key not in fresh:
            with HeadRenderer(head, W, H) as r:
                fresh[key] = r.render(v).copy()
        assert np.array_equal(seen[k], fresh[key]), k
    assert not np.array_equal(fresh[id(turned)], fresh[id(rest)])  # the turn is seen


def _fifo_misses(tris, cache=32):
    """Vertex shadings a triangle with a first-in first-out cache of `cache` vertices."""
    import collections

    fifo: collections.deque = collections.deque(maxlen=cache)
    misses = 0
    for v in np.asarray(tris).ravel().tolist():
        if v not in fifo:
            misses += 1
            fifo.append(v)
    return misses / len(tris)


def test_the_vertex_cache_order_is_a_permutation_that_reuses_vertices():
    from thinkhead_native.face.head.renderer import vertex_cache_order

    n = 40  # a 40 x 40 grid of quads, its triangles shuffled
    a = np.arange(n)[:, None] * (n + 1) + np.arange(n)[None, :]
    quads = np.stack([a, a + 1, a + n + 1, a + n + 2], axis=-1).reshape(-1, 4)
    tris = np.concatenate([quads[:, [0, 2, 1]], quads[:, [1, 2, 3]]])
    tris = tris[np.random.default_rng(0).permutation(len(tris))]
    order = vertex_cache_order(tris)
    assert np.array_equal(np.sort(order), np.arange(len(tris)))
    assert np.array_equal(order, vertex_cache_order(tris))  # deterministic
    assert _fifo_misses(tris) > 2.0 and _fifo_misses(tris[order]) < 0.8
    assert len(vertex_cache_order(np.zeros((0, 3), np.int32))) == 0


def test_the_skins_draw_order_changes_no_pixel(head, opened, monkeypatch):
    """The video's skin is drawn in the vertex cache's order,
    the seen triangles still first: the frames are byte for byte those of the unordered
    triangles, and far fewer vertices are shaded again."""
    from thinkhead_native.face.head import renderer as head_renderer

    def frames(r):
        out = []
        for yaw in (0.0, 30.0):
            r.set_view(yaw)
            out += [r.render(v, phone).copy() for v, phone in ((head.vertices, None), (opened, "TH"))]
        return out

    with HeadRenderer(head, W, H) as r:
        ordered, tris, n_seen = frames(r), r.skin_triangles, r.n_skin_seen
    monkeypatch.setattr(head_renderer, "skin_draw_order", lambda tris, n_first: np.arange(len(tris)))
    with HeadRenderer(head, W, H) as r:
        plain, plain_tris = frames(r), r.skin_triangles
    assert n_seen < len(tris)
    for group in (slice(0, n_seen), slice(n_seen, None)):
        assert {tuple(t) for t in tris[group]} == {tuple(t) for t in plain_tris[group]}
    assert _fifo_misses(tris[:n_seen]) < 0.75 * _fifo_misses(plain_tris[:n_seen])
    for a, b in zip(ordered, plain):
        assert np.array_equal(a, b)
