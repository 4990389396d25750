"""Exports for other animation systems: description file, glTF, MPEG-4 FAP, blendshapes, CSV."""

import json

import numpy as np
import pytest

from thinkhead_native import facemesh as fm
from thinkhead_native.errors import InputError
from thinkhead_native.face.export import (
    FaceMotion,
    export_all,
    load_description,
    nnls,
    nnls_gram,
    solve_blendshape_weights,
    write_glb,
)
from thinkhead_native.face.export.csvout import read_pcs_csv, read_points_csv
from thinkhead_native.face.export.description import (
    DEFAULT_RULES,
    derive_shape,
    generate_description,
    parse_description,
)
from thinkhead_native.face.export.fap import fap_values, fapu_mm, read_fap

ARKIT_MOUTH = [
    "jawOpen",
    "mouthClose",
    "mouthFunnel",
    "mouthPucker",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
]


@pytest.fixture(scope="module")
def desc():
    return load_description()


@pytest.fixture(scope="module")
def neutral(desc):
    return desc.neutral.copy()


def smooth_trajectories(rng, frames, k, fps):
    t = np.arange(frames) / fps
    out = np.zeros((frames, k))
    for j in range(k):
        for _ in range(3):
            out[:, j] += rng.normal() * np.sin(2 * np.pi * rng.uniform(0.5, 4) * t + rng.uniform(0, 6))
    return out * 3.0


def synthetic_motion(rng, neutral, frames=60, k=6, fps=100.0):
    """A random low-rank PCA model over the real mesh: orthonormal smooth basis, smooth PCs."""
    n = len(neutral)
    raw = rng.normal(size=(k, n, 3))
    # Smooth each basis field over the face: weight by a Gaussian of the distance to a random point.
    for j in range(k):
        c = neutral[rng.integers(n)]
        raw[j] *= np.exp(-np.sum((neutral - c) ** 2, axis=1) / (2 * 30.0**2))[:, None]
    basis = np.linalg.qr(raw.reshape(k, -1).T)[0].T  # (k, n*3) orthonormal rows
    pcs = smooth_trajectories(rng, frames, k, fps)
    return FaceMotion(pcs=pcs, fps=fps, mean=neutral.reshape(-1), basis=basis, triangles=fm.triangles())


# --------------------------------------------------------------------------- description file
def test_default_description_is_valid_and_documented(desc):
    assert desc.units == "mm" and desc.n_points == fm.N_POINTS and desc.fps is None
    assert set(ARKIT_MOUTH) <= set(desc.shape_names)
    assert desc.feature_points["2.1"] == (fm.CHIN,)
    assert desc.feature_points["2.2"] == (fm.UPPER_LIP_INNER,) and desc.feature_points["2.3"] == (fm.LOWER_LIP_INNER,)
    assert desc.feature_points["8.3"] == (fm.MOUTH_CORNER_LEFT,) and desc.feature_points["8.4"] == (
        fm.MOUTH_CORNER_RIGHT,
    )
    assert {f.fap for f in desc.faps} >= {3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, *range(51, 61)}
    assert desc.raw["format"] == "thinkhead-face-description" and desc.raw["version"] == 1


def test_default_shapes_are_the_documented_rules_on_the_stored_neutral(desc, neutral):
    for shape in desc.shapes:
        dense = derive_shape(DEFAULT_RULES[shape.name], neutral)
        stored = shape.field(neutral, desc.reference_points)
        np.testing.assert_allclose(stored, dense, atol=0.0051, err_msg=shape.name)


def test_default_shapes_move_what_their_names_say(desc, neutral):
    f = dict(zip(desc.shape_names, desc.shape_fields(neutral)))
    assert f["jawOpen"][fm.CHIN, 1] == pytest.approx(-10, abs=0.01)
    assert abs(f["jawOpen"][fm.UPPER_LIP_OUTER]).max() < 0.01 and abs(f["jawOpen"][fm.NOSE_TIP]).max() == 0
    assert f["mouthStretchLeft"][fm.MOUTH_CORNER_LEFT, 0] > 4 and not f["mouthStretchLeft"][fm.MOUTH_CORNER_RIGHT].any()
    assert f["mouthStretchRight"][fm.MOUTH_CORNER_RIGHT, 0] < -4
    assert f["mouthPucker"][fm.MOUTH_CORNER_LEFT, 0] < -4 < 4 < f["mouthPucker"][fm.MOUTH_CORNER_RIGHT, 0]
    assert f["mouthPucker"][fm.UPPER_LIP_OUTER, 2] > 5 and f["mouthFunnel"][fm.UPPER_LIP_OUTER, 1] > 2
    assert f["mouthClose"][fm.LOWER_LIP_OUTER, 1] > 3 and f["mouthClose"][fm.UPPER_LIP_OUTER, 1] < -1
    assert f["mouthLowerDownLeft"][405, 1] < -3 and abs(f["mouthLowerDownLeft"][181, 1]) < 0.5


def test_derived_shape_is_evaluated_on_the_motions_neutral(desc, neutral):
    data = generate_description(neutral)
    data["shapes"] = [{"name": "jawOnly", "rule": DEFAULT_RULES["jawOpen"]}]
    d = parse_description(data, "mine.json")
    shifted = neutral + np.array([5.0, 0, 0])
    np.testing.assert_allclose(d.shape_fields(shifted)[0], derive_shape(DEFAULT_RULES["jawOpen"], neutral), atol=1e-9)


def _broken(tmp_path, neutral, change):
    data = generate_description(neutral, include_neutral=False)
    change(data)
    p = tmp_path / "rig.json"
    p.write_text(json.dumps(data))
    return p


@pytest.mark.parametrize(
    "change, key, words",
    [
        (lambda d: d.update(format="other"), "format", "thinkhead-face-description"),
        (lambda d: d.update(version=2), "version", "unsupported version 2"),
        (lambda d: d.update(units="m"), "units", "'mm'"),
        (lambda d: d.update(fps=-5), "fps", "positive"),
        (lambda d: d.update(shapes=[]), "shapes", "at least one shape"),
        (lambda d: d.pop("shapes"), "shapes", "missing"),
        (
            lambda d: d["shapes"][2]["points"].__setitem__(0, 468),
            "shapes[2] (mouthFunnel).points[0]",
            "out of range 0..467",
        ),
        (lambda d: d["shapes"][0]["points"].__setitem__(1, -1), "shapes[0] (jawOpen).points[1]", "out of range"),
        (lambda d: d["shapes"][1]["displacements_mm"].pop(), "shapes[1] (mouthClose).displacements_mm", "entries for"),
        (
            lambda d: d["shapes"][0].update(displacements_mm=[[0, 0, 0]] * len(d["shapes"][0]["points"])),
            "shapes[0] (jawOpen).displacements_mm",
            "empty",
        ),
        (lambda d: d["shapes"][3].update(name="jawOpen"), "shapes[3].name", "defined twice"),
        (
            lambda d: [d["shapes"][0].pop(k) for k in ("points", "displacements_mm", "rule")],
            "shapes[0] (jawOpen)",
            "needs 'points'",
        ),
        (lambda d: d["feature_points"]["2.1"].update(points=[999]), "feature_points.2.1.points[0]", "out of range"),
        (lambda d: d["faps"][0].update(fapu="XX"), "faps[0].fapu", "unknown FAPU"),
        (lambda d: d["faps"][0].update(feature_point="7.7"), "faps[0].feature_point", "unknown feature point"),
        (lambda d: d["fapu"]["MNS"].update(axis="w"), "fapu.MNS.axis", "'x', 'y' or 'z'"),
        (
            lambda d: d["shapes"][0]["rule"]["parts"][0].update(radius_mm=1),
            "shapes[0] (jawOpen).rule.parts[0].radius_mm",
            "core_mm < radius_mm",
        ),
    ],
)
def test_description_validation_errors_name_file_and_key(tmp_path, neutral, change, key, words):
    p = _broken(tmp_path, neutral, change)
    with pytest.raises(InputError) as e:
        load_description(p)
    msg = str(e.value)
    assert msg.startswith(f"{p}: key '{key}'") and words in msg and "\n" not in msg


def test_description_bad_json_and_missing_file(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text('{\n "format": "thinkhead-face-description",\n "version": 1,,\n}')
    with pytest.raises(InputError, match=r"bad\.json:3: not valid JSON"):
        load_description(p)
    with pytest.raises(InputError, match="no such face description"):
        load_description(tmp_path / "nope.json")


def test_description_cli_regenerates_and_checks(tmp_path, neutral, capsys):
    from thinkhead_native.export import main

    np.save(tmp_path / "n.npy", neutral)
    out = tmp_path / "d.json"
    assert main(["--neutral", str(tmp_path / "n.npy"), "-o", str(out)]) == 0
    assert main(["--check", str(out)]) == 0
    assert "ok, 20 shapes" in capsys.readouterr().out
    assert main(["--check", str(tmp_path / "n.npy")]) == 1  # not JSON: one line, exit 1


# --------------------------------------------------------------------------- glTF
def _accessor(g, blob, i):
    a = g.accessors[i]
    v = g.bufferViews[a.bufferView]
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[a.componentType]
    ncomp = {"SCALAR": 1, "VEC3": 3}[a.type]
    start = (v.byteOffset or 0) + (a.byteOffset or 0)
    arr = np.frombuffer(blob, dtype=dtype, count=a.count * ncomp, offset=start)
    return arr.reshape(a.count, ncomp) if ncomp > 1 else arr


def test_glb_round_trip_with_pygltflib(tmp_path, rng, neutral):
    pygltflib = pytest.importorskip("pygltflib")
    m = synthetic_motion(rng, neutral, frames=40, k=5, fps=30.0)
    path = write_glb(tmp_path / "face.glb", m)
    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    prim = g.meshes[0].primitives[0]
    pos = _accessor(g, blob, prim.attributes.POSITION)
    assert pos.shape == (fm.N_POINTS, 3)
    assert len(prim.targets) == 5 and g.meshes[0].extras["targetNames"][0] == "pc1"
    idx = _accessor(g, blob, prim.indices).reshape(-1, 3)
    assert idx.shape == (852, 3) and prim.mode == 4
    normals = _accessor(g, blob, prim.attributes.NORMAL)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1, atol=1e-5) and normals[fm.NOSE_TIP, 2] > 0.5
    anim = g.animations[0]
    s = anim.samplers[0]
    assert s.interpolation == "LINEAR" and anim.channels[0].target.path == "weights"
    assert anim.channels[0].target.node == 0 and g.nodes[0].mesh == 0
    times = _accessor(g, blob, s.input)
    assert len(times) == 40 and g.accessors[s.input].min == [0.0]
    assert g.accessors[s.input].max[0] == pytest.approx(39 / 30.0)
    np.testing.assert_allclose(np.diff(times), 1 / 30.0, atol=1e-6)
    weights = _accessor(g, blob, s.output).reshape(40, 5)
    targets = np.stack([_accessor(g, blob, t["POSITION"]) for t in prim.targets])
    assert np.abs(weights).max() < 10  # weights in standard deviations
    for k in (0, 17, 39):
        recon = pos + np.tensordot(weights[k], targets, axes=1)
        np.testing.assert_allclose(recon, m.points[k], atol=1e-3)
    assert g.asset.extras["fps"] == 30.0 and "mm" in g.asset.extras["units"]
    assert g.nodes[0].scale == [0.001, 0.001, 0.001]


def test_glb_markers_without_triangles_and_named_shapes(tmp_path, rng, neutral, desc):
    pygltflib = pytest.importorskip("pygltflib")
    full = synthetic_motion(rng, neutral, frames=12, k=3)
    ids = np.array(fm.MARKERS_18)
    cols = (ids[:, None] * 3 + np.arange(3)).reshape(-1)
    m = FaceMotion(pcs=full.pcs, fps=full.fps, mean=full.mean[cols], basis=full.basis[:, cols], point_ids=ids)
    g = pygltflib.GLTF2().load(str(write_glb(tmp_path / "m.glb", m)))
    assert g.meshes[0].primitives[0].mode == 0 and g.meshes[0].primitives[0].indices is None
    assert g.accessors[g.meshes[0].primitives[0].attributes.POSITION].count == 18
    g2 = pygltflib.GLTF2().load(str(write_glb(tmp_path / "s.glb", full, morphs="shapes", description=desc)))
    assert g2.meshes[0].extras["targetNames"] == desc.shape_names
    assert len(g2.meshes[0].primitives[0].targets) == len(desc.shapes)


# --------------------------------------------------------------------------- FAP
def jaw_motion(neutral, desc, d_mm, frames=11, fps=25.0):
    """One PC that moves the jaw-shape points straight down by 1 mm per unit, ramped 0..d_mm."""
    field = np.zeros_like(neutral)
    jaw = desc.shape_fields(neutral)[desc.shape_names.index("jawOpen")]
    field[:, 1] = -(np.abs(jaw[:, 1]) >= 9.5).astype(float)  # the rigid part of the jaw: chin, lower lip
    assert field[fm.CHIN, 1] == -1 and field[fm.LOWER_LIP_INNER, 1] == -1 and field[fm.UPPER_LIP_INNER, 1] == 0
    pcs = np.linspace(0, d_mm, frames)[:, None]
    return FaceMotion(pcs=pcs, fps=fps, mean=neutral.reshape(-1), basis=field.reshape(1, -1), triangles=fm.triangles())


def test_fap_open_jaw_from_a_synthetic_jaw_opening(tmp_path, neutral, desc):
    d = 8.0
    m = jaw_motion(neutral, desc, d)
    units = fapu_mm(m, desc)
    mns = neutral[2, 1] - neutral[fm.UPPER_LIP_INNER, 1]  # 9.15 (subnasale) to 2.2, on y
    assert units["MNS"] == pytest.approx(mns, rel=1e-6) and 15 < mns < 40
    assert units["MW"] == pytest.approx(neutral[fm.MOUTH_CORNER_LEFT, 0] - neutral[fm.MOUTH_CORNER_RIGHT, 0], rel=1e-6)
    faps, vals, _ = fap_values(m, desc)
    col = {f.fap: j for j, f in enumerate(faps)}
    np.testing.assert_allclose(vals[:, col[3]], np.linspace(0, d, 11) / mns * 1024, rtol=1e-5)
    assert np.abs(vals[:, col[5]]).max() < 1e-3  # lower lip moves with the jaw: relative 0
    assert np.abs(vals[:, col[4]]).max() < 1e-3  # upper lip does not move

    path = tmp_path / "jaw.fap"
    from thinkhead_native.face.export.fap import write_fap

    write_fap(path, m, desc, name="jaw test")
    text = path.read_text().splitlines()
    header = [ln for ln in text if not ln.startswith("#")][0]
    assert header == "2.1 jaw_test 25 11"
    name, fps, mask, ivals = read_fap(path)
    assert (name, fps, mask.shape) == ("jaw_test", 25.0, (11, 68))
    assert mask[:, 2].all() and not mask[:, 0].any() and not mask[:, 1].any()
    assert ivals[-1, 2] == round(d / mns * 1024) and ivals[0, 2] == 0
    assert mask[0].sum() == len(desc.faps)
    assert any("MNS = " in ln for ln in text if ln.startswith("#"))
    write_fap(path, m, desc, name="jaw", comments=False)
    bare = path.read_text().splitlines()
    assert bare[0] == "2.1 jaw 25 11" and len(bare) == 1 + 2 * 11
    assert bare[1:] == [ln for ln in text if not ln.startswith("#")][1:]


def test_fap_signs_of_lip_corners_and_upper_lip(neutral, desc):
    field = np.zeros_like(neutral)
    field[fm.MOUTH_CORNER_LEFT] = [1, 0, 0]  # both outer corners outward, upper lip mid down
    field[fm.MOUTH_CORNER_RIGHT] = [-1, 0, 0]
    field[fm.UPPER_LIP_OUTER] = [0, -1, 0]
    m = FaceMotion(pcs=[[0.0], [2.0]], fps=10, mean=neutral.reshape(-1), basis=field.reshape(1, -1))
    faps, vals, units = fap_values(m, desc)
    col = {f.fap: j for j, f in enumerate(faps)}
    assert vals[1, col[53]] == pytest.approx(2 / units["MW"] * 1024, rel=1e-5)  # stretch_l_cornerlip_o
    assert vals[1, col[54]] == pytest.approx(2 / units["MW"] * 1024, rel=1e-5)  # stretch_r_cornerlip_o
    assert vals[1, col[51]] == pytest.approx(2 / units["MNS"] * 1024, rel=1e-5)  # lower_t_midlip_o
    assert abs(vals[1, col[6]]) < 1e-6


def _subset(neutral, ids):
    ids = np.array(ids)
    cols = (ids[:, None] * 3 + np.arange(3)).reshape(-1)
    return FaceMotion(
        pcs=[[0.0], [1.0]], fps=10, mean=neutral.reshape(-1)[cols], basis=np.ones((1, cols.size)), point_ids=ids
    )


def test_fap_of_a_marker_set_writes_only_what_it_can_measure(neutral, desc):
    faps, vals, units = fap_values(_subset(neutral, fm.MARKERS_18), desc)
    assert set(units) == {"MW"}  # no subnasale, no eyes: only the mouth width
    assert [f.fap for f in faps] == [15, 53, 54]  # shift_jaw, the outer lip corners' stretch
    np.testing.assert_allclose(vals[1], np.array([-1, 1, -1]) * 1024 / units["MW"], rtol=1e-5)
    with pytest.raises(InputError, match="none of its FAPs"):
        fap_values(_subset(neutral, fm.STABLE), desc)


# --------------------------------------------------------------------------- NNLS, blendshapes
def test_nnls_matches_scipy(rng):
    so = pytest.importorskip("scipy.optimize")
    for m, s in ((40, 8), (9, 12), (300, 20)):  # over- and under-determined
        A = rng.normal(size=(m, s))
        B = rng.normal(size=(25, m))
        X = nnls(A, B)
        for b, x in zip(B, X):
            xs, rs = so.nnls(A, b)
            assert (x >= 0).all()
            assert np.linalg.norm(A @ x - b) == pytest.approx(rs, rel=1e-9, abs=1e-9)
            if m > s:
                np.testing.assert_allclose(x, xs, atol=1e-9)
    x1 = nnls(A, B[0])
    assert x1.shape == (20,) and np.allclose(x1, X[0])


def test_nnls_gram_handles_collinear_columns(rng):
    A = rng.normal(size=(30, 4))
    A = np.c_[A, A[:, 0]]  # a duplicated shape
    b = A[:, :4] @ np.array([1.0, 0.0, 2.0, 0.5])
    x = nnls_gram(A.T @ A, (A.T @ b)[None])[0]
    assert (x >= 0).all() and x[0] + x[4] == pytest.approx(1.0, abs=1e-8)
    np.testing.assert_allclose(A @ x, b, atol=1e-8)


def test_blendshape_weights_recover_a_known_mixture(neutral, desc, rng):
    fields = desc.shape_fields(neutral)
    truth = rng.uniform(0, 1, size=(50, len(fields))) * (rng.uniform(size=(50, len(fields))) < 0.4)
    left, right = desc.shape_names.index("mouthLeft"), desc.shape_names.index("mouthRight")
    truth[:, right] *= truth[:, left] == 0  # opposite shapes: the mixture is unique only if one is 0
    pts = neutral + np.tensordot(truth, fields, axes=1)
    m = FaceMotion(
        pcs=np.zeros((50, 1)), fps=30, mean=neutral.reshape(-1), basis=np.zeros((1, neutral.size)), points=pts
    )
    w = solve_blendshape_weights(m, desc)
    np.testing.assert_allclose(w, truth, atol=1e-4)


# --------------------------------------------------------------------------- CSV, export_all
def test_export_all_writes_every_kind(tmp_path, rng, neutral, desc):
    m = synthetic_motion(rng, neutral, frames=101, k=4, fps=100.0)
    out = export_all(
        m,
        {
            "glb": tmp_path / "a.glb",
            "fap": tmp_path / "a.fap",
            "csv": tmp_path / "pts.csv",
            "blendshapes": tmp_path / "w.csv",
            "blendshapes_json": tmp_path / "w.json",
            "glb_shapes": None,
        },
        fps=25,
    )
    assert set(out) == {"glb", "fap", "csv", "pcs_csv", "blendshapes", "blendshapes_json"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.fap", "a.glb", "pts.csv", "pts.pcs.csv", "w.csv", "w.json"]

    times, pts, ids = read_points_csv(tmp_path / "pts.csv")
    assert len(times) == 26 and times[-1] == pytest.approx(1.0) and (ids == np.arange(468)).all()
    head = (tmp_path / "pts.csv").read_text().splitlines()[:4]
    assert "fps 25" in head[0] and "mm" in head[1] and "p13_upper_lip_inner_x" in head[3]
    t2, pcs = read_pcs_csv(tmp_path / "pts.pcs.csv")
    np.testing.assert_allclose(t2, times)
    np.testing.assert_allclose(pcs[0], m.pcs[0], rtol=1e-5, atol=1e-5)  # frame 0 kept at time 0
    recon = m.mean.reshape(-1, 3) + (pcs @ m.basis).reshape(26, -1, 3)
    np.testing.assert_allclose(pts, recon, atol=2e-3)  # CSV rounds to 0.1 µm / 6 digits

    from thinkhead_native.face.head.asset import ARKIT_NAMES

    doc = json.loads((tmp_path / "w.json").read_text())
    assert doc["fps"] == 25 and doc["shapes"] == list(ARKIT_NAMES) and len(doc["weights"]) == 26
    assert doc["format"] == "thinkhead-arkit-weights" and "median_relative_residual" in doc["residual"]
    lines = (tmp_path / "w.csv").read_text().splitlines()
    assert lines[0].startswith("# ") and "fps 25" in lines[0] and "relative residual" in lines[1]
    assert lines[2] == "frame,time_s," + ",".join(ARKIT_NAMES)
    row = lines[3 + 4].split(",")
    assert row[0] == "4" and float(row[1]) == pytest.approx(0.16)
    np.testing.assert_allclose([float(v) for v in row[2:]], doc["weights"][4], atol=2e-6)
    assert min(min(r) for r in doc["weights"]) >= 0 and max(max(r) for r in doc["weights"]) <= 1
    assert read_fap(tmp_path / "a.fap")[1] == 25.0

    # A description of one's own rig: its shapes, by NNLS, as before.
    own = export_all(m, {"blendshapes_json": tmp_path / "own.json"}, description=desc, fps=25)
    assert json.loads(own["blendshapes_json"].read_text())["shapes"] == desc.shape_names


def test_csv_round_trip_at_native_rate(tmp_path, rng, neutral):
    m = synthetic_motion(rng, neutral, frames=7, k=3, fps=30.0)
    export_all(m, {"points_csv": tmp_path / "p.csv", "pcs_csv": tmp_path / "c.csv"})
    times, pts, _ = read_points_csv(tmp_path / "p.csv")
    np.testing.assert_allclose(times, np.arange(7) / 30.0, atol=1e-6)
    np.testing.assert_allclose(pts, m.points, atol=1e-4)
    np.testing.assert_allclose(read_pcs_csv(tmp_path / "c.csv")[1], m.pcs, rtol=1e-5, atol=1e-6)


def test_export_all_rejects_unknown_kinds_and_leaves_nothing(tmp_path, rng, neutral):
    m = synthetic_motion(rng, neutral, frames=5, k=2)
    with pytest.raises(InputError, match="unknown export kind.*bvh"):
        export_all(m, {"bvh": tmp_path / "x.bvh"})
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(InputError, match="bad.json: key 'format'"):
        export_all(m, {"fap": tmp_path / "x.fap"}, description=bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


def test_face_motion_checks_shapes(neutral):
    with pytest.raises(InputError, match="basis"):
        FaceMotion(pcs=np.zeros((3, 2)), fps=25, mean=neutral.reshape(-1), basis=np.zeros((3, neutral.size)))
    with pytest.raises(InputError, match="fps"):
        FaceMotion(pcs=np.zeros((3, 1)), fps=0, mean=neutral.reshape(-1), basis=np.zeros((1, neutral.size)))


def test_description_fps_sets_the_export_rate_and_variance_scales_glb_weights(tmp_path, rng, neutral):
    pygltflib = pytest.importorskip("pygltflib")
    m = synthetic_motion(rng, neutral, frames=31, k=3, fps=30.0)
    m.variance = np.array([4.0, 1.0, 0.25])
    data = generate_description(neutral, include_neutral=False)
    data["fps"] = 10
    out = export_all(m, {"glb_pcs": tmp_path / "a.glb", "pcs_csv": tmp_path / "c.csv"}, description=data)
    times, pcs = read_pcs_csv(out["pcs_csv"])
    np.testing.assert_allclose(times, np.arange(11) / 10.0, atol=1e-6)
    g = pygltflib.GLTF2().load(str(out["glb_pcs"]))
    s = g.animations[0].samplers[0]
    w = _accessor(g, g.binary_blob(), s.output).reshape(11, 3)
    np.testing.assert_allclose(w, pcs / np.array([2.0, 1.0, 0.5]), rtol=1e-4, atol=1e-5)
    assert g.asset.extras["fps"] == 10
