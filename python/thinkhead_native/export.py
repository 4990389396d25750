"""Face description tool: ``python -m thinkhead_native.export``.

python -m thinkhead_native.export --neutral MEAN.npy -o FILE.json   derive the default shapes
                                                                     on a neutral face
python -m thinkhead_native.export --check FILE.json                 validate a description
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .cli import ArgumentParser, main_guard
from .errors import InputError, UsageError
from .files import atomic_output, check_distinct


def _load_neutral(path: str):
    import numpy as np

    from . import facemesh as fm

    p = Path(path)
    try:
        arr = np.load(p) if p.suffix == ".npy" else np.array(json.loads(p.read_text()), dtype=np.float64)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: cannot read a neutral face ({exc})") from None
    arr = np.asarray(arr, dtype=np.float64)
    if arr.size == fm.N_POINTS * 3:
        arr = arr.reshape(fm.N_POINTS, 3)
    if arr.shape != (fm.N_POINTS, 3):
        raise InputError(f"{path}: expected {fm.N_POINTS} x 3 points in mm, got shape {arr.shape}")
    return arr


@main_guard
def main(argv=None):
    # Imported inside the guard (numpy and the C++ core take a moment): Ctrl-C is one line.
    from .face.export.description import dump_description, generate_description, load_description

    p = ArgumentParser(
        prog="python -m thinkhead_native.export",
        description="Derive the default shapes on a neutral face, or check a description file.",
    )
    p.add_argument("--neutral", help="neutral face: .npy or JSON, 468 x 3 mm (e.g. a database's mean face)")
    p.add_argument("--source", default="", help="text for the file's 'source' field (say where the face came from)")
    p.add_argument("-o", "--output", help="description file to write")
    p.add_argument("--check", metavar="FILE", help="validate a description file and list its shapes")
    a = p.parse_args(argv)
    if a.check:
        d = load_description(a.check)
        print(
            f"{a.check}: ok, {len(d.shapes)} shapes ({', '.join(d.shape_names)}), "
            f"{len(d.feature_points)} feature points, {len(d.faps)} FAPs"
        )
        return 0
    if not (a.neutral and a.output):
        raise UsageError("give --neutral FILE and -o OUTPUT (or --check FILE)")
    check_distinct({"--neutral": a.neutral}, {"-o": a.output})
    desc = generate_description(_load_neutral(a.neutral), source=a.source)
    with atomic_output(a.output) as tmp:
        tmp.write_text(dump_description(desc), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
