"""Held-out protocols inside one database (evaluate.heldout, `evaluate --folds-by`)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import synth

from thinkhead_native.errors import InputError
from thinkhead_native.evaluate import heldout as H
from thinkhead_native.evaluate.__main__ import main as evaluate_main
from thinkhead_native.motion import sliding_window as sw
from thinkhead_native.motion.generator import GeneratorOptions

SMALL = {"hidden": 8, "epochs": 1}


@pytest.fixture(scope="module")
def db():
    return synth.make_db(synth.grid_sentences(24, seed=6), k=4, noise=0.02)


def fake_words(db):
    """Six words a sentence; the 'letter' slot takes one of three letters by sentence index."""
    return {
        sid: [(0.1 * j, 0.1 * j + 0.3, f"w{j}") if j != 3 else (0.5, 0.8, "abc"[i % 3]) for j in range(6)]
        for i, sid in enumerate(db.sentence_ids)
    }


def test_folds_of_a_slot_hold_out_every_sentence_with_its_word(db):
    words = fake_words(db)
    folds = H.heldout_folds(db, "letter", words)
    assert [label for label, _ in folds] == ["a", "b", "c"]
    for label, ids in folds:
        assert ids and all(words[sid][3][2] == label for sid in ids)
    assert sorted(sid for _, ids in folds for sid in ids) == sorted(db.sentence_ids)
    assert len(H.heldout_folds(db, "sentence")) == 10
    with pytest.raises(InputError, match="needs the corpus"):
        H.heldout_folds(db, "digit", None)
    with pytest.raises(InputError, match="must be one of"):
        H.heldout_folds(db, "vowel", words)


def test_each_fold_model_and_index_leave_the_fold_out(db, monkeypatch):
    trained = []
    real = sw.train_model

    def spy(db_, exclude=(), **kw):
        model = real(db_, exclude=exclude, **kw)
        trained.append((set(exclude), model.trained_on))
        return model

    monkeypatch.setattr(sw, "train_model", spy)
    rows = H.run_heldout(db, "letter", words=fake_words(db), training=SMALL)
    assert len(trained) == 3 and all(not (held & seen) for held, seen in trained)
    assert sorted(r["id"] for r in rows) == sorted(db.sentence_ids)
    for r in rows:
        assert set(r["unit"]) == {"pc1", "lip", "word_pc1", "word_lip"}
        assert np.isfinite(r["unit"]["pc1"]) and np.isfinite(r["blend"]["pc1"])
    # the blend is a different synthesis from unit selection; without the model they are one
    assert any(abs(r["unit"]["pc1"] - r["blend"]["pc1"]) > 1e-6 for r in rows)
    alone = H.run_heldout(db, "letter", GeneratorOptions(w_model=0.0), words=fake_words(db))
    pc1 = lambda r, m: (r[m]["pc1"], r[m]["word_pc1"])  # noqa: E731 (lip R is NaN: no lip points here)
    assert all(pc1(r, "unit") == pc1(r, "blend") for r in alone)
    assert [pc1(r, "unit") for r in alone] == [pc1(r, "unit") for r in rows]
    text = H.format_heldout("letter", rows, 0.6)
    assert "| unit selection |" in text and "word PC1 R" in text


def test_grid_words_reads_the_corpus_alignments(tmp_path):
    (tmp_path / "align").mkdir()
    (tmp_path / "align" / "a1.align").write_text(
        "0 10000 sil\n10000 20000 bin\n20000 30000 blue\n30000 40000 at\n40000 50000 f\n"
        "50000 60000 two\n60000 70000 now\n70000 80000 sil\n"
    )
    (tmp_path / "align" / "a2.align").write_text("0 10000 sil\n10000 20000 bin\n")
    words = H.grid_words(tmp_path, ["a1", "a2", "a3"])
    assert list(words) == ["a1"] and words["a1"][3] == (1.6, 2.0, "f")


def test_evaluate_folds_by_command(tmp_path, db, capsys, monkeypatch):
    db.save(tmp_path / "d.thdb")
    monkeypatch.setattr(H.sw, "CHOSEN_TRAINING", {**sw.CHOSEN_TRAINING, **SMALL})
    out = tmp_path / "h.json"
    argv = ["--corpus", str(tmp_path), "--db", str(tmp_path / "d.thdb"), "--folds-by", "sentence", "--json", str(out)]
    assert evaluate_main(argv) == 0
    assert "held out by sentence" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["folds_by"] == "sentence" and len(doc["sentences"]) == db.n_sentences
    assert set(doc["summary"]) == {"unit", "blend"}


def test_fold_models_are_cached_per_training_setting(db, tmp_path, monkeypatch):
    monkeypatch.setenv("THINKHEAD_CACHE", str(tmp_path))
    held = list(db.sentence_ids[:3])
    samples = H.LazySamples(db)
    files = lambda: sorted((tmp_path / "folds").iterdir())  # noqa: E731
    H.fold_model(db, held, samples, SMALL, cache=True)
    assert len(files()) == 1
    logs: list[str] = []
    H.fold_model(db, held, samples, {**SMALL, "identity_half_s": None}, cache=True, log=logs.append)
    assert len(files()) == 2 and not logs  # another training setting: trained and cached anew
    # A setting that is None (off) keys as a training from before the setting existed.
    before = {k: v for k, v in sw.CHOSEN_TRAINING.items() if k != "identity_half_s"}
    monkeypatch.setattr(sw, "CHOSEN_TRAINING", before)
    model = H.fold_model(db, held, samples, SMALL, cache=True, log=logs.append)
    assert len(files()) == 2 and logs and "from the cache" in logs[0]
    assert model.trained_on == frozenset(db.sentence_ids) - set(held)
