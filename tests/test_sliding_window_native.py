"""The sliding-window model shipped: the C++ inference against its numpy twin (MLPModel), the
model file beside the database, the generator's blend (GeneratorOptions.w_model), the stream."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import synth

from thinkhead_native.errors import InputError
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.dbfile import MOTION_DB
from thinkhead_native.motion.generator import Generator, GeneratorOptions, parse_timing
from thinkhead_native.motion.stream import MotionStream
from thinkhead_native.train_model import main as train_main

CONFIG = sw.WindowConfig(input_half_s=0.09, input_step_s=0.03, output_half=3, soft=True)
# Phones the synthetic database lacks (SH, ZH) and a timing that starts after time 0.
TIMING = synth.timing_of("SIL B SH AA N ZH IY T SIL".split(), [0.3, 0.07, 0.11, 0.16, 0.05, 0.09, 0.2, 0.06, 0.4], 0.13)


def random_model(rng, config=CONFIG, n_pcs=4, hidden=24) -> sw.MLPModel:
    d, o = config.n_features, len(config.output_offsets) * n_pcs
    f = np.float32
    return sw.MLPModel(
        config,
        n_pcs,
        x_mean=rng.normal(size=d).astype(f) * 0.1,
        x_scale=rng.uniform(0.5, 2.0, d).astype(f),
        w1=rng.normal(scale=0.3, size=(d, hidden)).astype(f),
        b1=rng.normal(scale=0.3, size=hidden).astype(f),
        w2=rng.normal(scale=0.3, size=(hidden, o)).astype(f),
        b2=rng.normal(size=o).astype(f),
        y_mean=rng.normal(size=o).astype(f),
        y_scale=1.7,
    )


@pytest.fixture(scope="module")
def db():
    return synth.make_db(synth.grid_sentences(30, seed=3), k=4, noise=0.02)


@pytest.fixture(scope="module")
def trained(db):
    return sw.train_model(db, config=CONFIG, every=2, hidden=16, epochs=2)


# -- the C++ inference against the numpy twin --------------------------------------------------


@pytest.mark.parametrize("timing", [TIMING, [("AA", 0.0, 0.2)], [("SIL", 0.5, 0.51), ("B", 0.51, 0.6)]])
def test_cpp_model_equals_the_numpy_twin(rng, timing):
    model = random_model(rng)
    ids, bounds = parse_timing(timing)
    want = model.predict(timing)
    got = model.native().blend(ids, bounds, 300.0)
    assert got.shape == want.shape == (sw.output_grid(bounds).size, 4)
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4 * np.abs(want).max())
    times, frames = model.predict_frames(ids, bounds)
    np.testing.assert_allclose(model.native().frames(ids, bounds), frames, rtol=1e-4, atol=1e-4 * np.abs(frames).max())


@pytest.mark.parametrize("rate,half", [(50.0, 2), (50.0, 0), (100.0, 0)])
def test_cpp_model_equals_the_numpy_twin_at_other_model_rates(rng, rate, half):
    config = dataclasses.replace(CONFIG, frame_rate=rate, output_half=half)
    model = random_model(rng, config)
    ids, bounds = parse_timing(TIMING)
    want = model.predict(TIMING)
    np.testing.assert_allclose(
        model.native().blend(ids, bounds, 300.0), want, rtol=1e-4, atol=1e-4 * np.abs(want).max()
    )
    assert model.native().lookahead == pytest.approx(model.lookahead_s)


@pytest.mark.parametrize("hidden,n_pcs", [(70, 6), (136, 3)])
def test_cpp_model_equals_the_numpy_twin_at_other_sizes(rng, hidden, n_pcs):
    # Hidden sizes beyond the kernels' whole blocks of units (64, 24, 16, 8) and output windows
    # of an odd number of 16-output blocks (7 x 6 = 42 and 7 x 3 = 21 outputs), over a timing
    # of many 4-frame tiles; any range of frames alone is that range of the whole.
    model = random_model(rng, n_pcs=n_pcs, hidden=hidden)
    timing = synth.timing_of(
        [p for s, _ in synth.grid_sentences(2, seed=5) for p in s],
        [d for _, ds in synth.grid_sentences(2, seed=5) for d in ds],
    )
    ids, bounds = parse_timing(timing)
    want = model.predict(timing)
    got = model.native().blend(ids, bounds, 300.0)
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-4 * np.abs(want).max())
    for f0, f1 in ((0, 7), (101, 377), (len(got) - 3, len(got))):
        np.testing.assert_array_equal(model.native().blend(ids, bounds, 300.0, f0=f0, f1=f1), got[f0:f1])


def test_cpp_model_of_a_trained_model_with_unseen_phones(trained):
    ids, bounds = parse_timing(TIMING)
    want = trained.predict(TIMING)
    np.testing.assert_allclose(trained.native().blend(ids, bounds, 300.0), want, rtol=1e-4, atol=1e-4)


def test_blend_and_ranges(rng):
    model = random_model(rng)
    ids, bounds = parse_timing(TIMING)
    full = model.native().blend(ids, bounds, 300.0)
    unit = rng.normal(size=full.shape).astype(np.float32)
    out = unit.copy()
    model.native().blend(ids, bounds, 300.0, 0.6, out=out)
    np.testing.assert_allclose(out, 0.4 * unit + 0.6 * full, rtol=1e-5, atol=1e-5)
    # Any range of frames, computed alone, is that range of the whole.
    for f0, f1 in ((0, 1), (17, 95), (len(full) - 5, len(full))):
        np.testing.assert_array_equal(model.native().blend(ids, bounds, 300.0, f0=f0, f1=f1), full[f0:f1])


def test_silence_weight_falls_to_zero_inside_silences_without_a_step():
    ids, bounds = parse_timing(TIMING)  # SIL 0.13-0.43, speech to 1.17, SIL to 1.57
    t = sw.output_grid(bounds)
    s = sw.silence_weight_curve(ids, bounds, t, 0.1)
    speech = (t >= bounds[1]) & (t <= bounds[-2])
    assert np.all(s[speech] == 1.0)
    assert np.all(s[(t <= bounds[1] - 0.1) | (t >= bounds[-2] + 0.1)] == 0.0)
    assert 0 < s[np.argmin(np.abs(t - (bounds[1] - 0.05)))] < 1
    assert np.abs(np.diff(s)).max() <= np.pi / 60 + 1e-9  # a raised cosine over 30 frames at 300 Hz: no step
    assert np.all(sw.silence_weight_curve(ids, bounds, t, 0.0) == 1.0)
    # A pause between words dips, a short one not to zero.
    pause = synth.timing_of("B AA SIL T IY".split(), [0.1, 0.2, 0.12, 0.1, 0.2], 0.0)
    pi, pb = parse_timing(pause)
    ps = sw.silence_weight_curve(pi, pb, sw.output_grid(pb), 0.1)
    assert 0 < ps.min() < 0.5


@pytest.mark.parametrize("ramp", [0.05, 0.1])
def test_cpp_silence_ramp_equals_the_numpy_twin(rng, ramp):
    model = random_model(rng)
    timing = (
        TIMING[:4] + [("SIL", TIMING[3][2], TIMING[3][2] + 0.13)] + [(p, a + 0.13, b + 0.13) for p, a, b in TIMING[4:]]
    )
    ids, bounds = parse_timing(timing)
    full = model.native().blend(ids, bounds, 300.0)
    unit = rng.normal(size=full.shape).astype(np.float32)
    out = unit.copy()
    model.native().blend(ids, bounds, 300.0, 0.6, out=out, silence_ramp=ramp)
    w = 0.6 * sw.silence_weight_curve(ids, bounds, sw.output_grid(bounds), ramp)
    np.testing.assert_allclose(out, sw.blend(unit, full, w), rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(out[w == 0], unit[w == 0])  # the model skipped there
    # Any range alone is that range of the whole.
    for f0, f1 in ((0, 1), (17, 95), (len(full) - 5, len(full))):
        part = unit[f0:f1].copy()
        model.native().blend(ids, bounds, 300.0, 0.6, out=part, f0=f0, f1=f1, silence_ramp=ramp)
        np.testing.assert_array_equal(part, out[f0:f1])


def test_cpp_model_checks_sizes(rng):
    model = random_model(rng)
    ids, bounds = parse_timing(TIMING)
    with pytest.raises(ValueError, match="bounds"):
        model.native().blend(ids, bounds[:-1], 300.0)
    with pytest.raises(ValueError, match="out must be"):
        model.native().blend(ids, bounds, 300.0, 0.5, out=np.zeros((3, 4), np.float32))
    with pytest.raises(ValueError, match="weight"):
        model.native().blend(ids, bounds, 300.0, 1.5, out=np.zeros((len(sw.output_grid(bounds)), 4), np.float32))
    with pytest.raises(ValueError, match="phone id"):
        model.native().blend(np.array([41], np.uint8), np.array([0.0, 0.1]), 300.0)
    with pytest.raises(ValueError, match="increase"):
        model.native().blend(np.array([1, 2], np.uint8), np.array([0.0, 0.1, 0.1]), 300.0)
    bad = dataclasses.replace(model, w1=model.w1[:-1])
    with pytest.raises(ValueError, match="w1 has"):
        bad.native()
    with pytest.raises(InputError, match="soft bins"):
        dataclasses.replace(model, config=dataclasses.replace(CONFIG, soft=False)).native()


# -- the model file ----------------------------------------------------------------------------


def test_model_file_round_trip_and_tie_to_the_database(tmp_path, db, trained):
    path = tmp_path / "m.swm"
    sw.save_model(trained, path, db, {"epochs": 2})
    back = sw.load_model(path, db)
    for name in ("x_mean", "x_scale", "w1", "b1", "w2", "b2", "y_mean"):
        np.testing.assert_array_equal(getattr(back, name), getattr(trained, name))
    np.testing.assert_allclose(back.table, trained.table, rtol=1e-7)  # stored as float32
    assert back.config == trained.config and back.trained_on == trained.trained_on
    np.testing.assert_allclose(back.predict(TIMING), trained.predict(TIMING), rtol=1e-5, atol=1e-6)
    other = synth.make_db(synth.grid_sentences(30, seed=4), k=4, noise=0.02)
    assert sw.database_checksum(other) != sw.database_checksum(db)
    with pytest.raises(InputError, match="trained on another database") as exc:
        sw.load_model(path, other)
    assert "\n" not in str(exc.value)


def test_a_damaged_model_file_is_refused_in_one_line(tmp_path, db, trained):
    path = tmp_path / "m.swm"
    sw.save_model(trained, path, db)
    data = bytearray(path.read_bytes())
    cases = {
        "checksum mismatch": lambda d: d.__setitem__(len(d) // 2, d[len(d) // 2] ^ 0xFF),
        "truncated": lambda d: d.__delitem__(slice(len(d) - 100, len(d))),
        "bad magic": lambda d: d.__setitem__(slice(0, 8), MOTION_DB.magic),
    }
    for words, damage in cases.items():
        d = bytearray(data)
        damage(d)
        (tmp_path / "bad.swm").write_bytes(bytes(d))
        with pytest.raises(InputError, match=words) as exc:
            sw.load_model(tmp_path / "bad.swm")
        assert "\n" not in str(exc.value)
    with pytest.raises(InputError, match="no such model file"):
        sw.load_model(tmp_path / "none.swm")


def test_train_model_command_writes_the_file_the_generator_finds(tmp_path, capsys):
    small = synth.make_db(synth.grid_sentences(8, seed=5), k=4, noise=0.02)
    small.save(tmp_path / "s.thdb")
    assert train_main([str(tmp_path / "s.thdb"), "--epochs", "1", "--hidden", "8"]) == 0
    assert "wrote" in capsys.readouterr().out
    from thinkhead_native.motion.database import MotionDatabase

    loaded = MotionDatabase.load(tmp_path / "s.thdb")
    gen = Generator(loaded)
    assert gen.model is not None and gen.model_weight == GeneratorOptions().w_model
    assert Generator(loaded, exclude=[0]).model is None  # the shipped model saw every sentence
    assert Generator(loaded, model=None).model_weight == 0.0


# -- the generator and the stream ---------------------------------------------------------------


def test_generator_blends_the_model_at_w_model(db, trained):
    unit = Generator(db, model=None).generate(TIMING).pcs300
    ml = trained.predict(TIMING)
    ids, bounds = parse_timing(TIMING)
    s = sw.silence_weight_curve(ids, bounds, sw.output_grid(bounds))[:, None]
    for w in (0.0, 0.6, 1.0):
        got = Generator(db, model=trained, w_model=w, model_gate=0.0).generate(TIMING)
        np.testing.assert_allclose(got.pcs300, (1 - w * s) * unit + w * s * ml, rtol=1e-4, atol=1e-4)
    # Deep in the silences the output is unit selection's, exactly.
    quiet = s[:, 0] == 0
    assert quiet.sum() > 100
    np.testing.assert_array_equal(Generator(db, model=trained).generate(TIMING).pcs300[quiet], unit[quiet])
    assert np.abs(Generator(db, model=trained).generate(TIMING).pcs300 - unit).max() > 1e-3
    with pytest.raises(InputError, match="w_model"):
        Generator(db, w_model=1.5)


# -- the coverage gate ---------------------------------------------------------------------------


def test_phone_gate_weights_and_crossfade():
    # Level codes 0-5 (triphone-exact .. monophone); monophones and stand-ins are gated.
    pw = sw.gate_phone_weights([0, 1, 2, 3, 4, 5, 0, -1], [0, 0, 0, 0, 0, 0, 1, 0], 0.6, 0.5)
    np.testing.assert_allclose(pw, [0.6, 0.6, 0.6, 0.6, 0.8, 0.8, 0.8, 0.6])
    np.testing.assert_allclose(sw.gate_phone_weights([5, 0], [1, 0], 0.6, 0.0), [0.6, 0.6])
    bounds = np.array([0.1, 0.2, 0.22, 0.4, 0.7])
    w = np.array([0.2, 1.0, 0.4, 0.9])
    t = np.arange(0.0, 0.8, 1 / 3000)
    c = sw.phone_gate_curve(bounds, w, t, 0.03)
    assert np.abs(np.diff(c)).max() <= 0.8 / (0.06 * 3000) + 1e-9  # a linear crossfade: no step
    # Away from boundaries (and beyond the ends) a phone's own weight; at a boundary between two
    # long phones the mean of the two.
    for at, want in ((0.0, 0.2), (0.3, 0.4), (0.55, 0.9), (0.8, 0.9), (0.4, 0.65)):
        assert c[np.argmin(np.abs(t - at))] == pytest.approx(want, abs=1e-3)
    # The short phone (20 ms) never reaches its weight inside a 60 ms window.
    assert c.max() < 1.0
    np.testing.assert_array_equal(sw.phone_gate_curve(bounds, w, [0.05, 0.2, 0.21, 0.9], 0.0), [0.2, 1.0, 1.0, 0.9])


@pytest.mark.parametrize("crossfade", [0.0, 0.01, 0.03, 0.2])
def test_cpp_phone_gate_equals_the_numpy_twin(rng, crossfade):
    model = random_model(rng)
    ids, bounds = parse_timing(TIMING)
    full = model.native().blend(ids, bounds, 300.0)
    unit = rng.normal(size=full.shape).astype(np.float32)
    pw = rng.uniform(0.0, 1.0, len(ids))
    pw[3] = 0.0
    out = unit.copy()
    model.native().blend(ids, bounds, 300.0, 0.9, out=out, silence_ramp=0.1, phone_weights=pw, crossfade=crossfade)
    grid = sw.output_grid(bounds)
    w = 0.9 * sw.silence_weight_curve(ids, bounds, grid, 0.1) * sw.phone_gate_curve(bounds, pw, grid, crossfade)
    np.testing.assert_allclose(out, sw.blend(unit, full, w), rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(out[w == 0], unit[w == 0])
    for f0, f1 in ((0, 1), (17, 95), (len(full) - 5, len(full))):
        part = unit[f0:f1].copy()
        model.native().blend(
            ids, bounds, 300.0, 0.9, out=part, f0=f0, f1=f1, silence_ramp=0.1, phone_weights=pw, crossfade=crossfade
        )
        np.testing.assert_array_equal(part, out[f0:f1])
    with pytest.raises(ValueError, match="phone_weights"):
        model.native().blend(ids, bounds, 300.0, 0.9, out=unit.copy(), phone_weights=pw[:-1])
    with pytest.raises(ValueError, match="phone_weights must be within"):
        model.native().blend(ids, bounds, 300.0, 0.9, out=unit.copy(), phone_weights=pw + 1.0)
    with pytest.raises(ValueError, match="crossfade"):
        model.native().blend(ids, bounds, 300.0, 0.9, out=unit.copy(), phone_weights=pw, crossfade=-1.0)


def test_generator_gates_the_model_by_the_level_that_served_each_phone(db, trained):
    # SH and ZH are stand-ins in the synthetic database: the model's weight rises around them.
    ids, bounds = parse_timing(TIMING)
    gated = Generator(db, model=trained, model_gate=0.5).generate(TIMING)
    const = Generator(db, model=trained, model_gate=0.0).generate(TIMING)
    unit, ml = gated.raw["unit_pcs"], trained.predict(TIMING)
    grid = sw.output_grid(bounds)
    stand_in = np.array([q != p for q, p in zip(gated.query_phones, gated.phones)])
    levels = gated.raw["phone_level"]
    assert stand_in.any() and (levels >= sw.GATE_LEVEL).any() and (~stand_in & (levels < sw.GATE_LEVEL)).any()
    pw = sw.gate_phone_weights(levels, stand_in, 0.6, 0.5)
    w = sw.silence_weight_curve(ids, bounds, grid) * sw.phone_gate_curve(bounds, pw, grid)
    np.testing.assert_allclose(gated.pcs300, sw.blend(unit, ml, w), rtol=1e-4, atol=1e-4)
    # Where every phone within the crossfade was served with context, the constant weight's output.
    near = sw.phone_gate_curve(bounds, pw, grid) > 0.6 + 1e-9
    assert near.any() and (~near).any()
    np.testing.assert_array_equal(gated.pcs300[~near], const.pcs300[~near])
    assert np.abs(gated.pcs300[near] - const.pcs300[near]).max() > 1e-3
    with pytest.raises(InputError, match="model_gate"):
        Generator(db, model_gate=1.5)


@pytest.fixture(scope="module")
def trained50(db):
    """A model at the shipped model's rate (50 Hz frames, 20 ms output steps)."""
    config = dataclasses.replace(CONFIG, frame_rate=50.0, output_half=2)
    return sw.train_model(db, config=config, every=1, hidden=16, epochs=2, identity_dropout=0.2)


@pytest.mark.parametrize(
    "selection,model,gate",
    [("kbest", "trained", 0.5), ("dp", "trained", 0.5), ("kbest", "trained50", 0.5), ("kbest", "trained", 0.0)],
)
def test_stream_with_the_model_equals_offline(request, db, selection, model, gate):
    trained = request.getfixturevalue(model)
    timing = synth.timing_of(
        ["SIL"] + [p for s, _ in synth.grid_sentences(3, seed=8) for p in s[1:-1]] + "SH T ZH SIL B AA SIL".split(),
        [0.3]
        + [d for _, ds in synth.grid_sentences(3, seed=8) for d in ds[1:-1]]
        + [0.1, 0.012, 0.09, 0.25, 0.08, 0.15, 0.4],
    )  # a lead-in, a pause and a lead-out: the model's weight falls inside them; a phone shorter
    # than the gate's crossfade (T), after which a frame waits for the level of the phone after it
    gen = Generator(db, model=trained, selection=selection, model_gate=gate)
    ref = gen.generate(timing)
    s = MotionStream(gen, fps=300.0, dp_lag=0)
    assert s.lookahead_s == pytest.approx(trained.lookahead_s) and s.lookahead_s > 0
    got, waited = [], []
    for p in timing:
        got.append(s.push(*p).frames)
        if s.frames_out:
            waited.append(p[2] - (s.frames_out - 1) / 300.0)
    got.append(s.finish().frames)
    np.testing.assert_allclose(np.concatenate(got), ref.at_fps(300.0), rtol=1e-5, atol=1e-5)
    assert min(waited) >= trained.lookahead_s - 1e-9  # no frame before its look-ahead is known
    np.testing.assert_array_equal(s._s.phone_levels, ref.raw["phone_level"])  # the gate's levels too


@pytest.mark.parametrize("n", [1, 2, 3, 4, 7])
def test_stream_phone_levels_are_the_offline_ones(db, n):
    timing = synth.timing_of("SIL B SH AA N ZH IY".split()[:n], [0.2, 0.07, 0.11, 0.16, 0.05, 0.09, 0.2])
    gen = Generator(db, model=None)
    ref = gen.generate(timing).raw["phone_level"]
    s = MotionStream(gen)
    for i, p in enumerate(timing):
        s.push(*p)
        got = s._s.phone_levels
        assert len(got) == i + 1 and got[-1] == -1  # the newest phone's level waits for the next
        known = got >= 0
        np.testing.assert_array_equal(got[known], ref[: i + 1][known])
        assert known.sum() == (i if i >= 2 else 0)  # the first unit needs three phones
    s.finish()
    np.testing.assert_array_equal(s._s.phone_levels, ref)


def test_the_shipped_model_is_tied_to_the_shipped_database_and_trained_as_chosen():
    from thinkhead_native import phones
    from thinkhead_native.articulation import DIMENSIONS
    from thinkhead_native.motion.database import MotionDatabase
    from thinkhead_native.motion.dbfile import read_container

    db = MotionDatabase.load()
    model = sw.model_for(db)  # load_model(path, db): refused if its database checksum differs
    assert model is not None and model.config == sw.CHOSEN_CONFIG
    assert len(model.trained_on) == db.n_sentences
    _, meta = read_container(sw.model_path(db.path), sw.MODEL_FILE)
    assert meta["database"] == sw.database_checksum(db)
    assert meta["training"] == {**sw.CHOSEN_TRAINING, "every": sw.CHOSEN_EVERY}
    # A phone GRID lacks adds nothing through its identity (its first-layer rows are zero).
    c = sw.CHOSEN_CONFIG
    sh = [j * c.per_phone + len(DIMENSIONS) + phones.PHONE_ID["SH"] for j in range(len(c.input_offsets))]
    assert not model.w1[sh].any()
    # The identity is an input near the frame only (CHOSEN_TRAINING identity_half_s): further out
    # every phone's identity rows are zero, the articulatory features' are not.
    far = np.flatnonzero(np.abs(c.input_offsets) > sw.CHOSEN_TRAINING["identity_half_s"] + 1e-9)
    assert 0 < len(far) < len(c.input_offsets)
    ident = [j * c.per_phone + len(DIMENSIONS) + p for j in far for p in range(sw.N_PHONES)]
    assert not model.w1[ident].any()
    assert model.w1[[j * c.per_phone + k for j in far for k in range(len(DIMENSIONS))]].any()


def test_stream_waits_for_the_gate_levels_behind_a_short_phone(rng, db):
    # A model that reads almost no timing ahead: the gate's crossfade then reaches past what the
    # model's look-ahead holds back, and a frame must wait for the next phone's level.
    config = sw.WindowConfig(input_half_s=0.0, input_step_s=0.01, output_half=0, soft=True)
    model = random_model(rng, config, n_pcs=db.n_pcs)
    assert model.lookahead_s < 0.03
    timing = synth.timing_of(
        "SIL B AA T SH ZH IY N T AA SIL".split(), [0.2, 0.08, 0.12, 0.01, 0.012, 0.1, 0.011, 0.09, 0.01, 0.15, 0.3]
    )
    gen = Generator(db, model=model)
    ref = gen.generate(timing)
    assert (
        len(
            set(
                sw.gate_phone_weights(
                    ref.raw["phone_level"], [q != p for q, p in zip(ref.query_phones, ref.phones)], 0.6, 0.5
                )
            )
        )
        == 2
    )
    s = MotionStream(gen, fps=300.0)
    got = [s.push(*p).frames for p in timing] + [s.finish().frames]
    np.testing.assert_allclose(np.concatenate(got), ref.at_fps(300.0), rtol=1e-5, atol=1e-5)
