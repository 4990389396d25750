"""Give a database the head-pose section of a rebuild of the same corpus, nothing else changed.

    .venv/bin/python -m thinkhead_native.build_db /work/shared/corpus/grid-s1 -o rebuilt.thdb
    .venv/bin/python docs/life/add_pose.py shipped.thdb rebuilt.thdb -o grid-s1.thdb

Why: the rebuild of GRID s1 reproduces every array of the shipped database except one phone
boundary (sentence bbal7s, 50 ms: pocketsphinx's alignment), and the head asset's registration
is fitted to the shipped database's rest face, which that boundary moves a little. So the
shipped file keeps its arrays and gains the rebuild's pose (which does not depend on the
alignment); this script refuses unless the sentences and the tracked motion are the same.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from thinkhead_native.motion.database import MotionDatabase


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("shipped")
    ap.add_argument("rebuilt")
    ap.add_argument("-o", "--output", required=True)
    a = ap.parse_args(argv)
    old, new = MotionDatabase.load(a.shipped), MotionDatabase.load(a.rebuilt)
    if new.pose is None:
        raise SystemExit(f"{a.rebuilt}: no pose section")
    if old.sentence_ids != new.sentence_ids:
        raise SystemExit("the two databases hold different sentences")
    for name in ("pcs_src", "src_offsets", "mean", "basis", "phone_id", "phone_offsets"):
        if not np.array_equal(getattr(old, name), getattr(new, name)):
            raise SystemExit(f"the two databases differ in {name}")
    moved = np.flatnonzero(np.abs(old.phone_start - new.phone_start) > 1e-6)
    print(f"{len(moved)} phone boundaries differ (kept as shipped); pose section added")
    old.pose = np.asarray(new.pose, np.float32)
    old.save(a.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
