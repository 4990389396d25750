"""A corpus of videos with plain transcripts (text/<id>.txt) builds like GRID's layout."""

import subprocess
import sys

import pytest

from thinkhead_native.build.alignment import check_transcripts, transcript_path
from thinkhead_native.build.corpus import corpus_ids
from thinkhead_native.build_db import main
from thinkhead_native.errors import InputError
from thinkhead_native.motion.database import MotionDatabase

# GRID sentences whose letters are said as the CMU lexicon says them (not "a" or "zed")
IDS = ("bbaf2n", "bbal7s", "bbbs4n", "bbie8n", "bbir6n", "bbwg1s")
TEXTS = (
    "Bin blue at F two now.",
    "Bin blue at L, seven soon.",
    "Bin blue by S four now.",
    "Bin blue in E eight now.",
    "Bin blue in R six now.",
    "Bin blue with G one soon.",
)


def _plain_corpus(root, corpus_dir, ids=IDS, texts=TEXTS):
    (root / "video").mkdir(parents=True)
    (root / "text").mkdir()
    for sid, text in zip(ids, texts):
        (root / "video" / f"{sid}.mp4").symlink_to(corpus_dir / "video" / f"{sid}.mp4")
        (root / "text" / f"{sid}.txt").write_text(text + "\n")
    return root


def test_ids_come_from_the_transcripts_without_an_ids_file(tmp_path):
    (tmp_path / "text").mkdir()
    for sid in ("b2", "a1"):
        (tmp_path / "text" / f"{sid}.txt").write_text("Hello there.\n")
    assert corpus_ids(tmp_path) == ["a1", "b2"]
    assert transcript_path(tmp_path, "a1") == tmp_path / "text" / "a1.txt"
    assert check_transcripts(tmp_path, ["a1", "b2"]) == 2


def test_a_word_the_lexicon_cannot_pronounce_is_one_line_naming_file_and_word(tmp_path, capsys):
    (tmp_path / "text").mkdir()
    (tmp_path / "video").mkdir()
    (tmp_path / "text" / "s1.txt").write_text("Hello there.\n")
    (tmp_path / "text" / "s2.txt").write_text("The glorptastic cat sat.\n")
    with pytest.raises(InputError, match=r"s2.txt: cannot pronounce 'glorptastic'"):
        check_transcripts(tmp_path, ["s1", "s2"])
    assert main([str(tmp_path), "-o", str(tmp_path / "db.thdb")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "text/s2.txt" in err[0] and "'glorptastic'" in err[0]
    (tmp_path / "text" / "s2.txt").write_text("It costs 25 dollars.\n")
    with pytest.raises(InputError, match=r"s2.txt: cannot pronounce '25'.*spell numbers"):
        check_transcripts(tmp_path, ["s1", "s2"])


@pytest.mark.corpus
@pytest.mark.slow
def test_build_and_evaluate_from_plain_transcripts(corpus_dir, tmp_path):
    corpus = _plain_corpus(tmp_path / "mine", corpus_dir)
    out = tmp_path / "mine.thdb"
    r = subprocess.run(
        [sys.executable, "-m", "thinkhead_native.build_db", str(corpus), "-o", str(out), "--jobs", "1"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    db = MotionDatabase.load(out)
    assert len(db.sentence_ids) >= len(IDS) - 1 and set(db.sentence_ids) <= set(IDS)
    # the transcripts' own words: "with" (W IH DH) and "seven" (S EH V AH N) came through the lexicon
    assert {"W", "DH", "V", "B", "UW"} <= db.phones_present
    # the new database speaks free text
    video = tmp_path / "hello.mp4"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "thinkhead_native.run",
            "Hello, how are you?",
            "--db",
            str(out),
            "--face",
            "mask",
            "-o",
            str(video),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert video.stat().st_size > 0
    # the held-out evaluation runs over the same plain corpus
    r = subprocess.run(
        [sys.executable, "-m", "thinkhead_native.evaluate", "--corpus", str(corpus), "--folds", "2", "--jobs", "1"],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert "PC1" in r.stdout or "pc1" in r.stdout.lower()
