"""The generator: triphone conversion, the query cascade and its coverage report, selection,
output sizes, input validation, and the C++ pipeline against the numpy reference."""

import numpy as np
import pytest
import synth

from thinkhead_native import InputError, phones
from thinkhead_native.motion import generator as G
from thinkhead_native.reference import baselines as V
from thinkhead_native.reference import generator as R

QUERY = ("SIL P L EY S SIL".split(), [0.3, 0.08, 0.08, 0.1, 0.08, 0.3])


def _timing(seq, durs, t0=0.0):
    return synth.timing_of(seq, durs, t0)


def _sent(text, durs=None):
    seq = text.split()
    return seq, durs or [synth.phone_duration(p) for p in seq]


def _check_reference(gen, timing):
    """The C++ generator, the numpy loop oracle and the vectorised baseline agree on everything
    for this timing. The PCs to 1e-5: the references blend in double, the C++ sums each frame's
    interpolated rows in float32 (cpp/detail/blend_kernel.inc); measured over the benchmark's
    sentences (synthetic and shipped database, kbest, dp, original, 3 s to a minute) that moves
    the float32 output by at most 2 of its ulps: 7.6e-6 PC units on PCs up to 78 (1.4e-7 of
    their range), 1.1e-6 mm at the face points (docs/performance.md)."""
    motion = gen.generate(timing)
    ids, b = G.parse_timing(timing)
    ix = R.Index(gen.db)
    for ref in (R.generate, V.generate):
        want = ref(ix, ids, b, gen.substitute, gen.options, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE)
        for key, val in motion.raw.items():
            np.testing.assert_array_equal(val, want[key], err_msg=f"{ref.__module__}: {key}")
        np.testing.assert_allclose(motion.pcs300, want["pcs"], rtol=1e-5, atol=1e-5, err_msg=ref.__module__)
    return motion


def _levels(motion):
    return [c.level for c in motion.coverage]


# -- triphone conversion ---------------------------------------------------------------------------


def test_units_are_the_triphones_with_their_vectors():
    timing = [("SIL", 0.0, 0.2), ("HH", 0.2, 0.25), ("AW", 0.25, 0.4), ("D", 0.4, 0.45), ("UW", 0.45, 0.6)]
    u = G.units(timing)
    assert [n for n, _ in u] == ["SIL-HH+AW", "HH-AW+D", "AW-D+UW"]
    np.testing.assert_allclose(u[0][1], (0.2, 0.25, 0.4))
    np.testing.assert_allclose(u[1][1], (0.05, 0.2, 0.25))
    np.testing.assert_allclose(u[2][1], (0.15, 0.2, 0.35))
    assert G.units(timing[:2]) == [("SIL-HH", (0.2, 0.25))]
    assert G.units(timing[:1]) == [("SIL", (0.2,))]


def test_aliases_are_mapped_to_canonical_phones():
    ids, b = G.parse_timing([("pau", 0, 0.2), ("hh", 0.2, 0.3), ("ax", 0.3, 0.4)])
    assert [phones.PHONES[i] for i in ids] == ["SIL", "HH", "AH"]
    np.testing.assert_allclose(b, [0, 0.2, 0.3, 0.4])


# -- the query cascade, each level reached ----------------------------------------------------------


def test_exact_triphones_when_the_database_has_the_sentence():
    db = synth.make_db([QUERY, _sent("SIL B IH N SIL")])
    m = _check_reference(G.Generator(db), synth.db_timing(db, 0))  # the recorded timing
    assert _levels(m) == ["triphone-exact"] * 6
    # The same sentence, same timing: the synthesis is its recording.
    rec = db.pcs[db.offsets[0] : db.offsets[1]]
    n = min(len(rec), len(m.pcs300))
    np.testing.assert_allclose(m.pcs300[:n], rec[:n], atol=1e-4)


def test_triphone_level_when_the_vectors_differ():
    slow = (QUERY[0], [d * 1.5 for d in QUERY[1]])
    db = synth.make_db([slow, _sent("SIL B IH N SIL")])
    m = _check_reference(G.Generator(db), _timing(*QUERY))
    assert _levels(m) == ["triphone"] * 6
    assert m.level_share("triphone") == 1.0 and m.level_share("triphone-exact") == 0.0


def test_diphone_level_when_the_triphone_is_missing():
    db = synth.make_db([_sent("SIL P L AA SIL"), _sent("SIL B L EY S SIL"), _sent("SIL P AA SIL")])
    m = _check_reference(G.Generator(db), _timing(*QUERY))
    cov = {c.phone: c for c in m.coverage}
    assert cov["L"].level in ("diphone", "diphone-exact")
    assert cov["EY"].level.startswith("triphone")  # L-EY+S is in the database
    pieces = m.raw["piece_len"]
    assert sorted(pieces.tolist()) == [2, 2, 3, 3, 3]


def test_monophone_level_when_the_diphones_are_missing():
    db = synth.make_db([_sent("SIL P AA SIL"), _sent("SIL AA L AA SIL"), _sent("SIL EY S SIL")])
    m = _check_reference(G.Generator(db, selection="original"), _timing(*QUERY))
    cov = {c.phone: c for c in m.coverage}
    assert cov["L"].level in ("monophone", "monophone-exact")
    assert cov["P"].served_by.startswith("diphone") or cov["P"].served_by.startswith("monophone")
    assert all(c.entries for c in m.coverage)


def test_max_level_ignores_the_longer_entries_the_database_has():
    db = synth.make_db([QUERY, _sent("SIL B IH N SIL")])
    timing = synth.db_timing(db, 0)  # every triphone of it is in the database, exactly
    assert _levels(_check_reference(G.Generator(db, max_level=3), timing)) == ["triphone-exact"] * 6
    di = _check_reference(G.Generator(db, max_level=2, selection="dp"), timing)
    assert _levels(di) == ["diphone-exact"] * 6 and sorted(set(di.raw["piece_len"].tolist())) == [2]
    assert len(di.raw["piece_len"]) == 2 * 4  # each of the 4 triphones split into its 2 diphones
    assert di.level_share("triphone") == 0.0 and di.level_share("diphone") == 1.0
    mono = _check_reference(G.Generator(db, max_level=1), timing)
    assert _levels(mono) == ["monophone-exact"] * 6 and set(mono.raw["piece_len"].tolist()) == {1}
    assert all(c.entries for c in mono.coverage)


def test_viseme_substitute_for_a_phone_the_database_never_saw():
    db = synth.make_db([_sent("SIL P L IY S SIL"), _sent("SIL B IH N SIL")])
    gen = G.Generator(db)
    assert "EY" not in gen.phones_present
    m = _check_reference(gen, _timing(*QUERY))
    cov = {c.phone: c for c in m.coverage}
    assert cov["EY"].level == "viseme" and cov["EY"].substitute == "IY"
    # With EY replaced by IY the whole sentence is in the database.
    assert cov["EY"].served_by.startswith("triphone")
    assert m.level_counts()["viseme"] == 1


def test_viseme_substitute_is_never_silence():
    db = synth.make_db([_sent("SIL AA B AA SIL"), _sent("SIL B AA SIL")])
    gen = G.Generator(db)
    speech = [p for p in phones.ARPABET]
    timing = _timing(["SIL"] + speech + ["SIL"], [0.3] + [0.08] * len(speech) + [0.3])
    m = gen.generate(timing)
    for c in m.coverage[1:-1]:
        assert c.substitute != "SIL" and c.level != "triphone-exact"
        if c.phone not in ("AA", "B"):
            assert c.level == "viseme" and c.substitute in ("AA", "B")
    assert np.isfinite(m.pcs300).all()
    table = G.substitute_table(gen.present)
    assert all(table[phones.PHONE_ID[p]] != phones.PHONE_ID["SIL"] for p in speech)


def test_every_level_reported_and_reference_agrees_on_a_mixed_database():
    db = synth.make_db(synth.grid_sentences(30, seed=11), k=5, noise=0.02)
    gen = G.Generator(db)
    rng = np.random.default_rng(2)
    speech = [p for p in phones.ARPABET if p in gen.phones_present]
    seq = ["SIL"] + list(rng.choice(speech, size=25)) + ["ZH", "AA", "SIL"]
    durs = [0.3] + list(rng.uniform(0.05, 0.15, size=len(seq) - 2)) + [0.3]
    m = _check_reference(gen, _timing(seq, durs))
    levels = set(_levels(m))
    assert "viseme" in levels and levels & {"monophone", "monophone-exact"}
    assert len(m.coverage) == len(seq)


# -- C++ equals numpy for every option --------------------------------------------------------------


@pytest.fixture(scope="module")
def noisy_db():
    return synth.make_db(synth.grid_sentences(40, seed=4), k=6, noise=0.02)


@pytest.mark.parametrize("selection", ["original", "dp", "kbest"])
@pytest.mark.parametrize("warp", ["c0", "c1"])
@pytest.mark.parametrize("smooth", [0.0, 12.0])
@pytest.mark.parametrize("max_level", [3, 2, 1])
def test_cpp_equals_reference_for_each_option(noisy_db, selection, warp, smooth, max_level):
    gen = G.Generator(noisy_db, selection=selection, warp=warp, smooth_hz=smooth, k=3, cap=7, max_level=max_level)
    seq, durs = synth.grid_sentences(1, seed=101)[0]
    _check_reference(gen, _timing(seq, durs, t0=0.05))


CONTEXT_COSTS = [("viseme", 0.0), ("graded", 0.0), ("graded", 1.5), ("viseme", 1.5)]


@pytest.mark.parametrize("selection", ["original", "dp", "kbest"])
@pytest.mark.parametrize("max_level", [3, 2, 1])
@pytest.mark.parametrize("cost, w2", CONTEXT_COSTS)
def test_cpp_equals_reference_with_the_context_cost(noisy_db, selection, max_level, cost, w2):
    seq, durs = synth.grid_sentences(1, seed=101)[0]
    timing = _timing(seq, durs, t0=0.05)
    kw = dict(selection=selection, k=3, cap=7, max_level=max_level, context_cost=cost)
    base = G.Generator(noisy_db, **kw, w_context=0.0, w_context2=0.0)
    gen = G.Generator(noisy_db, **kw, w_context=2.0, w_context2=w2)
    m = _check_reference(gen, timing)
    m0 = base.generate(timing)
    split = m0.raw["piece_len"] < 3
    if max_level < 3:  # the context cost changes the candidates of the split pieces
        assert split.all() and not np.array_equal(m.raw["chosen"], m0.raw["chosen"])
    # triphone pieces have no context term: kbest's candidates stay
    off0, off1 = m0.raw["chosen_offsets"], m.raw["chosen_offsets"]
    for p in np.flatnonzero(~split) if selection == "kbest" else []:
        np.testing.assert_array_equal(m.raw["chosen"][off1[p] : off1[p + 1]], m0.raw["chosen"][off0[p] : off0[p + 1]])


def test_context_cost_prefers_the_entry_with_matching_neighbour_visemes():
    # AA after K and before K, its duration the target's (vector cost 0), against AA between
    # B and T, 20 ms longer (vector cost 1); the target's AA is between P (bilabial) and
    # D (alveolar): two mismatches (cost 2 w) against none, in the monophone piece of AA's own
    # unit P-AA+D (both its neighbours inside the unit).
    db = synth.make_db(
        [_sent("SIL K AA K SIL", [0.2, 0.08, 0.15, 0.08, 0.2]), _sent("SIL B AA T SIL", [0.2, 0.08, 0.17, 0.08, 0.2])]
    )
    ix = R.Index(db)

    def sentence_of_piece(timing, unit, first, **kw):
        """The source sentence chosen for the monophone pieces at `first` in `unit`."""
        opts = {"w_context": 0.0, "w_context2": 0.0, "context_cost": "viseme", **kw}
        m = _check_reference(G.Generator(db, max_level=1, k=1, **opts), timing)
        r = m.raw
        ps = np.flatnonzero((r["piece_unit"] == unit) & (r["piece_first"] == first))
        (s,) = {int(ix.phone_sentence[db.seg_first[r["chosen"][r["chosen_offsets"][p]]]]) for p in ps}
        return s

    timing = _timing("SIL P AA D SIL".split(), [0.2, 0.08, 0.15, 0.08, 0.2])
    assert sentence_of_piece(timing, 1, 2) == 0
    assert sentence_of_piece(timing, 1, 2, w_context=0.4) == 0  # 0.8 < 1
    assert sentence_of_piece(timing, 1, 2, w_context=1.0) == 1  # 2 > 1
    # The edges are SIL: the utterance's first SIL (nothing before it, B after it) matches the
    # sentence-initial SIL before B (both sides), not the one before K (all vector costs 0).
    timing = _timing("SIL B".split(), [0.2, 0.08])
    assert sentence_of_piece(timing, 0, 0) == 0  # the tie goes to the lower entry
    assert sentence_of_piece(timing, 0, 0, w_context=1.0) == 1


def _sentence_of_piece(db, timing, unit, first, **kw):
    """The source sentence of the monophone pieces at `first` in `unit` (k=1, C++ = numpy)."""
    opts = {"w_context": 0.0, "w_context2": 0.0, **kw}
    m = _check_reference(G.Generator(db, max_level=1, k=1, **opts), timing)
    r, ix = m.raw, R.Index(db)
    ps = np.flatnonzero((r["piece_unit"] == unit) & (r["piece_first"] == first))
    (s,) = {int(ix.phone_sentence[db.seg_first[r["chosen"][r["chosen_offsets"][p]]]]) for p in ps}
    return s


def test_graded_context_cost_prefers_the_nearer_neighbour():
    # AA after K (velar) at the target's duration (vector cost 0) against AA after F
    # (labiodental), 20 ms longer (vector cost 1); the target's AA follows P (bilabial). Both
    # are another viseme class than P: the viseme cost ties them and the duration decides; the
    # graded one charges F less than K, and with a weight that spans the difference F wins.
    # (The third sentence has P, so that P is its own query phone, not a stand-in.)
    db = synth.make_db(
        [
            _sent("SIL K AA SIL", [0.2, 0.08, 0.15, 0.2]),
            _sent("SIL F AA SIL", [0.2, 0.08, 0.17, 0.2]),
            _sent("SIL P IY SIL", [0.2, 0.08, 0.15, 0.2]),
        ]
    )
    T = G.CONTEXT_DISTANCE
    p, f, k = (phones.PHONE_ID[x] for x in ("P", "F", "K"))
    assert 0 < T[p, f] < T[p, k] <= 1 and T[p, p] == 0
    w = 2.0 / float(T[p, k] - T[p, f])  # the gap costs 2 > 1
    timing = _timing("SIL P AA SIL".split(), [0.2, 0.08, 0.15, 0.2])
    assert _sentence_of_piece(db, timing, 1, 2, w_context=w, context_cost="viseme") == 0
    assert _sentence_of_piece(db, timing, 1, 2, w_context=w, context_cost="graded") == 1
    assert _sentence_of_piece(db, timing, 1, 2, w_context=0.5 / float(T[p, k] - T[p, f]), context_cost="graded") == 0


def test_distance_2_neighbours_count_with_w_context2():
    # Two sources of AA differ only two phones before it (M against IY, each followed by P);
    # AA of sentence 0 (the target's M) is 20 ms longer (vector cost 1).
    db = synth.make_db(
        [_sent("SIL M P AA SIL", [0.2, 0.08, 0.08, 0.17, 0.2]), _sent("SIL IY P AA SIL", [0.2, 0.08, 0.08, 0.15, 0.2])]
    )
    timing = _timing("SIL M P AA SIL".split(), [0.2, 0.08, 0.08, 0.15, 0.2])
    for cost in ("viseme", "graded"):
        # AA is phone 3, its monophone pieces in unit 2 (P-AA+SIL): at distance 1 P and SIL
        # match both sources; at distance 2 on the left M matches sentence 0 only.
        assert _sentence_of_piece(db, timing, 2, 3, w_context=4.0, context_cost=cost) == 1
        assert _sentence_of_piece(db, timing, 2, 3, w_context=4.0, w_context2=4.0, context_cost=cost) == 0


def test_context_cost_zero_is_bit_identical_to_no_context_cost(noisy_db):
    assert G.Generator(noisy_db).options.w_context == G.GeneratorOptions().w_context > 0
    seq, durs = synth.grid_sentences(1, seed=103)[0]
    ids, b = G.parse_timing(_timing(seq, durs))
    for cost in ("viseme", "graded"):
        gen = G.Generator(noisy_db, max_level=1, w_context=0.0, w_context2=0.0, context_cost=cost)
        plain = gen.index.generate(ids, b, gen.substitute, gen.options)  # no table at all
        off = gen.index.generate(
            ids, b, gen.substitute, gen.options, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE
        )
        for key in plain:
            np.testing.assert_array_equal(plain[key], off[key], err_msg=key)
    assert G.VISEME_TABLE[phones.PHONE_ID["P"]] == G.VISEME_TABLE[phones.PHONE_ID["M"]]
    assert G.VISEME_TABLE[phones.PHONE_ID["P"]] != G.VISEME_TABLE[phones.PHONE_ID["F"]]


@pytest.fixture(scope="module")
def tied_db():
    """Durations on a 10 ms grid: many candidates of a piece tie in target cost (and in context
    cost), so that the ranking's tie rule (the lower entry) decides."""
    sents = [(s, [round(d, 2) for d in ds]) for s, ds in synth.grid_sentences(150, seed=12)]
    return synth.make_db(sents, k=4, noise=0.02)


FREE_TEXT = "SIL HH EH L OW SIL W AH T S DH AH W EH DH ER L AY K IH N B AA S T AH N SIL".split()


@pytest.mark.parametrize("max_level", [2, 1])
@pytest.mark.parametrize("cap", [1, 6, 40])
@pytest.mark.parametrize("cost, w1, w2", [("graded", 8.0, 2.0), ("viseme", 2.0, 0.0), ("graded", 0.0, 1.0)])
@pytest.mark.parametrize("exact_tol", [0.0, 0.006])
def test_every_candidate_of_a_free_text_query_equals_the_reference(tied_db, max_level, cap, cost, w1, w2, exact_tol):
    """The index's bounded search of a group (its entries bucketed by source neighbours and
    sorted by duration, cpp/segment_index.h) keeps exactly the cap candidates a full ranking
    would, in its order: every candidate of every piece (kbest with k = cap at stage 2)."""
    rng = np.random.default_rng(cap)
    durs = [0.25 if p == "SIL" else round(float(rng.uniform(0.04, 0.16)), 2) for p in FREE_TEXT]
    ids, b = G.parse_timing(_timing(FREE_TEXT, durs))
    kw = dict(max_level=max_level, cap=cap, k=cap, context_cost=cost, w_context=w1, w_context2=w2)
    gen = G.Generator(tied_db, exact_tol=exact_tol, **kw)
    o, tables = gen.options, dict(viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE)
    got = gen.index.generate(ids, b, gen.substitute, o, last_stage=2, **tables)
    want = R.generate(R.Index(tied_db), ids, b, gen.substitute, o, last_stage=2, **tables)
    for key in got:
        np.testing.assert_array_equal(got[key], want[key], err_msg=key)
    assert np.diff(got["chosen_offsets"]).max() == cap  # the pools are larger than the cap


@pytest.mark.parametrize("selection", ["original", "dp", "kbest"])
@pytest.mark.parametrize("max_level", [3, 2, 1])
def test_stages_stop_after_query_and_selection(noisy_db, selection, max_level):
    gen = G.Generator(noisy_db, selection=selection, cap=9, max_level=max_level)
    seq, durs = synth.grid_sentences(1, seed=106)[0]
    ids, b = G.parse_timing(_timing(seq, durs))
    full = gen.generate_arrays(ids, b).raw
    o, tables = gen.options, dict(viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE)
    ix = R.Index(noisy_db)
    for stage in (1, 2):
        got = gen.index.generate(ids, b, gen.substitute, o, last_stage=stage, **tables)
        want = R.generate(ix, ids, b, gen.substitute, o, last_stage=stage, **tables)
        fast = V.generate(ix, ids, b, gen.substitute, o, last_stage=stage, **tables)
        assert "pcs" not in got and set(got) == set(want) == set(fast)
        for key in got:
            np.testing.assert_array_equal(fast[key], want[key], err_msg=key)
        for key in got:
            np.testing.assert_array_equal(got[key], want[key], err_msg=key)
            if stage == 2 or not key.startswith("chosen"):
                np.testing.assert_array_equal(got[key], full[key], err_msg=key)
    assert len(gen.index.generate(ids, b, gen.substitute, o, last_stage=1, **tables)["chosen"]) == 0
    with pytest.raises(ValueError, match="last_stage"):
        gen.index.generate(ids, b, gen.substitute, o, last_stage=4, **tables)


@pytest.mark.parametrize("n", [1, 2, 3])
@pytest.mark.parametrize("selection", ["original", "dp", "kbest"])
@pytest.mark.parametrize("max_level", [3, 2, 1])
def test_short_sequences(noisy_db, n, selection, max_level):
    seq = ["SIL", "B", "IH"][:n]
    m = _check_reference(
        G.Generator(noisy_db, selection=selection, max_level=max_level), _timing(seq, [0.2, 0.07, 0.1][:n])
    )
    want = {1: ["monophone"], 2: ["diphone"], 3: ["triphone"]}[min(n, max_level)]
    assert {c.level.split("-")[0] for c in m.coverage} == set(want)
    assert m.pcs300.shape == (G._core.output_frames(m.bounds, 300.0), noisy_db.n_pcs)


def test_selections_differ_and_are_deterministic(noisy_db):
    seq, durs = synth.grid_sentences(1, seed=102)[0]
    timing = _timing(seq, durs)
    outs = {s: G.Generator(noisy_db, selection=s).generate(timing).pcs300 for s in G._core.Selection.__members__}
    assert set(outs) == {"original", "dp", "kbest"}
    assert not np.array_equal(outs["dp"], outs["kbest"])
    default = G.GeneratorOptions().selection.name
    np.testing.assert_array_equal(outs[default], G.Generator(noisy_db).generate(timing).pcs300)


def test_kbest_uses_k_entries(noisy_db):
    seq, durs = synth.grid_sentences(1, seed=103)[0]
    m = G.Generator(noisy_db, selection="kbest", k=4).generate(_timing(seq, durs))
    counts = np.diff(m.raw["chosen_offsets"])
    np.testing.assert_array_equal(counts, np.minimum(4, m.raw["piece_candidates"]))


def test_smoothing_lowers_jerk(noisy_db):
    seq, durs = synth.grid_sentences(1, seed=104)[0]
    timing = _timing(seq, durs)
    raw = G.Generator(noisy_db, warp="c0").generate(timing).pcs300
    smooth = G.Generator(noisy_db, warp="c0", smooth_hz=8.0).generate(timing).pcs300
    assert np.abs(np.diff(smooth, 3, 0)).mean() < 0.5 * np.abs(np.diff(raw, 3, 0)).mean()


# -- synthesis of held-out sentences ------------------------------------------------------------------


@pytest.mark.parametrize("selection", ["original", "dp", "kbest"])
def test_held_out_sentence_correlates_with_its_recording(selection):
    db = synth.make_db(synth.grid_sentences(150, seed=21), k=4)
    rs = []
    for s in range(5):
        gen = G.Generator(db, selection=selection, exclude=[s])
        m = gen.generate(synth.db_timing(db, s))
        rec = db.pcs[db.offsets[s] : db.offsets[s + 1], 0]
        n = min(len(rec), len(m.pcs300))
        rs.append(np.corrcoef(m.pcs300[:n, 0], rec[:n])[0, 1])
        assert m.level_share("triphone") > 0.5
    assert min(rs) > 0.9, rs


def test_excluding_a_sentence_removes_its_exact_match():
    db = synth.make_db([QUERY, _sent("SIL P L EY S SIL", [0.45, 0.12, 0.12, 0.15, 0.12, 0.45])])
    timing = _timing(*QUERY)
    assert _levels(G.Generator(db, exact_tol=0.010).generate(timing))[2] == "triphone-exact"
    held = G.Generator(db, exclude=[0], exact_tol=0.010).generate(timing)
    assert _levels(held)[2] == "triphone"
    s1 = set(range(int(db.phone_offsets[1]), int(db.phone_offsets[2])))
    assert all(int(db.seg_first[e]) in s1 for c in held.coverage for e in c.entries)


# -- output sizes ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "end,fps,n", [(1.0, 25, 25), (1.02, 25, 26), (0.999, 25, 25), (2.5, 30, 75), (2.51, 29.97, 76), (0.01, 25, 1)]
)
def test_output_length_at_fps_matches_the_rule(noisy_db, end, fps, n):
    timing = [("SIL", 0.0, end * 0.4), ("B", end * 0.4, end * 0.7), ("SIL", end * 0.7, end)]
    m = G.Generator(noisy_db).generate(timing)
    assert m.n_frames(fps) == n
    assert n / fps >= end - 1e-6 and (n - 1) / fps < end
    assert m.at_fps(fps).shape == (n, noisy_db.n_pcs)
    assert m.points(fps).shape == (n, noisy_db.n_points, 3)
    F = len(m.pcs300)
    assert F == int(np.floor(end * 300 + 1e-9)) + 1 and m.rate == 300 and m.duration == pytest.approx(end)


def test_at_fps_samples_the_300hz_output_and_holds_before_t0(noisy_db):
    seq, durs = synth.grid_sentences(1, seed=105)[0]
    m = G.Generator(noisy_db).generate(_timing(seq, durs, t0=0.5))
    assert m.t0 == 0.5
    y = m.at_fps(300)
    np.testing.assert_allclose(y[150 : 150 + len(m.pcs300) - 1], m.pcs300[:-1], atol=1e-4)
    np.testing.assert_allclose(y[:150], np.repeat(m.pcs300[:1], 150, 0), atol=1e-5)
    np.testing.assert_allclose(m.points(25), noisy_db.points(m.at_fps(25)), rtol=1e-6)


# -- bad input ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "timing,match",
    [
        ([], "empty"),
        ([("SIL", 0, 0.2), ("B", 0.2, 0.2)], r"phone 1 \(B\).*not after its start"),
        ([("SIL", 0, 0.2), ("B", 0.3, 0.4)], r"phone 1 \(B\) starts at 0.3000 s but phone 0 ends"),
        ([("SIL", 0, 0.2), ("B", 0.1, 0.4)], "contiguous"),
        ([("SIL", 0, 0.2), ("B", 0.2, float("nan"))], r"phone 1 \(B\).*finite"),
        ([("SIL", 0, 0.2), ("QQ", 0.2, 0.3)], r"phone 1: unknown phone 'QQ'"),
        ([("SIL", 0, 0.2), ("B", 0.2)], r"phone 1: expected \(phone, start_s, end_s\)"),
        ([("SIL", -0.1, 0.2)], "before time 0"),
        ([(3, 0, 0.2)], "phone 0: expected a phone name"),
    ],
)
def test_bad_timing_raises_input_error(noisy_db, timing, match):
    with pytest.raises(InputError, match=match):
        G.Generator(noisy_db).generate(timing)


def test_bad_options_raise_input_error(noisy_db):
    for kw, match in [
        ({"selection": "best"}, "GeneratorOptions.selection must be one of original, dp, kbest"),
        ({"warp": "c2"}, "GeneratorOptions.warp must be one of c0, c1"),
        ({"smooth_hz": -1}, "GeneratorOptions.smooth_hz must be"),
        ({"smooth_hz": 200}, r"smooth_hz must be 0 \(off\) or a cutoff in Hz below 150"),
        ({"k": 0}, "GeneratorOptions.k must be >= 1, got 0"),
        ({"tau": 0}, "tau must be"),
        ({"max_level": 0}, "max_level must be"),
        ({"max_level": 4}, "max_level must be"),
        ({"max_level": "2"}, "max_level must be an integer"),
        ({"max_level": True}, "max_level must be"),
        ({"w_context": -1}, "w_context must be"),
        ({"w_context": float("inf")}, "w_context must be"),
        ({"w_context": "x"}, "w_context must be"),
        ({"dp_lag": -1}, "dp_lag must be"),
        ({"smooth": 12.0}, "GeneratorOptions has no option 'smooth'"),
    ]:
        with pytest.raises(InputError, match=match) as err:
            G.Generator(noisy_db, **kw)
        assert "\n" not in str(err.value)
    with pytest.raises(InputError, match="options must be a GeneratorOptions, got dict"):
        G.Generator(noisy_db, {"k": 3})
    # The options object and keyword changes are the same thing; the object is copied.
    o = G.GeneratorOptions(selection="dp", k=3)
    gen = G.Generator(noisy_db, o, cap=7)
    assert gen.options == o.replace(cap=7) and gen.options is not o
    assert G.Generator(noisy_db, selection="dp", k=3, cap=7).options == gen.options


def test_cpp_validates_again(noisy_db):
    gen = G.Generator(noisy_db)
    ix, sub = gen.index, gen.substitute
    ids = np.array([0, 7, 0], np.uint8)
    opts = G.GeneratorOptions(selection="dp", k=5, exact_tol=0.01, w_context=0.0, w_context2=0.0, context_cost="viseme")
    good = np.array([0, 0.2, 0.3, 0.5])
    with pytest.raises(ValueError, match="phone 1 does not end after it starts"):
        ix.generate(ids, np.array([0, 0.2, 0.2, 0.5]), sub, opts)
    with pytest.raises(ValueError, match="boundary 2 is not finite"):
        ix.generate(ids, np.array([0, 0.2, np.nan, 0.5]), sub, opts)
    with pytest.raises(ValueError, match="phone 1 has an unknown id 77"):
        ix.generate(np.array([0, 77, 0], np.uint8), good, sub, opts)
    no_sub = sub.copy()
    no_sub[7] = 255
    with pytest.raises(ValueError, match=r"phone 1 \(B\) has no entry in the database"):
        ix.generate(ids, good, no_sub, opts)
    with pytest.raises(ValueError, match="substitute must have 40 values, got 39"):
        ix.generate(ids, good, sub[:39], opts)
    with pytest.raises(ValueError, match="empty"):
        ix.generate(np.zeros(0, np.uint8), np.array([0.0]), sub, opts)
    with pytest.raises(ValueError, match="GeneratorOptions.selection must be original, dp or kbest, got 5"):
        ix.generate(ids, good, sub, opts.replace(selection=G._core.Selection(5)))
    with pytest.raises(ValueError, match="GeneratorOptions.warp must be c0 or c1, got 2"):
        ix.generate(ids, good, sub, opts.replace(warp=G._core.Warp(2)))
    with pytest.raises(ValueError, match="bounds must have 4"):
        ix.generate(ids, np.array([0, 0.2, 0.5]), sub, opts)
    with pytest.raises(TypeError):
        ix.generate(ids, good, sub, 1, 1)  # no positional option list
    for bad in (0, 4):
        with pytest.raises(ValueError, match="GeneratorOptions.max_level must be 1"):
            ix.generate(ids, good, sub, opts.replace(max_level=bad))
        with pytest.raises(ValueError, match="GeneratorOptions.max_level must be 1"):
            G._core.GeneratorStream(ix, sub, opts.replace(max_level=bad))
    with pytest.raises(ValueError, match="GeneratorOptions.smooth_hz must be .* below 150"):
        ix.generate(ids, good, sub, opts.replace(smooth_hz=150.0))
    with pytest.raises(ValueError, match="GeneratorOptions.w_context must be"):
        ix.generate(ids, good, sub, opts.replace(w_context=-1.0), viseme=G.VISEME_TABLE)
    with pytest.raises(ValueError, match="needs a viseme table"):
        ix.generate(ids, good, sub, opts.replace(w_context=1.0))
    with pytest.raises(ValueError, match="needs a viseme table"):
        G._core.GeneratorStream(ix, sub, opts.replace(w_context=1.0))
    with pytest.raises(ValueError, match="viseme table must have 40 values, got 3"):
        ix.generate(ids, good, sub, opts, viseme=G.VISEME_TABLE[:3])
    graded = opts.replace(w_context=1.0, context_cost="graded")
    with pytest.raises(ValueError, match="graded .* needs a distance table"):
        ix.generate(ids, good, sub, graded, viseme=G.VISEME_TABLE)
    with pytest.raises(ValueError, match="graded .* needs a distance table"):
        G._core.GeneratorStream(ix, sub, opts.replace(w_context=0.0, w_context2=1.0, context_cost="graded"))
    with pytest.raises(ValueError, match=r"distance must be a \(40, 40\) table"):
        ix.generate(ids, good, sub, graded, distance=G.CONTEXT_DISTANCE[:3])
    with pytest.raises(ValueError, match=r"distance must be a \(40, 40\) table"):
        G._core.GeneratorStream(ix, sub, graded, distance=G.CONTEXT_DISTANCE.ravel())
    for value in (np.nan, -0.1, 1.5):
        bad_dist = G.CONTEXT_DISTANCE.copy()
        bad_dist[3, 5] = value
        with pytest.raises(ValueError, match="distance table value 125 is not within 0..1"):
            ix.generate(ids, good, sub, graded, distance=bad_dist)
    with pytest.raises(ValueError, match="GeneratorOptions.w_context2 must be"):
        ix.generate(ids, good, sub, opts.replace(w_context2=-1.0), viseme=G.VISEME_TABLE)
    with pytest.raises(ValueError, match="GeneratorOptions.context_cost must be one of viseme, graded"):
        opts.replace(context_cost="binary")
    with pytest.raises(ValueError, match="stream: substitute must have 40 values"):
        G._core.GeneratorStream(ix, sub[:3], opts)
    with pytest.raises(ValueError, match="GeneratorOptions.dp_lag must be >= 0"):
        G._core.GeneratorStream(ix, sub, opts.replace(dp_lag=-1))
    with pytest.raises(ValueError, match="the stream has no smoothing"):
        G._core.GeneratorStream(ix, sub, opts.replace(smooth_hz=12.0))
    bad_vis = G.VISEME_TABLE.copy()
    bad_vis[3] = 200
    with pytest.raises(ValueError, match="viseme class out of range"):
        ix.generate(ids, good, sub, opts.replace(w_context=1.0), viseme=bad_vis)
    # The numpy twin refuses what the C++ one does.
    with pytest.raises(ValueError, match="GeneratorOptions.k must be >= 1"):
        R.generate(R.Index(noisy_db), ids, good, sub, opts.replace(k=0))
    with pytest.raises(ValueError, match="needs a viseme table"):
        R.generate(R.Index(noisy_db), ids, good, sub, opts.replace(w_context=1.0))
    with pytest.raises(ValueError, match="graded .* needs a distance table"):
        R.generate(R.Index(noisy_db), ids, good, sub, graded, viseme=G.VISEME_TABLE)


# -- joins of spliced monophones (join_mode, join_s) ------------------------------------------------


def _mono_joins(m):
    r = m.raw
    f, n, u = r["piece_first"], r["piece_len"], r["piece_unit"]
    return [
        int(f[p]) + 1 for p in range(len(f) - 1) if n[p] == n[p + 1] == 1 and u[p] == u[p + 1] and f[p + 1] == f[p] + 1
    ]


def _join_jumps(m):
    """Per monophone join: the largest |frame-to-frame change| (over the PCs) of the two frames
    straddling the boundary."""
    y = m.pcs300.astype(np.float64)
    lo = np.ceil((m.bounds - m.t0) * m.rate - 1e-9).astype(int)
    return [np.abs(y[lo[i]] - y[lo[i] - 1]).max() for i in _mono_joins(m)]


@pytest.mark.parametrize("mode", [1, 2])
@pytest.mark.parametrize("selection", ["kbest", "dp", "original"])
@pytest.mark.parametrize("warp", ["c0", "c1"])
def test_cpp_equals_reference_with_joins(noisy_db, mode, selection, warp):
    seq, durs = synth.grid_sentences(1, seed=101)[0]
    timing = _timing(seq, durs, t0=0.05)
    gen = G.Generator(noisy_db, selection=selection, warp=warp, k=3, cap=7, max_level=1, join_mode=mode, join_s=0.03)
    m = _check_reference(gen, timing)
    assert _mono_joins(m)
    off = G.Generator(noisy_db, selection=selection, warp=warp, k=3, cap=7, max_level=1, join_mode=0).generate(timing)
    assert not np.array_equal(m.pcs300, off.pcs300)


def test_joins_remove_the_step_where_monophones_meet():
    # Two sentences whose P and AA motion differ a lot: "P AA" queried as monophones (no
    # diphone P AA) is P's end from one recording beside AA's start from another, a step.
    db = synth.make_db([_sent("SIL P IY SIL"), _sent("SIL UW AA SIL")], k=4, noise=0.0)
    timing = _timing(*_sent("SIL P AA SIL", [0.2, 0.1, 0.15, 0.2]))
    steps = {}
    for mode in (0, 1, 2):
        m = G.Generator(db, max_level=1, join_mode=mode, join_s=0.04).generate(timing)
        steps[mode] = max(_join_jumps(m))
        y = m.pcs300.astype(np.float64)
        steps[(mode, "else")] = np.abs(np.diff(y, axis=0)).max()
    assert steps[0] > 5 * max(steps[1], steps[2])  # the join was the largest jump; now it is not
    assert steps[0] >= steps[(0, "else")] and steps[(1, "else")] < steps[(0, "else")]


def test_joins_leave_triphone_served_frames_bit_for_bit(noisy_db):
    seq, durs = synth.grid_sentences(1, seed=101)[0]
    timing = _timing(seq, durs, t0=0.05)
    base = G.Generator(noisy_db, k=3, cap=7, join_mode=0).generate(timing)
    assert not _mono_joins(base)  # GRID-like text on a GRID-like database: triphones
    for mode in (1, 2):
        m = G.Generator(noisy_db, k=3, cap=7, join_mode=mode).generate(timing)
        np.testing.assert_array_equal(m.pcs300, base.pcs300)
    # with monophones, only the frames within join_s of a join change
    kw = dict(k=3, cap=7, max_level=1)
    m0 = G.Generator(noisy_db, **kw, join_mode=0).generate(timing)
    m2 = G.Generator(noisy_db, **kw, join_mode=2, join_s=0.02).generate(timing)
    t = m0.t0 + np.arange(len(m0.pcs300)) / m0.rate
    near = np.zeros(len(t), bool)
    for i in _mono_joins(m0):
        near |= np.abs(t - m0.bounds[i]) < 0.02
    changed = (m2.pcs300 != m0.pcs300).any(axis=1)
    assert changed.any() and not (changed & ~near).any()


def test_join_options_are_checked():
    with pytest.raises(InputError, match="join_mode"):
        G.options_from(join_mode=3)
    with pytest.raises(InputError, match="join_s"):
        G.options_from(join_s=0.5)
