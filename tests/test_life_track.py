"""The LifeTrack container: shapes, ranges and fitting to a frame count."""

import numpy as np
import pytest

from thinkhead_native.errors import InputError
from thinkhead_native.motion.life import LifeTrack


def test_still_track_is_at_rest():
    t = LifeTrack.still(5, 25)
    assert t.n_frames == 5
    assert not t.blink.any() and not t.gaze.any() and not t.head_rotation.any()


def test_fitted_cuts_and_holds_the_last_frame():
    t = LifeTrack.still(3, 25)
    t.blink[2] = [0.5, 0.25]
    longer = t.fitted(6)
    assert longer.n_frames == 6 and np.allclose(longer.blink[3:], [0.5, 0.25])
    assert t.fitted(2).n_frames == 2
    assert LifeTrack.still(0, 25).fitted(4).n_frames == 4


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(blink=np.full((4, 2), 1.5)), "blink must be in"),
        (dict(gaze=np.zeros((3, 2))), "has 3 frames"),
        (dict(head_rotation=np.zeros((4, 2))), r"must be \(frames, 3\)"),
        (dict(head_translation=np.full((4, 3), np.nan)), "non-finite"),
        (dict(fps=0.0), "fps must be"),
    ],
)
def test_bad_tracks_are_refused(change, message):
    base = dict(
        fps=25.0,
        head_rotation=np.zeros((4, 3)),
        head_translation=np.zeros((4, 3)),
        blink=np.zeros((4, 2)),
        gaze=np.zeros((4, 2)),
    )
    base.update(change)
    with pytest.raises(InputError, match=message):
        LifeTrack(**base)
