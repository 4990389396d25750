"""Vectorised numpy/scipy versions of the kernels: what a competent numpy user would write.

The twins in `reference.generator` and `reference.spline` follow the C++ loop by loop (they are
the test oracles); the benchmark's ratios are taken against these instead, each using the
library routine where one exists (`scipy.linalg.solve_banded`, `solveh_banded`) and whole-array
operations elsewhere. Each is tested against its oracle (tests/test_baselines.py).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded, solveh_banded

from .generator import FALL, FLAT, RISE, frame_ranges
from .spline import resampled_length, spline_eval  # the evaluation is vectorised already

# -- spline resampling ------------------------------------------------------------------------


def spline_coefficients(y) -> np.ndarray:
    """c with (c[i-1] + 6 c[i] + c[i+1]) / 8 = y[i], mirrored ends, all channels in one banded solve."""
    y = np.asarray(y, np.float64)
    n = y.shape[0]
    if n == 1:  # the mirrored neighbours fall off: 6 c = 8 y, as the oracle
        return 8.0 * y / 6.0
    ab = np.empty((3, n))
    ab[0], ab[1], ab[2] = 1.0, 6.0, 1.0  # super-, main and sub-diagonal
    ab[0, 1] = 2.0  # mirrored ends: c[-1] = c[1], c[n] = c[n-2]
    ab[2, -2] = 2.0
    return solve_banded((1, 1), ab, 8.0 * y.reshape(n, -1), check_finite=False).reshape(y.shape)


def spline_resample(traj, rate_in: float, rate_out: float = 300.0) -> np.ndarray:
    y = np.asarray(traj, dtype=np.float32)
    m = resampled_length(y.shape[0], rate_in, rate_out)
    return spline_eval(spline_coefficients(y), np.arange(m) * (rate_in / rate_out)).astype(np.float32)


# -- minimum-jerk smoothing -------------------------------------------------------------------


def min_jerk(x, lam: float) -> np.ndarray:
    """(I + lam D3^T D3)^-1 x per channel: the banded matrix built from its stencil, one
    `solveh_banded` call (LAPACK's banded Cholesky) for all channels."""
    x = np.asarray(x, np.float64)
    f = x.shape[0]
    if f < 4 or lam == 0:
        return x.copy()
    c = np.array([-1.0, 3.0, -3.0, 1.0])
    upper = np.zeros((4, f))  # LAPACK's upper form: upper[3 - d, j] = A(j - d, j)
    i = np.arange(f)
    for d in range(4):
        # Row r = i - k of D3 covers i (coefficient c[k]) and i + d (c[k + d]), for 0 <= r <= f - 4.
        band = np.zeros(f - d)
        for k in range(4 - d):
            r = i[: f - d] - k
            band += np.where((r >= 0) & (r <= f - 4), lam * c[k] * c[k + d], 0.0)
        upper[3 - d, d:] = band + (1.0 if d == 0 else 0.0)
    return solveh_banded(upper, x, check_finite=False)


# -- blending -----------------------------------------------------------------------------------


def blend(bounds, rate: float, first, length, codes, trajs) -> np.ndarray:
    """Weight-normalised sum of segments: a loop over the segments' phones, whole frame ranges
    at a time, and the uncovered frames filled by index arithmetic."""
    b = np.asarray(bounds, np.float64)
    n = len(b) - 1
    lo = frame_ranges(b, rate)
    frames = int(lo[-1])
    t = b[0] + np.arange(frames) / rate
    acc = np.zeros((frames, np.asarray(trajs[0]).shape[1]))
    wsum = np.zeros(frames)
    for p in range(len(first)):
        f0, tr = lo[first[p]], np.asarray(trajs[p], np.float64)
        for j in range(length[p]):
            i = first[p] + j
            code = int(codes[p][j])
            if (code == RISE and i == 0) or (code == FALL and i == n - 1):
                code = FLAT
            a, e = lo[i], lo[i + 1]
            if code == FLAT:
                acc[a:e] += tr[a - f0 : e - f0]
                wsum[a:e] += 1.0
                continue
            u = np.clip((t[a:e] - b[i]) / (b[i + 1] - b[i]), 0.0, 1.0)
            w = 0.5 - 0.5 * np.cos(np.pi * u) if code == RISE else 0.5 + 0.5 * np.cos(np.pi * u)
            acc[a:e] += w[:, None] * tr[a - f0 : e - f0]
            wsum[a:e] += w
    covered = wsum > 0
    out = np.zeros_like(acc)
    out[covered] = acc[covered] / wsum[covered, None]
    # An uncovered frame repeats the last covered one before it (or stays 0).
    last = np.maximum.accumulate(np.where(covered, np.arange(frames), -1))
    fill = ~covered & (last >= 0)
    out[fill] = out[last[fill]]
    return out
