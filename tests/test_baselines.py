"""The vectorised numpy/scipy baselines of the benchmark compute what the loop oracles compute."""

import numpy as np
import pytest

from thinkhead_native import _core
from thinkhead_native.reference import baselines as V
from thinkhead_native.reference import generator as R
from thinkhead_native.reference import spline as S


@pytest.mark.parametrize("frames", [1, 2, 5, 76])
def test_spline_baseline_equals_the_oracle(frames, rng):
    y = rng.normal(size=(frames, 7)).astype(np.float32)
    np.testing.assert_allclose(V.spline_resample(y, 25.0, 300.0), S.spline_resample(y, 25.0, 300.0), atol=1e-5)
    np.testing.assert_allclose(V.spline_coefficients(y[:, 0]), S.spline_coefficients(y[:, 0]), atol=1e-5)


@pytest.mark.parametrize("frames", [3, 4, 5, 9, 300])
def test_min_jerk_baseline_equals_the_oracle(frames, rng):
    x = rng.normal(size=(frames, 4))
    lam = _core.min_jerk_lambda(12.0, 300.0)
    np.testing.assert_allclose(V.min_jerk(x, lam), R.min_jerk(x, lam), rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(V.min_jerk(x, 0.5), R.min_jerk_dense(x, 0.5), rtol=1e-8, atol=1e-10)


def test_blend_baseline_equals_the_oracle(rng):
    bounds = np.cumsum(np.r_[0.0, rng.uniform(0.03, 0.2, 12)])
    lo = R.frame_ranges(bounds, 300.0)
    pieces = [(0, 2), (1, 3), (2, 3), (5, 2), (6, 3), (9, 3)]  # phones 4 and 8 stay uncovered
    first = np.array([p for p, _ in pieces], np.int32)
    length = np.array([n for _, n in pieces], np.int32)
    codes = rng.integers(0, 3, size=(len(pieces), 3)).astype(np.uint8)
    trajs = [rng.normal(size=(lo[f + n] - lo[f], 3)) for f, n in pieces]
    np.testing.assert_allclose(
        V.blend(bounds, 300.0, first, length, codes, trajs),
        R.blend(bounds, 300.0, first, length, codes, trajs),
        atol=1e-12,
    )
