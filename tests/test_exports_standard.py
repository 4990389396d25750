"""Exports that standard rigs and tools take as they are: ARKit weights, the whole-head glTF (read back
with pygltflib and played in Blender), speech timing (JSON, TextGrid read by praatio, WAV), visemes
for TalkingHead, and MPEG-4 FAP with its direction rules and FAP 1 (read by a strict reader)."""

import json
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import numpy as np
import pytest

from thinkhead_native import facemesh as fm
from thinkhead_native.errors import InputError
from thinkhead_native.face.export import FaceMotion, export_all, fit_arkit, load_description
from thinkhead_native.face.export.arkit import GAZE_UNITS, HEAD_COLUMNS, compare_fits
from thinkhead_native.face.export.headglb import head_quaternions, quaternion_matrix
from thinkhead_native.face.head.asset import ARKIT_NAMES, load_head_asset
from thinkhead_native.face.head.retarget import OPPOSED_PAIRS, Retargeter
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.life import LifeTrack

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def db():
    return MotionDatabase.load()


@pytest.fixture(scope="module")
def head():
    return load_head_asset()


@pytest.fixture(scope="module")
def retargeter(head):
    return Retargeter(head, pinned=GAZE_UNITS)


def recorded_motion(db, sentence=3, step=12, life=None):
    """A stretch of a recorded sentence of the shipped database as a FaceMotion at 300/step fps."""
    pcs = db.pcs[db.offsets[sentence] : db.offsets[sentence + 1]][::step]
    return FaceMotion(
        pcs=pcs,
        fps=300.0 / step,
        mean=db.mean,
        basis=db.basis,
        triangles=db.triangles,
        point_ids=db.point_ids,
        variance=db.variance,
        neutral=db.rest_points(),
        life=life,
    )


def synthetic_life(n, fps, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    rot = np.stack([0.15 * np.sin(2 * t + 0.3), 0.08 * np.sin(3 * t), 0.05 * np.cos(1.5 * t)], axis=1)
    move = np.stack([2.0 * np.sin(t), 1.0 * np.cos(2 * t), 0.5 * t], axis=1)
    blink = np.zeros((n, 2))
    blink[n // 3 : n // 3 + 3] = [1.0, 0.8]
    gaze = np.stack([0.3 * np.sin(4 * t), -0.2 * np.cos(t)], axis=1) + rng.normal(0, 0.01, (n, 2))
    return LifeTrack(fps, rot, move, blink, gaze)


# --------------------------------------------------------------------------- ARKit weights
def test_bounded_fit_is_the_regularised_least_squares_scipy_solves(db, retargeter):
    """The reduced solve of the retargeter against lsq_linear on the full regularised problem."""
    from scipy.optimize import lsq_linear

    rt = retargeter
    motion = recorded_motion(db, step=30)
    fitted = (np.linalg.norm(rt.basis, axis=0) > 1e-6) & ~np.isin(np.array(rt.names), GAZE_UNITS)
    rest = motion.mesh_points(motion.rest)
    deltas = rt.displacements(motion.mesh_points(motion.points.astype(np.float64), fill=rest), rest)
    fit = fit_arkit(motion, retargeter=rt)
    a = rt.basis[:, fitted]
    checked = 0
    for k, d in enumerate(deltas):
        w = fit.weights[k, fitted]
        # |a w - d|^2 + l2 |w|^2 + l1 sum w = |[a; sqrt(l2) I] w - [d; -l1 / (2 sqrt(l2))]|^2 + const
        big = np.vstack([a, np.sqrt(rt.l2) * np.eye(a.shape[1])])
        rhs = np.concatenate([d.reshape(-1), np.full(a.shape[1], -rt.l1 / (2 * np.sqrt(rt.l2)))])
        names = [n for n, f in zip(rt.names, fitted) if f]
        active = {n for n, v in zip(names, w) if v > 0}
        if any(x in active and y in active for x, y in OPPOSED_PAIRS):
            raise AssertionError(f"frame {k}: both of an opposed pair are active")
        # The reference: scipy on the full problem with the same side of each opposed pair held at
        # 0 (a unit that is 0 while its partner is active); it must find the same optimum.
        upper = np.ones(len(names))
        for x, y in OPPOSED_PAIRS:
            if x in names and y in names:
                if x in active:
                    upper[names.index(y)] = 0.0
                elif y in active:
                    upper[names.index(x)] = 0.0
        free = upper > 0
        ref = np.zeros(len(names))
        ref[free] = lsq_linear(big[:, free], rhs, bounds=(0.0, 1.0), method="bvls", tol=1e-12).x
        on = {n for n, v in zip(names, ref) if v > 1e-9}
        if any(x in on and y in on for x, y in OPPOSED_PAIRS):
            continue  # a pair both at 0 in w that the unpinned optimum would use: another branch
        cost = np.sum((big @ w - rhs) ** 2)
        assert cost <= np.sum((big @ ref - rhs) ** 2) * (1 + 1e-6) + 1e-6, k
        np.testing.assert_allclose(w, ref, atol=2e-3)
        checked += 1
    assert checked >= 0.6 * len(deltas)


def test_arkit_weights_are_52_in_range_sparse_and_zero_at_rest(db, retargeter):
    motion = recorded_motion(db)
    fit = fit_arkit(motion, retargeter=retargeter)
    assert fit.names == ARKIT_NAMES and fit.weights.shape == (motion.n_frames, 52)
    assert fit.weights.min() >= 0 and fit.weights.max() <= 1
    assert (fit.weights > 1e-3).sum(axis=1).mean() < 20  # sparse
    assert fit.weights[:, [ARKIT_NAMES.index(n) for n in GAZE_UNITS]].max() == 0  # no iris: no gaze
    for a, b in OPPOSED_PAIRS:
        i, j = ARKIT_NAMES.index(a), ARKIT_NAMES.index(b)
        assert not ((fit.weights[:, i] > 0) & (fit.weights[:, j] > 0)).any(), (a, b)
    assert np.isfinite(fit.summary()["median_relative_residual"])
    # At rest every weight is exactly 0.
    still = FaceMotion(
        pcs=np.repeat(db.rest_pcs()[None], 4, axis=0),
        fps=25,
        mean=db.mean,
        basis=db.basis,
        point_ids=db.point_ids,
        neutral=db.rest_points(),
    )
    assert fit_arkit(still, retargeter=retargeter).weights.max() == 0.0


def test_arkit_weights_recover_a_known_mixture_without_regularisation(db, head):
    rt = Retargeter(head, l2=1e-9, l1=0.0, pinned=GAZE_UNITS)
    truth = np.zeros((3, 52))
    truth[0, ARKIT_NAMES.index("jawOpen")] = 0.6
    truth[1, [ARKIT_NAMES.index("mouthSmileLeft"), ARKIT_NAMES.index("mouthPucker")]] = [0.4, 0.3]
    truth[2, [ARKIT_NAMES.index("mouthFunnel"), ARKIT_NAMES.index("mouthLeft")]] = [0.5, 0.2]
    rest = db.rest_points()
    head_delta = (truth @ rt.basis.T).reshape(3, 468, 3)
    points = rest + head_delta @ rt.rotation / rt.scale  # the registration's similarity, inverted
    m = FaceMotion(
        pcs=np.zeros((3, 1)), fps=25, mean=db.mean, basis=np.zeros((1, db.mean.size)), points=points, neutral=rest
    )
    fit = fit_arkit(m, retargeter=rt)
    np.testing.assert_allclose(fit.weights, truth, atol=1e-3)
    assert fit.residual_mm.max() < 1e-3


def test_a_marker_database_is_refused_in_one_line(db, retargeter):
    ids = np.array(fm.MARKERS_18)
    cols = (ids[:, None] * 3 + np.arange(3)).reshape(-1)
    full = recorded_motion(db, step=60)
    m = FaceMotion(
        pcs=full.pcs, fps=full.fps, mean=full.mean[cols], basis=full.basis[:, cols], point_ids=ids, neutral=None
    )
    with pytest.raises(InputError) as e:
        fit_arkit(m, retargeter=retargeter)
    msg = str(e.value)
    assert "18 points cannot carry the ARKit fit" in msg and "\n" not in msg


def test_life_fills_blinks_gaze_and_head_columns(db, retargeter, head):
    motion = recorded_motion(db, step=20)
    life = synthetic_life(motion.n_frames, motion.fps)
    motion.life = life
    fit = fit_arkit(motion, retargeter=retargeter)
    col = {n: i for i, n in enumerate(fit.columns)}
    assert fit.columns[-3:] == list(HEAD_COLUMNS) and fit.table.shape == (motion.n_frames, 55)
    np.testing.assert_allclose(fit.table[:, col["headYaw"]], life.head_rotation[:, 0], atol=1e-6)
    assert (fit.weights[:, col["eyeBlinkLeft"]] >= life.blink[:, 0] - 1e-6).all()
    assert fit.weights[:, col["eyeBlinkLeft"]].max() == 1.0
    yaw = life.gaze[:, 0]
    assert (fit.weights[yaw > 0.05, col["eyeLookOutLeft"]] > 0).all()
    assert (fit.weights[yaw > 0.05, col["eyeLookInLeft"]] == 0).all()
    assert (fit.weights[yaw < -0.05, col["eyeLookOutRight"]] > 0).all()
    for a, b in OPPOSED_PAIRS:
        assert not ((fit.weights[:, col[a]] > 0) & (fit.weights[:, col[b]] > 0)).any(), (a, b)
    assert fit.weights.min() >= 0 and fit.weights.max() <= 1


def test_residual_table_has_both_fits(db, retargeter):
    out = compare_fits(recorded_motion(db, step=30), load_description(), retargeter=retargeter)
    old, new = out["nnls_description"], out["arkit_bounded"]
    assert old["shapes"] == 20 and new["shapes"] == 52
    assert new["weight_max"] <= 1 < old["weight_max"]
    for row in (old, new):
        for part in ("all_points", "lips"):
            assert 0 <= row[part]["median_relative"] < 1.5


# --------------------------------------------------------------------------- the whole-head glb
def _acc(g, blob, i):
    a = g.accessors[i]
    v = g.bufferViews[a.bufferView]
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[a.componentType]
    n = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[a.type]
    arr = np.frombuffer(blob, dtype=dtype, count=a.count * n, offset=(v.byteOffset or 0) + (a.byteOffset or 0))
    return arr.reshape(a.count, n) if n > 1 else arr


def _png_size(data: bytes):
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h, depth, colour = struct.unpack(">IIBB", data[16:26])
    pos, idat = 8, b""
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        assert struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])[0] == zlib.crc32(kind + body)
        idat += body if kind == b"IDAT" else b""
        pos += 12 + length
    raw = zlib.decompress(idat)
    assert len(raw) == h * (1 + 3 * w) and depth == 8 and colour == 2
    return w, h


def file_vertices(g, blob, t):
    """Every vertex's world position (m, glTF axes) at time t, evaluated from the file alone:
    LINEAR weights, slerp rotation, LINEAR translation, node transforms."""
    anim = g.animations[0]
    node = g.nodes[1]
    times = _acc(g, blob, anim.samplers[0].input).astype(np.float64)
    k = int(np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1))
    k1 = min(k + 1, len(times) - 1)
    u = 0.0 if k1 == k else (t - times[k]) / (times[k1] - times[k])
    u = float(np.clip(u, 0, 1))
    rot, move = np.eye(3), np.zeros(3)
    weights = None
    for ch in anim.channels:
        out = _acc(g, blob, anim.samplers[ch.sampler].output).astype(np.float64)
        if ch.target.path == "weights":
            w = out.reshape(len(times), -1)
            weights = (1 - u) * w[k] + u * w[k1]
        elif ch.target.path == "rotation":
            q0, q1 = out[k], out[k1]
            if q0 @ q1 < 0:
                q1 = -q1
            ang = np.arccos(np.clip(q0 @ q1, -1, 1))
            q = q0 if ang < 1e-9 else (np.sin((1 - u) * ang) * q0 + np.sin(u * ang) * q1) / np.sin(ang)
            rot = quaternion_matrix(q)
        elif ch.target.path == "translation":
            move = (1 - u) * out[k] + u * out[k1]
    assert node.mesh == 0 and g.nodes[0].children == [1]
    scale = np.array(g.nodes[0].scale)
    parts = []
    for prim in g.meshes[0].primitives:
        base = _acc(g, blob, prim.attributes.POSITION).astype(np.float64)
        targets = np.stack([_acc(g, blob, tg["POSITION"]) for tg in prim.targets]).astype(np.float64)
        local = base + np.tensordot(weights, targets, axes=1)
        used = np.unique(_acc(g, blob, prim.indices))  # what an importer keeps of the primitive
        parts.append(local[used])
    local = np.concatenate(parts)
    return (local @ rot.T + move) * scale


@pytest.fixture(scope="module")
def head_glb(tmp_path_factory, db):
    motion = recorded_motion(db, step=12)
    motion.life = synthetic_life(motion.n_frames, motion.fps, seed=3)
    path = tmp_path_factory.mktemp("glb") / "head.glb"
    export_all(motion, {"glb": path})
    return path, motion


def test_head_glb_reads_back_whole_with_pygltflib(head_glb, head):
    pygltflib = pytest.importorskip("pygltflib")
    path, motion = head_glb
    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    mesh = g.meshes[0]
    assert mesh.extras["targetNames"] == list(ARKIT_NAMES)
    assert [p.extras["part"] for p in mesh.primitives] == list(head.parts)
    assert sum(g.accessors[p.attributes.POSITION].count for p in mesh.primitives) == head.n_vertices
    for prim, part in zip(mesh.primitives, head.parts.values()):
        assert len(prim.targets) == 52 and prim.mode == 4
        uv = _acc(g, blob, prim.attributes.TEXCOORD_0)
        np.testing.assert_array_equal(uv, head.uvs[part.vertex_slice])
        assert g.materials[prim.material].name == part.material
    skin = g.materials[mesh.primitives[0].material]
    assert skin.pbrMetallicRoughness.baseColorTexture.index == 0
    img = g.images[g.textures[0].source]
    view = g.bufferViews[img.bufferView]
    assert img.mimeType == "image/png"
    assert _png_size(blob[view.byteOffset : view.byteOffset + view.byteLength]) == (512, 512)
    # The animation: 52 weights in [0, 1] a frame, the head's rotation and translation.
    anim = g.animations[0]
    paths = [c.target.path for c in anim.channels]
    assert paths == ["weights", "rotation", "translation"] and {c.target.node for c in anim.channels} == {1}
    times = _acc(g, blob, anim.samplers[0].input)
    np.testing.assert_allclose(times, np.arange(motion.n_frames) / motion.fps, atol=1e-6)
    w = _acc(g, blob, anim.samplers[0].output).reshape(motion.n_frames, 52)
    assert w.min() >= 0 and w.max() <= 1 and w.max() > 0.1
    quats = _acc(g, blob, anim.samplers[1].output)
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1, atol=1e-6)
    np.testing.assert_allclose(quats, head_quaternions(motion.life.head_rotation), atol=1e-6)
    for extras in (g.asset.extras, g.scenes[0].extras):
        assert extras["fps"] == motion.fps and extras["frame_start"] == 0
        assert extras["frame_end"] == motion.n_frames - 1 and extras["frames"] == motion.n_frames


def test_head_rotation_follows_the_life_conventions():
    up, left, tip = (head_quaternions(np.array([r])) for r in ([0, 0.3, 0], [0.3, 0, 0], [0, 0, 0.3]))
    front, top = np.array([0, 0, 1.0]), np.array([0, 1.0, 0])
    assert (quaternion_matrix(up[0]) @ front)[1] > 0.25  # pitch > 0: the face tilts up
    assert (quaternion_matrix(left[0]) @ front)[0] > 0.25  # yaw > 0: to the face's left (+x)
    assert (quaternion_matrix(tip[0]) @ top)[0] > 0.25  # roll > 0: the top toward its left


def test_mask_pc_glb_stays_available(tmp_path, db):
    pygltflib = pytest.importorskip("pygltflib")
    motion = recorded_motion(db, step=60)
    out = export_all(motion, {"glb_pcs": tmp_path / "mask.glb"})
    g = pygltflib.GLTF2().load(str(out["glb_pcs"]))
    assert g.meshes[0].extras["targetNames"][0] == "pc1" and g.asset.extras["morph_targets"] == "pcs"


def run_blender(glb: Path, out: Path, fps=None):
    cmd = ["blender", "-b", "--factory-startup", "--python", str(HERE / "blender_glb_check.py"), "--", str(glb)]
    cmd += [str(out)] + ([str(fps)] if fps else [])
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0 and "blender-check-done" in r.stdout, r.stdout[-2000:] + r.stderr[-2000:]
    data = np.load(out)
    return data["coords"], json.loads(str(data["info"]))


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("blender") is None, reason="blender is not installed (apt-get install blender)")
@pytest.mark.parametrize("scene_fps", [None, 25])
def test_blender_plays_every_vertex_where_the_file_says(head_glb, tmp_path, scene_fps):
    pygltflib = pytest.importorskip("pygltflib")
    path, motion = head_glb
    coords, info = run_blender(path, tmp_path / "blender.npz", scene_fps)
    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    assert info["n_vertices"] == coords.shape[1] == sum(len(p) for p in [file_vertices(g, blob, 0.0)])
    assert info["shape_keys"] == list(ARKIT_NAMES)
    assert set(info["slider_min"]) == {0.0} and set(info["slider_max"]) == {1.0}
    assert info["materials"] == ["skin", "eye", "lashes", "teeth", "tongue"] and info["uv_layers"]
    props = info["scene_properties"]
    assert props["fps"] == motion.fps and props["frame_end"] == motion.n_frames - 1
    fps = info["fps"]
    assert fps == (scene_fps or 24)
    # Blender keys the animation by time at its scene rate: frames 0 .. (F-1) / fps_file * fps.
    end = (motion.n_frames - 1) / motion.fps * fps
    assert info["action_ranges"][0] == pytest.approx([0.0, end], abs=1e-3)
    worst = 0.0
    for frame, got in zip(info["frames"], coords):
        want = file_vertices(g, blob, frame / fps)
        want_blender = want[:, [0, 2, 1]] * np.array([1.0, -1.0, 1.0])  # glTF y up -> Blender z up
        worst = max(worst, float(np.abs(got - want_blender).max()))
    assert len(info["frames"]) >= int(end)
    assert worst < 1e-4, f"largest difference {worst * 1000:.4f} mm"  # 0.1 mm, in metres
