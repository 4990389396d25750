"""The measurement scripts of docs/free_text/ run (on a small synthetic database), so that a
change of the package's layout or API does not silently break the documented commands."""

import importlib.util
import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from synth import GRIDLIKE, make_db

from thinkhead_native.motion.generator import Generator

SCRIPTS = Path(__file__).resolve().parents[1] / "docs" / "free_text"


def load(name):
    sys.path.insert(0, str(SCRIPTS))
    try:
        spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(SCRIPTS))


@pytest.fixture(scope="module")
def db():
    db = make_db(GRIDLIKE * 4, noise=0.02)
    db.point_ids = np.array([13, 14, 61, 291, 0, 1], np.int32)  # Face Mesh ids: the lips are measured
    return db


def test_recorded_timing_is_the_sentence_and_misses_the_exact_level(db):
    car = load("context_and_r")
    timing = car.recorded_timing(db, 0)
    assert [p for p, _, _ in timing] == GRIDLIKE[0][0]
    # The sentence is in the database three more times with the same float32 times: unstretched
    # they would all be "exact" matches; stretched by 1e-6 none is.
    exact = [(p, float(db.phone_start[i]), float(db.phone_end[i])) for i, (p, _, _) in enumerate(timing)]
    g = Generator(db, exclude=["s0"], max_level=1)
    assert all(c.served_by == "monophone-exact" for c in g.generate(exact).coverage)
    assert not any(c.served_by.endswith("-exact") for c in g.generate(timing).coverage)


def test_context_and_r_prints_its_tables(db, monkeypatch, tmp_path, capsys):
    car = load("context_and_r")
    monkeypatch.setattr(car, "MotionDatabase", type("Load", (), {"load": staticmethod(lambda: db)}))
    car.main(str(tmp_path / "out.json"))
    out = capsys.readouterr().out
    rows = json.loads((tmp_path / "out.json").read_text())
    assert len(rows) == db.n_sentences and set(rows[0]) == {"id", *car.CONFIGS}
    for name in car.CONFIGS:
        assert f"| {name} |" in out
    # Every sentence is in the database 4 times: held out, its copies serve it at every level.
    assert all(r["default"]["pc1_r_speech"] > 0.9 and r["default"]["sides"] == 1.0 for r in rows)


def test_unseen_words_runs_on_given_word_groups(db):
    uw = load("unseen_words")
    words = {}
    for i, sid in enumerate(db.sentence_ids):
        end = float(db.phone_end[db.phone_offsets[i + 1] - 1])
        words[sid] = [(end * k / 6, end * (k + 1) / 6, f"w{k}{i % 3}") for k in range(6)]
    held = [sid for sid, ws in words.items() if ws[3][2] == "w31"]
    rows = uw.run(db, words, "letter", [held])
    assert [r["id"] for r in rows] == held and len(held) == 4
    for r in rows:
        assert r["word"] == "w31" and math.isfinite(r["word_sides"]) and sum(r["word_levels"].values()) > 0
        assert math.isfinite(r["pc1_r_word"]) and math.isfinite(r["lip_r_speech"])
