"""Articulatory features of the canonical phones and the graded distance between them."""

import itertools

import numpy as np
import pytest

from thinkhead_native import articulation, phones
from thinkhead_native.errors import InputError


def test_every_canonical_phone_has_features_in_range():
    assert set(articulation.FEATURES) == set(phones.PHONES)
    for p in phones.PHONES:
        f = articulation.features(p)
        assert f.phone == p and f.kind in articulation.KINDS and f.manner in articulation.MANNERS
        assert (f.kind == "vowel") == (p in phones.VOWELS) and (f.kind == "silence") == (p == phones.SIL)
        assert (f.place in articulation.PLACES) == (f.kind == "consonant")
        for v in (f.rounding, f.openness, f.frontness, *(f.end or ())):
            assert 0.0 <= v <= 1.0
        v = articulation.feature_vector(p)
        assert v.shape == (len(articulation.DIMENSIONS),) == articulation.WEIGHTS.shape
        assert ((0 <= v) & (v <= 1)).all()
    # Only the diphthongs glide.
    assert {p for p, f in articulation.FEATURES.items() if f.end} == {"AW", "AY", "EY", "OW", "OY"}


def test_the_distance_is_symmetric_zero_on_the_diagonal_and_separates_every_pair():
    D = articulation.DISTANCE
    assert D.shape == (len(phones.PHONES),) * 2 and D.dtype == np.float32
    np.testing.assert_array_equal(D, D.T)
    np.testing.assert_array_equal(np.diag(D), 0)
    off = D[~np.eye(len(D), dtype=bool)]
    assert off.min() > 0 and D.max() <= 1
    assert not D.flags.writeable


def test_the_distance_is_a_metric():
    D = articulation.DISTANCE.astype(np.float64)
    # d(a, c) <= d(a, b) + d(b, c) for every triple (the broadcast checks all 40^3).
    assert (D[:, None, :] <= D[:, :, None] + D[None, :, :] + 1e-6).all()


def test_graded_distances_follow_articulation():
    d = articulation.distance
    assert d("B", "P") < d("B", "AA")
    assert d("B", "P") < d("B", "D") < d("B", "AA")  # voicing < place < closure against open vowel
    assert d("P", "M") < d("P", "K")  # nasal and voicing < lips against velum
    assert d("F", "V") < d("F", "P") < d("F", "K")
    assert d("IY", "IH") < d("IY", "EH") < d("IY", "AA")  # vowel height is graded
    assert d("UW", "W") < d("UW", "IY")  # rounded glide near the rounded vowel
    assert d("Y", "IY") < d("Y", "UW")
    assert d("SH", "ZH") < d("SH", "S") < d("SH", "AA")
    assert d("ER", "R") < d("ER", "IY")
    assert d("AY", "AA") < d("AY", "UW")  # a diphthong is nearest its start
    for p in phones.ARPABET:  # silence differs from all speech
        assert d(phones.SIL, p) > min(d(p, q) for q in phones.ARPABET if q != p)


def test_phones_of_a_viseme_class_are_nearer_each_other_than_to_the_rest():
    D = articulation.DISTANCE
    speech = range(1, len(phones.PHONES))
    for cls, members in phones.VISEME_CLASSES.items():
        if len(members) < 2:
            continue
        ids = [phones.PHONE_ID[p] for p in members]
        others = [i for i in speech if i not in ids]
        within = np.mean([D[a, b] for a, b in itertools.combinations(ids, 2)])
        assert within < D[np.ix_(ids, others)].mean(), cls


def test_the_nearest_stand_in_for_a_phone_grid_lacks_is_of_its_viseme_class():
    grid_lacks = {"ER", "HH", "NG", "OY", "SH", "UH", "ZH"}
    for p in grid_lacks:
        ranked = articulation.nearest(p, len(phones.PHONES) - 1)
        assert [d for _, d in ranked] == sorted(d for _, d in ranked)
        stand_in = next(q for q, _ in ranked if q not in grid_lacks and q != phones.SIL)
        assert stand_in in phones.VISEME_CLASSES[phones.VISEME_OF[p]], (p, stand_in)


@pytest.mark.parametrize("bad", ["ax", "XX", "", None, 3])
def test_unknown_phones_are_refused(bad):
    with pytest.raises(InputError, match="unknown phone"):
        articulation.distance("B", bad)
    with pytest.raises(InputError, match="unknown phone"):
        articulation.features(bad)


def test_the_generators_graded_context_table():
    T = articulation.CONTEXT_DISTANCE
    assert T.shape == (40, 40) and T.dtype == np.float32 and not T.flags.writeable
    np.testing.assert_array_equal(T, T.T)
    assert (np.diag(T) == 0).all() and T.min() >= 0 and T.max() == 1
    s = articulation.CONTEXT_SATURATION
    np.testing.assert_allclose(T, np.minimum(1, articulation.DISTANCE / s), rtol=1e-6)
    near = articulation.context_distance(1.0)
    np.testing.assert_allclose(near, articulation.DISTANCE, rtol=1e-6)  # below 1: no saturation
    with pytest.raises(InputError, match="saturation must be > 0"):
        articulation.context_distance(0.0)
