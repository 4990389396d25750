"""The coverage-matched evaluation (evaluate.covmatch, `evaluate --coverage-matched`): the
generator's per-phone restriction (C++ against the numpy reference), the draws against the
text's distribution, the run on a synthetic database, and bad input."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import synth
from conftest import one_line

from thinkhead_native import phones
from thinkhead_native.coverage import LEVELS, MATCHES, phone_reports
from thinkhead_native.evaluate import covmatch as C
from thinkhead_native.evaluate.__main__ import main as evaluate_main
from thinkhead_native.motion import generator as G
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.reference import generator as R

SMALL = {"hidden": 8, "epochs": 1}


@pytest.fixture(scope="module")
def db():
    return synth.make_db(synth.grid_sentences(40, seed=4), k=6, noise=0.02)


def _sentence(seed=101):
    seq, durs = synth.grid_sentences(1, seed=seed)[0]
    ids, bounds = G.parse_timing(synth.timing_of(seq, durs, 0.05))
    return ids, bounds


def _run(gen, ids, bounds, restriction, query_ids=None):
    """The C++ generator under `restriction`, checked against the numpy reference."""
    m = gen.generate_arrays(ids, bounds, restriction=restriction, query_ids=query_ids)
    q = ids if query_ids is None else query_ids
    ref = R.generate(
        R.Index(gen.db),
        q,
        bounds,
        gen.substitute,
        gen.options,
        viseme=G.VISEME_TABLE,
        distance=G.CONTEXT_DISTANCE,
        restriction=restriction,
    )
    for key, val in m.raw.items():
        if key != "unit_pcs":
            np.testing.assert_array_equal(val, ref[key], err_msg=key)
    np.testing.assert_allclose(m.raw.get("unit_pcs", m.pcs300), ref["pcs"], rtol=1e-5, atol=1e-5)
    return m


def _pieces_over(m, i):
    r = m.raw
    return [(int(f), int(n)) for f, n in zip(r["piece_first"], r["piece_len"]) if f <= i < f + n]


@pytest.mark.parametrize("selection", ["kbest", "dp", "original"])
def test_a_phone_drawn_monophone_gets_no_triphone_nor_diphone(db, selection):
    gen = G.Generator(db, selection=selection, k=3, cap=7, model=None)
    ids, bounds = _sentence()
    free = _run(gen, ids, bounds, None)
    i = 5
    assert free.coverage[i].served_by.startswith("triphone")  # without the restriction
    flags = np.zeros(len(ids), np.uint8)
    flags[i] = C.NO_TRIPHONE | C.CUT_AFTER
    flags[i - 1] = C.CUT_AFTER
    m = _run(gen, ids, bounds, flags)
    assert m.coverage[i].served_by.startswith("monophone")
    assert all(n == 1 for _, n in _pieces_over(m, i))  # in every unit, not only its own
    # no triphone alone: the unit splits into its diphones, which span both boundaries
    flags[:] = 0
    flags[i] = C.NO_TRIPHONE
    m = _run(gen, ids, bounds, flags)
    assert m.coverage[i].served_by.startswith("diphone")
    assert (m.raw["piece_len"][m.raw["piece_unit"] == i - 1] == 2).all()
    # and the neighbours' own triphones stay
    assert m.coverage[i - 1].served_by.startswith("triphone") and m.coverage[i + 1].served_by.startswith("triphone")


def test_an_unmatched_side_keeps_only_candidates_of_another_context(db):
    gen = G.Generator(db, k=5, cap=40, model=None)
    ids, bounds = _sentence()
    n = len(ids)
    every = np.full(n, C.NO_TRIPHONE | C.CUT_AFTER, np.uint8)
    base = phone_reports(_run(gen, ids, bounds, every), db)
    m = _run(gen, ids, bounds, every | C.UNMATCHED_LEFT | C.UNMATCHED_RIGHT)
    reps = phone_reports(m, db)
    # The context cost finds matching neighbours without the flags; with them, a side matches
    # only where no candidate of another context exists (then all stay).
    assert np.mean([r.left + r.right for r in base]) > np.mean([r.left + r.right for r in reps]) + 0.5
    ix = R.Index(db)
    r = m.raw
    for p in range(len(r["piece_first"])):
        f = int(r["piece_first"][p])
        ents = r["chosen"][r["chosen_offsets"][p] : r["chosen_offsets"][p + 1]]
        lc = G.VISEME_TABLE[ids[f - 1]] if f > 0 else G.VISEME_TABLE[0]
        rc = G.VISEME_TABLE[ids[f + 1]] if f + 1 < n else G.VISEME_TABLE[0]
        pool = ix.lookup(1, ids[f : f + 1])
        most = ix.context_mismatches(pool, G.VISEME_TABLE, lc, rc).max()
        assert (ix.context_mismatches(ents, G.VISEME_TABLE, lc, rc) == most).all(), p


def test_a_stand_in_is_looked_up_but_the_phone_is_reported(db):
    gen = G.Generator(db, model=None)
    ids, bounds = _sentence()
    i = int(np.flatnonzero(ids == phones.PHONE_ID["B"])[0]) if (ids == phones.PHONE_ID["B"]).any() else 2
    cands = C.stand_ins(gen.present)[int(ids[i])]
    assert cands and all(G.VISEME_TABLE[q] == G.VISEME_TABLE[ids[i]] and q != ids[i] for q in cands)
    q = ids.copy()
    q[i] = cands[0]
    m = _run(gen, ids, bounds, np.zeros(len(ids), np.uint8), q)
    assert m.coverage[i].level == "viseme" and m.coverage[i].substitute == phones.PHONES[cands[0]]
    assert m.phones[i] == phones.PHONES[ids[i]]


def test_bad_restrictions_are_refused(db):
    gen = G.Generator(db, model=None)
    ids, bounds = _sentence()
    with pytest.raises(ValueError, match="restriction"):
        gen.generate_arrays(ids, bounds, restriction=np.zeros(len(ids) - 1, np.uint8))
    with pytest.raises(ValueError, match="0..15"):
        gen.generate_arrays(ids, bounds, restriction=np.full(len(ids), 16, np.uint8))
    with pytest.raises(ValueError, match="restriction"):
        R.generate(
            R.Index(db),
            ids,
            bounds,
            gen.substitute,
            viseme=G.VISEME_TABLE,
            distance=G.CONTEXT_DISTANCE,
            restriction=np.full(len(ids), 16),
        )


# -- the draws ------------------------------------------------------------------------------------


def _ring(rng, n=600):
    """Records with runs, like a text's: levels and contexts in stretches."""
    out = []
    while len(out) < n:
        lv = LEVELS[rng.choice(4, p=[0.1, 0.12, 0.7, 0.08])]
        m = "both" if lv in ("triphone", "diphone") else MATCHES[rng.choice(3, p=[0.3, 0.5, 0.2])]
        for _ in range(int(rng.integers(1, 6))):
            left = m == "both" or (m == "one" and rng.random() < 0.5)
            out.append(
                C.Record(
                    lv,
                    m,
                    lv != "triphone",
                    False,
                    lv in ("monophone", "viseme"),
                    not left,
                    not (m == "both" or (m == "one" and not left)),
                    lv == "viseme",
                )
            )
    return out[:n]


def test_the_drawn_distribution_matches_the_text_within_sampling_error():
    rng = np.random.default_rng(3)
    ring = _ring(rng)
    target = C.distribution((r.level, r.match) for r in ring)
    sentences = [
        np.array([0] + list(rng.integers(1, 40, size=int(rng.integers(15, 30)))) + [0], np.uint8) for _ in range(900)
    ]
    draw_rng = np.random.default_rng(0)
    drawn = []
    for ids in sentences:
        d = C.draw(ids, ring, draw_rng, {})
        assert (d.restriction[ids == 0] & ~np.uint8(C.CUT_AFTER) == 0).all()  # SIL only takes cuts
        drawn += [(r.level, r.match) for r in d.records if r is not None]
        assert sum(r is not None for r in d.records) == int((ids != 0).sum())
    got = C.distribution(drawn)
    bound = C.sampling_bound(target, len(sentences))
    for cell in C.CELLS:
        assert abs(got[cell] - target[cell]) <= bound[cell], cell
    # a skewed ring is not matched by chance: the check can fail
    skew = C.distribution(drawn[: len(drawn) // 50] + [("monophone", "none")] * (len(drawn) // 5))
    assert any(abs(skew[c] - target[c]) > bound[c] for c in C.CELLS)
    # the same seed, the same draws
    a = C.draw(sentences[0], ring, np.random.default_rng(5), {})
    b = C.draw(sentences[0], ring, np.random.default_rng(5), {})
    np.testing.assert_array_equal(a.restriction, b.restriction)


def test_records_of_a_motion_say_what_the_database_lacked(db):
    gen = G.Generator(db, model=None, max_level=1)
    ids, bounds = _sentence()
    recs = C.motion_records(gen.generate_arrays(ids, bounds), db)
    assert len(recs) == int((ids != phones.PHONE_ID["SIL"]).sum())
    assert all(r.no_triphone and r.cut_before and r.cut_after and r.level == "monophone" for r in recs)
    recs = C.motion_records(G.Generator(db, model=None).generate_arrays(ids, bounds), db)
    assert all(not r.cut_before and not r.cut_after for r in recs[1:-1])


def test_run_covmatch_replays_the_coverage_onto_held_out_sentences(db, monkeypatch):
    monkeypatch.setattr(sw, "CHOSEN_TRAINING", {**sw.CHOSEN_TRAINING, **SMALL})
    ids, bounds = _sentence(seed=7)
    text = {
        "records": C.motion_records(G.Generator(db, model=None, max_level=1).generate_arrays(ids, bounds), db),
        "sentences": 1,
        "source": "test",
    }
    folds = [("a", list(db.sentence_ids[:3])), ("b", list(db.sentence_ids[3:5]))]
    res = C.run_covmatch(db, text, G.GeneratorOptions(), seed=1, folds=folds)
    assert [r["id"] for r in res["rows"]] == db.sentence_ids[:5]
    got = C.distribution(res["realised"])
    assert got["triphone", "both"] == 0 and got["diphone", "both"] == 0
    free = C.distribution(res["drawn"])
    assert free["monophone", "both"] + free["monophone", "one"] + free["monophone", "none"] == pytest.approx(1)
    s = C.summarise_covmatch(res)
    assert s["free_unit_pc1"] > s["restricted_unit_pc1"]
    table = C.format_covmatch(text, res, 0.6)
    assert "| monophone |" in table and "with the model (w_model 0.6)" in table


# -- the command ----------------------------------------------------------------------------------


def test_bad_input_is_one_line(tmp_path):
    db_path = tmp_path / "d.thdb"
    synth.make_db(synth.grid_sentences(12, seed=1), k=4).save(db_path)
    base = [sys.executable, "-m", "thinkhead_native.evaluate", "--corpus", str(tmp_path), "--db", str(db_path)]
    r = subprocess.run([*base, "--coverage-matched", str(tmp_path / "missing.txt")], capture_output=True, text=True)
    one_line(r, 1, "missing.txt", "no such file")
    (tmp_path / "empty.txt").write_text("# only a comment\n\n")
    r = subprocess.run([*base, "--coverage-matched", str(tmp_path / "empty.txt")], capture_output=True, text=True)
    one_line(r, 1, "empty.txt", "no text")
    r = subprocess.run(
        [*base, "--coverage-matched", "Hello there.", "--compare-options"], capture_output=True, text=True
    )
    one_line(r, 2, "runs alone")
    r = subprocess.run([*base, "--fold-limit", "2"], capture_output=True, text=True)
    one_line(r, 2, "--coverage-matched")
    r = subprocess.run([*base, "--coverage-matched", "Hello there.", "--voice", "bob"], capture_output=True, text=True)
    one_line(r, 2, "unknown voice")


@pytest.mark.skipif(shutil.which("festival") is None, reason="festival is not installed")
@pytest.mark.festival
def test_the_command_on_a_text(tmp_path, monkeypatch, capsys):
    db = synth.make_db(synth.grid_sentences(30, seed=2), k=4, noise=0.02)
    db.save(tmp_path / "d.thdb")
    monkeypatch.setattr(sw, "CHOSEN_TRAINING", {**sw.CHOSEN_TRAINING, **SMALL})
    out = tmp_path / "c.json"
    argv = [
        "--corpus",
        str(tmp_path),
        "--db",
        str(tmp_path / "d.thdb"),
        "--coverage-matched",
        "Set a timer for fifteen minutes.",
        "--fold-limit",
        "2",
        "--json",
        str(out),
    ]
    assert evaluate_main(argv) == 0
    text = capsys.readouterr().out
    assert "coverage-matched:" in text and "| level |" in text
    doc = json.loads(out.read_text())
    assert len(doc["folds"]) == 2 and doc["sentences"]
    assert abs(sum(doc["drawn"].values()) - 1) < 1e-9 and abs(sum(doc["target"].values()) - 1) < 1e-9
