"""Exports that standard rigs and tools take as they are: ARKit weights, the whole-head glTF (read back
with pygltflib and played in Blender), speech timing (JSON, TextGrid read by praatio, WAV), visemes
for TalkingHead, and MPEG-4 FAP with its directions, ranges, FAP 1 and FAP 2 (read by a strict reader)."""

import json
import shutil
import struct
import subprocess
import wave
import zlib
from pathlib import Path

import numpy as np
import pytest

from thinkhead_native import facemesh as fm
from thinkhead_native.errors import InputError
from thinkhead_native.face.export import (
    FaceMotion,
    SpeechTrack,
    export_all,
    fit_arkit,
    load_description,
    rest_in_silence,
)
from thinkhead_native.face.export.arkit import (
    ARKIT_L1,
    GAZE_UNITS,
    HEAD_COLUMNS,
    LIP_WEIGHT,
    arkit_retargeter,
    compare_fits,
    residual_correctives,
)
from thinkhead_native.face.export.fap import fap_values, read_fap
from thinkhead_native.face.export.headglb import head_quaternions, quaternion_matrix
from thinkhead_native.face.export.speech import OVR_VISEMES, PHONE_VISEME, talkinghead_audio, viseme_intervals
from thinkhead_native.face.head.asset import ARKIT_NAMES
from thinkhead_native.face.head.retarget import OPPOSED_PAIRS, Retargeter
from thinkhead_native.motion.database import MotionDatabase
from thinkhead_native.motion.life import LifeTrack
from thinkhead_native.speech.timing import PhoneTiming

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def db():
    return MotionDatabase.load()


@pytest.fixture(scope="module")
def retargeter(head):
    return arkit_retargeter(head)  # as the export fits: lips weighted, its own L1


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
    """The reduced solve of the retargeter against lsq_linear on the full regularised problem, the
    lip points weighted by LIP_WEIGHT as the export fits them."""
    from scipy.optimize import lsq_linear

    rt = retargeter
    motion = recorded_motion(db, step=30)
    fitted = (np.linalg.norm(rt.basis, axis=0) > 1e-6) & ~np.isin(np.array(rt.names), GAZE_UNITS)
    rest = motion.mesh_points(motion.rest)
    deltas = rt.displacements(motion.mesh_points(motion.points.astype(np.float64), fill=rest), rest)
    fit = fit_arkit(motion, retargeter=rt)
    assert LIP_WEIGHT > 1 and rt.l1 == ARKIT_L1
    row = np.ones((468, 3))
    row[list(fm.LIPS)] = np.sqrt(LIP_WEIGHT)  # sum_i c_i |B_i w - d_i|^2: rows scaled by sqrt(c_i)
    a = rt.basis[:, fitted] * row.reshape(-1, 1)
    checked = 0
    for k, d in enumerate(deltas):
        w = fit.weights[k, fitted]
        # |a w - d|^2 + l2 |w|^2 + l1 sum w = |[a; sqrt(l2) I] w - [d; -l1 / (2 sqrt(l2))]|^2 + const
        big = np.vstack([a, np.sqrt(rt.l2) * np.eye(a.shape[1])])
        rhs = np.concatenate([(d * row).reshape(-1), np.full(a.shape[1], -rt.l1 / (2 * np.sqrt(rt.l2)))])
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
        if any((x in on or y in on) and not (x in active or y in active) for x, y in OPPOSED_PAIRS):
            # a pair both at 0 in w that the optimum without that pin uses: the solver pinned one of
            # them in an earlier round (its partner then left), another branch of the pair rule
            continue
        cost = np.sum((big @ w - rhs) ** 2)
        assert cost <= np.sum((big @ ref - rhs) ** 2) * (1 + 1e-6) + 1e-6, k
        np.testing.assert_allclose(w, ref, atol=1e-2)  # the cost above is the test; flat directions move w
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


@pytest.fixture(scope="module")
def corrective_glb(tmp_path_factory, db):
    motion = recorded_motion(db, sentence=7, step=12)
    motion.life = synthetic_life(motion.n_frames, motion.fps, seed=4)
    path = tmp_path_factory.mktemp("glb") / "corrective.glb"
    export_all(motion, {"glb": path}, glb_correctives=3)
    return path, motion


CORRECTIVE_NAMES = [f"corrective{c:02d}_{s}" for c in (1, 2, 3) for s in ("pos", "neg")]


def test_correctives_are_extra_targets_in_range(corrective_glb, head):
    pygltflib = pytest.importorskip("pygltflib")
    path, motion = corrective_glb
    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    assert g.meshes[0].extras["targetNames"] == list(ARKIT_NAMES) + CORRECTIVE_NAMES
    assert all(len(p.targets) == 58 for p in g.meshes[0].primitives)
    assert "6 correctives" in g.asset.extras["morph_targets"]
    w = _acc(g, blob, g.animations[0].samplers[0].output).reshape(motion.n_frames, 58)
    assert w.min() >= 0 and w.max() <= 1
    cw = w[:, 52:]
    assert not ((cw[:, 0::2] > 0) & (cw[:, 1::2] > 0)).any()  # a pair's two sides are never both on
    assert (cw.max(axis=0)[0::2] + cw.max(axis=0)[1::2] >= 1 - 1e-6).all()  # each direction reaches 1
    # Only the skin's face region moves: the eyes, teeth and tongue keep still.
    for prim in g.meshes[0].primitives[1:]:
        for tg in prim.targets[52:]:
            assert np.abs(_acc(g, blob, tg["POSITION"])).max() == 0


def test_correctives_carry_what_the_weights_leave(db, retargeter):
    motion = recorded_motion(db, sentence=7, step=10)
    fit = fit_arkit(motion, retargeter=retargeter)
    cor = residual_correctives(motion, fit, retargeter, 4)
    assert cor.names == tuple(f"corrective{c:02d}_{s}" for c in (1, 2, 3, 4) for s in ("pos", "neg"))
    assert 0.5 < cor.explained <= 1
    rest = motion.mesh_points(motion.rest)
    d = retargeter.displacements(motion.mesh_points(motion.points.astype(np.float64), fill=rest), rest)
    still = retargeter.correspondence_motion(retargeter.head.vertices)
    at_points = np.stack([retargeter.correspondence_motion(retargeter.head.vertices + t) - still for t in cor.targets])
    plain = (fit.weights @ retargeter.basis.T).reshape(d.shape) - d
    fixed = plain + np.tensordot(cor.weights, at_points, axes=1)
    lips = list(fm.LIPS)
    assert np.sqrt((fixed**2).mean()) < 0.6 * np.sqrt((plain**2).mean())
    assert np.sqrt((fixed[:, lips] ** 2).mean()) < 0.6 * np.sqrt((plain[:, lips] ** 2).mean())
    with pytest.raises(InputError):
        residual_correctives(motion, fit, retargeter, 0)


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
    assert _png_size(blob[view.byteOffset : view.byteOffset + view.byteLength]) == head.texture.shape[1::-1]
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
@pytest.mark.parametrize("which, scene_fps", [("plain", None), ("plain", 25), ("correctives", 25)])
def test_blender_plays_every_vertex_where_the_file_says(request, which, tmp_path, scene_fps):
    pygltflib = pytest.importorskip("pygltflib")
    path, motion = request.getfixturevalue("head_glb" if which == "plain" else "corrective_glb")
    coords, info = run_blender(path, tmp_path / "blender.npz", scene_fps)
    g = pygltflib.GLTF2().load(str(path))
    blob = g.binary_blob()
    assert info["n_vertices"] == coords.shape[1] == sum(len(p) for p in [file_vertices(g, blob, 0.0)])
    assert info["shape_keys"] == list(ARKIT_NAMES) + (CORRECTIVE_NAMES if which == "correctives" else [])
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
    print(f"blender {which} scene fps {fps}: largest difference {worst * 1000:.5f} mm")
    assert worst < 1e-4, f"largest difference {worst * 1000:.4f} mm"  # 0.1 mm, in metres


def test_generated_silence_is_at_rest(db, retargeter):
    from thinkhead_native.motion.generator import Generator

    timing = [("SIL", 0.0, 0.8), ("B", 0.8, 0.9), ("AA", 0.9, 1.1), ("M", 1.1, 1.2), ("SIL", 1.2, 2.2)]
    gen = Generator(db).generate(timing)
    fps = 25.0
    m = FaceMotion(
        pcs=gen.at_fps(fps),
        fps=fps,
        mean=db.mean,
        basis=db.basis,
        point_ids=db.point_ids,
        variance=db.variance,
        neutral=db.rest_points(),
    )
    assert fit_arkit(m, retargeter=retargeter).weights.max() > 0.2  # the database's silences move
    m = rest_in_silence(m, timing)  # what export_all does with the speech's timing
    fit = fit_arkit(m, retargeter=retargeter)
    t = m.times
    quiet = (t < 0.6) | (t > 1.4)
    speaking = (t > 0.9) & (t < 1.1)
    assert fit.weights[quiet].max() == 0.0
    assert fit.weights[speaking, ARKIT_NAMES.index("jawOpen")].max() > 0.05


# --------------------------------------------------------------------------- speech timing, visemes, WAV
def strict_textgrid(path):
    """A strict reader of the long TextGrid format: every interval tier covers xmin..xmax without gaps."""
    lines = [ln.strip() for ln in Path(path).read_text(encoding="utf-8").splitlines()]
    assert lines[:2] == ['File type = "ooTextFile"', 'Object class = "TextGrid"']
    pos = 2

    def take(key):
        nonlocal pos
        while not lines[pos]:
            pos += 1
        k, _, v = lines[pos].partition(" = ")
        assert k == key, (pos, lines[pos], key)
        pos += 1
        return v

    xmin, xmax = float(take("xmin")), float(take("xmax"))
    assert lines[pos] == "tiers? <exists>"
    pos += 1
    tiers = {}
    for k in range(int(take("size"))):
        assert lines[pos + (k == 0)].startswith("item")
        pos += 1 + (k == 0)
        assert take("class") == '"IntervalTier"'
        name = take("name").strip('"')
        t0, t1 = float(take("xmin")), float(take("xmax"))
        assert (t0, t1) == (xmin, xmax)
        n = int(take("intervals: size"))
        items, last = [], t0
        for j in range(n):
            assert lines[pos] == f"intervals [{j + 1}]:"
            pos += 1
            a, b, text = float(take("xmin")), float(take("xmax")), take("text")
            assert a == last and b > a and text.startswith('"') and text.endswith('"')
            items.append((text[1:-1].replace('""', '"'), a, b))
            last = b
        assert last == t1
        tiers[name] = items
    return xmax, tiers


def check_speech_exports(out, duration, n_samples, rate, words):
    with wave.open(str(out["wav"])) as w:
        assert (w.getnchannels(), w.getsampwidth(), w.getframerate(), w.getnframes()) == (1, 2, rate, n_samples)
    doc = json.loads(out["timing_json"].read_text())
    assert doc["duration_s"] == pytest.approx(n_samples / rate, abs=1e-6) == pytest.approx(duration, abs=1e-6)
    phones = doc["phones"]
    assert phones[0]["start"] == 0 and phones[-1]["end"] == pytest.approx(duration, abs=0.011)
    assert all(a["end"] == b["start"] for a, b in zip(phones, phones[1:]))
    assert [w["word"] for w in doc["words"]] == [w for w, _, _ in words]
    assert all(0 <= w["start"] < w["end"] <= duration + 1e-6 for w in doc["words"])
    vis = doc["visemes"]
    assert {v["viseme"] for v in vis} <= set(OVR_VISEMES)
    assert all(a["viseme"] != b["viseme"] for a, b in zip(vis, vis[1:]))
    th = doc["talkinghead"]
    assert len(th["words"]) == len(th["wtimes"]) == len(th["wdurations"]) == len(words)
    assert len(th["visemes"]) == len(th["vtimes"]) == len(th["vdurations"]) > 0 and "sil" not in th["visemes"]
    assert all(t + d <= round(duration * 1000) + 1 and d > 0 for t, d in zip(th["vtimes"], th["vdurations"]))
    assert th["vtimes"] == sorted(th["vtimes"]) and th["duration_ms"] == round(duration * 1000)
    # Praat TextGrid, read by praatio and by a strict reader of the format.
    xmax, tiers = strict_textgrid(out["textgrid"])
    assert xmax == pytest.approx(duration, abs=1e-6) and set(tiers) == {"phones", "words"}
    assert [t for t, _, _ in tiers["words"] if t] == [w for w, _, _ in words]
    praatio = pytest.importorskip("praatio.textgrid")
    tg = praatio.openTextgrid(str(out["textgrid"]), includeEmptyIntervals=True)
    assert tg.maxTimestamp == pytest.approx(duration, abs=1e-6)
    got = [(e.label, e.start, e.end) for e in tg.getTier("phones").entries]
    assert [p for p, _, _ in got] == [p["phone"] for p in phones]
    np.testing.assert_allclose([e for _, _, e in got], [p["end"] for p in phones], atol=1e-6)
    return doc


def test_speech_exports_read_back_with_independent_readers(tmp_path, db):
    rate = 16000
    timing = PhoneTiming(
        [("SIL", 0, 0.2), ("HH", 0.2, 0.3), ("AH", 0.3, 0.4), ("L", 0.4, 0.5), ("OW", 0.5, 0.7)]
        + [("B", 0.7, 0.78), ("IY", 0.78, 0.9), ("SIL", 0.9, 1.25)]
    )
    samples = (np.sin(np.arange(int(1.25 * rate)) / 20) * 3000).astype(np.int16)
    words = (("hello", 0.2, 0.7), ('"bee"', 0.7, 0.9))
    speech = SpeechTrack(timing, words, samples, rate)
    kinds = {"wav": tmp_path / "s.wav", "timing_json": tmp_path / "t.json", "textgrid": tmp_path / "t.TextGrid"}
    out = export_all(recorded_motion(db, step=60), kinds, speech=speech)
    doc = check_speech_exports(out, 1.25, len(samples), rate, words)
    assert [v["viseme"] for v in doc["visemes"]] == ["sil", "I", "aa", "nn", "O", "PP", "I", "sil"]
    with pytest.raises(InputError, match="need the speech"):
        export_all(recorded_motion(db, step=60), {"wav": tmp_path / "x.wav"})


def test_every_phone_has_an_oculus_viseme():
    from thinkhead_native import phones

    assert set(PHONE_VISEME) == set(phones.PHONES) and set(PHONE_VISEME.values()) == set(OVR_VISEMES)
    th = talkinghead_audio([("SIL", 0, 0.1), ("M", 0.1, 0.2), ("B", 0.2, 0.3), ("AA", 0.3, 0.5)], [], 0.5)
    assert (th["visemes"], th["vtimes"], th["vdurations"]) == (["PP", "aa"], [100, 300], [200, 200])
    assert [v.label for v in viseme_intervals([("SIL", 0, 0.1), ("SIL", 0.1, 0.2)])] == ["sil"]


@pytest.mark.festival
@pytest.mark.skipif(shutil.which("festival") is None, reason="festival is not installed")
def test_run_exports_the_speech_festival_said(tmp_path):
    from thinkhead_native.run import main

    names = {"wav": "s.wav", "timing": "t.json", "textgrid": "t.TextGrid", "fap": "a.fap", "blendshapes": "w.csv"}
    args = ["Bin blue at f two now.", "-q"]
    for flag, name in names.items():
        args += [f"--export-{flag}", str(tmp_path / name)]
    assert main(args) == 0
    with wave.open(str(tmp_path / "s.wav")) as w:
        n, rate = w.getnframes(), w.getframerate()
    doc = json.loads((tmp_path / "t.json").read_text())
    words = [(w["word"], w["start"], w["end"]) for w in doc["words"]]
    assert [w.lower() for w, _, _ in words] == ["bin", "blue", "at", "f", "two", "now"]
    out = {"wav": tmp_path / "s.wav", "timing_json": tmp_path / "t.json", "textgrid": tmp_path / "t.TextGrid"}
    check_speech_exports(out, n / rate, n, rate, words)
    fap = strict_fap(tmp_path / "a.fap")
    assert fap["mask"][0] == 1 and abs(len(fap["frames"]) - n / rate * 25) <= 2


# --------------------------------------------------------------------------- MPEG-4 FAP
#: The FAPs the standard defines as unidirectional (values >= 0), by number: open_jaw, thrust_jaw,
#: lift_l_cheek, lift_r_cheek, tongue_roll.
MPEG4_UNIDIRECTIONAL = {3, 14, 41, 42, 47}
# ISO/IEC 14496-2 Table C-1 as the MPEG-4 FBA decoder of visage|SDK sets its defaults
# (CFBADecoder::init, FBADecoder.cpp): FAP number -> (quantiser step, I-frame max |quantised value|,
# P-frame max |quantised change|), written out here apart from the package's copy.
TABLE_C1 = {3: (4, 1080, 360), 4: (2, 600, 180), 5: (2, 1860, 600)}
TABLE_C1.update({n: (2, 600, 180) for n in (6, 7, 8, 9, 12, 13)})
TABLE_C1.update({10: (2, 1860, 600), 11: (2, 1860, 600), 14: (1, 600, 180)})
TABLE_C1.update({n: (1, 1080, 360) for n in (15, 16, 17)})
TABLE_C1.update({18: (1, 420, 180), 19: (1, 1080, 600), 20: (1, 1080, 600), 21: (1, 600, 240), 22: (1, 600, 240)})
TABLE_C1.update({23: (128, 1200, 420), 24: (128, 1200, 420), 25: (128, 900, 300), 26: (128, 900, 300)})
TABLE_C1.update({27: (1, 600, 180), 28: (1, 600, 180), 29: (1, 420, 120), 30: (1, 420, 120)})
TABLE_C1.update({n: (2, 900, 360) for n in range(31, 37)})
TABLE_C1.update({37: (1, 900, 300), 38: (1, 900, 300), 39: (2, 900, 300), 40: (2, 900, 300)})
TABLE_C1.update({41: (2, 600, 180), 42: (2, 600, 180), 47: (512, 1080, 420)})
TABLE_C1.update({n: (1, 1080, 420) for n in (43, 44, 45, 46)})
TABLE_C1.update({n: (170, 1860, 600) for n in (48, 49, 50)})
TABLE_C1.update({n: (2, 600, 180) for n in (51, 53, 54, 55, 56, 59, 60)})
TABLE_C1.update({n: (2, 1860, 600) for n in (52, 57, 58)})
TABLE_C1.update({61: (1, 540, 120), 62: (1, 540, 120), 63: (1, 680, 180), 64: (1, 900, 180)})
TABLE_C1.update({65: (1, 900, 240), 66: (1, 900, 240), 67: (1, 900, 300), 68: (1, 900, 300)})


def strict_fap(path):
    """A strict reader of the ASCII FAP file (XFace's layout): header "2.1 name fps frames", then per
    frame a line of 68 mask bits and a line "frame v...", FAP 1 as four integers, FAP 2 as six.
    Every value must be within its FAP's range (Table C-1: the I-frame range times the step, from 0
    when unidirectional) and change from the frame before by at most the P-frame range times the step."""
    lines = [ln for ln in Path(path).read_text(encoding="ascii").splitlines() if not ln.startswith("#")]
    head = lines[0].split()
    assert len(head) == 4 and head[0] == "2.1" and float(head[2]) > 0
    n = int(head[3])
    assert len(lines) == 1 + 2 * n
    assert set(TABLE_C1) == set(range(3, 69))
    frames, mask0 = [], None
    for k in range(n):
        mask = [int(x) for x in lines[1 + 2 * k].split()]
        assert len(mask) == 68 and set(mask) <= {0, 1}
        mask0 = mask if mask0 is None else mask0
        vals = [int(x) for x in lines[2 + 2 * k].split()]  # int() refuses anything but integers
        assert vals[0] == k
        vals = vals[1:]
        row = {}
        for fap in range(1, 69):
            if not mask[fap - 1]:
                continue
            width = {1: 4, 2: 6}.get(fap, 1)
            row[fap], vals = (vals[:width] if width > 1 else vals[0]), vals[width:]
        assert not vals, f"frame {k}: {len(vals)} values left over"
        if 1 in row:
            sel1, sel2, blend, vdef = row[1]
            assert 0 <= sel1 <= 14 and 0 <= sel2 <= 14 and 0 <= blend <= 63 and vdef in (0, 1)
        if 2 in row:
            e1, i1, e2, i2, init, edef = row[2]
            assert 0 <= e1 <= 6 and 0 <= e2 <= 6 and 0 <= i1 <= 63 and 0 <= i2 <= 63 and {init, edef} <= {0, 1}
        for fap, value in row.items():
            if fap <= 2:
                continue
            step, i_max, p_max = TABLE_C1[fap]
            low = 0 if fap in MPEG4_UNIDIRECTIONAL else -i_max * step
            assert low <= value <= i_max * step, (k, fap, value)
            if frames and fap in frames[-1]:
                assert abs(value - frames[-1][fap]) <= p_max * step, (k, fap, value, frames[-1][fap])
        frames.append(row)
    return {"fps": float(head[2]), "mask": mask0, "frames": frames}


def test_fap_keeps_directions_and_sends_visemes(tmp_path, db):
    motion = recorded_motion(db, sentence=5, step=12)
    timing = [("SIL", 0.0, 0.3), ("P", 0.3, 0.4), ("AA", 0.4, 0.8), ("S", 0.8, 1.0), ("SIL", 1.0, 3.0)]
    out = export_all(motion, {"fap": tmp_path / "a.fap"}, speech=SpeechTrack(timing))
    fap = strict_fap(out["fap"])
    assert fap["fps"] == motion.fps and fap["mask"][0] == 1 and fap["mask"][1] == 1
    for row in fap["frames"]:
        assert row[2] == [0, 0, 0, 0, 0, 0]  # FAP 2: the neutral face
        for num, value in row.items():
            if num in MPEG4_UNIDIRECTIONAL:
                assert value >= 0, (num, value)
    # Mid-phone frames: select1 is the phone's viseme at full weight.
    by_time = {round(k / motion.fps, 6): row[1] for k, row in enumerate(fap["frames"])}
    number = {v: i for i, v in enumerate(OVR_VISEMES)}
    for t, v in ((0.6, "aa"), (0.1, "sil"), (2.0, "sil")):
        sel = min(by_time, key=lambda x: abs(x - t))
        assert by_time[sel][0] == number[v]
        assert by_time[sel][2] >= 50
    # The package's own reader agrees with the strict one.
    _, _, mask, vals, vis, expr = read_fap(out["fap"], expressions=True)
    assert mask[:, 0].all() and (vis[:, 0] == [row[1][0] for row in fap["frames"]]).all()
    assert (vals[:, 2] == [row[3] for row in fap["frames"]]).all()
    assert (expr == 0).all() and not mask[:, 1].any()


def test_fap_sends_the_expression_asked_for(tmp_path, db):
    motion = recorded_motion(db, sentence=5, step=24)
    out = export_all(motion, {"fap": tmp_path / "a.fap"}, fap_expression=("joy", 40))
    fap = strict_fap(out["fap"])
    assert fap["mask"][0] == 0 and fap["mask"][1] == 1  # no speech: no visemes
    assert all(row[2] == [1, 40, 0, 0, 0, 0] for row in fap["frames"])
    out = export_all(motion, {"fap": tmp_path / "b.fap"}, fap_expression=(("sadness", 20), ("surprise", 63)))
    assert strict_fap(out["fap"])["frames"][0][2] == [2, 20, 6, 63, 0, 0]
    _, _, _, _, _, expr = read_fap(out["fap"], expressions=True)
    assert (expr == [2, 20, 6, 63, 0, 0]).all()
    for bad in ("glee", ("joy", 64), ("joy", 2.5)):
        with pytest.raises(InputError) as e:
            export_all(motion, {"fap": tmp_path / "c.fap"}, fap_expression=bad)
        assert "\n" not in str(e.value) and "FAP 2" in str(e.value)
    assert not (tmp_path / "c.fap").exists()


def test_fap_carries_the_head_rotation_of_a_life_track(tmp_path, db):
    motion = recorded_motion(db, sentence=5, step=12)
    motion.life = synthetic_life(motion.n_frames, motion.fps, seed=2)
    out = export_all(motion, {"fap": tmp_path / "a.fap"})
    fap = strict_fap(out["fap"])
    assert fap["mask"][47:50] == [1, 1, 1]
    rot = motion.life.head_rotation.astype(np.float64)  # [yaw, pitch, roll] rad, LifeTrack signs
    for k, row in enumerate(fap["frames"]):
        # MPEG-4: head_pitch > 0 down, head_yaw > 0 to the face's left, head_roll > 0 to its right; AU = 1e-5 rad
        assert [row[48], row[49], row[50]] == [round(-rot[k, 1] * 1e5), round(rot[k, 0] * 1e5), round(-rot[k, 2] * 1e5)]
    assert max(abs(row[49]) for row in fap["frames"]) > 10000  # the head turns up to 0.15 rad
    _, _, mask, vals = read_fap(out["fap"])
    assert (vals[:, 48] == [row[49] for row in fap["frames"]]).all()
    assert "48 head_pitch from the life track" in out["fap"].read_text(encoding="ascii")


def test_fap_values_stay_in_their_ranges(tmp_path, db):
    """A jaw opened 20 cm in one frame: open_jaw is held at its range's end, and its change from
    frame to frame at the P-frame range; the strict reader checks every value."""
    desc = load_description()
    neutral = desc.neutral
    jaw = desc.shape_fields(neutral)[desc.shape_names.index("jawOpen")]  # the chin drops 10 mm
    amounts = np.array([0.0, 20.0, 20.0, 20.0, 20.0, 0.0, -20.0])
    motion = FaceMotion(
        pcs=amounts[:, None], fps=25, mean=neutral.reshape(-1), basis=jaw.reshape(1, -1), triangles=fm.triangles()
    )
    faps, vals, units = fap_values(motion, desc)
    col = {f.fap: j for j, f in enumerate(faps)}
    assert 200 / units["MNS"] * 1024 > 4320  # the opening is beyond the range ...
    assert vals[1, col[3]] == 4 * 1080 and vals[6, col[3]] == 0  # ... so it is held at its end
    out = export_all(motion, {"fap": tmp_path / "a.fap"}, relax_silence=False)
    frames = strict_fap(out["fap"])["frames"]
    jaw_track = [row[3] for row in frames]
    assert jaw_track[:5] == [0, 1440, 2880, 4320, 4320]  # 360 x 4 a frame at most
    assert jaw_track[5:] == [2880, 1440]
    text = out["fap"].read_text(encoding="ascii")
    assert "Table C-1" in text and " changes held" in text


def test_thrust_jaw_does_not_count_the_opening(db):
    desc = load_description()
    neutral = desc.neutral
    jaw = desc.shape_fields(neutral)[desc.shape_names.index("jawOpen")]

    def motion(field, amounts):
        return FaceMotion(
            pcs=np.asarray(amounts, float)[:, None],
            fps=25,
            mean=neutral.reshape(-1),
            basis=field.reshape(1, -1),
            triangles=fm.triangles(),
        )

    faps, vals, units = fap_values(motion(jaw, [0, 0.5, 1.0, -0.5]), desc)
    col = {f.fap: j for j, f in enumerate(faps)}
    assert vals[2, col[3]] == pytest.approx(10 / units["MNS"] * 1024, rel=1e-3)  # the chin drops 10 mm
    assert np.abs(vals[:, col[14]]).max() < 1e-6  # the opening's own backward swing: no thrust
    assert vals[3, col[3]] == 0  # a jaw above rest: open_jaw stays at 0 (unidirectional)
    forward = np.zeros_like(neutral)
    forward[:, 2] = np.abs(jaw[:, 1]) > 1  # the jaw pushed forward 1 mm per unit
    faps, vals, units = fap_values(motion(forward, [0, 3.0, -3.0]), desc)
    col = {f.fap: j for j, f in enumerate(faps)}
    assert vals[1, col[14]] == pytest.approx(3 / units["MNS"] * 1024, rel=1e-3)
    assert vals[2, col[14]] == 0


def test_a_life_track_at_another_rate_is_resampled_to_the_export(tmp_path, db):
    motion = recorded_motion(db, step=12)  # 25 fps
    life = synthetic_life(2 * motion.n_frames, 2 * motion.fps)  # 50 fps
    motion.life = life
    out = export_all(motion, {"blendshapes_json": tmp_path / "w.json"})
    doc = json.loads(out["blendshapes_json"].read_text())
    yaw = np.array(doc["weights"])[:, doc["shapes"].index("headYaw")]
    np.testing.assert_allclose(yaw, life.head_rotation[::2, 0], atol=1e-5)
    assert motion.life is life  # the caller's motion is left as it was
