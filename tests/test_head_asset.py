"""The shipped head asset: it loads, its checksum holds, bad files are refused in one line, and its
geometry is a head (Face Units, eyes in their sockets, teeth inside the mouth)."""

import os
import struct
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

from thinkhead_native.errors import InputError
from thinkhead_native.face.head import ARKIT_NAMES, load_head_asset
from thinkhead_native.face.head import asset as asset_mod
from thinkhead_native.face.head.build_asset import add_registration, build_head, decimate_skin, macro_target_weights
from thinkhead_native.face.head.build_asset import main as build_main
from thinkhead_native.face.head.source import AnnySource, parse_obj, parse_target
from thinkhead_native.motion.database import MotionDatabase

SHIPPED = asset_mod.default_asset_path()


def _one_line_error(path, match):
    with pytest.raises(InputError) as e:
        load_head_asset(path)
    msg = str(e.value)
    assert "\n" not in msg and str(path) in msg and match in msg, msg


def test_the_shipped_asset_loads_and_its_checksum_holds(head):
    data = SHIPPED.read_bytes()
    length, crc = struct.unpack_from("<QI", data, len(data) - 12)
    assert length == len(data) < 3_000_000
    assert zlib.crc32(data[: -len(asset_mod.TRAILER) - 12]) & 0xFFFFFFFF == crc
    assert head.meta["units"] == "mm"
    assert set(head.parts) >= {"skin", "eye_left", "eye_right", "lashes", "teeth_upper", "teeth_lower", "tongue"}
    # Parts tile the vertex and triangle arrays, and each part's triangles stay in its own rows.
    spans = sorted((p.vertex_start, p.vertex_stop) for p in head.parts.values())
    assert spans[0][0] == 0 and spans[-1][1] == head.n_vertices
    assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))
    for p in head.parts.values():
        t = head.triangles[p.triangle_slice]
        assert t.size and t.min() >= p.vertex_start and t.max() < p.vertex_stop
        assert p.material in head.materials
    assert head.texture.dtype == np.uint8 and head.texture.shape[2] == 3
    assert head.uvs.min() >= 0 and head.uvs.max() <= 1
    for j in ("head", "jaw", "chin", "eye_left", "eye_right", "neck"):
        assert head.joints[j].shape == (3,)


@pytest.mark.parametrize("damage", ["flip", "truncate", "empty"])
def test_a_damaged_or_truncated_asset_is_refused_in_one_line(tmp_path, damage):
    data = bytearray(SHIPPED.read_bytes())
    p = tmp_path / "head.thha"
    if damage == "flip":
        data[len(data) // 2] ^= 0x55
        p.write_bytes(bytes(data))
        _one_line_error(p, "checksum")
    elif damage == "truncate":
        p.write_bytes(bytes(data[: len(data) - 1000]))
        _one_line_error(p, "truncated")
    else:
        p.write_bytes(b"")
        _one_line_error(p, "bad magic")


def test_a_missing_or_foreign_file_is_refused_in_one_line(tmp_path):
    _one_line_error(tmp_path / "nothing.thha", "no such head asset file")
    _one_line_error(tmp_path, "is a directory")
    db = Path(asset_mod.__file__).resolve().parents[2] / "data" / "grid-s1.thdb"
    _one_line_error(db, "not a thinkhead head asset")
    text = tmp_path / "t.thha"
    text.write_text("v 0 0 0\n")
    _one_line_error(text, "not a thinkhead head asset")


def test_a_whole_file_with_missing_parts_is_refused(tmp_path):
    arrays, meta = asset_mod.read_asset_file(SHIPPED)
    arrays = dict(arrays)
    del arrays["fu_delta"]
    p = tmp_path / "h.thha"
    asset_mod.write_asset_file(p, arrays, meta)
    _one_line_error(p, "no array 'fu_delta'")
    arrays, meta = asset_mod.read_asset_file(SHIPPED)
    meta = dict(meta, face_units=list(meta["face_units"])[:51])
    asset_mod.write_asset_file(p, arrays, meta)
    _one_line_error(p, "52 ARKit")


def test_the_face_units_are_the_52_arkit_shapes_and_all_move_the_head(head):
    assert head.face_unit_names == ARKIT_NAMES and len(set(ARKIT_NAMES)) == 52
    for name in ARKIT_NAMES:
        idx, d = head.face_unit(name)
        assert len(idx) > 0 and np.abs(d).max() > 0.1, name  # mm
    with pytest.raises(InputError, match="unknown face unit 'jawOpn'"):
        head.face_unit("jawOpn")


def _skin(head, vertices=None):
    v = head.vertices if vertices is None else vertices
    return v[head.part("skin").vertex_slice]


def test_jaw_open_moves_the_chin_and_the_lower_teeth_down_not_the_skull(head):
    rest = head.vertices
    opened = head.deform({"jawOpen": 1.0})
    skin = head.part("skin").vertex_slice
    chin = head.joints["chin"]
    near_chin = np.flatnonzero(np.linalg.norm(rest[skin] - chin, axis=1) < 15) + skin.start
    assert len(near_chin) > 5
    assert np.mean(opened[near_chin, 1] - rest[near_chin, 1]) < -8  # mm, down
    lower, upper = head.part("teeth_lower").vertex_slice, head.part("teeth_upper").vertex_slice
    assert np.mean(opened[lower, 1] - rest[lower, 1]) < -5
    assert np.abs(opened[upper] - rest[upper]).max() < 0.5
    top = np.flatnonzero(rest[skin, 1] > head.joints["eye_left"][1] + 30) + skin.start
    assert np.abs(opened[top] - rest[top]).max() < 0.5
    # Weight 0 is the rest shape exactly; the dense and sparse forms agree.
    np.testing.assert_array_equal(head.deform(np.zeros(52)), rest)
    np.testing.assert_allclose(opened - rest, head.face_unit_dense("jawOpen"), atol=1e-4)


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_eyes_sit_in_their_sockets_between_the_eyelids(head, side):
    eye = head.vertices[head.part(f"eye_{side}").vertex_slice]
    centre = eye.mean(axis=0)
    radius = np.linalg.norm(eye - centre, axis=1).max()
    assert 12 < radius < 20  # an eyeball, in mm
    np.testing.assert_allclose(centre, head.joints[f"eye_{side}"], atol=1.0)
    assert np.sign(centre[0]) == (1 if side == "left" else -1)  # +x is the head's left
    # The eyelids: skin resting on the front of the eyeball, all round the centre.
    skin = _skin(head)
    d = np.linalg.norm(skin - centre, axis=1)
    lids = skin[(d < radius + 3) & (skin[:, 2] > centre[2] + 0.5 * radius)] - centre
    assert len(lids) >= 20
    for axis in (0, 1):
        assert lids[:, axis].min() < -5 and lids[:, axis].max() > 5, axis
    # Open, the front of the eye shows through the lids; blinking closes them over it.
    skin_t = head.triangles[head.part("skin").triangle_slice]
    pole = centre + np.array([0.0, 0.0, radius + 0.1])
    forward = np.array([0.0, 0.0, 1.0])
    blink = "eyeBlink" + side.capitalize()
    assert not _ray_hits([pole], forward, head.vertices.astype(np.float64), skin_t)[0]
    assert _ray_hits([pole], forward, head.deform({blink: 1.0}).astype(np.float64), skin_t)[0]


def _ray_hits(origins, direction, v, tri):
    """For each origin, whether the ray origin + s * direction (s > 0) crosses a triangle."""
    a, b, c = v[tri[:, 0]], v[tri[:, 1]], v[tri[:, 2]]
    e1, e2 = b - a, c - a
    p = np.cross(direction, e2)
    det = np.einsum("ij,ij->i", e1, p)
    ok = np.abs(det) > 1e-9
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    out = []
    for o in origins:
        s = o - a
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        w = (q @ direction) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        out.append(bool(np.any(ok & (u >= 0) & (w >= 0) & (u + w <= 1) & (t > 0))))
    return np.array(out)


def test_the_teeth_and_tongue_are_inside_the_closed_mouth(head):
    skin_t = head.triangles[head.part("skin").triangle_slice]
    v = head.vertices.astype(np.float64)
    for part in ("teeth_upper", "teeth_lower", "tongue"):
        pts = v[head.part(part).vertex_slice][::3]
        # The base mesh's lips part by a slit at the tongue's height: straight ahead, its sides
        # may show through it, so the tongue is only checked in the other directions.
        ahead = [[0, 0, 1]] if part != "tongue" else []
        for direction in ahead + [[0, 0, -1], [1, 0, 0], [-1, 0, 0], [0, -1, 0]]:
            hit = _ray_hits(pts, np.asarray(direction, float), v, skin_t)
            assert hit.all(), (part, direction, int((~hit).sum()))
    upper = v[head.part("teeth_upper").vertex_slice].mean(axis=0)
    lower = v[head.part("teeth_lower").vertex_slice].mean(axis=0)
    assert upper[1] > lower[1] and abs(upper[0]) < 1 and abs(lower[0]) < 1
    assert head.joints["chin"][1] < lower[1] < upper[1] < head.joints["eye_left"][1]


def test_macro_weights_follow_anny_for_a_young_adult_male():
    w = macro_target_weights()
    assert w["universal-male-young-averagemuscle-averageweight"] == 1.0
    for race in ("african", "asian", "caucasian"):
        assert w[f"{race}-male-young"] == pytest.approx(1 / 3)
    assert w["height/male-young-averagemuscle-averageweight-minheight"] == 0.5
    assert w["proportions/male-young-averagemuscle-averageweight-uncommonproportions"] == 0.5
    assert len(w) == 8 and not any("female" in k for k in w)
    # Between anchors the weights split linearly, and they still sum per block to 1.
    w = macro_target_weights(age=0.5 + 1 / 6, muscle=0.75)
    assert sum(v for k, v in w.items() if k.startswith("universal-")) == pytest.approx(1.0)
    assert w["universal-male-young-averagemuscle-averageweight"] == pytest.approx(0.5)
    with pytest.raises(InputError, match="age"):
        macro_target_weights(age=0.1)


def test_target_and_obj_lines_are_checked():
    idx, d = parse_target("# c\n3 0.1 0 -0.2\n\n5 0 0 1\n", 10, "x.target")
    assert idx.tolist() == [3, 5] and d[0].tolist() == [0.1, 0.0, -0.2]
    with pytest.raises(InputError, match=r"x.target:2: vertex 12 outside 0..9"):
        parse_target("1 0 0 0\n12 0 0 0\n", 10, "x.target")
    with pytest.raises(InputError, match=r"x.target:1: expected"):
        parse_target("1 0 0\n", 10, "x.target")
    m = parse_obj("v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0 0\ng a\nf 1/1 2/1 3/1\n")
    assert m.groups["a"][0].tolist() == [[0, 1, 2, 2]]
    with pytest.raises(InputError, match=r"base.obj:2: expected a face"):
        parse_obj("v 0 0 0\nf a/b c/d e/f\n")


def test_the_builder_refuses_a_missing_or_foreign_wheel_in_one_line(tmp_path, capsys):
    assert build_main(["--wheel", str(tmp_path / "no.whl"), "-o", str(tmp_path / "h.thha")]) == 1
    z = tmp_path / "other.whl"
    with zipfile.ZipFile(z, "w") as f:
        f.writestr("x/y.txt", "hi")
    assert build_main(["--wheel", str(z), "-o", str(tmp_path / "h.thha")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "no such wheel" in err[0] and "not an anny wheel" in err[1]
    assert not (tmp_path / "h.thha").exists()


def _anny_wheel():
    env = os.environ.get("THINKHEAD_ANNY_WHEEL")
    return Path(env) if env else None


@pytest.mark.skipif(_anny_wheel() is None, reason="set THINKHEAD_ANNY_WHEEL to an anny wheel to rebuild")
def test_the_build_reproduces_the_shipped_arrays():
    arrays, meta = build_head(AnnySource(wheel=_anny_wheel()), log=lambda m: None)
    add_registration(arrays, meta, MotionDatabase.load(), log=lambda m: None)
    decimate_skin(arrays, meta, log=lambda m: None)
    shipped, shipped_meta = asset_mod.read_asset_file(SHIPPED)
    assert set(arrays) == set(shipped)
    for name, a in arrays.items():
        if name not in ("reg_triangle", "reg_bary"):
            np.testing.assert_array_equal(a, shipped[name], err_msg=name)
    # A registered point on an edge is as near to both triangles that share it; which one wins
    # the tie differs with the numpy version (8 of 468 under numpy 2). The point is the same.
    v, f = arrays["vertices"].astype(np.float64), arrays["triangles"]

    def surface_points(asset):
        return np.einsum("pk,pkd->pd", asset["reg_bary"].astype(np.float64), v[f[asset["reg_triangle"]]])

    np.testing.assert_allclose(surface_points(arrays), surface_points(shipped), atol=1e-5)
    assert (arrays["reg_triangle"] == shipped["reg_triangle"]).mean() > 0.95
    assert meta["parts"] == shipped_meta["parts"]
    assert meta["registration"]["report"] == shipped_meta["registration"]["report"]
