"""Face points and PC trajectories as CSV (with readers for round trips).

Both files begin with '#' comment lines stating what they hold, the frame rate and the units
(numpy.loadtxt / pandas.read_csv(comment="#") skip them), then a header row, then one row a frame.

points: time_s, then x y z of every point: columns p<mesh index>[_<name>]_<x|y|z>, mm,
        face-local coordinates (x to the viewer's right, y up, z toward the viewer).
pcs:    time_s, pc1 .. pcK: the PC coefficients; points = mean + pcs @ basis (mm).
"""

from __future__ import annotations

import csv

import numpy as np

from ... import facemesh as fm
from ...errors import InputError
from ...files import atomic_output

POINT_NAMES = {
    v: k.lower()
    for k, v in vars(fm).items()
    if k.isupper() and isinstance(v, int) and k not in ("N_POINTS",) and not k.endswith("_MM")
}


def point_columns(point_ids) -> list[str]:
    cols = []
    for i in point_ids:
        base = f"p{int(i)}" + (f"_{POINT_NAMES[int(i)]}" if int(i) in POINT_NAMES else "")
        cols += [f"{base}_x", f"{base}_y", f"{base}_z"]
    return cols


def _write(path, comments, header, times, values, fmt):
    with atomic_output(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        for line in comments:
            f.write(f"# {line}\n")
        wr = csv.writer(f, lineterminator="\n")
        wr.writerow(header)
        for t, row in zip(times, values):
            wr.writerow([f"{t:.6f}", *(fmt % v for v in row)])
    return path


def write_points_csv(path, motion):
    """time_s + x,y,z (mm) of every point per frame."""
    return _write(
        path,
        [
            f"thinkhead-native face points; fps {motion.fps:g}; frames {motion.n_frames}; points {motion.n_points}",
            "units: time_s seconds, coordinates mm; face-local: x to the viewer's right, y up, z toward the viewer",
            "columns: p<index in the 468-point MediaPipe Face Mesh>[_<name>]_<axis>",
        ],
        ["time_s", *point_columns(motion.point_ids)],
        motion.times,
        motion.points.reshape(motion.n_frames, -1),
        "%.4f",
    )


def write_pcs_csv(path, motion):
    """time_s + pc1..pcK per frame."""
    k = motion.pcs.shape[1]
    return _write(
        path,
        [
            f"thinkhead-native PC trajectories; fps {motion.fps:g}; frames {motion.n_frames}; PCs {k}",
            "units: time_s seconds; pcN coefficients of the PCA basis: points = mean + pcs @ basis, in mm",
        ],
        ["time_s", *(f"pc{j + 1}" for j in range(k))],
        motion.times,
        motion.pcs,
        "%.6g",
    )


def read_csv(path):
    """(comments, header, data (F, C) float64) of a CSV written here."""
    comments, rows, header = [], [], None
    with open(path, newline="", encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            if line.startswith("#"):
                comments.append(line[1:].strip())
                continue
            if header is None:
                header = next(csv.reader([line]))
                continue
            if not line.strip():
                continue
            try:
                rows.append([float(v) for v in line.split(",")])
            except ValueError:
                raise InputError(f"{path}:{n}: expected {len(header)} numbers") from None
            if len(rows[-1]) != len(header):
                raise InputError(f"{path}:{n}: expected {len(header)} values, got {len(rows[-1])}")
    if header is None:
        raise InputError(f"{path}: no header row")
    return comments, header, np.array(rows, dtype=np.float64).reshape(-1, len(header))


def read_points_csv(path):
    """(times (F,), points (F, N, 3) mm, point_ids (N,)) from a points CSV."""
    _, header, data = read_csv(path)
    if header[0] != "time_s" or (len(header) - 1) % 3:
        raise InputError(f"{path}:1: expected time_s and x,y,z columns per point")
    ids = np.array([int(h.split("_")[0][1:]) for h in header[1::3]], dtype=np.int64)
    return data[:, 0], data[:, 1:].reshape(len(data), -1, 3), ids


def read_pcs_csv(path):
    """(times (F,), pcs (F, K)) from a PC CSV."""
    _, header, data = read_csv(path)
    if header[0] != "time_s":
        raise InputError(f"{path}:1: expected time_s as the first column")
    return data[:, 0], data[:, 1:]
