"""GeneratorOptions: one definition (the C++ struct, bound once), used the same everywhere:
defaults, validation naming the field, repr round trip, pickling, equality, the users."""

from __future__ import annotations

import argparse
import copy
import math
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
import synth

import thinkhead_native as tn
from thinkhead_native import _core, run
from thinkhead_native.errors import InputError
from thinkhead_native.evaluate import protocol as E
from thinkhead_native.motion import generator as G
from thinkhead_native.motion.stream import MotionStream
from thinkhead_native.reference import generator as R

FIELDS = [
    "selection",
    "warp",
    "k",
    "cap",
    "exact_tol",
    "tau",
    "w_cont",
    "w_join",
    "max_level",
    "context_cost",
    "w_context",
    "w_context2",
    "smooth_hz",
    "dp_lag",
    "w_model",
    "model_gate",
    "join_mode",
    "join_s",
]


@pytest.fixture(scope="module")
def db():
    return synth.make_db(synth.grid_sentences(30, seed=4), k=5, noise=0.02)


def test_the_defaults_are_the_evaluated_ones():
    # docs/evaluation.md chose these; cpp/generator_options.h holds them, nothing else does.
    o = tn.GeneratorOptions()
    assert tn.GeneratorOptions is G.GeneratorOptions is _core.GeneratorOptions
    assert list(o.to_dict()) == FIELDS
    assert o.to_dict() == {
        "selection": "kbest",
        "warp": "c1",
        "k": 20,
        "cap": 40,
        "exact_tol": 0.0,
        "tau": 0.02,
        "w_cont": 1.0,
        "w_join": 1.0,
        "max_level": 3,
        "context_cost": "graded",
        "w_context": 8.0,
        "w_context2": 2.0,
        "smooth_hz": 0.0,
        "dp_lag": 16,
        "w_model": 0.6,
        "model_gate": 0.5,
        "join_mode": 1,
        "join_s": 0.06,
    }
    assert o.selection == _core.Selection.kbest and o.warp == _core.Warp.c1
    o.validate()
    o.validate(300.0)
    for name in FIELDS:  # each field documents itself, and the class lists them with their defaults
        assert getattr(tn.GeneratorOptions, name).__doc__
        assert f"  {name} (" in tn.GeneratorOptions.__doc__


def test_every_user_starts_from_the_same_defaults(db):
    default = tn.GeneratorOptions()
    gen = G.Generator(db)
    assert gen.options == default
    assert MotionStream(gen).options == default
    assert E.Options().generator == default
    assert G.options_from_flags(run.parser().parse_args(["hello"])) == default
    with tn.TalkingHead(db) as head:
        assert head.generator.options == default and head.motion_stream().options == default
    # The numpy reference's default is the same object's, and so is what the C++ job runs.
    timing = synth.timing_of(*synth.grid_sentences(1, seed=3)[0])
    ids, b = G.parse_timing(timing)
    ref = R.generate(R.Index(db), ids, b, gen.substitute, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE)
    raw = gen.index.generate(ids, b, gen.substitute, default, viseme=G.VISEME_TABLE, distance=G.CONTEXT_DISTANCE)
    np.testing.assert_array_equal(ref["chosen"], raw["chosen"])
    np.testing.assert_array_equal(raw["pcs"], gen.generate(timing).pcs300)


BAD = {
    "selection": _core.Selection(7),
    "warp": _core.Warp(-1),
    "k": 0,
    "cap": -3,
    "exact_tol": -0.01,
    "tau": 0.0,
    "w_cont": math.nan,
    "w_join": -1.0,
    "max_level": 4,
    "context_cost": _core.ContextCost(5),
    "w_context": math.inf,
    "w_context2": -1.0,
    "smooth_hz": -2.0,
    "dp_lag": -1,
    "w_model": 1.2,
    "model_gate": -0.1,
    "join_mode": 3,
    "join_s": math.nan,
}


@pytest.mark.parametrize("name", FIELDS)
def test_validate_names_the_field_and_its_range(name):
    o = tn.GeneratorOptions(**{name: BAD[name]})
    with pytest.raises(ValueError, match=rf"^GeneratorOptions\.{name} must be .+, got ") as err:
        o.validate()
    assert "\n" not in str(err.value)
    # and the Python users turn it into one InputError line
    with pytest.raises(InputError, match=rf"^GeneratorOptions\.{name} must be"):
        G.options_from(o)


def test_smoothing_is_checked_against_the_rate():
    o = tn.GeneratorOptions(smooth_hz=150.0)
    o.validate()  # no rate: any finite cutoff >= 0
    with pytest.raises(ValueError, match=r"smooth_hz must be 0 \(off\) or a cutoff in Hz below 150.0"):
        o.validate(300.0)
    o.replace(smooth_hz=149.9).validate(300.0)


def test_values_are_typed_and_enums_take_their_names():
    o = tn.GeneratorOptions(selection="dp", warp=_core.Warp.c0, k=np.int64(3), tau=np.float32(0.5), cap=7)
    assert (o.selection, o.warp, o.k, o.cap) == (_core.Selection.dp, _core.Warp.c0, 3, 7)
    assert type(o.k) is int and type(o.tau) is float and o.tau == 0.5
    o.selection = "original"
    o.w_join = 2  # an int is a number
    assert o.selection == _core.Selection.original and o.w_join == 2.0
    for kw, match in [
        ({"selection": "best"}, "selection must be one of original, dp, kbest, got 'best'"),
        ({"selection": 1}, "selection must be one of"),
        ({"warp": "C1"}, "warp must be one of c0, c1"),
        ({"k": 2.0}, "k must be an integer, got 2.0"),
        ({"k": True}, "k must be an integer"),
        ({"k": 2**40}, "k must be an integer in the int range"),
        ({"tau": "0.1"}, "tau must be a number, got '0.1'"),
        ({"tau": None}, "tau must be a number"),
    ]:
        with pytest.raises(ValueError, match=match):
            tn.GeneratorOptions(**kw)
    with pytest.raises(TypeError, match="GeneratorOptions has no option 'smooth' .options: selection, warp"):
        tn.GeneratorOptions(smooth=3.0)
    with pytest.raises(TypeError):
        tn.GeneratorOptions("dp")  # keywords only
    with pytest.raises(ValueError, match="k must be an integer"):
        o.k = "3"


@pytest.mark.parametrize(
    "changes",
    [
        {},
        {"selection": "dp", "warp": "c0", "k": 1, "cap": 1000},
        {"tau": 0.1 + 0.2, "exact_tol": 1e-05, "w_cont": 1e300, "w_join": 5e-324},
        {"smooth_hz": 12.5, "max_level": 1, "w_context": 0.0, "dp_lag": 0},
        {"w_context": math.inf, "selection": _core.Selection(9)},
    ],
)
def test_repr_round_trips_and_copies_are_equal(changes):
    o = tn.GeneratorOptions(**changes)
    text = repr(o)
    assert text.startswith("GeneratorOptions(selection=") and "\n" not in text
    back = eval(text, {"GeneratorOptions": tn.GeneratorOptions, "Selection": _core.Selection})
    assert back == o and not (back != o) and repr(back) == text
    for c in (pickle.loads(pickle.dumps(o)), copy.copy(o), copy.deepcopy(o), o.replace()):
        assert c == o and c is not o
    assert o.to_dict() == back.to_dict()


def test_equality_and_replace():
    a = tn.GeneratorOptions()
    b = a.replace(k=5)
    assert a != b and b == tn.GeneratorOptions(k=5) and a.k == 20  # replace copies
    assert a != "GeneratorOptions()" and a != a.to_dict()
    assert tn.GeneratorOptions(exact_tol=0.0) == tn.GeneratorOptions(exact_tol=-0.0)
    assert tn.GeneratorOptions(tau=math.nan) != tn.GeneratorOptions(tau=math.nan)  # as floats compare
    with pytest.raises(TypeError):
        hash(a)  # mutable: not hashable


def _echo(options):
    return options, repr(options)


def test_options_cross_process_boundaries():
    grid = [o.generator for o in E.OPTION_GRID[:4]]
    with ProcessPoolExecutor(1) as pool:
        back = list(pool.map(_echo, grid))
    assert [b for b, _ in back] == grid and [r for _, r in back] == [repr(g) for g in grid]


def test_flags_read_their_help_and_defaults_from_the_options():
    ap = argparse.ArgumentParser()
    G.add_option_flags(ap, ["selection", "k", "smooth_hz"])
    text = " ".join(ap.format_help().split())
    assert "--selection {original,dp,kbest}" in text and "--smooth SMOOTH" in text and "--cap" not in text
    assert "kbest: candidates averaged (>= 1) (default 20)" in text
    assert "(default kbest)" in text
    with pytest.raises(SystemExit):
        ap.parse_args(["--k", "0"])
    help_run = " ".join(run.parser().format_help().split())
    assert "(default kbest)" in help_run and "(default 20)" in help_run and "--w-context" in help_run
