"""The coverage report: the context-match logic on small hand-made cases, on a synthetic
database through the generator, and the real command (Festival, the shipped database)."""

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
from synth import make_db

from thinkhead_native import coverage, phones
from thinkhead_native.errors import InputError
from thinkhead_native.motion.generator import Generator

needs_festival = pytest.mark.skipif(shutil.which("festival") is None, reason="festival is not installed")


def ids(text):
    return np.array([phones.PHONE_ID[p] for p in text.split()], np.uint8)


# Two recorded sentences; global phone indices in brackets:
#   s0: SIL(0) B(1) AA(2) T(3) SIL(4)        s1: SIL(5) M(6) AA(7) K(8) SIL(9)
DB_PHONES = ids("SIL B AA T SIL SIL M AA K SIL")
DB_OFFSETS = np.array([0, 5, 10], np.int64)
# Entries (seg_* rows) by their first phone: 0 mono AA of s0, 1 mono AA of s1, 2 triphone SIL-B+AA,
# 3 triphone AA-T+SIL, 4 triphone B-AA+T, 5 diphone B-AA, 6 diphone AA-K, 7 mono SIL (s0 start).
SEG_FIRST = np.array([2, 7, 0, 2, 1, 1, 7, 0], np.int32)


def raw_of(pieces):
    """The generator's report from [(first, len, unit, [entries]), ...] in emission order."""
    chosen, off = [], [0]
    for _, _, _, ents in pieces:
        chosen += ents
        off.append(len(chosen))
    return {
        "piece_first": [p[0] for p in pieces],
        "piece_len": [p[1] for p in pieces],
        "piece_unit": [p[2] for p in pieces],
        "chosen": np.array(chosen, np.int32),
        "chosen_offsets": off,
        "seg_first": SEG_FIRST,
    }


def shares(target, pieces):
    return coverage.context_shares(ids(target), raw_of(pieces), DB_PHONES, DB_OFFSETS)


def test_source_neighbours_are_silence_beyond_each_sentence():
    left, right = coverage.source_neighbours(DB_PHONES, DB_OFFSETS)
    names = lambda a: " ".join(phones.PHONES[i] for i in a)  # noqa: E731
    assert names(left) == "SIL SIL B AA T SIL SIL M AA K"
    assert names(right) == "B AA T SIL SIL M AA K SIL SIL"
    # A sentence that does not start with SIL still gets SIL beyond its edge.
    left, right = coverage.source_neighbours(ids("B AA AA T"), np.array([0, 2, 4]))
    assert left.tolist() == [0, phones.PHONE_ID["B"], 0, phones.PHONE_ID["AA"]]
    assert right.tolist() == [phones.PHONE_ID["AA"], 0, phones.PHONE_ID["T"], 0]


def test_a_triphone_from_the_same_context_matches_on_both_sides():
    # SIL B AA T SIL, served by the recorded triphones themselves.
    left, right, n = shares("SIL B AA T SIL", [(0, 3, 0, [2]), (1, 3, 1, [4]), (2, 3, 2, [3])])
    assert left.tolist() == right.tolist() == [1.0] * 5
    assert n.tolist() == [1] * 5


def test_a_monophone_is_judged_by_its_source_neighbours_viseme_classes():
    # Target P AA D: P is bilabial like B and M, D alveolar like T, not velar like K.
    # Unit 1 (P AA D) split into monophones; AA's left edge is the first AA piece, its right
    # edge the last.
    def case(ents_left, ents_right):
        pieces = [
            (0, 3, 0, [2]),
            (1, 1, 1, [0]),
            (2, 1, 1, ents_left),
            (2, 1, 1, ents_right),
            (3, 1, 1, [0]),
            (2, 3, 2, [3]),
        ]
        left, right, n = shares("SIL P AA D SIL", pieces)
        return left[2], right[2], n[2]

    assert case([0], [0]) == (1.0, 1.0, 2)  # from s0: B _ T, the same classes: both
    assert case([1], [1]) == (1.0, 0.0, 2)  # from s1: M _ K, right is velar: one side
    assert case([0, 1], [0, 1]) == (1.0, 0.5, 4)  # half of the candidates: not matched
    assert coverage.match_class(1.0, 0.5) == "one"
    assert coverage.match_class(0.6, 0.51) == "both"
    assert coverage.match_class(0.5, 0.0) == "none"
    # The right edge is the later piece.
    assert case([1], [0]) == (1.0, 1.0, 2)
    assert case([0], [1]) == (1.0, 0.0, 2)


def test_context_distances_grade_the_source_neighbours():
    from thinkhead_native.articulation import DISTANCE, distance

    pieces = [(0, 3, 0, [2]), (1, 1, 1, [0]), (2, 1, 1, [0, 1]), (2, 1, 1, [1]), (3, 1, 1, [0]), (2, 3, 2, [3])]
    raw = raw_of(pieces)
    left, right = coverage.context_distances(ids("SIL P AA D SIL"), raw, DB_PHONES, DB_OFFSETS)
    # AA: left edge from s0 (B) and s1 (M) against P; right edge from s1 (K) against D.
    assert left[2] == pytest.approx((distance("P", "B") + distance("P", "M")) / 2)
    assert right[2] == pytest.approx(distance("D", "K"))
    # A table of ones on the off-diagonal counts the mismatched phones (not classes).
    ones = 1.0 - np.eye(len(DISTANCE), dtype=np.float32)
    left, right = coverage.context_distances(ids("SIL P AA D SIL"), raw, DB_PHONES, DB_OFFSETS, table=ones)
    assert (left[2], right[2]) == (1.0, 1.0)
    # The recorded triphones themselves: every neighbour the same phone.
    left, right = coverage.context_distances(
        ids("SIL B AA T SIL"), raw_of([(0, 3, 0, [2]), (1, 3, 1, [4]), (2, 3, 2, [3])]), DB_PHONES, DB_OFFSETS
    )
    assert left.tolist() == right.tolist() == [0.0] * 5


def test_the_two_diphones_of_a_split_triphone_make_its_edges():
    # Target B AA K: the diphones B-AA (s0) and AA-K (s1) serve AA, each matching its own side.
    pieces = [(0, 3, 0, [2]), (1, 2, 1, [5]), (2, 2, 1, [6]), (2, 3, 2, [3])]
    left, right, _ = shares("SIL B AA K SIL", pieces)
    assert (left[2], right[2]) == (1.0, 1.0)
    assert coverage.edge_pieces(2, 5, *[raw_of(pieces)[k] for k in ("piece_first", "piece_len", "piece_unit")]) == (
        [1],
        [2],
    )
    # Phone B (own unit 0, position 1 of a triphone from s0) and the edges of the utterance.
    assert (left[0], right[0], left[1], right[1]) == (1.0, 1.0, 1.0, 1.0)
    # K, the middle of unit 2, comes from the triphone AA-T+SIL (entry 3): T's neighbours there,
    # AA and SIL, are K's in the target.
    assert (left[3], right[3]) == (1.0, 1.0)


def test_the_utterance_edge_is_silence_in_the_target():
    # One monophone for a one-phone utterance: the target's neighbours are SIL on both sides;
    # the entry (mono SIL at the start of s0) has SIL before it and B after it.
    left, right, n = shares("SIL", [(0, 1, 0, [7])])
    assert (left[0], right[0], n[0]) == (1.0, 0.0, 1)


def test_edge_pieces_refuses_a_phone_no_piece_covers():
    with pytest.raises(ValueError, match="no piece"):
        coverage.edge_pieces(3, 5, [0, 1], [3, 3], [0, 1])


# ---------------------------------------------------------------- through the generator


def _db():
    return make_db(
        [("SIL B AA T SIL".split(), [0.3, 0.1, 0.15, 0.1, 0.3]), ("SIL M AA K SIL".split(), [0.3, 0.1, 0.15, 0.1, 0.3])]
    )


def _reports(db, text):
    seq = text.split()
    durs = [0.3] + [0.12] * (len(seq) - 2) + [0.3]
    t = np.concatenate([[0], np.cumsum(durs)])
    motion = Generator(db).generate([(p, t[i], t[i + 1]) for i, p in enumerate(seq)])
    return {r.phone if r.phone != "SIL" else f"SIL{i}": r for i, r in enumerate(coverage.phone_reports(motion, db))}


@pytest.mark.parametrize(
    "text, level, match",
    [
        ("SIL B AA T SIL", "triphone", "both"),  # a recorded triphone
        ("SIL M AA T SIL", "diphone", "both"),  # M-AA from s1, AA-T from s0
        ("SIL B AA B SIL", "monophone", "one"),  # B-AA found; AA-B not: AA's right edge is a monophone
        ("SIL T AA B SIL", "monophone", "none"),  # neither diphone: AA from B _ T or M _ K
        ("SIL P AA T SIL", "triphone", "both"),  # P stands in as B, then the triphone B-AA+T
    ],
)
def test_levels_and_context_of_the_centre_phone(text, level, match):
    db = _db()
    rep = _reports(db, text)
    aa = rep["AA"]
    assert (aa.level, aa.match) == (level, match)
    if "P" in rep:
        assert rep["P"].level == "viseme" and rep["P"].substitute == "B"
        assert rep["P"].query_level == "triphone"


def test_totals_count_every_phone_once():
    db = _db()
    reps = list(_reports(db, "SIL T AA B SIL").values()) + list(_reports(db, "SIL P AA T SIL").values())
    t = coverage.totals(reps, speech_only=True)
    assert t["phones"] == 6 == sum(t["levels"].values()) == sum(t["matches"].values())
    assert sum(sum(v.values()) for v in t["level_match"].values()) == 6
    assert t["levels"]["viseme"] == 1 and t["level_match"]["monophone"]["none"] >= 1
    assert coverage.totals(reps, speech_only=False)["phones"] == 10
    assert 0.0 <= t["edge_match"] <= 1.0
    assert coverage.per_phone_levels(reps)["P"] == {"triphone": 0, "diphone": 0, "monophone": 0, "viseme": 1}


# ---------------------------------------------------------------- reading the text


def test_read_lines_takes_a_file_with_comments_or_the_text(tmp_path):
    f = tmp_path / "t.txt"
    f.write_text("# a comment\nHello there.\n\n  # another\nHow are you?\n")
    lines, source = coverage.read_lines(str(f))
    assert lines == [(f"{f}:2", "Hello there."), (f"{f}:5", "How are you?")] and source == str(f)
    assert coverage.read_lines("Hello there.") == ([("text", "Hello there.")], None)
    assert coverage.read_lines("hello") == ([("text", "hello")], None)


@pytest.mark.parametrize(
    "arg, match",
    [
        ("", "empty text"),
        ("   ", "empty text"),
        ("missing.txt", "no such file"),
        ("some/dir/file", "no such file"),
    ],
)
def test_read_lines_errors(arg, match):
    with pytest.raises(InputError, match=match):
        coverage.read_lines(arg)


def test_read_lines_refuses_comment_only_and_binary_files_and_directories(tmp_path):
    (tmp_path / "c.txt").write_text("# nothing\n\n")
    (tmp_path / "b.txt").write_bytes(b"\xff\xfe\x00bad")
    with pytest.raises(InputError, match="no text"):
        coverage.read_lines(str(tmp_path / "c.txt"))
    with pytest.raises(InputError, match="not UTF-8"):
        coverage.read_lines(str(tmp_path / "b.txt"))
    with pytest.raises(InputError, match="is a directory"):
        coverage.read_lines(str(tmp_path))


# ---------------------------------------------------------------- the command


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "thinkhead_native.coverage", *args], capture_output=True, text=True, timeout=300
    )


@needs_festival
@pytest.mark.festival
def test_command_reports_every_phone_and_consistent_totals(tmp_path):
    out = tmp_path / "cov.json"
    text = tmp_path / "t.txt"
    text.write_text("# two sentences\nBin blue at f two now.\nShe measured the noisy hallway, didn't she?\n")
    p = run(str(text), "--json", str(out))
    assert p.returncode == 0, p.stderr
    assert "speech phones (SIL left out)" in p.stdout and "Bin blue at f two now." in p.stdout
    rep = json.loads(out.read_text())
    assert rep["lines"] == rep["sentences"] == 2
    every = [r for s in rep["per_sentence"] for r in s["phones"]]
    assert rep["all"]["phones"] == len(every)
    assert rep["speech"]["phones"] == sum(r["phone"] != "SIL" for r in every)
    for t in (rep["speech"], rep["all"]):
        assert sum(t["levels"].values()) == sum(t["matches"].values()) == t["phones"]
    for r in every:
        assert r["level"] in coverage.LEVELS and r["match"] in coverage.MATCHES
        assert r["match"] == coverage.match_class(r["left"], r["right"])
        assert 0.0 <= r["left_distance"] <= 1.0 and 0.0 <= r["right_distance"] <= 1.0
    grid, free = rep["per_sentence"]
    # A GRID sentence is the database's own grammar: every phone from a triphone, in context.
    assert all(r["level"] == "triphone" and r["match"] == "both" for r in grid["phones"])
    assert all(r["left_distance"] == r["right_distance"] == 0.0 for r in grid["phones"])
    assert rep["speech"]["neighbour_distance"] > 0.0
    # Phones GRID never has are stand-ins.
    spoken = {r["phone"]: r for r in free["phones"]}
    for ph in ("SH", "ZH", "ER", "HH", "OY"):
        assert (
            spoken[ph]["level"] == "viseme" and spoken[ph]["substitute"] in phones.VISEME_CLASSES[phones.VISEME_OF[ph]]
        ), ph
    assert rep["by_phone"]["ZH"]["viseme"] >= 1


@needs_festival
@pytest.mark.festival
def test_command_reads_standard_input():
    p = subprocess.run(
        [sys.executable, "-m", "thinkhead_native.coverage", "-", "--json", "-"],
        input="# a\nHi.\n\nBye.\n",
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert p.returncode == 0, p.stderr
    rep = json.loads(p.stdout)
    assert rep["source"] == "stdin" and [s["where"] for s in rep["per_sentence"]] == ["stdin:2", "stdin:4"]


@needs_festival
@pytest.mark.festival
def test_command_text_summary_and_json_to_stdout():
    p = run("Good morning, how are you?", "--summary")
    assert p.returncode == 0, p.stderr
    assert "Good morning" not in p.stdout and "all phones:" in p.stdout
    p = run("Good morning.", "--json", "-", "--voice", "slt")
    assert p.returncode == 0, p.stderr
    rep = json.loads(p.stdout)
    assert rep["voice"] == "slt" and rep["source"] == "text" and rep["per_sentence"][0]["text"] == "Good morning."


@pytest.mark.parametrize(
    "args, match, code",
    [
        (("",), "error: empty text", 1),
        (("no_such_text.txt",), "error: no_such_text.txt: no such file", 1),
        (("Hello there.", "--db", "/nonexistent/x.thdb"), "error: /nonexistent/x.thdb: no such database file", 1),
        (("Hello there.", "--voice", "nobody"), "error: unknown voice 'nobody'", 2),
        (("?!",), "error: text '?!': nothing to say", 1),
        (("/tmp",), "error: /tmp: is a directory", 1),
    ],
)
def test_command_errors_are_one_line(args, match, code):
    p = run(*args)
    assert p.returncode == code
    assert p.stderr.startswith(match), p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr


def test_command_error_names_the_line_of_the_file(tmp_path):
    f = tmp_path / "t.txt"
    f.write_text("# header\nHello.\n?!\n")
    p = run(str(f))
    assert (
        p.returncode == 1
        and p.stderr.strip() == f"error: {f}:3: nothing to say (expected at least one letter or digit)"
    ), p.stderr


def test_command_exclude_leaves_sentences_out_and_names_a_bad_list(tmp_path):
    ids = tmp_path / "ids.txt"
    ids.write_text("no_such_sentence\n")
    p = run("Hello there.", "--exclude", str(ids))
    assert p.returncode == 1 and p.stderr.strip() == f"error: {ids}: no sentence 'no_such_sentence' in the database"
    p = run("Hello there.", "--exclude", str(tmp_path / "none.txt"))
    assert p.returncode == 1 and "no such id list" in p.stderr
    if shutil.which("festival"):
        ids.write_text("bbaf2n bbaf3s\n")
        p = run("Bin blue at f two now.", "--exclude", str(ids), "--summary")
        assert p.returncode == 0, p.stderr
        assert "(2 sentences left out)" in p.stdout


@needs_festival
@pytest.mark.festival
def test_a_given_generator_is_used_for_ablations():
    from thinkhead_native.motion.database import MotionDatabase

    db = MotionDatabase.load()
    rep = coverage.coverage_of_text("Bin blue at f two now.", generator=Generator(db, max_level=1), progress=False)
    assert rep["generator"] == "given"
    assert rep["all"]["levels"]["monophone"] == rep["all"]["phones"]
    default = coverage.coverage_of_text("Bin blue at f two now.", db=db, progress=False)
    assert default["all"]["levels"]["triphone"] == default["all"]["phones"]
    # Monophones only: fewer of the candidates come from the same viseme context.
    assert rep["speech"]["edge_match"] < default["speech"]["edge_match"] == 1.0
