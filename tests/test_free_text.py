"""The free-text sample (python/thinkhead_native/data/free_text.txt): ordinary English, not GRID,
with its source and licence stated, and every English phone once Festival has spoken it."""

import shutil
from collections import Counter
from pathlib import Path

import pytest

import thinkhead_native
from thinkhead_native import phones
from thinkhead_native.speech.tts import clean_text, split_sentences

FREE_TEXT = Path(thinkhead_native.__file__).parent / "data" / "free_text.txt"
#: Phones GRID s1 never has: the sample must hold them.
NOT_IN_GRID = ("ER", "HH", "NG", "OY", "SH", "UH", "ZH")

needs_festival = pytest.mark.skipif(shutil.which("festival") is None, reason="festival is not installed")


def _lines():
    raw = FREE_TEXT.read_text(encoding="utf-8").splitlines()
    header = [line for line in raw if line.startswith("#")]
    text = [line for line in raw if line.strip() and not line.startswith("#")]
    return header, text


def test_the_sample_states_its_source_and_licence_in_its_header():
    header, _ = _lines()
    head = " ".join(header).lower()
    assert "written for thinkhead-native" in head and "licensed with the project" in head


def test_the_sample_has_at_least_200_distinct_sentences_one_a_line():
    _, text = _lines()
    assert len(text) >= 200
    assert len(set(text)) == len(text), [t for t, n in Counter(text).items() if n > 1]
    for line in text:
        # One sentence a line: Festival's splitter keeps it whole, and it is plain ASCII.
        assert list(split_sentences(line)) == [clean_text(line)] == [line], line


def test_the_sample_is_not_grid_and_mixes_short_and_long_sentences():
    _, text = _lines()
    words = [len(t.split()) for t in text]
    assert min(words) <= 2 and max(words) >= 18
    assert sum(w >= 12 for w in words) >= 10
    grid_colours = {"bin", "lay", "place", "set"}
    starts = Counter(t.split()[0].lower().strip(",.") for t in text)
    assert sum(starts[c] for c in grid_colours) <= 2
    # Numbers both as digits (Festival reads them out) and spelt as said.
    assert sum(any(ch.isdigit() for ch in t) for t in text) >= 5
    assert sum(any(w in t.lower().split() for w in ("seven", "forty", "hundred", "thousand")) for t in text) >= 5


@needs_festival
@pytest.mark.festival
@pytest.mark.slow
def test_festival_speaks_every_english_phone_in_the_sample():
    from thinkhead_native.speech.tts import Festival

    _, text = _lines()
    counts = Counter()
    with Festival("kal") as tts:
        for line in text:
            counts.update(p.phone for p in tts.synthesize_sentence(line).timing)
    missing = [p for p in phones.ARPABET if counts[p] == 0]
    assert not missing
    for p in NOT_IN_GRID:
        assert counts[p] >= 10, (p, counts[p])
