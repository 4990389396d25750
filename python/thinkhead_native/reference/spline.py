"""Quadratic B-spline resampling in numpy (reference of cpp/spline_resample.cpp)."""

from __future__ import annotations

import numpy as np


def resampled_length(n: int, rate_in: float, rate_out: float) -> int:
    return int(np.floor((n - 1) * rate_out / rate_in + 1e-9)) + 1


def spline_coefficients(y: np.ndarray) -> np.ndarray:
    """Coefficients c with (c[i-1] + 6 c[i] + c[i+1]) / 8 = y[i], mirrored ends."""
    y = np.asarray(y, dtype=np.float64)
    n = y.shape[0]
    lower = np.ones(n)
    upper = np.ones(n)
    lower[-1] = 2.0
    upper[0] = 2.0
    diag = np.full(n, 6.0)
    rhs = 8.0 * y.copy()
    # Thomas algorithm (forward elimination, back substitution).
    cp = np.zeros(n)
    cp[0] = upper[0] / diag[0]
    rhs[0] = rhs[0] / diag[0]
    for i in range(1, n):
        denom = diag[i] - lower[i] * cp[i - 1]
        cp[i] = upper[i] / denom if i < n - 1 else 0.0
        rhs[i] = (rhs[i] - lower[i] * rhs[i - 1]) / denom
    for i in range(n - 2, -1, -1):
        rhs[i] -= cp[i] * rhs[i + 1]
    return rhs


def spline_eval(coef: np.ndarray, x: np.ndarray) -> np.ndarray:
    n = coef.shape[0]
    x = np.clip(np.asarray(x, dtype=np.float64), 0.0, n - 1)
    k = np.floor(x + 0.5).astype(np.int64)
    d = x - k

    def mirror(j):
        j = np.where(j < 0, -j, j)
        return np.where(j >= n, 2 * (n - 1) - j, j)

    wl = 0.5 * (0.5 - d) ** 2
    wc = 0.75 - d**2
    wr = 0.5 * (0.5 + d) ** 2
    shape = (-1,) + (1,) * (coef.ndim - 1)
    return (
        wl.reshape(shape) * coef[mirror(k - 1)]
        + wc.reshape(shape) * coef[mirror(k)]
        + wr.reshape(shape) * coef[mirror(k + 1)]
    )


def spline_resample(traj, rate_in: float, rate_out: float = 300.0) -> np.ndarray:
    y = np.asarray(traj, dtype=np.float32)
    m = resampled_length(y.shape[0], rate_in, rate_out)
    x = np.arange(m) * (rate_in / rate_out)
    return spline_eval(spline_coefficients(y), x).astype(np.float32)


def spline_at_times(traj, rate_in: float, times) -> np.ndarray:
    y = np.asarray(traj, dtype=np.float32)
    x = np.asarray(times, dtype=np.float64) * rate_in
    return spline_eval(spline_coefficients(y), x).astype(np.float32)
