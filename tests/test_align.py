import shutil

import numpy as np
import pytest

from thinkhead_native import phones
from thinkhead_native.audio import decode_audio
from thinkhead_native.build import alignment, corpus
from thinkhead_native.errors import InputError
from thinkhead_native.speech import align


def have(tool):
    return shutil.which(tool) is not None


@pytest.fixture(autouse=True)
def tmp_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("THINKHEAD_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


# ---- GRID .align files


def test_read_grid_align(tmp_path):
    p = tmp_path / "s.align"
    p.write_text("0 23750 sil\n23750 29500 bin\n29500 34000 blue\n34000 74500 sil\n")
    w = corpus.read_grid_align(p)
    assert w[1] == (0.95, 1.18, "bin") and w[-1][1] == pytest.approx(2.98)
    assert corpus.transcript(w) == ["bin", "blue"]


@pytest.mark.parametrize(
    "text, line, what",
    [
        ("0 100 sil\n100 200\n", 2, "expected 'start end word'"),
        ("0 100 sil\n100 2x0 bin\n", 2, "must be integers"),
        ("0 100 sil\n\n300 200 bin\n", 3, "end 200 before start 300"),
        ("0 100 sil\n50 200 bin\n", 2, "before the previous word ends"),
    ],
)
def test_malformed_align_lines_name_file_and_line(tmp_path, text, line, what):
    p = tmp_path / "bad.align"
    p.write_text(text)
    with pytest.raises(InputError, match=f"bad.align:{line}: .*{what}"):
        corpus.read_grid_align(p)


# ---- pronunciations


def test_pronunciations_of_grid_words():
    assert align.pronunciation("a") == ["EY"]
    assert align.pronunciation("z") == ["Z", "EH", "D"]
    assert align.pronunciation("bin") == ["B", "IH", "N"]
    assert align.pronunciation("Please") == ["P", "L", "IY", "Z"]
    # ARPAbet S/T/D/N stay themselves (phones.canonical would read them as SAMPA)
    assert align.pronunciation("set") == ["S", "EH", "T"]
    assert align.pronunciation("seven") == ["S", "EH", "V", "AH", "N"]
    for w in (
        "bin lay place set blue green red white at by in with one two three four five six "
        "seven eight nine zero now please again soon".split()
    ):
        assert all(p in phones.PHONE_ID and p != phones.SIL for p in align.pronunciation(w))


def test_unknown_word_is_named():
    with pytest.raises(InputError, match="unknown word 'blorptastic'"):
        align.force_align(np.zeros(16000, np.int16), 16000, ["bin", "blorptastic"])


def test_nothing_to_align():
    with pytest.raises(InputError, match="no words"):
        align.force_align(np.zeros(16000, np.int16), 16000, ["sil", " "])
    with pytest.raises(InputError, match="audio is empty"):
        align.force_align(np.zeros(0, np.int16), 16000, ["bin"])


def test_speech_span_finds_a_tone_in_noise(rng):
    rate = 16000
    x = rng.normal(scale=30, size=3 * rate)
    t = np.arange(int(0.8 * rate)) / rate
    x[int(1.0 * rate) : int(1.8 * rate)] += 6000 * np.sin(2 * np.pi * 300 * t)
    on, off = align.speech_span(x.astype(np.int16), rate)
    assert on == pytest.approx(1.0, abs=0.03)
    assert off == pytest.approx(1.8, abs=0.04)
    assert align.speech_span(np.zeros(3 * rate, np.int16), rate) is None


def test_edge_rule_cuts_a_swallowed_silence():
    segs = [("P", 0.0, 0.68), ("L", 0.68, 0.72), ("EY", 0.72, 2.5), ("SIL", 2.5, 3.0)]
    out = align.trim_edges(segs, (0.65, 1.85))
    assert out[0] == ("SIL", 0.0, pytest.approx(0.55))
    assert out[1] == ("P", pytest.approx(0.55), 0.68)
    # the final vowel may end at most 0.12 s after the detected offset
    assert out[3][0] == "EY" and out[3][2] == pytest.approx(1.97)
    assert out[4] == ("SIL", pytest.approx(1.97), 3.0) and len(out) == 5
    # within the allowances: unchanged
    ok = [("SIL", 0.0, 0.6), ("P", 0.6, 0.68), ("EY", 0.68, 1.9), ("SIL", 1.9, 3.0)]
    assert align.trim_edges(ok, (0.65, 1.85)) == ok
    # no speech detected: unchanged
    assert align.trim_edges(segs, None) == segs


# ---- real GRID sentences


def check_segments(segs, duration, words):
    assert segs[0][1] == 0.0 and segs[-1][2] == pytest.approx(duration, abs=1e-6)
    for (p, s, e), nxt in zip(segs, segs[1:] + [None]):
        assert p in phones.PHONE_ID and e > s
        if nxt is not None:
            assert nxt[1] == pytest.approx(e)  # contiguous: no gap, no overlap
            assert not (p == phones.SIL and nxt[0] == phones.SIL)
    want = [q for w in words for q in align.pronunciation(w)]
    assert [p for p, _, _ in segs if p != phones.SIL] == want


@pytest.mark.corpus
def test_align_grid_sentence(corpus_dir):
    if not have("ffmpeg"):
        pytest.skip("ffmpeg not installed")
    audio = decode_audio(corpus_dir / "video" / "bbaf2n.mp4", 16000)
    assert audio.dtype == np.int16 and 2.9 < audio.size / 16000 < 3.1
    grid = corpus.read_grid_align(corpus_dir / "align" / "bbaf2n.align")
    words = corpus.transcript(grid)
    assert words == ["bin", "blue", "at", "f", "two", "now"]
    segs = align.force_align(audio, 16000, words)
    check_segments(segs, audio.size / 16000, words)
    assert segs[0][0] == phones.SIL and segs[-1][0] == phones.SIL
    # the first phone (B of "bin") starts near GRID's own word start (0.95 s)
    first = next(x for x in segs if x[0] != phones.SIL)
    assert first[0] == "B" and abs(first[1] - grid[1][0]) < 0.1
    # 10 ms resolution
    assert all(abs(s * 100 - round(s * 100)) < 1e-6 for _, s, _ in segs)


@pytest.mark.corpus
def test_initial_plosive_does_not_swallow_the_silence(corpus_dir, tmp_cache, monkeypatch):
    """pwix2p: pocketsphinx alone gives "P" from 0.00 to 0.68 s; speech starts at about 0.62 s."""
    if not have("ffmpeg"):
        pytest.skip("ffmpeg not installed")
    video, al = corpus_dir / "video" / "pwix2p.mp4", corpus_dir / "align" / "pwix2p.align"
    audio = decode_audio(video, 16000)
    words = corpus.transcript(corpus.read_grid_align(al))
    with pytest.raises(InputError, match="implausible alignment: P lasts"):
        align.force_align(audio, 16000, words, fix_edges=False)
    segs = alignment.align_sentence(video, al)
    check_segments(segs, audio.size / 16000, words)
    assert segs[0][0] == phones.SIL and segs[0][2] > 0.45
    assert segs[1][0] == "P" and segs[1][2] - segs[1][1] < 0.2
    # a second call reads the cache
    monkeypatch.setattr(align, "force_align", lambda *a, **k: pytest.fail("aligned again"))
    assert alignment.align_sentence(video, al) == segs
    assert len(list((tmp_cache / "align").glob("pwix2p-*.json"))) == 1
    res = alignment.align_corpus(corpus_dir, ["pwix2p"], jobs=1, progress=False)
    assert res.phones == {"pwix2p": segs} and res.failed == {}


@pytest.mark.corpus
def test_failed_alignment_is_reported_not_raised(corpus_dir, tmp_path):
    """A transcript that does not fit the audio: implausible or failed, reported with the id."""
    if not have("ffmpeg"):
        pytest.skip("ffmpeg not installed")
    corpus = tmp_path / "c"
    (corpus / "video").mkdir(parents=True)
    (corpus / "align").mkdir()
    (corpus / "video" / "x1.mp4").symlink_to(corpus_dir / "video" / "bbaf2n.mp4")
    (corpus / "align" / "x1.align").write_text("0 20000 sil\n20000 30000 unknownword\n")
    res = alignment.align_corpus(corpus, ["x1"], jobs=1, progress=False)
    assert res.phones == {} and "x1" in res.failed and "unknownword" in res.failed["x1"]
