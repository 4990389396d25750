"""Retargeting the 468-point face motion onto the head: ARKit weights, direct deformation, both."""

import numpy as np
import pytest

from thinkhead_native.errors import InputError
from thinkhead_native.face.head import load_head_asset
from thinkhead_native.face.head.retarget import (
    OPPOSED_PAIRS,
    REGION_MM,
    MouthEdges,
    Retargeter,
    held_out_sentences,
)
from thinkhead_native.motion.database import MotionDatabase


@pytest.fixture(scope="module")
def rt():
    return Retargeter(load_head_asset())


@pytest.fixture(scope="module")
def recorded(rt):
    """Head-frame displacements of recorded frames (every 30th 300 Hz frame of 3 sentences)."""
    db = MotionDatabase.load()
    rest = db.points(db.rest_pcs()[None])[0]
    idx = held_out_sentences(db, 3, seed=7)
    pts = np.concatenate([db.points(db.pcs[db.offsets[s] : db.offsets[s + 1]][::30]) for s in idx])
    return rt.displacements(pts, rest)


def _unit(rt, name, w):
    return (rt.basis[:, rt.names.index(name)] * w).reshape(-1, 3)


def test_the_rest_face_maps_to_all_zero_weights_and_the_rest_head(rt):
    zero = np.zeros((468, 3))
    assert np.all(rt.weights(zero) == 0)
    for method in ("weights", "direct", "combined"):
        f = rt.frame(zero, method)
        np.testing.assert_array_equal(f.weights, 0)
        np.testing.assert_allclose(f.vertices, rt.head.vertices, atol=1e-9)


def test_weights_stay_in_bounds_on_recorded_and_exaggerated_motion(rt, recorded, rng):
    for delta in list(recorded) + [3 * recorded[len(recorded) // 2], rng.normal(scale=2.0, size=(468, 3))]:
        w = rt.weights(delta)
        assert w.shape == (52,) and w.min() >= 0 and w.max() <= 1


def test_a_synthetic_jaw_open_is_recovered_as_jaw_open(rt):
    w = rt.weights(_unit(rt, "jawOpen", 0.6))
    k = rt.names.index("jawOpen")
    assert w[k] == pytest.approx(0.6, abs=0.08)
    others = np.delete(w, k)
    assert others.max() < 0.05 and others.sum() < 0.15
    # Beyond the shape's full extent the weight stops at its bound.
    assert rt.weights(_unit(rt, "jawOpen", 1.8))[k] == 1.0


def test_opposed_pairs_are_never_both_active(rt, recorded):
    pairs = [(rt.names.index(a), rt.names.index(b)) for a, b in OPPOSED_PAIRS]
    mixed = (
        _unit(rt, "mouthLeft", 0.5)
        + _unit(rt, "mouthRight", 0.4)
        + _unit(rt, "mouthSmileLeft", 0.3)
        + _unit(rt, "mouthFrownLeft", 0.3)
    )
    for delta in list(recorded) + [mixed]:
        w = rt.weights(delta)
        for i, j in pairs:
            assert not (w[i] > 0 and w[j] > 0), (rt.names[i], rt.names[j], w[i], w[j])
    w = rt.weights(mixed)
    assert w[rt.names.index("mouthLeft")] > 0.2 and w[rt.names.index("mouthRight")] == 0


def test_the_direct_deformation_follows_the_points_and_leaves_the_skull_still(rt):
    head = rt.head
    delta = _unit(rt, "mouthSmileLeft", 0.8) + _unit(rt, "jawOpen", 0.3)
    moved = head.vertices + rt.direct(delta)
    err = np.linalg.norm(rt.correspondence_motion(moved) - delta, axis=1)
    assert err.mean() < 0.1 * np.linalg.norm(delta, axis=1).mean()
    skin = head.part("skin").vertex_slice
    far = np.min(np.linalg.norm(head.vertices[skin][:, None] - rt.rest_corr[None], axis=2), axis=1)
    outside = np.flatnonzero(far > REGION_MM) + skin.start  # skull, neck, ears
    assert len(outside) > 1000 and np.abs(moved[outside] - head.vertices[outside]).max() == 0
    teeth = head.part("teeth_lower").vertex_slice
    assert np.abs(moved[teeth] - head.vertices[teeth]).max() == 0  # only (a) moves the jaw's teeth


def test_combined_fits_at_least_as_well_as_weights_alone(rt, recorded):
    res = {}
    for method in ("weights", "combined"):
        errs = [np.linalg.norm(rt.correspondence_motion(rt.frame(d, method).vertices) - d, axis=1) for d in recorded]
        res[method] = np.mean(errs)
    assert res["combined"] <= res["weights"]
    assert res["combined"] < 0.5 * res["weights"]
    # The combined head also opens its jaw (teeth) when the recorded mouth opens.
    k = rt.names.index("jawOpen")
    opening = max(recorded, key=lambda d: -d[152, 1])  # the chin lowest
    assert rt.frame(opening, "combined").weights[k] > 0.1


def test_bad_frames_and_methods_are_refused(rt):
    with pytest.raises(InputError, match=r"shape \(frames, 468, 3\)"):
        rt.displacements(np.zeros((2, 400, 3)), np.zeros((468, 3)))
    with pytest.raises(InputError, match="unknown retargeting method 'rbf'"):
        rt.frame(np.zeros((468, 3)), "rbf")


def test_the_evaluation_ranks_the_methods_on_held_out_motion():
    from thinkhead_native.face.head.retarget import evaluate

    out = evaluate(load_head_asset(), MotionDatabase.load(), n_sentences=1, seed=3, frame_step=60)
    assert out["frames"] > 5 and len(out["sentences"]) == 1
    for which in ("all", "held_out"):
        r = {m: out[m][which]["mean"] for m in ("none", "weights", "direct", "combined")}
        assert r["combined"] <= r["weights"] < r["none"], (which, r)
        assert r["direct"] < r["weights"]
    assert out["silence"]["frames"] > 0 and out["silence"]["weight_max_p95"] <= 1


def test_frames_retargets_a_sequence_of_database_points(rt):
    db = MotionDatabase.load()
    rest = db.points(db.rest_pcs()[None])[0]
    pts = db.points(db.pcs[db.offsets[0] : db.offsets[1]][::60])
    weights, verts = rt.frames(pts, rest, "combined")
    assert weights.shape == (len(pts), 52) and verts.shape == (len(pts), rt.head.n_vertices, 3)
    one = rt.frame(rt.displacements(pts[1], rest)[0], "combined")
    np.testing.assert_array_equal(weights[1], one.weights)
    np.testing.assert_allclose(verts[1], one.vertices, atol=1e-4)
    w_rest, v_rest = rt.frames(rest[None], rest)
    assert np.all(w_rest == 0)
    np.testing.assert_allclose(v_rest[0], rt.head.vertices, atol=1e-5)


def test_pinned_units_stay_at_zero(recorded):
    head = load_head_asset()
    look = tuple(n for n in head.face_unit_names if n.startswith("eyeLook"))
    rt = Retargeter(head, pinned=look)
    idx = [head.face_unit_number(n) for n in look]
    for d in recorded:
        assert np.all(rt.weights(d)[idx] == 0)
    with pytest.raises(InputError, match="unknown face unit 'eyeLook'"):
        Retargeter(head, pinned=("eyeLook",))


# ---------------------------------------------------------------- the fast path: C++ weights, linear maps


def test_cpp_bounded_weights_match_the_numpy_twin_and_the_scipy_oracle(rt, recorded, rng):
    from thinkhead_native import _core
    from thinkhead_native.reference import retarget as ref

    gram, upper, pairs, *_ = rt._linear_maps()
    deltas = np.concatenate([recorded, 3 * recorded[:2], rng.normal(scale=2.0, size=(2, 468, 3))])
    rhs = deltas.reshape(len(deltas), -1) @ rt.basis - 0.5 * rt.l1
    cpp = _core.bounded_weights(gram, rhs, upper, pairs)
    twin = ref.bounded_weights(gram, rhs, upper, pairs)
    oracle = np.array([rt.weights(d) for d in deltas])
    np.testing.assert_allclose(cpp, twin, atol=1e-10)
    np.testing.assert_allclose(cpp, oracle, atol=1e-6)
    assert cpp.min() >= 0 and cpp.max() <= 1
    # The same units active (the oracle's iterative solver leaves some at 1e-9 instead of 0).
    assert np.all((cpp > 1e-6) == (oracle > 1e-6))


def test_bounded_weights_respect_bounds_pins_and_pairs():
    from thinkhead_native import _core
    from thinkhead_native.reference import retarget as ref

    rng = np.random.default_rng(3)
    a = rng.normal(size=(30, 6))
    gram = a.T @ a + np.eye(6)
    rhs = rng.normal(scale=20.0, size=(40, 6))
    upper = np.array([1.0, 0.5, 0.0, 1.0, 1.0, 2.0])
    pairs = np.array([[0, 1], [3, 4]], np.int32)
    for w in (_core.bounded_weights(gram, rhs, upper, pairs), ref.bounded_weights(gram, rhs, upper, pairs)):
        assert np.all(w >= 0) and np.all(w <= upper) and np.all(w[:, 2] == 0)
        assert not np.any((w[:, 0] > 0) & (w[:, 1] > 0)) and not np.any((w[:, 3] > 0) & (w[:, 4] > 0))
    # Without pairs and bounds that never bind, the unconstrained minimum.
    free = _core.bounded_weights(
        gram, np.abs(rhs[:1]) * 0 + gram @ np.full(6, 0.3), np.full(6, 9.0), np.zeros((0, 2), np.int32)
    )
    np.testing.assert_allclose(free[0], 0.3, atol=1e-12)


def test_bounded_weights_refuse_bad_input():
    from thinkhead_native import _core

    g = np.eye(3)
    with pytest.raises(ValueError, match="rhs must be"):
        _core.bounded_weights(g, np.zeros((2, 4)), np.ones(3), np.zeros((0, 2), np.int32))
    with pytest.raises(ValueError, match="upper"):
        _core.bounded_weights(g, np.zeros((2, 3)), np.ones(2), np.zeros((0, 2), np.int32))
    with pytest.raises(ValueError, match="out of range"):
        _core.bounded_weights(g, np.zeros((2, 3)), np.ones(3), np.array([[0, 3]], np.int32))
    with pytest.raises(ValueError, match="upper bounds"):
        _core.bounded_weights(g, np.zeros((2, 3)), -np.ones(3), np.zeros((0, 2), np.int32))
    with pytest.raises(ValueError, match="not finite"):
        _core.bounded_weights(g, np.full((2, 3), np.nan), np.ones(3), np.zeros((0, 2), np.int32))
    with pytest.raises(RuntimeError, match="positive definite"):
        _core.bounded_weights(-np.eye(3), np.ones((1, 3)), np.ones(3), np.zeros((0, 2), np.int32))


def test_combined_frames_equal_the_frame_by_frame_oracle(rt, recorded):
    weights, verts = rt.combined_frames(recorded)
    assert verts.dtype == np.float32 and verts.shape == (len(recorded), rt.head.n_vertices, 3)
    for i in (0, len(recorded) // 2, len(recorded) - 1):
        one = rt.frame(recorded[i], "combined")
        np.testing.assert_allclose(weights[i], one.weights, atol=1e-9)
        np.testing.assert_allclose(verts[i], one.vertices, atol=2e-4)  # mm; float32 maps
    w0, v0 = rt.combined_frames(np.zeros((1, 468, 3)))
    assert np.all(w0 == 0)
    np.testing.assert_allclose(v0[0], rt.head.vertices, atol=1e-6)
    with pytest.raises(InputError, match=r"\(frames, 468, 3\)"):
        rt.combined_frames(np.zeros((468, 3)))


def test_the_direct_map_is_cached_and_a_damaged_entry_is_made_again(recorded):
    head = load_head_asset()
    first = Retargeter(head)
    path = first.linear_maps_file()
    path.unlink(missing_ok=True)
    w1, v1 = first.combined_frames(recorded[:3])
    assert path.is_file()
    w2, v2 = Retargeter(head).combined_frames(recorded[:3])  # from the cache
    np.testing.assert_array_equal(v1, v2)
    path.write_bytes(b"not an npz")
    w3, v3 = Retargeter(head).combined_frames(recorded[:3])
    np.testing.assert_array_equal(v1, v3)
    assert Retargeter(head, smoothness=0.7).linear_maps_file() != path


def test_the_open_mouth_has_smooth_lip_edges_that_never_cross(rt):
    """Recorded frames with the mouth open (4 mm or more in the middle), by the combined method:
    seen from the front the upper lip's lower edge and the lower lip's upper edge bend smoothly
    from column to column (1 mm apart) and the lower lip stays below the upper one everywhere. With
    upper-lip points registered on the lower lip, the lower lip's edge was pulled up in spikes
    (bends of 1.1 mm and up, the lips crossing by 1 mm)."""
    db = MotionDatabase.load()
    rest = db.points(db.rest_pcs()[None])[0]
    edges = MouthEdges(rt.head)
    up0, low0 = edges(rt.head.vertices)
    assert np.abs(up0 - low0).max() < 1.0  # at rest the lips meet all along the middle
    seen = 0
    for s in held_out_sentences(db, 8, seed=3):
        pts = db.points(db.pcs[db.offsets[s] : db.offsets[s + 1]][::10])
        _, verts = rt.combined_frames(rt.displacements(pts, rest))
        for v in verts:
            up, low = edges(v)
            if up[len(up) // 2] - low[len(low) // 2] < 4.0:
                continue
            seen += 1
            assert edges.roughness(up) < 0.6 and edges.roughness(low) < 0.75
            assert (up - low).min() > 0.5
    assert seen >= 20


BLAS_PROBE = """
import numpy as np
from thinkhead_native.face.head import load_head_asset, retarget
rt = retarget.Retargeter(load_head_asset())
controls = retarget._blas_thread_controls()
assert controls, "numpy's OpenBLAS was not found"
get = controls[0][0]
before = get()
seen = []
bounded = retarget._core.bounded_weights
def spy(*a):
    seen.append(get())
    return bounded(*a)
retarget._core.bounded_weights = spy
rt.combined_frames(np.zeros((3, 468, 3)))
print(before, seen[0], get())
"""


def test_the_retargeting_products_run_on_one_blas_thread_and_leave_the_callers_count(tmp_path):
    """Without OPENBLAS_NUM_THREADS (a library user), OpenBLAS's threads would take the products
    and then spin on the CPUs the drawing and ffmpeg need; the call sets one thread and restores
    the caller's."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    env["OPENBLAS_NUM_THREADS"] = "2"
    res = subprocess.run([sys.executable, "-c", BLAS_PROBE], capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr
    before, during, after = map(int, res.stdout.split())
    assert (before, during, after) == (2, 1, 2)
