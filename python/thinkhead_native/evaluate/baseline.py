"""The baseline measured beside the generator: each phone's mean pose, interpolated between phone centres."""

from __future__ import annotations

import numpy as np

from .. import phones
from ..motion.database import MotionDatabase


def phone_mean_poses(db: MotionDatabase) -> np.ndarray:
    """(len(PHONES), K) mean PC vector of each phone over the middle third of its instances.

    Phones the database lacks take their viseme substitute's pose (as the generator does)."""
    start, end = db.phone_frames()
    assert db.pcs is not None  # phone_frames() needs an upsampled database too
    third = (end - start) // 3
    a = start + third
    b = np.maximum(end - third, a + 1)
    cs = np.concatenate([np.zeros((1, db.n_pcs)), np.cumsum(db.pcs, axis=0, dtype=np.float64)])
    n_ph = len(phones.PHONES)
    sums = np.zeros((n_ph, db.n_pcs))
    np.add.at(sums, db.phone_id, cs[b] - cs[a])
    counts = np.bincount(db.phone_id, weights=(b - a), minlength=n_ph)
    means = sums / np.maximum(counts, 1)[:, None]
    present = db.phones_present
    for i, p in enumerate(phones.PHONES):
        if counts[i] == 0:
            means[i] = means[phones.PHONE_ID[phones.substitute(p, present)]]
    return means.astype(np.float32)


def baseline_trajectory(means: np.ndarray, timing, times) -> np.ndarray:
    """Each phone's mean pose at its centre, linearly interpolated in between, held at the ends."""
    centres = np.array([(a + b) / 2 for _, a, b in timing])
    poses = means[[phones.PHONE_ID[p] for p, _, _ in timing]]
    times = np.asarray(times, np.float64)
    return np.stack([np.interp(times, centres, poses[:, k]) for k in range(means.shape[1])], 1).astype(np.float32)
