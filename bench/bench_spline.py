"""Spline upsampling 25 Hz -> 300 Hz: C++ kernel against a vectorised numpy/scipy baseline
(scipy.linalg.solve_banded for the coefficients) and the loop oracle."""

from __future__ import annotations

import numpy as np
from _util import best_time

from thinkhead_native import _core
from thinkhead_native.reference import baselines
from thinkhead_native.reference import spline as ref


def run() -> list[dict]:
    rng = np.random.default_rng(0)
    rows = []
    for frames, ch, label in [
        (75, 20, "one sentence (3 s, 20 PCs)"),
        (1500, 20, "one minute (20 PCs)"),
        (75, 1404, "one sentence, 468 points xyz"),
    ]:
        y = rng.normal(size=(frames, ch)).astype(np.float32)
        cpp = best_time(lambda: _core.spline_resample(y, 25.0, 300.0))
        vec = best_time(lambda: baselines.spline_resample(y, 25.0, 300.0), repeat=3)
        loop = best_time(lambda: ref.spline_resample(y, 25.0, 300.0), repeat=3)
        rows.append({"name": f"spline 25->300 Hz, {label}", "cpp_s": cpp, "numpy_s": vec, "loop_s": loop})
    return rows
