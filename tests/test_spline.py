import numpy as np
import pytest

import thinkhead_native as th
from thinkhead_native import _core
from thinkhead_native.reference import spline as ref


@pytest.mark.parametrize("rate_in", [25.0, 60.0, 100.0])
@pytest.mark.parametrize("channels", [1, 7, 40])
def test_cpp_matches_numpy_reference(rng, rate_in, channels):
    y = rng.normal(size=(53, channels)).astype(np.float32)
    got = th.spline_resample(y, rate_in, 300.0)
    want = ref.spline_resample(y, rate_in, 300.0)
    assert got.shape == want.shape == (ref.resampled_length(53, rate_in, 300.0), channels)
    np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)


def test_interpolates_every_sample(rng):
    y = rng.normal(size=(75, 3)).astype(np.float32)
    up = th.spline_resample(y, 25.0, 300.0)
    assert up.shape == (74 * 12 + 1, 3)
    np.testing.assert_allclose(up[::12], y, atol=1e-5)


def test_matches_scipy_quadratic_spline(rng):
    ndimage = pytest.importorskip("scipy.ndimage")
    y = rng.normal(size=40).astype(np.float64)
    up = th.spline_resample(y.astype(np.float32), 25.0, 300.0)
    x = np.arange(up.shape[0]) / 12.0
    want = ndimage.map_coordinates(y, [x], order=2, mode="mirror")
    np.testing.assert_allclose(up, want, atol=1e-5)


def test_reproduces_quadratic_exactly_inside():
    # Quadratic spline interpolation reproduces polynomials of degree <= 2; the mirrored
    # ends disturb that only within a few samples (the error decays by ~0.17 a sample).
    t = np.arange(30, dtype=np.float32)
    np.testing.assert_allclose(th.spline_resample(np.full(30, 2.5, np.float32), 25, 300), 2.5, atol=1e-6)
    line = th.spline_resample(3 * t + 1, 25, 300)
    np.testing.assert_allclose(line[72:-72], 3 * (np.arange(72, line.size - 72) / 12.0) + 1, atol=2e-3)
    quad = th.spline_resample(0.1 * t**2, 25, 300)
    x = np.arange(72, quad.size - 72) / 12.0
    np.testing.assert_allclose(quad[72:-72], 0.1 * x**2, atol=2e-3)


def test_one_d_stays_one_d(rng):
    y = rng.normal(size=20).astype(np.float32)
    assert th.spline_resample(y, 25, 300).shape == (19 * 12 + 1,)


def test_at_times_matches_reference(rng):
    y = rng.normal(size=(30, 4)).astype(np.float32)
    times = np.sort(rng.uniform(-0.1, 1.3, size=100))
    np.testing.assert_allclose(
        th.spline_at_times(y, 25.0, times), ref.spline_at_times(y, 25.0, times), rtol=1e-5, atol=1e-5
    )


def test_c1_continuity(rng):
    y = rng.normal(size=12).astype(np.float32)
    up = th.spline_resample(y, 25.0, 25.0 * 400).astype(np.float64)
    d2 = np.diff(up, 2)
    # A kink would show as a second difference of the order of the first differences.
    assert np.abs(d2).max() < 20 * np.abs(np.diff(up)).max() / 400


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.zeros((2, 3), np.float32), "at least 3"),
        (np.zeros((4, 3, 2), np.float32), "1-D"),
        (np.array([0.0, np.nan, 1.0, 2.0], np.float32), "NaN"),
        (np.array([0.0, np.inf, 1.0, 2.0], np.float32), "NaN"),
        (np.zeros((5, 0), np.float32), "no channels"),
    ],
)
def test_bad_input_raises_clear_error(bad, message):
    with pytest.raises(th.InputError, match=message):
        th.spline_resample(bad, 25.0, 300.0)


@pytest.mark.parametrize("rate", [0.0, -25.0, float("nan")])
def test_bad_rate(rate):
    with pytest.raises(th.InputError, match="positive"):
        th.spline_resample(np.zeros(5, np.float32), rate, 300.0)


def test_core_checks_again_without_python_layer():
    # The C++ layer refuses bad input on its own, as a ValueError, never a crash.
    with pytest.raises(ValueError, match="at least 3"):
        _core.spline_resample(np.zeros(2, np.float32), 25.0, 300.0)
    with pytest.raises(ValueError, match="non-finite"):
        _core.spline_resample(np.array([1, np.nan, 2], np.float32), 25.0, 300.0)
    with pytest.raises(ValueError, match="positive"):
        _core.spline_resample(np.zeros(5, np.float32), 25.0, 0.0)
    with pytest.raises(ValueError, match="1-D"):
        _core.spline_resample(np.zeros((3, 3, 3), np.float32), 25.0, 300.0)


@pytest.mark.parametrize("rate_out", [300.0, 100.0, 62.5])
def test_batch_matches_one_by_one(rng, rate_out):
    lens = [3, 10, 75, 74]
    y = rng.normal(size=(sum(lens), 5)).astype(np.float32)
    src = np.concatenate([[0], np.cumsum(lens)]).astype(np.int64)
    out_lens = [_core.resampled_length(n, 25.0, rate_out) for n in lens]
    dst = np.concatenate([[0], np.cumsum(out_lens)]).astype(np.int64)
    out = np.full((dst[-1], 5), np.nan, np.float32)
    _core.spline_resample_batch(y, src, 25.0, rate_out, out, dst)
    for s in range(len(lens)):
        want = ref.spline_resample(y[src[s] : src[s + 1]], 25.0, rate_out)
        np.testing.assert_allclose(out[dst[s] : dst[s + 1]], want, rtol=1e-5, atol=1e-5)


def test_batch_refuses_mismatched_offsets(rng):
    y = rng.normal(size=(10, 2)).astype(np.float32)
    out = np.zeros((50, 2), np.float32)
    with pytest.raises(ValueError, match="resampled length"):
        _core.spline_resample_batch(y, np.array([0, 10]), 25.0, 300.0, out, np.array([0, 50]))
    with pytest.raises(ValueError, match="out of range"):
        _core.spline_resample_batch(y, np.array([0, 11]), 25.0, 300.0, out, np.array([0, 50]))
    with pytest.raises(ValueError, match="at least 3"):
        _core.spline_resample_batch(y, np.array([0, 2, 10]), 25.0, 300.0, out, np.array([0, 13, 50]))
