"""Database load time: read + verify + 300 Hz upsampling with the C++ kernel, against the
same load with the numpy reference upsampling. Uses the shipped default database, or a
synthetic one of GRID's size when none is built yet."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _util
import numpy as np
from _util import best_time

from thinkhead_native.motion import dbfile
from thinkhead_native.motion.database import MotionDatabase, default_database_path
from thinkhead_native.reference import baselines
from thinkhead_native.reference import spline as ref


def _synthetic(path: Path, sentences=900, frames=75, k=16):
    sys_path = Path(__file__).resolve().parents[1] / "tests"
    sys.path.insert(0, str(sys_path))
    from synth import make_db

    rng = np.random.default_rng(0)
    seqs = []
    for _ in range(sentences):
        n = 20
        seq = ["SIL"] + list(rng.choice(["B", "IH", "N", "L", "UW", "AE", "T", "EH", "F", "S"], n - 2)) + ["SIL"]
        seqs.append((seq, [0.5] + [0.09] * (n - 2) + [(frames - 1) / 25 - 0.5 - 0.09 * (n - 2)]))
    make_db(seqs, k=k, points=468).save(path)


def _numpy_upsample(db: MotionDatabase, resample=baselines.spline_resample) -> None:
    out = []
    for s in range(db.n_sentences):
        a, b = db.src_offsets[s], db.src_offsets[s + 1]
        out.append(resample(db.pcs_src[a:b], db.source_rate, db.rate))
    np.concatenate(out)


def fresh_load(path, repeat: int = 5) -> float:
    """Best time of MotionDatabase.load in new interpreters (numpy and the package imported
    first): what a command pays, page cache warm but nothing of the process warmed up."""
    code = (
        "import time, sys; from thinkhead_native.motion.database import MotionDatabase; "
        "t = time.perf_counter(); MotionDatabase.load(sys.argv[1]); print(time.perf_counter() - t)"
    )
    best = float("inf")
    for _ in range(1 if _util.QUICK else repeat):
        out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, check=True)
        best = min(best, float(out.stdout))
    return best


def run() -> list[dict]:
    path = default_database_path()
    label = "default database"
    tmp = None
    if not path.exists():
        tmp = tempfile.TemporaryDirectory()
        path = Path(tmp.name) / "synthetic.thdb"
        _synthetic(path)
        label = "synthetic GRID-size database"
    size_mb = path.stat().st_size / 1e6
    cached = best_time(lambda: MotionDatabase.load(path), repeat=5, min_time=0.2)
    # Without the cache (an unusable cache directory): the 300 Hz motion computed at every load.
    old_cache = os.environ.get("THINKHEAD_CACHE")
    with tempfile.NamedTemporaryFile() as not_a_dir:
        os.environ["THINKHEAD_CACHE"] = not_a_dir.name
        try:
            load = best_time(lambda: MotionDatabase.load(path), repeat=5, min_time=0.2)
        finally:
            if old_cache is None:
                os.environ.pop("THINKHEAD_CACHE")
            else:
                os.environ["THINKHEAD_CACHE"] = old_cache
    arrays, meta = dbfile.read_container(path)
    read = best_time(lambda: dbfile.read_container(path), repeat=5, min_time=0.2)
    db = MotionDatabase.load(path)
    t0 = time.perf_counter()
    _numpy_upsample(db)
    numpy_up = time.perf_counter() - t0
    t0 = time.perf_counter()
    _numpy_upsample(db, ref.spline_resample)
    loop_up = time.perf_counter() - t0
    cpp_up = best_time(db.upsample, repeat=5, min_time=0.2)
    rows = [
        {
            "name": f"load {label} ({size_mb:.1f} MB), total, the 300 Hz motion computed",
            "cpp_s": load,
            "numpy_s": load - cpp_up + numpy_up,
            "loop_s": load - cpp_up + loop_up,
        },
        {"name": "  of which read + verify checksum", "cpp_s": read, "numpy_s": None},
        {"name": "  with the 300 Hz motion mapped from the user cache", "value": cached, "unit": "s"},
        {"name": "  of which 300 Hz upsampling", "cpp_s": cpp_up, "numpy_s": numpy_up, "loop_s": loop_up},
        {
            "name": "load in a fresh process (after python + numpy)",
            "value": fresh_load(path),
            "unit": "s",
            "id": "db_fresh",
        },
    ]
    if tmp:
        tmp.cleanup()
    return rows
