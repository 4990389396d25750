"""Warps (C0, C1), the windowed blend, minimum-jerk smoothing and the selection kernels:
C++ against the numpy reference, then their properties."""

import numpy as np
import pytest

from thinkhead_native import _core
from thinkhead_native.reference import generator as R


def _knots(rng, n=4):
    x = np.cumsum(rng.uniform(0.03, 0.2, size=n))
    y = np.cumsum(rng.uniform(0.01, 0.3, size=n)) + 1.0
    return x, y


# -- warps ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind", [0, 1])
def test_warp_matches_reference(rng, kind):
    for n in (2, 3, 4):
        x, y = _knots(rng, n)
        t = np.concatenate([np.linspace(x[0] - 0.05, x[-1] + 0.05, 301), x])
        np.testing.assert_allclose(_core.warp(kind, x, y, t), R.warp(kind, x, y, t), rtol=1e-12, atol=1e-12)


def test_fc_slopes_match_reference(rng):
    for n in (2, 3, 4, 6):
        x, y = _knots(rng, n)
        np.testing.assert_allclose(_core.fc_slopes(x, y), R.fc_slopes(x, y), rtol=1e-12)


@pytest.mark.parametrize("kind", [0, 1])
def test_warp_maps_knots_exactly_and_clamps(rng, kind):
    x, y = _knots(rng, 4)
    np.testing.assert_allclose(_core.warp(kind, x, y, x), y, rtol=0, atol=1e-12)
    out = _core.warp(kind, x, y, np.array([x[0] - 1, x[-1] + 1]))
    np.testing.assert_array_equal(out, [y[0], y[-1]])


def test_c0_is_piecewise_linear(rng):
    x, y = _knots(rng, 4)
    for k in range(3):
        t = np.linspace(x[k], x[k + 1], 50)
        s = _core.warp(0, x, y, t)
        np.testing.assert_allclose(s, y[k] + (t - x[k]) * (y[k + 1] - y[k]) / (x[k + 1] - x[k]), atol=1e-12)
    # The slope jumps at an inner knot (C0 only) when the neighbouring phones are stretched differently.
    x, y = np.array([0.0, 0.1, 0.2]), np.array([0.0, 0.05, 0.25])
    h = 1e-6
    s = _core.warp(0, x, y, np.array([0.1 - h, 0.1, 0.1 + h]))
    assert abs((s[1] - s[0]) / h - 0.5) < 1e-6 and abs((s[2] - s[1]) / h - 2.0) < 1e-6


def test_c1_is_monotone_with_continuous_velocity(rng):
    for _ in range(20):
        x, y = _knots(rng, 4)
        t = np.linspace(x[0], x[-1], 4001)
        s = _core.warp(1, x, y, t)
        assert (np.diff(s) > 0).all()
        h = 1e-7
        for xk in x[1:-1]:
            left = (_core.warp(1, x, y, np.array([xk]))[0] - _core.warp(1, x, y, np.array([xk - h]))[0]) / h
            right = (_core.warp(1, x, y, np.array([xk + h]))[0] - _core.warp(1, x, y, np.array([xk]))[0]) / h
            assert left == pytest.approx(right, rel=1e-4, abs=1e-5)


def test_c1_is_the_line_when_the_knots_are_collinear():
    x = np.array([0.0, 0.1, 0.3, 0.4])
    y = 2 * x + 1
    t = np.linspace(0, 0.4, 41)
    np.testing.assert_allclose(_core.warp(1, x, y, t), 2 * t + 1, atol=1e-12)


def test_warp_rejects_bad_knots():
    with pytest.raises(ValueError, match="strictly increasing"):
        _core.warp(0, np.array([0.0, 0.1, 0.1]), np.array([0.0, 0.1, 0.2]), np.array([0.05]))
    with pytest.raises(ValueError, match="strictly increasing"):
        _core.warp(1, np.array([0.0, 0.1]), np.array([0.2, 0.1]), np.array([0.05]))
    with pytest.raises(ValueError, match="2..64 knots"):
        _core.warp(1, np.array([0.0]), np.array([0.0]), np.array([0.0]))
    with pytest.raises(ValueError, match="kind"):
        _core.warp(2, np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([0.5]))
    with pytest.raises(ValueError, match="NaN"):
        _core.warp(0, np.array([0.0, 1.0]), np.array([0.0, 1.0]), np.array([np.nan]))


# -- blend ----------------------------------------------------------------------------------------


def _bounds(rng, n):
    return np.concatenate([[0.2], 0.2 + np.cumsum(rng.uniform(0.04, 0.15, size=n))])


def _triphone_pieces(n):
    first = np.arange(n - 2, dtype=np.int32)
    codes = np.tile(np.array([[1, 0, 2]], np.uint8), (n - 2, 1))
    return first, np.full(n - 2, 3, np.int32), codes


def test_output_frames_rule(rng):
    b = np.array([0.1, 0.2, 0.5])
    assert _core.output_frames(b, 300.0) == R.output_frames(b, 300.0) == 121
    for _ in range(50):
        b = _bounds(rng, 7)
        F = _core.output_frames(b, 300.0)
        assert F == R.output_frames(b, 300.0)
        assert b[0] + (F - 1) / 300 <= b[-1] + 1e-9 < b[0] + F / 300


def test_blend_of_identical_segments_is_that_segment(rng):
    n, K = 9, 3
    b = _bounds(rng, n)
    lo = R.frame_ranges(b, 300.0)
    sig = rng.normal(size=(int(lo[-1]), K))
    first, length, codes = _triphone_pieces(n)
    trajs = [sig[lo[f] : lo[f + 3]] for f in first]
    np.testing.assert_allclose(_core.blend(b, 300.0, first, length, codes, trajs), sig, rtol=1e-12, atol=1e-12)


def test_blend_matches_reference(rng):
    n, K = 10, 4
    b = _bounds(rng, n)
    lo = R.frame_ranges(b, 300.0)
    first, length, codes = _triphone_pieces(n)
    # Replace one triphone by its two diphones, one of those by monophones.
    first = np.concatenate([first[:3], [3, 4, 4, 5], first[4:]]).astype(np.int32)
    length = np.concatenate([length[:3], [2, 1, 1, 1], length[4:]]).astype(np.int32)
    codes = np.concatenate([codes[:3], [[1, 2, 0], [1, 0, 0], [2, 0, 0], [2, 0, 0]], codes[4:]]).astype(np.uint8)
    trajs = [rng.normal(size=(lo[f + n_] - lo[f], K)) for f, n_ in zip(first, length)]
    got = _core.blend(b, 300.0, first, length, codes, trajs)
    np.testing.assert_allclose(got, R.blend(b, 300.0, first, length, codes, trajs), rtol=1e-12, atol=1e-12)


def test_blend_weights_interpolate_between_segments(rng):
    # Two triphones over four phones, constant 0 and 1: the output rises smoothly from 0 to 1
    # across the shared phones, flat outside them.
    b = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    lo = R.frame_ranges(b, 300.0)
    first, length, codes = _triphone_pieces(4)
    trajs = [np.zeros((lo[3] - lo[0], 1)), np.ones((lo[4] - lo[1], 1))]
    out = _core.blend(b, 300.0, first, length, codes, trajs)[:, 0]
    assert (out[: lo[1]] == 0).all() and (out[lo[3] :] == 1).all()
    assert (np.diff(out) >= -1e-12).all()
    assert out[lo[2]] == pytest.approx(0.5)


def test_blend_edge_phones_keep_their_weight():
    # A single triphone (3 phones): its RISE/FALL on the edge phones become FLAT.
    b = np.array([0.0, 0.1, 0.2, 0.3])
    F = _core.output_frames(b, 300.0)
    sig = np.linspace(0, 1, F)[:, None]
    out = _core.blend(
        b, 300.0, np.array([0], np.int32), np.array([3], np.int32), np.array([[1, 0, 2]], np.uint8), [sig]
    )
    np.testing.assert_allclose(out, sig, atol=1e-12)


def test_blend_rejects_bad_segments():
    b = np.array([0.0, 0.1, 0.2])
    with pytest.raises(ValueError, match="trajectory 0 must be"):
        _core.blend(
            b, 300.0, np.array([0], np.int32), np.array([2], np.int32), np.zeros((1, 3), np.uint8), [np.zeros((5, 2))]
        )
    with pytest.raises(ValueError, match="out of range"):
        _core.blend(
            b, 300.0, np.array([1], np.int32), np.array([2], np.int32), np.zeros((1, 3), np.uint8), [np.zeros((5, 2))]
        )
    with pytest.raises(ValueError, match="increase"):
        _core.blend(
            np.array([0.0, 0.1, 0.1]),
            300.0,
            np.array([0], np.int32),
            np.array([1], np.int32),
            np.zeros((1, 3), np.uint8),
            [np.zeros((5, 2))],
        )


# -- minimum-jerk smoothing --------------------------------------------------------------------------


def test_min_jerk_matches_banded_and_dense_references(rng):
    x = rng.normal(size=(120, 3))
    lam = _core.min_jerk_lambda(12.0, 300.0)
    assert lam == pytest.approx(R.min_jerk_lambda(12.0, 300.0))
    got = _core.min_jerk(x, lam)
    np.testing.assert_allclose(got, R.min_jerk(x, lam), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(got, R.min_jerk_dense(x, lam), rtol=1e-7, atol=1e-7)


def test_min_jerk_keeps_quadratics_and_lowers_jerk(rng):
    t = np.linspace(-1, 1, 200)[:, None]
    quad = 3 * t**2 - t + 0.5
    lam = _core.min_jerk_lambda(5.0, 300.0)
    np.testing.assert_allclose(_core.min_jerk(quad, lam), quad, atol=1e-6)
    x = np.cumsum(rng.normal(size=(600, 2)), 0)
    y = _core.min_jerk(x, lam)
    assert np.abs(np.diff(y, 3, axis=0)).mean() < 0.05 * np.abs(np.diff(x, 3, axis=0)).mean()


def test_min_jerk_cutoff_halves_the_gain():
    rate, fc = 300.0, 10.0
    lam = _core.min_jerk_lambda(fc, rate)
    t = np.arange(6000) / rate
    x = np.sin(2 * np.pi * fc * t)[:, None]
    y = _core.min_jerk(x, lam)
    mid = slice(1000, 5000)
    assert np.abs(y[mid]).max() / np.abs(x[mid]).max() == pytest.approx(0.5, abs=0.01)


def test_min_jerk_short_and_bad():
    x = np.arange(6.0).reshape(3, 2)
    np.testing.assert_array_equal(_core.min_jerk(x, 100.0), x)
    with pytest.raises(ValueError, match="cutoff"):
        _core.min_jerk_lambda(200.0, 300.0)
    with pytest.raises(ValueError, match="lam"):
        _core.min_jerk(np.zeros((10, 1)), -1.0)


# -- selection kernels ---------------------------------------------------------------------------------


def test_viterbi_matches_reference_and_brute_force(rng):
    import itertools

    for _ in range(20):
        counts = rng.integers(1, 5, size=4).astype(np.int32)
        unary = [rng.integers(0, 20, size=c).astype(np.int64) for c in counts]
        pairs = [rng.integers(0, 20, size=(counts[j - 1], counts[j])).astype(np.int64) for j in range(1, 4)]
        got = _core.viterbi(np.concatenate(unary), counts, np.concatenate([p.ravel() for p in pairs]))
        want = R.viterbi(unary, pairs)
        np.testing.assert_array_equal(got, want)

        def total(ch):
            return sum(unary[j][ch[j]] for j in range(4)) + sum(pairs[j - 1][ch[j - 1], ch[j]] for j in range(1, 4))

        best = min(total(ch) for ch in itertools.product(*[range(c) for c in counts]))
        assert total(got) == best


def test_join_costs_match_reference(rng):
    a, b = rng.normal(size=(7, 12)), rng.normal(size=(5, 12))
    np.testing.assert_array_equal(_core.join_costs(a, b, 1 / 12), R.join_costs(a, b, 1 / 12))


def test_viterbi_rejects_bad_sizes():
    with pytest.raises(ValueError, match="unary"):
        _core.viterbi(np.zeros(3, np.int64), np.array([2, 2], np.int32), np.zeros(4, np.int64))
    with pytest.raises(ValueError, match="at least one"):
        _core.viterbi(np.zeros(2, np.int64), np.array([2, 0], np.int32), np.zeros(0, np.int64))
