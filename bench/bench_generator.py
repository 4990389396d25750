"""The generator: C++ kernels and the whole one-call pipeline against numpy: the vectorised
numpy/scipy baseline a competent user would write (reference/baselines: the whole generator,
blending, minimum-jerk smoothing), with the loop oracle's time beside it (reference/generator,
the test oracle); a row compared only with its oracle says "[oracle]". On a synthetic database
of realistic size (900 GRID-grammar sentences, ~17k phones, 20 PCs). Targets: the C++
generator >= 10x the vectorised baseline on every generator row; 10 s of speech by unit
selection (no model) < 2 ms in C++."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from _util import best_time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import synth

from thinkhead_native import _core
from thinkhead_native.motion import generator as G
from thinkhead_native.motion import sliding_window as SW
from thinkhead_native.reference import baselines as V
from thinkhead_native.reference import generator as R


def utterance(seconds: float, seed: int) -> list[tuple[str, float, float]]:
    """GRID-grammar speech of about `seconds`, a pause between sentences."""
    rng = np.random.default_rng(seed)
    seq, durs = ["SIL"], [0.3]
    while sum(durs) < seconds - 0.3:
        s, d = synth.grid_sentences(1, seed=int(rng.integers(1 << 30)))[0]
        seq += s[1:-1] + ["SIL"]
        durs += d[1:-1] + [0.25]
    durs[-1] = 0.3
    return synth.timing_of(seq, durs)


def _pieces_and_ranks(gen, ix_ref, timing):
    """What the selection and warp stages see: the pieces and their chosen candidates."""
    ids, b = G.parse_timing(timing)
    pieces = R._pieces(
        ix_ref, gen.substitute[ids].astype(np.int64), b, gen.options, G.VISEME_TABLE, G.CONTEXT_DISTANCE, ids
    )
    return ids, b, pieces


def run() -> list[dict]:
    db = synth.make_db(synth.grid_sentences(900, seed=9), k=20, points=30, noise=0.01)
    rows = []
    n_ph = len(db.phone_id)

    cpp = best_time(lambda: G.build_index(db), repeat=5)
    num = best_time(lambda: R.Index(db), repeat=1, min_time=0.0)
    rows.append(
        {"name": f"index build ({db.n_sentences} sentences, {n_ph} phones) [oracle]", "cpp_s": cpp, "numpy_s": num}
    )

    gen = G.Generator(db)
    ix, ref_ix = gen.index, R.Index(db)
    minute = utterance(60.0, 1)
    ids, b, pieces = _pieces_and_ranks(gen, ref_ix, minute)
    qids = gen.substitute[ids]
    tri = [(u, qids[u : u + 3].copy()) for u in range(len(ids) - 2)]
    vecs = [np.array([b[u + 1] - b[u], b[u + 2] - b[u], b[u + 3] - b[u]]) for u, _ in tri]

    tau, cap = gen.options.tau, gen.options.cap

    def cpp_lookup():
        for (_u, key), v in zip(tri, vecs):
            ix.nearest(3, key, v, tau, cap)

    def num_lookup():
        for (_u, key), v in zip(tri, vecs):
            e = ref_ix.lookup(3, key)
            if len(e):
                ref_ix.nearest(3, e, v, tau, cap)

    rows.append(
        {
            "name": f"index lookup + nearest, {len(tri)} calls from Python [oracle]",
            "cpp_s": best_time(cpp_lookup),
            "numpy_s": best_time(num_lookup, repeat=3),
        }
    )

    # The generator's own stages on the one-minute input: the query cascade (lookup, exact
    # match, nearest by vector), then the query plus the selection (one C++ call each), with
    # the same options object on both sides.
    o, vis, dist = gen.options, G.VISEME_TABLE, G.CONTEXT_DISTANCE
    for stage, label in [(1, "query cascade"), (2, f"query + selection ({o.selection.name})")]:
        cpp = best_time(lambda: ix.generate(ids, b, gen.substitute, o, last_stage=stage, viseme=vis, distance=dist))
        num = best_time(
            lambda: V.generate(ref_ix, ids, b, gen.substitute, o, last_stage=stage, viseme=vis, distance=dist), repeat=3
        )
        loop = best_time(
            lambda: R.generate(ref_ix, ids, b, gen.substitute, o, last_stage=stage, viseme=vis, distance=dist),
            repeat=1,
            min_time=0.0,
        )
        rows.append({"name": f"{label}, 1 min, {len(pieces)} segments", "cpp_s": cpp, "numpy_s": num, "loop_s": loop})

    # Selection kernels alone (join costs + Viterbi) through their bindings.
    rng = np.random.default_rng(0)
    K = db.n_pcs
    samples = [rng.normal(size=(len(p.cands), 3 * K)) for p in pieces]
    unary = [p.costs for p in pieces]

    def cpp_select():
        pairs = [_core.join_costs(samples[j - 1], samples[j], 1.0 / (3 * K)).ravel() for j in range(1, len(pieces))]
        _core.viterbi(np.concatenate(unary), np.array([len(u) for u in unary], np.int32), np.concatenate(pairs))

    def num_select():
        pairs = [R.join_costs(samples[j - 1], samples[j], 1.0 / (3 * K)) for j in range(1, len(pieces))]
        R.viterbi(unary, pairs)

    rows.append(
        {
            "name": f"join costs + Viterbi kernels, {len(pieces)} segments [oracle, vectorised per step]",
            "cpp_s": best_time(cpp_select),
            "numpy_s": best_time(num_select, repeat=3),
        }
    )

    # Warping: every chosen segment's C1 warp at its output frames.
    lo = R.frame_ranges(b, 300.0)
    t_all = b[0] + np.arange(lo[-1]) / 300.0
    jobs = []
    for p in pieces:
        x = b[p.first : p.first + p.len + 1]
        y = ref_ix.source_knots(int(p.cands[0]))
        jobs.append((x, y, t_all[lo[p.first] : lo[p.first + p.len]]))

    def cpp_warp():
        for x, y, t in jobs:
            _core.warp(1, x, y, t)

    def num_warp():
        for x, y, t in jobs:
            R.warp(1, x, y, t)

    rows.append(
        {
            "name": f"warping (C1), {len(jobs)} segments, 1 min [oracle, vectorised per segment]",
            "cpp_s": best_time(cpp_warp),
            "numpy_s": best_time(num_warp, repeat=3),
        }
    )

    # Blending.
    first = np.array([p.first for p in pieces], np.int32)
    length = np.array([p.len for p in pieces], np.int32)
    codes = np.array([list(p.codes) + [0] * (3 - p.len) for p in pieces], np.uint8)
    trajs = [rng.normal(size=(lo[f + n] - lo[f], K)) for f, n in zip(first, length)]
    rows.append(
        {
            "name": f"blending, {len(pieces)} segments, 1 min, {K} PCs",
            "cpp_s": best_time(lambda: _core.blend(b, 300.0, first, length, codes, trajs)),
            "numpy_s": best_time(lambda: V.blend(b, 300.0, first, length, codes, trajs), repeat=3),
            "loop_s": best_time(lambda: R.blend(b, 300.0, first, length, codes, trajs), repeat=2),
        }
    )

    x = rng.normal(size=(int(lo[-1]), K))
    lam = _core.min_jerk_lambda(12.0, 300.0)
    rows.append(
        {
            "name": "minimum-jerk smoothing, 1 min, 20 PCs (scipy solveh_banded)",
            "cpp_s": best_time(lambda: _core.min_jerk(x, lam)),
            "numpy_s": best_time(lambda: V.min_jerk(x, lam), repeat=5),
            "loop_s": best_time(lambda: R.min_jerk(x, lam), repeat=1, min_time=0.0),
        }
    )

    # The whole generator, one C++ call, unit selection alone (no model), against the
    # vectorised baseline and the loop oracle.
    for label, timing, options, rid in [
        ("one sentence (3 s)", utterance(3.0, 2), {}, None),
        ("10 s", utterance(10.0, 3), {}, "generator_10s"),
        ("10 s, dp", utterance(10.0, 3), {"selection": "dp"}, None),
        ("one minute", minute, {}, None),
        ("one minute, original c0", minute, {"selection": "original", "warp": "c0"}, None),
        ("one minute, kbest + smoothing", minute, {"smooth_hz": 12.0}, None),
    ]:
        g = G.Generator(db, **options)
        ids, b = G.parse_timing(timing)
        cpp = best_time(lambda: g.generate_arrays(ids, b))
        big = timing is minute
        num = best_time(
            lambda: V.generate(
                ref_ix, ids, b, g.substitute, g.options, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE
            ),
            repeat=3,
        )
        loop = best_time(
            lambda: R.generate(
                ref_ix, ids, b, g.substitute, g.options, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE
            ),
            repeat=1 if big else 3,
            min_time=0.0 if big else 0.05,
        )
        sel = g.options.selection.name
        row = {"name": f"generator {sel}, {label}, {len(ids)} phones", "cpp_s": cpp, "numpy_s": num, "loop_s": loop}
        if rid:
            row["id"] = rid
        rows.append(row)

    # The learned sliding-window model (the shipped model's windows and size, random weights,
    # this database's PCs), alone and blended into the generator at the default weight.
    model = random_model(db.n_pcs)
    ids, b = G.parse_timing(utterance(10.0, 3))
    native = model.native()
    rows.append(
        {
            "name": f"sliding-window model, 10 s, {len(ids)} phones, hidden {model.w1.shape[1]}, {db.n_pcs} PCs",
            "cpp_s": best_time(lambda: native.blend(ids, b, 300.0)),
            "numpy_s": best_time(lambda: model.predict_arrays(ids, b), repeat=3),
        }
    )
    g = G.Generator(db, model=model)
    rows.append(
        {
            "name": f"generator {g.options.selection.name} + model {g.model_weight:g}, 10 s, {len(ids)} phones",
            "cpp_s": best_time(lambda: g.generate_arrays(ids, b)),
            "numpy_s": best_time(
                lambda: (
                    V.generate(
                        ref_ix, ids, b, g.substitute, g.options, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE
                    ),
                    model.predict_arrays(ids, b),
                ),
                repeat=3,
            ),
        }
    )
    return rows


def random_model(n_pcs: int, seed: int = 0) -> SW.MLPModel:
    """An MLP of the shipped model's shape (windows, hidden units) with random weights."""
    rng = np.random.default_rng(seed)
    c, h = SW.CHOSEN_CONFIG, SW.CHOSEN_TRAINING["hidden"]
    d, o = c.n_features, len(c.output_offsets) * n_pcs
    f = np.float32
    return SW.MLPModel(
        c,
        n_pcs,
        x_mean=np.zeros(d, f),
        x_scale=np.ones(d, f),
        w1=rng.normal(scale=(2 / d) ** 0.5, size=(d, h)).astype(f),
        b1=rng.normal(scale=0.1, size=h).astype(f),
        w2=rng.normal(scale=h**-0.5, size=(h, o)).astype(f),
        b2=np.zeros(o, f),
        y_mean=np.zeros(o, f),
        y_scale=1.0,
    )
