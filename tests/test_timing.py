"""Phone timings: the PhoneTiming rules, the readers on sample files and bad input, writers, fuzzing."""

import math
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from thinkhead_native.errors import InputError
from thinkhead_native.speech import timing as tm
from thinkhead_native.speech.timing import PhoneTiming, read_timing

DATA = Path(__file__).parent / "data" / "timing"
HELLO = ("SIL", "HH", "AH", "L", "OW", "W", "ER", "L", "D", "SIL")
HELLO_ENDS = [0.22, 0.2871, 0.3294, 0.4111, 0.5615, 0.637, 0.7374, 0.8249, 0.9007, 1.3495]
SAMPLES = [
    "hello.seg",
    "hello_htk.lab",
    "hello_mocha.lab",
    "hello_long.TextGrid",
    "hello_short.TextGrid",
    "hello.pho",
    "hello.json",
    "hello_list.json",
]


# ---------------------------------------------------------------- PhoneTiming rules


def test_contiguous_from_zero_with_gaps_filled_and_silences_merged():
    t = PhoneTiming([("pau", 0.1, 0.2), ("sil", 0.2, 0.3), ("hh", 0.3, 0.4), ("AY1", 0.5, 0.7)])
    assert t.phones == ("SIL", "HH", "SIL", "AY")
    np.testing.assert_allclose(t.boundaries, [0.0, 0.3, 0.4, 0.5, 0.7])
    assert t.starts[0] == 0.0 and t.end == pytest.approx(0.7)
    assert np.all(t.durations > 0)
    assert list(t)[1] == ("HH", 0.3, 0.4)
    assert t[-1].phone == "AY" and t[-1].duration == pytest.approx(0.2)


def test_leading_speech_gets_a_leading_silence_and_tiny_gaps_close():
    t = PhoneTiming([("B", 0.05, 0.1), ("AA", 0.10004, 0.2)])
    assert t.phones == ("SIL", "B", "AA")
    assert t.boundaries[2] == pytest.approx(0.1)


def test_boundaries_are_read_only():
    t = PhoneTiming([("B", 0.0, 0.1)])
    with pytest.raises(ValueError):
        t.boundaries[0] = 1.0


@pytest.mark.parametrize(
    "segs, msg",
    [
        ([], "no phones"),
        ([("B", 0.0, 0.1), ("AA", 0.05, 0.2)], "before the previous segment ends"),
        ([("B", 0.0, 0.1), ("AA", 0.2, 0.2)], "duration of 0 s"),
        ([("B", 0.3, 0.1)], "duration of -0.2 s"),
        ([("B", -0.1, 0.1)], "negative start"),
        ([("B", 0.0, math.nan)], "finite"),
        ([("B", 0.0, math.inf)], "finite"),
        ([("XQ", 0.0, 0.1)], "unknown phone 'XQ'"),
        ([("B", 0.0, 25.0)], "longer than 20 s"),
        ([("B", 0.0, 0.1), ("AA", 30.0, 30.1)], "gap of 29.9 s"),
        ([("B", "x", 0.1)], "numeric times"),
        ([("B", 0.1)], "expected \\(phone, start, end\\)"),
        ([(3, 0.0, 0.1)], "phone name"),
    ],
)
def test_constructor_refuses(segs, msg):
    with pytest.raises(InputError, match=msg):
        PhoneTiming(segs)


def test_constructor_errors_name_the_segment():
    with pytest.raises(InputError, match=r"^x\.seg: segment 2: "):
        PhoneTiming([("B", 0.0, 0.1), ("AA", 0.1, 0.1)], source="x.seg")


def test_limits_on_total_length_and_count():
    with pytest.raises(InputError, match="longer than 3600 s"):
        PhoneTiming(("AA", 10.0 * i, 10.0 * i + 10.0) for i in range(400))
    with pytest.raises(InputError, match="more than 100000 phones"):
        PhoneTiming(("AA", 0.01 * i, 0.01 * i + 0.01) for i in range(100_001))


def test_fitted_to_pads_or_trims_the_last_silence():
    t = PhoneTiming([("B", 0.0, 0.1), ("SIL", 0.1, 0.3)])
    assert t.fitted_to(0.5).end == 0.5 and t.fitted_to(0.5).phones == ("B", "SIL")
    assert t.fitted_to(0.25).end == 0.25
    speech_end = PhoneTiming([("B", 0.0, 0.1)])
    assert speech_end.fitted_to(0.2).phones == ("B", "SIL")
    with pytest.raises(InputError, match="cannot be cut"):
        speech_end.fitted_to(0.05)
    with pytest.raises(InputError, match="cannot be cut"):
        t.fitted_to(0.1)


def test_concatenate_and_shift():
    a = PhoneTiming([("SIL", 0, 0.1), ("B", 0.1, 0.2), ("SIL", 0.2, 0.3)])
    b = PhoneTiming([("SIL", 0, 0.1), ("AA", 0.1, 0.4)])
    c = PhoneTiming.concatenate([a, b])
    assert c.phones == ("SIL", "B", "SIL", "AA")
    np.testing.assert_allclose(c.boundaries, [0, 0.1, 0.2, 0.4, 0.7])
    s = b.shifted(1.0)
    assert s.phones == ("SIL", "AA") and s.end == pytest.approx(1.4)


def test_from_arrays_and_equality():
    t = PhoneTiming.from_arrays(["B", "AA"], [0.0, 0.1], [0.1, 0.2])
    assert t == PhoneTiming([("B", 0, 0.1), ("AA", 0.1, 0.2)])
    assert t != PhoneTiming([("B", 0, 0.1), ("AA", 0.1, 0.3)])
    with pytest.raises(InputError, match="equal lengths"):
        PhoneTiming.from_arrays(["B"], [0.0, 0.1], [0.1, 0.2])


# ---------------------------------------------------------------- readers on samples


@pytest.mark.parametrize("name", SAMPLES)
def test_samples_read_alike(name):
    t = read_timing(DATA / name)
    assert t.phones == HELLO
    np.testing.assert_allclose(t.ends, HELLO_ENDS, atol=1e-9)
    assert t.starts[0] == 0.0


@pytest.mark.parametrize(
    "name, fmt",
    [
        ("hello.seg", "seg"),
        ("hello_htk.lab", "htk"),
        ("hello_long.TextGrid", "textgrid"),
        ("hello_short.TextGrid", "textgrid"),
        ("hello.pho", "pho"),
        ("hello.json", "json"),
    ],
)
def test_format_from_content_when_the_extension_is_unknown(tmp_path, name, fmt):
    copy = tmp_path / "timing.txt"
    shutil.copy(DATA / name, copy)
    assert read_timing(copy).phones == HELLO
    assert read_timing(copy, format=fmt).phones == HELLO


def test_lab_with_a_hash_header_is_read_as_festival_labels(tmp_path):
    p = tmp_path / "x.lab"
    p.write_text("#\n0.1 125 pau\n0.3 125 b\n")
    assert read_timing(p).phones == ("SIL", "B")


def test_textgrid_in_utf16_with_bom(tmp_path):
    p = tmp_path / "u16.TextGrid"
    p.write_bytes((DATA / "hello_long.TextGrid").read_text().encode("utf-16"))
    assert read_timing(p).phones == HELLO


def test_textgrid_without_a_phone_tier_uses_the_first_interval_tier(tmp_path):
    p = tmp_path / "t.TextGrid"
    p.write_text(
        'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n0.3\n<exists>\n1\n'
        '"IntervalTier"\n"labels"\n0\n0.3\n2\n0\n0.1\n"b"\n0.1\n0.3\n"aa"\n'
    )
    assert read_timing(p).phones == ("B", "AA")


@pytest.mark.parametrize("writer, ext", [(tm.write_seg, ".seg"), (tm.write_json, ".json")])
def test_writers_round_trip_atomically(tmp_path, writer, ext):
    t = read_timing(DATA / "hello.pho")
    out = tmp_path / f"out{ext}"
    writer(t, out)
    back = read_timing(out)
    assert back.phones == t.phones
    np.testing.assert_allclose(back.boundaries, t.boundaries, atol=1e-6)
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary left behind


# ---------------------------------------------------------------- bad input

BAD = [
    ("e.seg", b"", r"e\.seg:1: empty file"),
    ("e.json", b"  \n\n", r"e\.json:1: empty file"),
    ("noh.seg", b"0.1 125 pau\n", r"noh\.seg:1: expected a Festival/ESPS label file"),
    ("trunc.seg", b"#\n0.1 125 pau\n0.2 125", r"trunc\.seg:3: expected 'END_TIME COLOUR PHONE'"),
    ("nophones.seg", b"sep ;\n#\n\n", r"nophones\.seg:2: no phones after the '#' line"),
    ("unsorted.seg", b"#\n0.3 125 pau\n0.2 125 b\n", r"unsorted\.seg:3: phone 'B' has a duration of -0\.1"),
    ("zero.seg", b"#\n0.3 125 pau\n0.3 125 b\n", r"zero\.seg:3: phone 'B' has a duration of 0 s"),
    ("nan.seg", b"#\nnan 125 pau\n", r"nan\.seg:2: expected an end time in seconds as a finite"),
    ("word.seg", b"#\n0.1 125 pau\nabc 125 b\n", r"word\.seg:3: expected an end time in seconds \(a number\)"),
    ("unk.seg", b"#\n0.1 125 pau\n0.2 125 zz\n", r"unk\.seg:3: unknown phone 'zz'"),
    ("long.seg", b"#\n0.1 125 pau\n25.0 125 aa\n", r"long\.seg:3: phone 'AA' lasts 24\.9 s; refusing"),
    (
        "hour.seg",
        b"#\n" + b"".join(b"%d 125 aa\n" % (10 * i) for i in range(1, 400)),
        r"hour\.seg:362: end time 3610 s; refusing timings longer than 3600 s",
    ),
    ("utf.seg", b"#\n0.1 125 pau\n0.2 125 \xff\xfe\n", r"utf\.seg:3: byte offset 22: invalid UTF-8"),
    ("nul.seg", b"#\n0.1 125 pau\x00\n", r"nul\.seg:2: NUL character"),
    ("short.lab", b"0 100 sil\n100 200\n", r"short\.lab:2: expected 'START END LABEL'"),
    ("neg.lab", b"0 100 sil\n-50 200 b\n", r"neg\.lab:2: negative start time -5e-06 s"),
    ("overlap.lab", b"0.0 0.5 sil\n0.4 0.6 b\n", r"overlap\.lab:2: starts at 0\.4 s, before"),
    ("badnum.lab", b"0 1x sil\n", r"badnum\.lab:1: expected an end time \(a number\)"),
    ("empty.lab", b"///\n0 1 b\n", r"empty\.lab:1: no labels"),
    ("unk.lab", b"0 100 sil\n100 200 qq\n", r"unk\.lab:2: unknown phone 'qq'"),
    ("badpitch.pho", b"_ 100\na 50 10\n", r"badpitch\.pho:2: expected pitch targets in pairs"),
    ("pitchrange.pho", b"_ 100\na 50 150 100\n", r"pitchrange\.pho:2: pitch target \(150, 100\)"),
    ("dur0.pho", b"_ 100\na 0\n", r"dur0\.pho:2: duration 0 ms; expected a positive"),
    ("negdur.pho", b"_ 100\na -5\n", r"negdur\.pho:2: duration -5 ms"),
    ("onlycomment.pho", b"; nothing\n", r"onlycomment\.pho:1: no phones"),
    ("unk.pho", b"_ 100\nQQ 50\n", r"unk\.pho:2: unknown SAMPA phone 'QQ'"),
    ("syntax.json", b'{"phones": [\n {"phone": "B", "start": 0, "end": 0.1},\n', r"syntax\.json:3: invalid JSON"),
    ("nokey.json", b'{\n"phonemes": []}', r'nokey\.json:1: expected a key "phones"'),
    ("notlist.json", b'{"phones": 3}', r"notlist\.json:1: expected a list of phones"),
    (
        "missing.json",
        b'{"phones": [\n{"phone": "B", "start": 0}\n]}',
        r"missing\.json:2: phone 1: missing key\(s\) end",
    ),
    (
        "strtime.json",
        b'[\n["B", 0, 0.1],\n["AA", "0.1", 0.2]]',
        r"strtime\.json:3: phone 2: expected start in seconds as a number",
    ),
    ("nan.json", b'[["B", 0, NaN]]', r"nan\.json:1: phone 1: end must be a finite number"),
    ("bool.json", b'[["B", 0, true]]', r"bool\.json:1: phone 1: expected end"),
    ("order.json", b'[\n["B", 0.2, 0.3],\n["AA", 0.1, 0.2]\n]', r"order\.json:3: starts at 0\.1 s, before"),
    ("emptylist.json", b'{"phones": []}', r"emptylist\.json:1: the list of phones is empty"),
    ("unk.json", b'[\n["XX", 0, 0.1]]', r"unk\.json:2: unknown phone 'XX'"),
    ("huge.json", b'[["B", 0, 1' + b"0" * 400 + b"]]", r"huge\.json:1: phone 1: end must be a finite"),
    (
        "hdr.TextGrid",
        b'File type = "ooTextFile"\nObject class = "Pitch"\n',
        r'hdr\.TextGrid:2: expected Object class = "TextGrid"',
    ),
    (
        "trunc.TextGrid",
        b'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n'
        b'"IntervalTier"\n"phones"\n0\n1\n2\n0\n0.5\n"b"\n',
        r"trunc\.TextGrid:\d+: file ends early; expected an interval xmin",
    ),
    (
        "notier.TextGrid",
        b'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<absent>\n',
        r"notier\.TextGrid:5: the TextGrid has no tiers",
    ),
    (
        "points.TextGrid",
        b'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n"TextTier"\n"p"\n0\n1\n0\n',
        r"points\.TextGrid:1: no interval tier",
    ),
    (
        "unk.TextGrid",
        b'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n'
        b'"IntervalTier"\n"phones"\n0\n1\n1\n0\n1\n"hello"\n',
        r"unk\.TextGrid:12: unknown phone 'hello'",
    ),
    (
        "badclass.TextGrid",
        b'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n"Tier"\n"phones"\n0\n1\n0\n',
        r"badclass\.TextGrid:7: expected a tier class",
    ),
    (
        "junk.TextGrid",
        b'File type = "ooTextFile"\nObject class = "TextGrid"\n0\n1\n<exists>\n1\n'
        b'"IntervalTier"\n"phones"\n0\n1\n1\n0\n1\n"b"\n"extra"\n',
        r"junk\.TextGrid:15: unexpected data after the last tier",
    ),
    ("unknown.txt", b"hello there\n", r"unknown\.txt:1: cannot tell the timing format"),
]


@pytest.mark.parametrize("name, content, msg", BAD, ids=[b[0] for b in BAD])
def test_bad_files_give_one_line_errors_with_file_and_line(tmp_path, name, content, msg):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(InputError) as info:
        read_timing(p)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(str(tmp_path)), text
    assert re.search(msg, text), text


def test_missing_file_directory_and_unknown_format(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_timing(tmp_path / "nope.seg")
    with pytest.raises(InputError, match="is a directory"):
        read_timing(tmp_path)
    with pytest.raises(InputError, match="unknown timing format 'wav'"):
        read_timing(DATA / "hello.seg", format="wav")


def test_too_many_phones_stops_early(tmp_path):
    p = tmp_path / "many.pho"
    p.write_text("a 10\n" * 100_001)
    with pytest.raises(InputError, match=r"many\.pho:100001: more than 100000 phones"):
        read_timing(p)


def test_oversized_file_is_refused_before_reading(tmp_path, monkeypatch):
    monkeypatch.setattr(tm, "MAX_FILE_BYTES", 100)
    with pytest.raises(InputError, match="refusing timing files larger than"):
        read_timing(DATA / "hello_long.TextGrid")


# ---------------------------------------------------------------- fuzzing

EXTS = [".seg", ".lab", ".TextGrid", ".pho", ".json", ".txt"]
FUZZ = settings(
    max_examples=int(os.environ.get("THINKHEAD_FUZZ_EXAMPLES", "150")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)


def _read_or_input_error(path):
    try:
        t = read_timing(path)
    except InputError as exc:
        assert "\n" not in str(exc)
        return None
    assert len(t) >= 1 and t.starts[0] == 0.0 and np.all(t.durations > 0)
    return t


@FUZZ
@given(data=st.binary(max_size=400), ext=st.sampled_from(EXTS))
def test_random_bytes_only_raise_input_error(tmp_path, data, ext):
    p = tmp_path / f"fuzz{ext}"
    p.write_bytes(data)
    _read_or_input_error(p)


_SOURCES = {name: (DATA / name).read_bytes() for name in SAMPLES}


@st.composite
def _mutated(draw):
    name = draw(st.sampled_from(SAMPLES))
    data = bytearray(_SOURCES[name])
    for _ in range(draw(st.integers(1, 6))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "truncate", "dup"]))
        i = draw(st.integers(0, max(len(data) - 1, 0)))
        if op == "flip" and data:
            data[i] = draw(st.integers(0, 255))
        elif op == "insert":
            data[i:i] = draw(
                st.sampled_from(
                    [b"-", b"nan", b"\xff", b'"', b"\n", b"#", b"1e9", b"0", b"[", b"{", b" ", b"<exists>", b";"]
                )
            )
        elif op == "delete":
            del data[i : i + draw(st.integers(1, 20))]
        elif op == "truncate":
            del data[i:]
        elif op == "dup":
            j = draw(st.integers(i, min(len(data), i + 40)))
            data[j:j] = data[i:j]
    return name, bytes(data)


@FUZZ
@given(case=_mutated())
def test_mutated_valid_files_only_raise_input_error(tmp_path, case):
    name, data = case
    p = tmp_path / name
    p.write_bytes(data)
    _read_or_input_error(p)
