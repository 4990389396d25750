"""The C++ segment index (lookup by phone names, search by onset-duration vector) against the
numpy reference."""

import gc

import numpy as np
import pytest
import synth

from thinkhead_native import _core, phones
from thinkhead_native.motion import generator as G
from thinkhead_native.reference import generator as R


@pytest.fixture(scope="module")
def db():
    return synth.make_db(synth.grid_sentences(40, seed=3), k=4, noise=0.01)


def _keys(db, level):
    sel = np.flatnonzero(db.seg_level == level)
    return {tuple(int(db.phone_id[db.seg_first[e] + j]) for j in range(level)) for e in sel}


def test_phone_names_match_python():
    assert _core.phone_names() == list(phones.PHONES)


def test_lookup_matches_reference_for_every_key(db):
    ix = G.build_index(db)
    ref = R.Index(db)
    assert ix.n_keys == len(ref.groups)
    assert ix.n_indexed == len(db.seg_level) and ix.n_skipped == 0
    for level in (1, 2, 3):
        for key in _keys(db, level):
            got = ix.lookup(level, np.array(key, np.uint8))
            np.testing.assert_array_equal(got, ref.lookup(level, key))
            assert len(got) and (db.seg_level[got] == level).all()
            for j in range(level):
                assert (db.phone_id[db.seg_first[got] + j] == key[j]).all()


def test_lookup_of_an_absent_key_is_empty(db):
    ix = G.build_index(db)
    zh = phones.PHONE_ID["ZH"]
    assert len(ix.lookup(1, np.array([zh], np.uint8))) == 0
    assert len(ix.lookup(3, np.array([zh, zh, zh], np.uint8))) == 0
    assert not ix.present()[zh] and ix.present()[phones.PHONE_ID["B"]]


def test_within_and_nearest_match_reference(db, rng):
    ix = G.build_index(db)
    ref = R.Index(db)
    for level in (1, 2, 3):
        for key in sorted(_keys(db, level))[:25]:
            ents = ref.lookup(level, key)
            base = db.seg_vector[ents[0]].astype(np.float64)
            vec = base + rng.normal(scale=0.01, size=3)
            k8 = np.array(key, np.uint8)
            np.testing.assert_array_equal(ix.within(level, k8, vec, 0.01), ref.within(level, ents, vec, 0.01))
            got_e, got_c = ix.nearest(level, k8, vec, 0.02, 5)
            want_e, want_c = ref.nearest(level, ents, vec, 0.02, 5)
            np.testing.assert_array_equal(got_e, want_e)
            np.testing.assert_array_equal(got_c, want_c)
            assert len(got_e) == min(5, len(ents)) and (np.diff(got_c) >= 0).all()


def test_within_is_every_component_within_tolerance(db):
    ix = G.build_index(db)
    key = sorted(_keys(db, 3))[0]
    ents = ix.lookup(3, np.array(key, np.uint8))
    vec = db.seg_vector[ents[0]].astype(np.float64)
    hits = ix.within(3, np.array(key, np.uint8), vec, 0.010)
    assert ents[0] in hits
    d = np.abs(db.seg_vector[ents].astype(np.float64) - vec).max(1)
    np.testing.assert_array_equal(np.sort(hits), np.sort(ents[d <= 0.010]))


def test_nearest_is_ordered_by_vector_distance(db):
    ix = G.build_index(db)
    key = max(_keys(db, 3), key=lambda k: len(ix.lookup(3, np.array(k, np.uint8))))
    ents = ix.lookup(3, np.array(key, np.uint8))
    vec = np.array([0.1, 0.2, 0.3])
    got, costs = ix.nearest(3, np.array(key, np.uint8), vec, 0.02, 3)
    d = (((db.seg_vector[ents] - vec) / 0.02) ** 2).sum(1)
    np.testing.assert_array_equal(got, ents[np.argsort(d, kind="stable")[:3]])
    np.testing.assert_array_equal(costs, R.quantise(np.sort(d)[:3]))


def test_exclude_leaves_sentences_out(db):
    mask = np.zeros(db.n_sentences, np.uint8)
    mask[:5] = 1
    ix = G.build_index(db, exclude=range(5))
    ref = R.Index(db, exclude=mask)
    first_sentence = db.phone_sentence()[db.seg_first]
    assert ix.n_indexed == int((first_sentence >= 5).sum())
    for level in (1, 2, 3):
        for key in _keys(db, level):
            got = ix.lookup(level, np.array(key, np.uint8))
            np.testing.assert_array_equal(got, ref.lookup(level, key))
            assert (first_sentence[got] >= 5).all()
    by_id = G.build_index(db, exclude=["s0", "s1", "s2", "s3", "s4"])
    assert by_id.n_indexed == ix.n_indexed


def test_exclude_validation(db):
    with pytest.raises(ValueError, match="no sentence 'nope'"):
        G.build_index(db, exclude=["nope"])
    with pytest.raises(ValueError, match="out of range"):
        G.build_index(db, exclude=[db.n_sentences])
    with pytest.raises(ValueError, match="every sentence"):
        G.build_index(db, exclude=range(db.n_sentences))


def test_index_keeps_its_arrays_alive(db):
    # Built from temporary copies that only the index references afterwards.
    args = [
        np.array(a)
        for a in (
            db.phone_id,
            db.phone_start,
            db.phone_end,
            db.phone_offsets,
            db.seg_level,
            db.seg_first,
            db.seg_vector,
            db.pcs,
            db.offsets,
            db.variance,
        )
    ]
    ix = _core.SegmentIndex(*args, float(db.rate))
    want = G.build_index(db)
    del args
    gc.collect()
    key = np.array(sorted(_keys(db, 3))[0], np.uint8)
    np.testing.assert_array_equal(ix.lookup(3, key), want.lookup(3, key))
    timing = synth.db_timing(db, 0)
    ids, b = G.parse_timing(timing)
    sub = G.substitute_table(ix.present())
    opts = G.GeneratorOptions(selection="dp", k=5, exact_tol=0.01, w_context=0.0, w_context2=0.0)
    a = ix.generate(ids, b, sub, opts)["pcs"]
    c = want.generate(ids, b, sub, opts)["pcs"]
    np.testing.assert_array_equal(a, c)


def test_segment_index_is_cached_on_the_database(db):
    assert G.segment_index(db) is G.segment_index(db)


def test_bad_database_arrays_raise_value_error(db):
    good = [
        db.phone_id,
        db.phone_start,
        db.phone_end,
        db.phone_offsets,
        db.seg_level,
        db.seg_first,
        db.seg_vector,
        db.pcs,
        db.offsets,
        db.variance,
    ]

    def build(i, value):
        args = list(good)
        args[i] = value
        return _core.SegmentIndex(*args, float(db.rate))

    with pytest.raises(ValueError, match="phone_start must have"):
        build(1, db.phone_start[:-1])
    bad_first = db.seg_first.copy()
    bad_first[-1] = len(db.phone_id)
    with pytest.raises(ValueError, match="segment phones out of range"):
        build(5, bad_first)
    bad_level = db.seg_level.copy()
    bad_level[0] = 4
    with pytest.raises(ValueError, match="segment level"):
        build(4, bad_level)
    bad_off = db.offsets.copy()
    bad_off[-1] += 1
    with pytest.raises(ValueError, match="offsets do not end"):
        build(8, bad_off)
    bad_vec = db.seg_vector.copy()
    bad_vec[3, 0] = np.nan
    with pytest.raises(ValueError, match="non-finite segment vector"):
        build(6, bad_vec)
    ix = G.build_index(db)
    with pytest.raises(ValueError, match="level must be"):
        ix.lookup(4, np.zeros(4, np.uint8))
    with pytest.raises(ValueError, match="ids must have 3"):
        ix.lookup(3, np.zeros(2, np.uint8))


def test_quantise_matches_reference(rng):
    c = np.concatenate([rng.exponential(size=100), [0.0, -1.0, 1e5, np.nan, 2.0**-31, 3 * 2.0**-31]])
    np.testing.assert_array_equal(_core.quantise_costs(c), R.quantise(c))


def test_realistic_size_index_builds(rng):
    # ~900 sentences x 20 phones: the shape of the GRID database.
    db = synth.make_db(synth.grid_sentences(900, seed=5), k=8)
    ix = G.build_index(db)
    assert ix.n_indexed == len(db.seg_level)
    assert ix.n_keys == sum(len(_keys(db, level)) for level in (1, 2, 3))
