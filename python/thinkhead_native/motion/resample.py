"""Second-order spline resampling of trajectories (C++ kernel, validated here)."""

from __future__ import annotations

import numpy as np

from .. import _core
from ..errors import InputError


def _as_trajectory(traj, name: str = "traj") -> np.ndarray:
    arr = np.ascontiguousarray(traj, dtype=np.float32)
    if arr.ndim not in (1, 2):
        raise InputError(f"{name} must be 1-D (frames) or 2-D (frames, channels), got shape {arr.shape}")
    if arr.shape[0] < 3:
        raise InputError(f"{name} needs at least 3 frames for spline resampling, got {arr.shape[0]}")
    if arr.ndim == 2 and arr.shape[1] == 0:
        raise InputError(f"{name} has no channels")
    if not np.isfinite(arr).all():
        raise InputError(f"{name} holds NaN or inf values")
    return arr


def _check_rate(rate: float, name: str) -> float:
    rate = float(rate)
    if not np.isfinite(rate) or rate <= 0:
        raise InputError(f"{name} must be a positive rate in Hz, got {rate}")
    return rate


def spline_resample(traj, rate_in: float, rate_out: float = 300.0) -> np.ndarray:
    """Resample `traj` (frames[, channels]) from `rate_in` to `rate_out` Hz.

    Frame 0 stays at time 0; the output ends at the last input frame's time
    (no extrapolation). Returns float32 of shape (resampled_length, channels).
    """
    arr = _as_trajectory(traj)
    return _core.spline_resample(arr, _check_rate(rate_in, "rate_in"), _check_rate(rate_out, "rate_out"))


def spline_at_times(traj, rate_in: float, times) -> np.ndarray:
    """Evaluate the quadratic spline through `traj` (sampled at `rate_in`) at `times` in seconds."""
    arr = _as_trajectory(traj)
    t = np.ascontiguousarray(times, dtype=np.float64)
    if t.ndim != 1:
        raise InputError(f"times must be 1-D, got shape {t.shape}")
    if not np.isfinite(t).all():
        raise InputError("times hold NaN or inf values")
    return _core.spline_at_times(arr, _check_rate(rate_in, "rate_in"), t)
