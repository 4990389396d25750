"""Word times on every input of `run`: a timing file's words (TextGrid word tier, JSON "words"),
the forced alignment's words (a recording with its transcript, espeak-ng), checked through the
timing JSON and TextGrid exports (read back with praatio)."""

import json
import shutil

import numpy as np
import pytest

from thinkhead_native.errors import InputError
from thinkhead_native.speech.timing import PhoneTiming, read_words
from thinkhead_native.speech.tts import Speech

needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")

RATE = 16000
PHONES = [("SIL", 0, 0.2), ("HH", 0.2, 0.3), ("AH", 0.3, 0.4), ("L", 0.4, 0.5), ("OW", 0.5, 0.7)]
PHONES += [("B", 0.7, 0.78), ("IY", 0.78, 0.9), ("SIL", 0.9, 1.25)]
WORDS = [("hello", 0.2, 0.7), ("bee", 0.7, 0.9)]


def _textgrid(path, phones, words, xmax):
    def tier(name, items):
        rows = "".join(
            f'        intervals [{k + 1}]:\n            xmin = {a}\n            xmax = {b}\n            text = "{t}"\n'
            for k, (t, a, b) in enumerate(items)
        )
        return (
            f'    item []:\n        class = "IntervalTier"\n        name = "{name}"\n        xmin = 0\n'
            f"        xmax = {xmax}\n        intervals: size = {len(items)}\n" + rows
        )

    # the word tier first (a phone tier is found by its name), with a pause labelled "sil"
    tiers = [tier("words", [("sil", 0, words[0][1])] + words + [("", words[-1][2], xmax)]), tier("phones", phones)]
    path.write_text(
        'File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = '
        f"{xmax}\ntiers? <exists>\nsize = {len(tiers)}\nitem []:\n" + "".join(tiers)
    )
    return path


def _wav(path, seconds):
    samples = (np.sin(np.arange(int(seconds * RATE)) / 20) * 3000).astype(np.int16)
    Speech(samples, RATE, PhoneTiming([("SIL", 0, samples.size / RATE)])).write_wav(path)
    return path


def _run_exports(tmp_path, args):
    from thinkhead_native.run import main

    out = {"json": tmp_path / "out.json", "tg": tmp_path / "out.TextGrid"}
    assert main([*args, "-q", "--export-timing", str(out["json"]), "--export-textgrid", str(out["tg"])]) == 0
    doc = json.loads(out["json"].read_text())
    words = [(w["word"], w["start"], w["end"]) for w in doc["words"]]
    praatio = pytest.importorskip("praatio.textgrid")
    tg = praatio.openTextgrid(str(out["tg"]), includeEmptyIntervals=False)
    got = [(e.label, e.start, e.end) for e in tg.getTier("words").entries]
    assert [w for w, _, _ in got] == [w for w, _, _ in words]
    np.testing.assert_allclose([(a, b) for _, a, b in got], [(a, b) for _, a, b in words], atol=1e-6)
    assert [w for w in doc["talkinghead"]["words"]] == [w for w, _, _ in words]
    return words, [(p["phone"], p["start"], p["end"]) for p in doc["phones"]]


def test_a_textgrid_word_tier_reaches_the_exports(tmp_path):
    tg = _textgrid(tmp_path / "in.TextGrid", PHONES, WORDS, 1.25)
    assert read_words(tg) == tuple(WORDS)
    words, _ = _run_exports(tmp_path, ["--timing", str(tg), "--audio", str(_wav(tmp_path / "a.wav", 1.25))])
    assert words == WORDS


def test_json_timing_words_reach_the_exports_and_other_formats_have_none(tmp_path):
    wav = _wav(tmp_path / "a.wav", 1.25)
    js = tmp_path / "in.json"
    js.write_text(
        json.dumps(
            {"phones": [list(p) for p in PHONES], "words": [{"word": w, "start": a, "end": b} for w, a, b in WORDS]}
        )
    )
    words, _ = _run_exports(tmp_path, ["--timing", str(js), "--audio", str(wav)])
    assert words == WORDS
    seg = tmp_path / "in.seg"
    seg.write_text("#\n" + "".join(f"{e} 125 {p}\n" for p, _, e in PHONES))
    assert read_words(seg) == ()
    words, _ = _run_exports(tmp_path, ["--timing", str(seg), "--audio", str(wav)])
    assert words == []


def test_bad_words_in_a_timing_file_are_refused_with_their_line(tmp_path):
    js = tmp_path / "bad.json"
    js.write_text('{"phones": [["SIL", 0, 1]],\n "words": [["a", 0.5, 0.6],\n ["b", 0.1, 0.2]]}')
    with pytest.raises(InputError, match=r"bad.json:3: word 'b' .* time order"):
        read_words(js)
    js.write_text('{"phones": [["SIL", 0, 1]],\n "words": [\n {"word": "a", "start": "0"}]}')
    with pytest.raises(InputError, match=r"bad.json:3: word 1: expected"):
        read_words(js)


def _check_aligned_words(words, phones, transcript_words):
    """Each word spans exactly its own pronunciation's phones in the exported phone list."""
    from thinkhead_native.speech.align import pronunciation

    assert [w for w, _, _ in words] == transcript_words
    speech = [p for p in phones if p[0] != "SIL"]
    k = 0
    for w, a, b in words:
        pron = pronunciation(w)
        mine = speech[k : k + len(pron)]
        assert [p for p, _, _ in mine] == pron, w
        assert (a, b) == pytest.approx((mine[0][1], mine[-1][2]), abs=1e-6), w
        k += len(pron)
    assert k == len(speech)
    assert all(b1 <= a2 + 1e-9 for (_, _, b1), (_, a2, _) in zip(words, words[1:]))


@needs_espeak
def test_a_recording_and_espeak_get_the_alignments_words(tmp_path):
    pytest.importorskip("pocketsphinx")
    from thinkhead_native.speech.tts import Espeak

    text = "Please bring me the blue cup."
    samples, rate = Espeak("en").synthesize_audio(text)
    wav = tmp_path / "me.wav"
    Speech(samples, rate, PhoneTiming([("SIL", 0, samples.size / rate)])).write_wav(wav)
    want = ["please", "bring", "me", "the", "blue", "cup"]
    words, phones = _run_exports(tmp_path, ["--audio", str(wav), "--text", text])
    _check_aligned_words(words, phones, want)
    words, phones = _run_exports(tmp_path, [text, "--tts", "espeak"])
    _check_aligned_words(words, phones, want)
