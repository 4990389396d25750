import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import needs_tracking

from thinkhead_native import facemesh, phones
from thinkhead_native.build.builder import SentenceInput, assemble, tidy_phones
from thinkhead_native.build_db import main
from thinkhead_native.errors import InputError
from thinkhead_native.motion.database import MotionDatabase


def test_tidy_phones_fills_gaps_merges_silence_and_clips():
    seq = [("SIL", 0.0, 0.3), ("SIL", 0.3, 0.5), ("B", 0.55, 0.6), ("IH", 0.6, 0.7), ("SIL", 0.7, 9.0)]
    out = tidy_phones(seq, 1.0)
    assert [p for p, _, _ in out] == ["SIL", "B", "IH", "SIL"]
    assert out[0] == ("SIL", 0.0, 0.55)  # merged, and the gap before B is silence
    assert out[-1][2] == 1.0
    assert all(a[2] == b[1] for a, b in zip(out, out[1:]))


def test_tidy_phones_adds_silence_at_the_ends():
    out = tidy_phones([("B", 0.1, 0.2), ("AA", 0.2, 0.4)], 0.6)
    assert [p for p, _, _ in out] == ["SIL", "B", "AA", "SIL"]
    with pytest.raises(InputError, match="starts in speech"):
        tidy_phones([("B", 0.0, 0.2), ("SIL", 0.2, 0.4)], 0.4)


def _fake_sentence(rng, sid, seq, fps=25.0):
    n = 60
    base = rng.normal(size=(facemesh.N_POINTS, 3)).astype(np.float32) * 30
    jaw = np.zeros((facemesh.N_POINTS, 3), np.float32)
    jaw[list(facemesh.LIPS), 1] = -1.0
    open_ = np.sin(np.linspace(0, 6, n)) ** 2 * 8
    pts = base + open_[:, None, None] * jaw + rng.normal(size=(n, facemesh.N_POINTS, 3)).astype(np.float32) * 0.01
    dur = (n - 1) / fps
    step = dur / (len(seq) + 2)
    timing = [("SIL", 0.0, step)] + [(p, step * (i + 1), step * (i + 2)) for i, p in enumerate(seq)]
    timing.append(("SIL", step * (len(seq) + 1), dur))
    return SentenceInput(sid, fps, pts, np.ones(n, bool), timing)


def test_assemble_builds_a_consistent_database(rng, tmp_path):
    sents = [_fake_sentence(rng, f"s{i}", "B IH N B L UW".split()) for i in range(3)]
    db = assemble(sents, "mesh", 0.99)
    assert db.n_points == 468 and len(db.triangles) == 852
    assert db.n_pcs >= 1
    # 8 phones a sentence: 8 mono-, 7 di-, 6 triphones each.
    assert db.level_counts() == {"monophones": 24, "diphones": 21, "triphones": 18}
    db18 = assemble(sents, "18", 0.99)
    assert db18.n_points == 18 and len(db18.triangles) == 0
    assert list(db18.point_ids) == list(facemesh.MARKERS_18)
    db.save(tmp_path / "a.thdb")
    assert MotionDatabase.load(tmp_path / "a.thdb").phones_present == {"SIL", "B", "IH", "N", "L", "UW"}


def test_assemble_refuses_mixed_rates_and_unknown_marker_sets(rng):
    a = _fake_sentence(rng, "a", ["B"])
    b = _fake_sentence(rng, "b", ["B"], fps=30.0)
    with pytest.raises(InputError, match="frame rates"):
        assemble([a, b])
    with pytest.raises(InputError, match="unknown marker set"):
        assemble([a], marker_set="42")
    with pytest.raises(InputError, match="no usable"):
        assemble([])


def test_cli_bad_corpus_is_one_line_and_exit_1(tmp_path, capsys):
    assert main([str(tmp_path / "nothing"), "-o", str(tmp_path / "x.thdb")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such corpus directory" in err[0]
    assert not (tmp_path / "x.thdb").exists()


@needs_tracking
@pytest.mark.corpus
@pytest.mark.slow
def test_build_from_real_sentences(corpus_dir, tmp_path):
    ids = corpus_dir.joinpath("ids.txt").read_text().split()[:4]
    (tmp_path / "ids.txt").write_text("\n".join(ids))
    (tmp_path / "ex.txt").write_text(ids[3])
    out = tmp_path / "db.thdb"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "thinkhead_native.build_db",
            str(corpus_dir),
            "-o",
            str(out),
            "--ids",
            str(tmp_path / "ids.txt"),
            "--exclude",
            str(tmp_path / "ex.txt"),
            "--jobs",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "sentences used" in r.stdout
    db = MotionDatabase.load(out)
    assert set(db.sentence_ids) <= set(ids[:3]) and ids[3] not in db.sentence_ids
    assert db.texture is not None and db.uv.shape == (468, 2)
    assert db.ref_stable is not None and db.meta["mm_per_px"] > 0
    # GRID sentences start with a command word: bin, lay, place or set.
    assert {"B", "L", "P", "S"} & db.phones_present
    assert db.meta["build_report"]["sentences_used"] == len(db.sentence_ids)
    info = subprocess.run(
        [sys.executable, "-m", "thinkhead_native.db_info", str(out), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert info.returncode == 0, info.stderr
    s = json.loads(info.stdout)
    assert s["sentences"] == len(db.sentence_ids) and s["entries"]["triphones"] > 0
    assert 0.99 <= s["variance_explained_total"] <= 1.0
    assert phones.SIL in s["phones_covered"]


@pytest.mark.corpus
def test_build_from_motion_capture_markers(corpus_dir, tmp_path):
    """Marker CSV files (time, x y z per marker) enter at the marker-trajectory step; the
    sound comes from audio/<id>.wav and the transcript from align/<id>.align."""
    ids = corpus_dir.joinpath("ids.txt").read_text().split()[:2]
    corpus = tmp_path / "mocap"
    for d in ("markers", "audio", "align"):
        (corpus / d).mkdir(parents=True)
    rng = np.random.default_rng(3)
    for sid in ids:
        subprocess.run(
            [
                "ffmpeg",
                "-v",
                "error",
                "-i",
                str(corpus_dir / "video" / f"{sid}.mp4"),
                "-ac",
                "1",
                "-ar",
                "16000",
                str(corpus / "audio" / f"{sid}.wav"),
            ],
            check=True,
        )
        (corpus / "align" / f"{sid}.align").write_bytes((corpus_dir / "align" / f"{sid}.align").read_bytes())
        t = np.arange(75) / 25.0
        base = rng.normal(size=(10, 3)) * 20
        motion = np.sin(2 * np.pi * 3 * t)[:, None, None] * rng.normal(size=(1, 10, 3))
        pts = base + motion
        rows = ["time," + ",".join(f"m{j}_{a}" for j in range(10) for a in "xyz")]
        rows += [f"{ti:.4f}," + ",".join(f"{v:.4f}" for v in p.ravel()) for ti, p in zip(t, pts)]
        (corpus / "markers" / f"{sid}.csv").write_text("\n".join(rows) + "\n")
    (corpus / "ids.txt").write_text("\n".join(ids) + "\n")
    out = tmp_path / "mocap.thdb"
    assert main([str(corpus), "-o", str(out), "--jobs", "1"]) == 0
    db = MotionDatabase.load(out)
    assert db.n_points == 10 and len(db.triangles) == 0 and db.meta["marker_set"] == "custom"
    assert db.n_sentences == 2 and db.texture is None
    assert db.level_counts()["triphones"] > 0
