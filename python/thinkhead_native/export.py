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


def _compare_blendshapes(database, n_sentences: int, seed: int = 0, lip_weight=None) -> dict:
    """The two blendshape fits on every 10th 300 Hz frame (30 fps) of `n_sentences` recorded
    sentences (drawn with `seed`); `lip_weight`: the ARKit fit's (None: its default)."""
    import numpy as np

    from .face.export import FaceMotion
    from .face.export.arkit import LIP_WEIGHT, compare_fits
    from .face.export.description import load_description
    from .face.head.retarget import held_out_sentences
    from .motion.database import MotionDatabase

    db = MotionDatabase.load(database)
    idx = held_out_sentences(db, n_sentences, seed=seed)
    recorded, offsets = db.pcs, db.offsets
    assert recorded is not None and offsets is not None, "a loaded database has its recorded PCs"
    pcs = np.concatenate([recorded[offsets[s] : offsets[s + 1]][::10] for s in idx])
    motion = FaceMotion(
        pcs=pcs, fps=30.0, mean=db.mean, basis=db.basis, point_ids=db.point_ids, neutral=db.rest_points()
    )
    weight = LIP_WEIGHT if lip_weight is None else lip_weight
    lengths = [len(recorded[offsets[s] : offsets[s + 1]][::10]) for s in idx]
    fits = compare_fits(motion, load_description(), lip_weight=weight, segments=lengths)
    return {"sentences": len(idx), "seed": seed, "lip_weight": weight, **fits}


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
    p.add_argument(
        "--compare-blendshapes",
        type=int,
        metavar="N",
        help="residual of the description's shapes (NNLS) and of the 52 ARKit weights on N recorded sentences",
    )
    p.add_argument("--database", help="with --compare-blendshapes: the motion database (default: the shipped one)")
    p.add_argument("--seed", type=int, default=0, help="with --compare-blendshapes: which sentences (default 0)")
    p.add_argument(
        "--lip-weight",
        type=float,
        metavar="W",
        help="with --compare-blendshapes: the lip points' weight in the ARKit fit (default: the export's)",
    )
    a = p.parse_args(argv)
    if a.lip_weight is not None and not a.lip_weight > 0:
        raise UsageError(f"--lip-weight must be a positive number, got {a.lip_weight:g}")
    if a.compare_blendshapes:
        out = _compare_blendshapes(a.database, a.compare_blendshapes, a.seed, a.lip_weight)
        print(json.dumps(out, indent=1))
        return 0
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
