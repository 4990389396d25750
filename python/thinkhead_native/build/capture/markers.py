"""Motion-capture markers from CSV: they enter the database build in place of face tracking."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...errors import InputError


def load_marker_csv(path):
    """Read motion-capture markers: ``time,x0,y0,z0,x1,y1,z1,...`` -> (times (F,), points (F,M,3)).

    One row a frame; time in seconds, strictly increasing; coordinates in millimetres in
    face-local axes (x right, y up, z toward the viewer; head motion already removed).
    An optional first row of column names (any non-numeric first field) is skipped; blank lines
    and lines starting with ``#`` are ignored. Bad rows raise InputError naming file:line.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise InputError(f"{path}: cannot read the marker file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text (CSV) file") from None
    rows, ncol, first = [], None, True
    for lineno, line in enumerate(text.splitlines(), 1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        fields = [x.strip() for x in s.split(",")]
        if first:
            first = False
            try:
                float(fields[0])
            except ValueError:  # header row
                if len(fields) < 4 or (len(fields) - 1) % 3:
                    raise InputError(f"{path}:{lineno}: header has {len(fields)} columns; expected "
                                     "time then x,y,z per marker (1 + 3*M columns)") from None
                ncol = len(fields)
                continue
        if ncol is None:
            if len(fields) < 4 or (len(fields) - 1) % 3:
                raise InputError(f"{path}:{lineno}: {len(fields)} columns; expected time then "
                                 "x,y,z per marker (1 + 3*M columns)")
            ncol = len(fields)
        if len(fields) != ncol:
            raise InputError(f"{path}:{lineno}: {len(fields)} columns; expected {ncol} like the "
                             "first row")
        try:
            vals = [float(x) for x in fields]
        except ValueError:
            bad = next(x for x in fields if not _is_float(x))
            raise InputError(f"{path}:{lineno}: {bad!r} is not a number") from None
        if not np.isfinite(vals).all():
            raise InputError(f"{path}:{lineno}: non-finite value (nan/inf)")
        if rows and vals[0] <= rows[-1][0]:
            raise InputError(f"{path}:{lineno}: time {vals[0]:g} s is not after the previous row's "
                             f"{rows[-1][0]:g} s (times must increase)")
        rows.append(vals)
    if not rows:
        raise InputError(f"{path}: no marker rows")
    a = np.array(rows, np.float64)
    return a[:, 0].copy(), a[:, 1:].reshape(len(rows), -1, 3).astype(np.float32)


def _is_float(x: str) -> bool:
    try:
        float(x)
        return True
    except ValueError:
        return False
