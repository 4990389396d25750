"""The sliding-window regression model (python/thinkhead_native/motion/sliding_window.py)."""

import numpy as np
import pytest
from synth import GRIDLIKE, make_db

from thinkhead_native import phones
from thinkhead_native.articulation import DIMENSIONS, feature_vector
from thinkhead_native.errors import InputError
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.generator import Generator, parse_timing

NA = len(DIMENSIONS)
TIMING = [("SIL", 0.0, 0.3), ("B", 0.3, 0.4), ("AA", 0.4, 0.6), ("SIL", 0.6, 0.9)]


def window_slot(x, config, offset_s):
    """The per-phone block of feature row x at input offset `offset_s`."""
    j = int(np.flatnonzero(np.isclose(config.input_offsets, offset_s))[0])
    return x[j * config.per_phone : (j + 1) * config.per_phone]


def test_features_of_a_known_timing():
    config = sw.WindowConfig(0.1, 0.02, 2)
    ids, bounds = parse_timing(TIMING)
    x = sw.features(ids, bounds, np.array([0.35]), config)[0]
    assert x.shape == (config.n_features,) == (11 * (NA + 40) + 3,)
    for offset, phone in ((0.0, "B"), (-0.04, "B"), (-0.06, "SIL"), (0.04, "B"), (0.06, "AA"), (0.1, "AA")):
        block = window_slot(x, config, offset)
        np.testing.assert_allclose(block[:NA], feature_vector(phone))
        assert block[NA:].argmax() == phones.PHONE_ID[phone] and block[NA:].sum() == 1
    np.testing.assert_allclose(x[-3:], [0.5, 0.25, 0.1])  # position in B, its square, B's duration
    # Beyond the timing the window reads silence.
    x = sw.features(ids, bounds, np.array([0.85]), config)[0]
    np.testing.assert_allclose(window_slot(x, config, 0.1)[:NA], feature_vector("SIL"))


def test_features_without_identity_have_no_one_hot():
    config = sw.WindowConfig(0.04, 0.02, 0, identity=False)
    ids, bounds = parse_timing(TIMING)
    x = sw.features(ids, bounds, np.array([0.45, 0.5]), config)
    assert x.shape == (2, 5 * NA + 3)  # offsets -40, -20, 0, 20, 40 ms
    np.testing.assert_allclose(x[1, NA : 2 * NA], feature_vector("AA"))


def test_output_window_averaging():
    # Every window predicts the frame's own index for every frame it covers: averaging keeps it.
    T, offsets = 7, np.array([-2, -1, 0, 1, 2])
    pred = np.arange(T)[:, None, None] + offsets[None, :, None] + np.zeros((1, 1, 2))
    np.testing.assert_allclose(sw.average_windows(pred.astype(float), offsets), np.arange(T)[:, None] + np.zeros(2))
    # A frame's value is the mean of what the windows around it said about it.
    pred = np.zeros((3, 3, 1))
    pred[0, 2, 0] = 3.0  # frame 0's window, about frame 1
    np.testing.assert_allclose(sw.average_windows(pred, np.array([-1, 0, 1]))[:, 0], [0, 1, 0])


def linear_truth_db(config, w_true, c_true, sentences, absent=()):
    """A synthetic database whose 300 Hz PCs are exactly features(t) @ w_true + c_true."""
    db = make_db(sentences)
    table = sw.phone_table(config.identity)
    for s in range(db.n_sentences):
        a, b = int(db.phone_offsets[s]), int(db.phone_offsets[s + 1])
        bounds = np.append(db.phone_start[a:b].astype(float), float(db.phone_end[b - 1]))
        rows = slice(db.offsets[s], db.offsets[s + 1])
        t = np.arange(db.offsets[s + 1] - db.offsets[s]) / db.rate
        db.pcs[rows] = sw.features(db.phone_id[a:b], bounds, t, config, table) @ w_true + c_true
    return db


def test_training_recovers_a_known_linear_map_and_makes_an_unseen_phone_from_its_features(rng):
    config = sw.WindowConfig(0.06, 0.02, 0, frame_rate=100.0, identity=False)
    w_true = rng.normal(size=(config.n_features, 4))
    c_true = rng.normal(size=4)
    db = linear_truth_db(config, w_true, c_true, GRIDLIKE * 2)
    assert "SH" not in db.phones_present
    model = sw.accumulate(db, None, config).fit(lam=1e-9)
    assert not model.phones_seen[phones.PHONE_ID["SH"]] and model.phones_seen[phones.PHONE_ID["B"]]
    timing = [("SIL", 0.0, 0.25), ("SH", 0.25, 0.37), ("IY", 0.37, 0.5), ("B", 0.5, 0.58), ("SIL", 0.58, 0.8)]
    ids, bounds = parse_timing(timing)
    times, pcs = model.predict_frames(ids, bounds)
    truth = sw.features(ids, bounds, times, config) @ w_true + c_true
    # Exact up to float32, SH included: it is made of the features the other phones taught.
    np.testing.assert_allclose(pcs, truth, atol=2e-3 * np.abs(truth).max())


def test_ridge_shrinks_towards_the_mean():
    config = sw.WindowConfig(0.04, 0.02, 1)
    stats = sw.accumulate(make_db(GRIDLIKE, noise=0.05), None, config)
    small, big = stats.fit(lam=1e-6), stats.fit(lam=1e6)
    assert np.abs(big.weights).max() < 1e-3 * np.abs(small.weights).max()
    assert sw.validation_mse(small, stats.groups[-1]) < sw.validation_mse(big, stats.groups[-1])


def test_validation_mse_from_statistics_equals_the_direct_error(rng):
    config = sw.WindowConfig(0.04, 0.02, 1)
    db = make_db(GRIDLIKE * 2, noise=0.05)
    stats = sw.accumulate(db, [["s0", "s1"]], config)
    model = stats.fit([0], lam=1e-3)
    X, Y = zip(*(sw.sentence_samples(db, s, config) for s in (0, 1)))
    X, Y = np.concatenate(X), np.concatenate(Y)
    direct = np.mean(((X - model.x_mean) @ model.weights + model.y_mean - Y) ** 2)
    assert sw.validation_mse(model, stats.groups[0]) == pytest.approx(direct, rel=1e-4)


@pytest.mark.parametrize(
    "timing",
    [
        TIMING,
        [("SIL", 0.013, 0.2017), ("P", 0.2017, 0.2693), ("UW", 0.2693, 0.4441), ("SIL", 0.4441, 0.71337)],
        [("SIL", 1.5, 1.6)],
    ],
)
def test_prediction_grid_equals_the_generators(timing):
    db = make_db(GRIDLIKE, noise=0.02)
    model = sw.accumulate(db, None, sw.WindowConfig(0.1, 0.02, 2)).fit(lam=1e-3)
    pcs = model.predict(timing)
    motion = Generator(db).generate(timing)
    assert pcs.shape == motion.pcs300.shape and pcs.dtype == np.float32
    ids, bounds = parse_timing(timing)
    grid = sw.output_grid(bounds, db.rate)
    assert grid[0] == motion.t0 and len(grid) == len(motion.pcs300)


def test_a_fold_model_never_saw_its_held_out_sentences():
    config = sw.WindowConfig(0.06, 0.02, 1)
    sentences = GRIDLIKE * 3
    db = make_db(sentences)
    folds = [["s0", "s4"], ["s1", "s5", "s7"]]
    stats = sw.accumulate(db, folds, config)
    model = stats.fit([0], lam=1e-3)
    assert model.trained_on == set(db.sentence_ids) - set(folds[0])
    # The fold's model equals the model of a database built without the fold's sentences.
    kept = [s for i, s in enumerate(sentences) if f"s{i}" not in folds[0]]
    alone = sw.accumulate(make_db(kept), None, config).fit(lam=1e-3)
    np.testing.assert_allclose(model.weights, alone.weights, rtol=1e-4, atol=1e-5 * np.abs(alone.weights).max())
    np.testing.assert_allclose(model.y_mean, alone.y_mean, rtol=1e-5, atol=1e-6)
    # ... and differs from the model that saw them.
    seen = stats.fit([], lam=1e-3)
    assert np.abs(seen.weights - model.weights).max() > 1e-3 * np.abs(model.weights).max()


def test_groups_are_checked():
    db = make_db(GRIDLIKE)
    with pytest.raises(InputError, match="two training groups"):
        sw.accumulate(db, [["s0"], ["s0"]], sw.WindowConfig(0.04, 0.02, 0))
    stats = sw.accumulate(db, [["s0"], ["s1", "s2"]], sw.WindowConfig(0.04, 0.02, 0))
    with pytest.raises(InputError, match="every training group"):
        stats.fit([0, 1])
    with pytest.raises(InputError, match="no training group"):
        stats.fit([5])


def test_blend_weights_follow_the_coverage_level():
    db = make_db(GRIDLIKE, noise=0.02)
    timing = [("SIL", 0.0, 0.3), ("B", 0.3, 0.4), ("ZH", 0.4, 0.5), ("UW", 0.5, 0.6), ("SIL", 0.6, 0.9)]
    motion = Generator(db).generate(timing)
    by = {"triphone": 0.0, "diphone": 0.2, "monophone": 0.6, "viseme": 1.0}
    per = sw.level_weights(motion, by)
    assert per[2] == 1.0  # ZH: GRID-like data has no ZH
    curve = sw.phone_weight_curve(motion.bounds, per, db.rate)
    assert curve.shape == (len(motion.pcs300),) and 0 <= curve.min() and curve.max() <= 1
    ids, bounds = parse_timing(timing)
    centre = np.argmin(np.abs(sw.output_grid(bounds, db.rate) - 0.45))
    assert curve[centre] == pytest.approx(1.0)
    us, ml = motion.pcs300, np.zeros_like(motion.pcs300)
    mixed = sw.blend(us, ml, curve)
    np.testing.assert_allclose(mixed[centre], 0, atol=1e-6)
    np.testing.assert_allclose(sw.blend(us, ml, 0.0), us)


def test_soft_features_are_the_phone_shares_of_each_bin():
    config = sw.WindowConfig(0.04, 0.02, 0, soft=True)
    ids, bounds = parse_timing(TIMING)
    # At 0.395 the centre bin 0.385..0.405 is three quarters B, one quarter AA.
    x = sw.features(ids, bounds, np.array([0.395]), config)[0]
    block = window_slot(x, config, 0.0)
    np.testing.assert_allclose(block[:NA], 0.75 * feature_vector("B") + 0.25 * feature_vector("AA"))
    assert block[NA + phones.PHONE_ID["B"]] == pytest.approx(0.75)
    # Bins wholly inside one phone (or beyond the timing, silence) equal the sampled features.
    t = np.array([0.05, 0.5, 1.2])
    hard = sw.features(ids, bounds, t, sw.WindowConfig(0.04, 0.02, 0))
    np.testing.assert_allclose(sw.features(ids, bounds, t, config)[:, :-3], hard[:, :-3], atol=1e-12)


def load_script(name):
    import importlib.util
    import sys
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs"
    sys.path[:0] = [str(docs / "learned"), str(docs / "free_text")]
    try:
        spec = importlib.util.spec_from_file_location(name, docs / "learned" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        del sys.path[:2]


def test_the_evaluation_script_runs_its_protocols_with_fold_models():
    ev = load_script("evaluate_learned")
    db = make_db(GRIDLIKE * 4, noise=0.02)
    db.point_ids = np.array([13, 14, 61, 291, 0, 1], np.int32)  # Face Mesh ids: the lips are measured
    words = {}
    for i, sid in enumerate(db.sentence_ids):
        end = float(db.phone_end[db.phone_offsets[i + 1] - 1])
        words[sid] = [(end * k / 6, end * (k + 1) / 6, f"w{k}{i % 3}") for k in range(6)]
    config = sw.WindowConfig(0.1, 0.02, 2, soft=True)
    rows = ev.run_protocol(db, "letter", words, config, 1e-3, progress=False)
    assert sorted(r["id"] for r in rows) == sorted(db.sentence_ids) and len({r["fold"] for r in rows}) == 3
    for r in rows:
        assert {"unit", "model", ev.RECOMMENDED} <= set(r)
        assert all(np.isfinite(r[k]["pc1"]) and np.isfinite(r[k]["lip_w"]) for k in ("unit", "model"))
    table = ev.table({"letter": rows})
    assert "| unit |" in table and f"| {ev.RECOMMENDED} |" in table


def test_the_evaluation_script_trains_an_mlp_per_fold(monkeypatch):
    ev = load_script("evaluate_learned")
    monkeypatch.setattr(ev, "MLP", dict(hidden=8, epochs=1))
    db = make_db(GRIDLIKE * 4, noise=0.02)
    db.point_ids = np.array([13, 14, 61, 291, 0, 1], np.int32)
    config = sw.WindowConfig(0.1, 0.02, 2, soft=True)
    rows = ev.run_protocol(db, "standard", {}, config, 1e-3, progress=False, kind="mlp")
    assert sorted(r["id"] for r in rows) == sorted(db.sentence_ids)
    assert all(np.isfinite(r["model"]["pc1"]) for r in rows)


def test_mlp_learns_the_training_windows():
    config = sw.WindowConfig(0.04, 0.02, 0, identity=False)
    db = make_db(GRIDLIKE * 2, noise=0.0)
    X, Y, owner = sw.all_samples(db, config)
    assert len(X) == len(Y) == len(owner) and set(owner) == set(range(db.n_sentences))
    mlp = sw.train_mlp(X, Y, config, db.n_pcs, hidden=32, epochs=30, lr=3e-3, seed=1)
    base = np.mean((Y - Y.mean(0)) ** 2)
    assert np.mean((mlp.apply(X) - Y) ** 2) < 0.35 * base  # a broken gradient stays near 1 x base
    timing = [("SIL", 0.0, 0.2), ("B", 0.2, 0.3), ("SIL", 0.3, 0.5)]
    assert mlp.predict(timing).shape == (sw.output_grid([0.0, 0.2, 0.3, 0.5]).size, db.n_pcs)


def test_mlp_inputs_constant_in_training_get_zero_weights_and_identity_dropout_trains():
    # The synthetic database lacks SH: its identity columns are constant (0) in training, so its
    # first-layer rows must be 0 (else SH would add its random initial weights at run time).
    config = sw.WindowConfig(0.04, 0.02, 0, identity=True)
    db = make_db(GRIDLIKE * 2, noise=0.0)
    X, Y, _ = sw.all_samples(db, config)
    sh = [j * config.per_phone + NA + phones.PHONE_ID["SH"] for j in range(len(config.input_offsets))]
    assert not X[:, sh].any()
    for dropout in (0.0, 0.3):
        mlp = sw.train_mlp(X, Y, config, db.n_pcs, hidden=32, epochs=30, lr=3e-3, seed=1, identity_dropout=dropout)
        assert not mlp.w1[sh].any() and mlp.w1.any()
        assert np.mean((mlp.apply(X) - Y) ** 2) < 0.5 * np.mean((Y - Y.mean(0)) ** 2)
    kept = sw.train_mlp(X, Y, config, db.n_pcs, hidden=16, epochs=1, seed=1, zero_constant=False)
    assert kept.w1[sh].any()
    # Hiding the identity changes the training (same seed, same data).
    a = sw.train_mlp(X, Y, config, db.n_pcs, hidden=16, epochs=1, seed=1)
    b = sw.train_mlp(X, Y, config, db.n_pcs, hidden=16, epochs=1, seed=1, identity_dropout=0.5)
    assert not np.allclose(a.w2, b.w2)


def test_an_ensemble_is_one_wider_mlp_predicting_the_mean_of_its_members():
    config = sw.WindowConfig(0.04, 0.02, 1, identity=True)
    db = make_db(GRIDLIKE * 2, noise=0.0)
    X, Y, _ = sw.all_samples(db, config)
    members = [sw.train_mlp(X, Y, config, db.n_pcs, hidden=8, epochs=1, seed=s) for s in (3, 4)]
    merged = sw.merge_ensemble(members)
    assert merged.w1.shape == (X.shape[1], 16) and merged.w2.shape == (16, Y.shape[1])
    np.testing.assert_allclose(merged.apply(X), (members[0].apply(X) + members[1].apply(X)) / 2, atol=1e-4)
    assert sw.merge_ensemble(members[:1]) is members[0]
    # train_model's ensemble: members with seeds seed, seed + 1, ... merged.
    model = sw.train_model(db, config=config, hidden=8, epochs=1, seed=3, ensemble=2)
    np.testing.assert_allclose(model.apply(X), merged.apply(X), atol=1e-4)
    with pytest.raises(InputError, match="ensemble"):
        sw.train_model(db, config=config, hidden=8, epochs=1, ensemble=0)
    other = sw.train_mlp(X[::2], Y[::2], config, db.n_pcs, hidden=8, epochs=1, seed=5)
    with pytest.raises(InputError, match="standardisation"):
        sw.merge_ensemble([members[0], other])


def test_identity_only_near_the_frame_gives_the_far_identities_zero_weights():
    config = sw.WindowConfig(0.04, 0.02, 0, identity=True)
    db = make_db(GRIDLIKE * 2, noise=0.0)
    X, Y, _ = sw.all_samples(db, config)
    before = X.copy()
    mlp = sw.train_mlp(X, Y, config, db.n_pcs, hidden=16, epochs=3, seed=1, identity_half_s=0.02)
    np.testing.assert_array_equal(X, before)  # the caller's samples are not changed
    rows = lambda offs: [  # noqa: E731
        j * config.per_phone + NA + p for j in offs for p in range(sw.N_PHONES)
    ]
    far, near = rows([0, 4]), rows([1, 2, 3])  # offsets -40, +40 ms; -20, 0, +20 ms
    assert not mlp.w1[far].any() and mlp.w1[near].any()
    assert mlp.w1[[j * config.per_phone + k for j in (0, 4) for k in range(NA)]].any()  # features kept
    full = sw.train_mlp(X, Y, config, db.n_pcs, hidden=16, epochs=3, seed=1)
    assert full.w1[far].any()


def test_features_only_near_the_frame_give_the_far_offsets_zero_weights():
    config = sw.WindowConfig(0.04, 0.02, 0, identity=True)
    db = make_db(GRIDLIKE * 2, noise=0.0)
    X, Y, _ = sw.all_samples(db, config)
    before = X.copy()
    mlp = sw.train_mlp(X, Y, config, db.n_pcs, hidden=16, epochs=3, seed=1, feature_half_s=0.02)
    np.testing.assert_array_equal(X, before)  # the caller's samples are not changed
    per = config.per_phone
    far = [j * per + k for j in (0, 4) for k in range(per)]  # offsets -40, +40 ms: features and identity
    near = [j * per + k for j in (1, 2, 3) for k in range(per)]
    assert not mlp.w1[far].any() and mlp.w1[near].any()
    assert mlp.w1[-3:].any()  # the position inputs are kept
    both = sw.train_mlp(X, Y, config, db.n_pcs, hidden=16, epochs=3, seed=1, feature_half_s=0.02, identity_half_s=0)
    np.testing.assert_array_equal(X, before)
    assert not both.w1[far].any()
    with pytest.raises(InputError, match="feature_half_s"):
        sw.train_mlp(X, Y, config, db.n_pcs, hidden=4, epochs=1, feature_half_s=0.02, zero_constant=False)
