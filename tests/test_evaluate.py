"""Evaluation: metrics on known signals, the baseline, folds, held-out checks, the command line
(end to end on a few real sentences: JSON keys and pictures), and bad arguments."""

import argparse
import json
import pickle

import numpy as np
import pytest
import synth
from conftest import needs_tracking

from thinkhead_native import InputError, phones
from thinkhead_native import evaluate as E
from thinkhead_native.build.builder import PreparedCorpus, SentenceInput
from thinkhead_native.evaluate.__main__ import main as evaluate_main
from thinkhead_native.motion import generator as G
from thinkhead_native.motion.database import MotionDatabase, default_database_path

REQUIRED_SUMMARY = (
    "pc1_r_mean",
    "pc1_r_median",
    "pc1_r_speech_mean",
    "lip_aperture_r_mean",
    "lip_aperture_r_speech_mean",
    "lip_rmse_mm_mean",
    "triphone_exact_share",
)


# -- metrics on known signals ----------------------------------------------------------------------


def test_pearson_known_values():
    t = np.linspace(0, 1, 50)
    x = np.sin(7 * t)
    assert E.pearson(x, x) == pytest.approx(1.0)
    assert E.pearson(x, -3 * x + 5) == pytest.approx(-1.0)  # scale and offset do not matter
    assert E.pearson(x, 2 * x + 1) == pytest.approx(1.0)
    assert abs(E.pearson(np.sin(2 * np.pi * 3 * t[:-1]), np.cos(2 * np.pi * 3 * t[:-1]))) < 1e-6
    assert np.isnan(E.pearson(x, np.full_like(x, 2.0)))  # a constant has no correlation
    y = x + np.random.default_rng(0).normal(size=50)
    assert E.pearson(x, y) == pytest.approx(np.corrcoef(x, y)[0, 1])


def test_jerk_of_a_cubic_and_of_a_line():
    fps = 25.0
    t = np.arange(40) / fps
    assert E.jerk_rms(2 * t**3, fps) == pytest.approx(12.0)  # d3/dt3 of 2 t^3
    assert E.jerk_rms(5 * t - 1, fps) == pytest.approx(0.0, abs=1e-6)
    two = np.stack([3 * t**3, 4 * t**3], 1)  # norm over channels: 6 * 5 = 30
    assert E.jerk_rms(two, fps) == pytest.approx(30.0)
    assert E.jerk_rms(2 * t**3, 2 * fps) == pytest.approx(12.0 * 8)  # same samples, twice the rate
    assert np.isnan(E.jerk_rms(t[:3], fps))


def test_speech_span_is_first_to_last_non_silence_phone():
    timing = [("SIL", 0.0, 0.5), ("B", 0.5, 0.6), ("SIL", 0.6, 0.7), ("IH", 0.7, 1.03), ("SIL", 1.03, 1.5)]
    # frames k / 10 s inside [0.5, 1.03]: 5..10; an inner silence does not end the speech
    assert E.speech_span(timing, 16, 10.0) == slice(5, 11)
    assert E.speech_span(timing, 8, 10.0) == slice(5, 8)  # clipped to the frames there are
    assert E.speech_span([("SIL", 0, 1.0)], 11, 10.0) == slice(0, 11)  # no speech: everything
    assert E.speech_span([("B", 0.0, 0.2), ("SIL", 0.2, 0.3)], 4, 10.0) == slice(0, 3)


def test_distances_use_the_named_mediapipe_points():
    pts = np.zeros((2, 4, 3), np.float32)
    pts[:, 1, 1] = [3.0, 4.0]  # point 14 (lower inner lip) below 13 by 3 then 4 mm
    pts[:, 3, 0] = 50.0  # 291 (left corner) 50 mm from 61
    d = E.distances(pts, [13, 14, 61, 291])
    np.testing.assert_allclose(d["lip_aperture"], [3, 4])
    np.testing.assert_allclose(d["mouth_width"], [50, 50])
    assert E.distances(pts, [0, 1, 2, 3]) == {}


def _face_db(sentences, **kw):
    """A synthetic database whose 6 points carry the mouth's MediaPipe ids."""
    db = synth.make_db(sentences, **kw)
    db.point_ids = np.array([13, 14, 61, 291, 0, 1], np.int32)
    return db


def _sentence_input(db, s, sid):
    """Database sentence s as a recording (SentenceInput) with id `sid`."""
    pcs = db.pcs_src[db.src_offsets[s] : db.src_offsets[s + 1]]
    return SentenceInput(sid, db.source_rate, db.points(pcs), np.ones(len(pcs), bool), synth.db_timing(db, s))


def test_compare_a_recording_with_itself_and_with_a_distortion():
    db = _face_db(synth.GRIDLIKE)
    rec = E.recording(db, _sentence_input(db, 0, "x"))
    m = E.compare(db, rec.pcs, rec)
    for k in ("pc1_r", "pc1_r_speech", "pc4_r", "lip_aperture_r", "lip_aperture_r_speech", "mouth_width_r"):
        assert m[k] == pytest.approx(1.0), k
    assert m["lip_rmse_mm"] == pytest.approx(0, abs=1e-3) and m["all_rmse_mm"] == pytest.approx(0, abs=1e-3)
    assert m["jerk_ratio"] == pytest.approx(1.0)
    assert "pc5_r" not in m  # the database has 4 PCs
    # Scaled PCs: R unchanged, RMSE grows, the jerk doubles.
    m2 = E.compare(db, 2 * rec.pcs, rec)
    assert m2["pc1_r"] == pytest.approx(1.0) and m2["jerk_ratio"] == pytest.approx(2.0)
    assert m2["all_rmse_mm"] > 0.1
    # A frame the tracker did not see is left out of R: garbage there changes nothing.
    rec.valid[3] = False
    bad = rec.pcs.copy()
    bad[3] += 100
    assert E.compare(db, bad, rec)["pc1_r"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="shape"):
        E.compare(db, rec.pcs[:-1], rec)


# -- the baseline -------------------------------------------------------------------------------


def test_phone_mean_poses_match_a_direct_computation():
    db = synth.make_db(synth.grid_sentences(6, seed=3))
    means = E.phone_mean_poses(db)
    start, end = db.phone_frames()
    p = phones.PHONE_ID["B"]
    rows = []
    for q in np.flatnonzero(db.phone_id == p):
        third = (end[q] - start[q]) // 3
        rows.append(db.pcs[start[q] + third : max(end[q] - third, start[q] + third + 1)])
    np.testing.assert_allclose(means[p], np.concatenate(rows).mean(0), rtol=1e-4, atol=1e-5)
    # A phone the database lacks takes its viseme substitute's pose.
    missing = next(q for q in phones.PHONES if q not in db.phones_present and q != phones.SIL)
    sub = phones.substitute(missing, db.phones_present)
    np.testing.assert_array_equal(means[phones.PHONE_ID[missing]], means[phones.PHONE_ID[sub]])


def test_baseline_interpolates_between_phone_centres():
    means = np.zeros((len(phones.PHONES), 2), np.float32)
    means[phones.PHONE_ID["B"]] = [1.0, -1.0]
    means[phones.PHONE_ID["IH"]] = [3.0, 2.0]
    timing = [("SIL", 0.0, 0.4), ("B", 0.4, 0.6), ("IH", 0.6, 1.0), ("SIL", 1.0, 1.4)]
    t = np.array([0.0, 0.2, 0.35, 0.5, 0.65, 0.8, 1.2, 1.4])
    y = E.baseline_trajectory(means, timing, t)
    np.testing.assert_allclose(y[:, 0], [0, 0, 0.5, 1, 2, 3, 0, 0], atol=1e-6)
    np.testing.assert_allclose(y[:, 1], [0, 0, -0.5, -1, 0.5, 2, 0, 0], atol=1e-6)


# -- folds and held-out evaluation ---------------------------------------------------------------------


def test_folds_are_disjoint_balanced_and_deterministic():
    ids = [f"s{i}" for i in range(23)]
    folds = E.folds_of(ids, 5)
    assert sorted(i for f in folds for i in f) == sorted(ids)
    assert sorted(len(f) for f in folds) == [4, 4, 5, 5, 5]
    assert folds == E.folds_of(ids, 5) and folds != E.folds_of(ids, 5, seed=1)
    assert sorted(len(f) for f in E.folds_of(ids, 23)) == [1] * 23  # leave-one-out
    for k in (1, 24):
        with pytest.raises(InputError, match="between 2 and the number of sentences"):
            E.folds_of(ids, k)


def _held_out_setup(n_train=30, n_test=5):
    sents = synth.grid_sentences(n_train + n_test, seed=11)
    full = _face_db(sents)
    train = _face_db(sents[n_test:])  # same seed: the same mean and basis
    train.sentence_ids = [f"t{i}" for i in range(n_train)]
    held = {f"h{i}": _sentence_input(full, i, f"h{i}") for i in range(n_test)}
    return train, PreparedCorpus(held, {})


def test_held_out_synthesis_beats_chance_and_reports_every_sentence():
    db, prep = _held_out_setup()
    opts = [E.Options(name="dp"), E.Options(selection="kbest", k=3, smooth_hz=8.0)]
    evs = E.evaluate_with_db(db, prep, opts)
    for ev in evs:
        assert [r["id"] for r in ev.rows] == list(prep.sentences)
        s = ev.summary()
        for k in REQUIRED_SUMMARY:
            assert k in s["method"] and k in s["baseline"], k
        # Noise-free phone-driven data: both follow the recording closely.
        assert s["method"]["pc1_r_mean"] > 0.9 and s["baseline"]["pc1_r_mean"] > 0.9
        assert s["method"]["lip_aperture_r_mean"] > 0.8
        assert 0 <= s["method"]["triphone_exact_share"] <= 1
        assert set(ev.curves) == set(prep.sentences)
    assert evs[1].generator["selection"] == "kbest" and evs[1].generator["smooth_hz"] == 8.0
    assert evs[0].generator == G.GeneratorOptions().to_dict()
    assert s["method"]["served_triphone_mean"] > 0.5  # (evs[1]'s)
    # Without triphone entries every phone is served by diphones (or monophones), and it is reported.
    di = E.evaluate_with_db(db, prep, [E.Options(max_level=2)])[0]
    assert di.generator["max_level"] == 2 and evs[0].generator["max_level"] == 3
    sd = di.summary()["method"]
    assert sd["served_triphone_mean"] == 0
    assert sd["served_diphone_mean"] + sd["served_monophone_mean"] == pytest.approx(1)
    assert "served_diphone" in E.format_table(di.summary())
    ctx = E.evaluate_with_db(db, prep, [E.Options(max_level=1, w_context=1.0)])[0]
    assert ctx.generator["w_context"] == 1.0 and evs[0].generator["w_context"] == G.GeneratorOptions().w_context
    # The baseline is the same in every option's rows.
    assert evs[0].rows[0]["baseline"] == evs[1].rows[0]["baseline"]
    # Synthesis misaligned by 0.2 s correlates worse: the comparison is sensitive to timing.
    rec = E.recording(db, prep.sentences["h0"])
    synth_pcs, _ = E.synthesise(G.Generator(db), rec)
    late = np.concatenate([np.repeat(synth_pcs[:1], 5, 0), synth_pcs[:-5]])
    assert E.compare(db, late, rec)["pc1_r_speech"] < E.compare(db, synth_pcs, rec)["pc1_r_speech"] - 0.1


def test_a_database_containing_the_sentences_is_refused():
    db, prep = _held_out_setup()
    db.sentence_ids[3] = "h2"
    with pytest.raises(InputError, match="contains 1 of the sentences"):
        E.evaluate_with_db(db, prep, [E.Options()])


def test_triphone_coverage_exact_and_inexact():
    db = synth.make_db([synth.GRIDLIKE[0], synth.GRIDLIKE[1]])
    seq, durs = synth.GRIDLIKE[0]
    for opts in ({}, {"exact_tol": 0.0, "selection": "kbest"}):  # independent of the options
        gen = G.Generator(db, **opts)
        assert E.triphone_coverage(gen, synth.db_timing(db, 0)) == (1.0, 1.0)
        assert E.triphone_coverage(gen, synth.timing_of(seq, [d * 1.5 for d in durs])) == (0.0, 1.0)
    # 17 phones, 15 triphones; the last two (N-AW+OW, AW-OW+SIL) are not in the database.
    other = synth.timing_of(seq[:-1] + ["OW", "SIL"], durs[:-1] + [0.1, 0.5])
    exact, anyv = E.triphone_coverage(G.Generator(db), other)
    assert exact == pytest.approx(13 / 15) and anyv == pytest.approx(13 / 15)
    # The cascade of a generator agrees when it does use the 10 ms tolerance.
    m = G.Generator(db).generate(synth.db_timing(db, 0))
    assert m.level_share("triphone-exact") == 1.0


def test_options_are_generator_options_with_a_label():
    assert E.Options().generator == G.GeneratorOptions() and E.Options().label == "default"
    o = E.Options(selection="dp", k=10, smooth_hz=8.0)
    assert o.generator == G.GeneratorOptions(selection="dp", k=10, smooth_hz=8.0)
    assert o.label == "selection=dp k=10 smooth_hz=8"  # the fields that differ, in field order
    assert E.Options(selection="kbest", k=5).label == "k=5"  # kbest is the default
    assert E.Options(selection="dp", name="x").label == "x"
    assert E.Options(max_level=1, w_context=2.0).label == "max_level=1 w_context=2"
    base = G.GeneratorOptions(warp="c0")
    assert E.Options(base, k=3).generator == base.replace(k=3)
    with pytest.raises(InputError, match="GeneratorOptions has no option 'smooth'"):
        E.Options(smooth=8.0)
    with pytest.raises(InputError, match="GeneratorOptions.k must be >= 1"):
        E.Options(k=0)
    # The option grid travels to worker processes: it pickles.
    back = pickle.loads(pickle.dumps(E.OPTION_GRID))
    assert [b.generator for b in back] == [g.generator for g in E.OPTION_GRID]
    assert [b.label for b in back] == [g.label for g in E.OPTION_GRID]


def test_command_line_flags_are_the_generator_options():
    ap = argparse.ArgumentParser()
    G.add_option_flags(ap)
    text = ap.format_help()
    for default in G.GeneratorOptions().to_dict().values():
        assert f"(default {default:g})" in text if not isinstance(default, str) else f"(default {default})" in text
    args = ap.parse_args(["--selection", "dp", "--k", "7", "--smooth", "6", "--w-context", "0"])
    assert G.options_from_flags(args) == G.GeneratorOptions(selection="dp", k=7, smooth_hz=6.0, w_context=0.0)
    assert G.options_from_flags(ap.parse_args([])) == G.GeneratorOptions()


def test_json_has_no_nan():
    db, prep = _held_out_setup(n_test=2)
    ev = E.evaluate_with_db(db, prep, [E.Options()])[0]
    ev.rows[0]["method"]["pc1_r"] = float("nan")
    doc = json.loads(json.dumps(ev.to_json(), allow_nan=False))
    assert doc["sentences"][0]["method"]["pc1_r"] is None
    assert doc["summary"]["method"]["sentences"] == 2


# -- the command line ---------------------------------------------------------------------------


def _err_lines(capsys):
    return capsys.readouterr().err.strip().splitlines()


# A wrong command line exits 2, a fault found while working (a missing file, too few sentences) 1.
@pytest.mark.parametrize(
    "args, says, code",
    [
        (["--folds", "2"], "--corpus", 2),
        (["--corpus", "{c}", "--folds", "2", "--db", "x.thdb"], "not allowed with", 2),
        (["--corpus", "{c}", "--folds", "1"], "between 2 and", 1),
        (["--corpus", "{c}", "--folds", "two"], "invalid int", 2),
        (
            ["--corpus", "{c}", "--smooth", "-1"],
            "argument --smooth: GeneratorOptions.smooth_hz must be finite and >= 0",
            2,
        ),
        (["--corpus", "{c}", "--k", "0"], "argument --k: GeneratorOptions.k must be >= 1, got 0", 2),
        (["--corpus", "{c}", "--k", "2.5"], "argument --k: expected an integer, got '2.5'", 2),
        (["--corpus", "{c}", "--selection", "best"], "invalid choice", 2),
        (["--corpus", "{c}", "--max-level", "4"], "GeneratorOptions.max_level must be 1 (monophones), 2 (diphones)", 2),
        (["--corpus", "{c}", "--w-context", "-1"], "GeneratorOptions.w_context must be finite and >= 0", 2),
        (["--corpus", "{c}", "--tau", "x"], "argument --tau: expected a number, got 'x'", 2),
        (["--corpus", "{c}", "--plot-ids", "a"], "--plot-ids needs --plots", 2),
        (["--corpus", "{c}", "--ids", "{c}/none.txt", "--folds", "2"], "no such id list", 1),
        (["--corpus", "{c}/nowhere", "--folds", "2"], "no such corpus directory", 1),
        (["--corpus", "{c}", "--db", "{c}/none.thdb"], "none.thdb", 1),
    ],
)
def test_bad_arguments_are_one_line_with_their_exit_code(tmp_path, capsys, args, says, code):
    (tmp_path / "ids.txt").write_text("a\nb\nc\n")
    args = [a.replace("{c}", str(tmp_path)) for a in args]
    assert evaluate_main(args) == code
    err = _err_lines(capsys)
    assert len(err) == 1 and err[0].startswith("error:") and says in err[0], err


def test_shipped_database_refuses_its_own_sentences(tmp_path, capsys):
    if not default_database_path().exists():
        pytest.skip("the default database is not built")
    db = MotionDatabase.load()
    (tmp_path / "ids.txt").write_text("\n".join(db.sentence_ids[:3]))
    assert evaluate_main(["--corpus", str(tmp_path)]) == 1
    err = _err_lines(capsys)
    assert len(err) == 1 and "contains all 3 sentences" in err[0] and "--folds" in err[0]


def _ids_file(path, ids):
    path.write_text("\n".join(ids) + "\n")
    return str(path)


@needs_tracking
@pytest.mark.corpus
@pytest.mark.slow
def test_two_folds_end_to_end_json_and_pictures(corpus_dir, tmp_path, capsys):
    ids = corpus_dir.joinpath("ids.txt").read_text().split()[:8]
    out = tmp_path / "ev.json"
    plots = tmp_path / "plots"
    rc = evaluate_main(
        [
            "--corpus",
            str(corpus_dir),
            "--ids",
            _ids_file(tmp_path / "ids.txt", ids),
            "--folds",
            "2",
            "--json",
            str(out),
            "--plots",
            str(plots),
            "--jobs",
            "1",
            "--compare-options",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "pc1_r_speech" in text and "baseline" in text and "2-fold" in text and "option comparison" in text
    doc = json.loads(out.read_text())
    for which in ("method", "baseline"):
        for k in REQUIRED_SUMMARY:
            assert isinstance(doc["summary"][which][k], float), (which, k)
    rows = doc["sentences"]
    assert sorted(r["id"] for r in rows) == sorted(ids)
    assert {r["fold"] for r in rows} == {0, 1}
    assert all(-1 <= r["method"]["pc1_r"] <= 1 for r in rows)
    assert doc["folds"] == 2 and doc["options"] == G.GeneratorOptions().to_dict()
    comp = doc["comparison"]
    assert len(comp) == len(E.OPTION_GRID) and comp[0]["label"] == "default"
    assert comp[0]["summary"]["pc1_r_mean"] == doc["summary"]["method"]["pc1_r_mean"]
    assert {c["options"]["selection"] for c in comp} == set(G._core.Selection.__members__)
    pngs = sorted(p.name for p in plots.glob("*.png"))
    assert "r_distribution.png" in pngs and sum(p.startswith("pc1_") for p in pngs) == 3
    for p in plots.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@needs_tracking
@pytest.mark.corpus
@pytest.mark.slow
def test_db_built_with_exclude_evaluates_only_the_held_out(corpus_dir, tmp_path, capsys):
    from thinkhead_native import build_db

    ids = corpus_dir.joinpath("ids.txt").read_text().split()[10:18]
    all_ids = _ids_file(tmp_path / "all.txt", ids)
    test_ids = _ids_file(tmp_path / "test.txt", ids[:2])
    db_path = tmp_path / "train.thdb"
    assert (
        build_db.main([str(corpus_dir), "-o", str(db_path), "--ids", all_ids, "--exclude", test_ids, "--jobs", "1"])
        == 0
    )
    out = tmp_path / "ev.json"
    rc = evaluate_main(
        [
            "--corpus",
            str(corpus_dir),
            "--ids",
            all_ids,
            "--db",
            str(db_path),
            "--json",
            str(out),
            "--plots",
            str(tmp_path / "p"),
            "--plot-ids",
            ids[1],
        ]
    )
    assert rc == 0
    cap = capsys.readouterr()
    assert "skipping 6 sentences" in cap.err
    doc = json.loads(out.read_text())
    assert sorted(r["id"] for r in doc["sentences"]) == sorted(ids[:2])
    assert sorted(doc["skipped"]) == sorted(ids[2:]) and doc["database"] == str(db_path)
    assert (tmp_path / "p" / f"pc1_{ids[1]}.png").is_file()
    # Only sentences the database contains: refused, one line.
    assert (
        evaluate_main(
            ["--corpus", str(corpus_dir), "--ids", _ids_file(tmp_path / "in.txt", ids[2:5]), "--db", str(db_path)]
        )
        == 1
    )
    err = _err_lines(capsys)
    assert len(err) == 1 and "contains all 3 sentences" in err[0]
