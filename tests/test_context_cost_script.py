"""docs/evaluation/context_cost.py (the graded context cost's measurement) runs: its variants
parse into options and tables, and its paired timing runs, on a small synthetic database."""

import importlib.util
from pathlib import Path

import numpy as np
import synth

from thinkhead_native import articulation
from thinkhead_native.motion import generator as G

SCRIPT = Path(__file__).resolve().parents[1] / "docs" / "evaluation" / "context_cost.py"


def _load():
    spec = importlib.util.spec_from_file_location("context_cost", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_variants_parse_into_options_and_tables(capsys):
    cc = _load()
    label, fields, table = cc.parse_variant("g:context_cost=graded,saturation=0.15,w_context=8,w_context2=2")
    assert label == "g" and fields == {"context_cost": "graded", "w_context": 8.0, "w_context2": 2.0}
    np.testing.assert_array_equal(table, articulation.context_distance(0.15))
    assert not np.array_equal(table, G.CONTEXT_DISTANCE)
    _, _, default = cc.parse_variant("v:context_cost=viseme")
    np.testing.assert_array_equal(default, G.CONTEXT_DISTANCE)
    with cc.distance_table(table):
        assert G.CONTEXT_DISTANCE is table
    np.testing.assert_array_equal(G.CONTEXT_DISTANCE, articulation.CONTEXT_DISTANCE)

    db = synth.make_db(synth.grid_sentences(100, seed=5), k=3)
    variants = [cc.parse_variant(v) for v in ("v:context_cost=viseme,w_context=4,w_context2=0", "g:")]
    cc.time_variants(db, variants, max_level=1, repeats=2)
    out = capsys.readouterr().out
    assert "| v |" in out and "| g |" in out and "CPU ms per 10 s" in out
