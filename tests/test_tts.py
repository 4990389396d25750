"""TTS front end: text cleaning and splitting, Speech, Festival (warm process, escaping, restarts),
espeak-ng and recorded speech with forced alignment."""

import os
import shutil
import signal
import wave
from pathlib import Path

import numpy as np
import pytest

from thinkhead_native import phones
from thinkhead_native.errors import InputError, ToolError
from thinkhead_native.speech import tts
from thinkhead_native.speech.timing import PhoneTiming
from thinkhead_native.speech.tts import Espeak, Festival, Speech, clean_text, split_sentences

needs_festival = pytest.mark.skipif(shutil.which("festival") is None, reason="festival is not installed")
needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng is not installed")


def _has_align():
    try:
        import pocketsphinx  # noqa: F401

        from thinkhead_native.speech import align  # noqa: F401
    except ModuleNotFoundError:
        return False
    return True


needs_align = pytest.mark.skipif(not _has_align(), reason="thinkhead_native.speech.align or pocketsphinx is missing")


# ---------------------------------------------------------------- text


def test_clean_text_is_printable_ascii_on_one_line():
    assert (
        clean_text("caf\u00e9  na\u00efve\n\u201cquoted\u201d \u2014 it\u2019s\t\x00\x07ok")
        == 'cafe naive "quoted" - it\'s ok'
    )
    assert clean_text("\u202e\u200bhi\ufeff") == "hi"
    with pytest.raises(InputError, match="expected text as a string"):
        clean_text(b"bytes")


def test_split_sentences():
    text = 'He said "Stop." Then he left!  Really? yes\n\nNew paragraph'
    assert list(split_sentences(text)) == ['He said "Stop."', "Then he left!", "Really?", "yes New paragraph"]
    long = ("word " * 100 + ", " + "more " * 100).strip()
    pieces = list(split_sentences(long, max_chars=120))
    assert all(len(p) <= 120 for p in pieces) and len(pieces) > 5
    assert " ".join(pieces).split() == clean_text(long).split()
    assert list(split_sentences("... ?! ---")) == []
    assert list(split_sentences("x" * 300, max_chars=100)) == ["x" * 100] * 3


def test_words_of():
    assert tts.words_of("Hello, World! It's 2 o'clock.") == ["hello", "world", "it's", "two", "o'clock"]


# ---------------------------------------------------------------- Speech


def _timing(end):
    return PhoneTiming([("SIL", 0, end / 2), ("AA", end / 2, end)])


def test_speech_validates_and_writes_wav(tmp_path):
    s = Speech(np.arange(1600, dtype=np.int16), 16000, _timing(0.1), "a")
    out = tmp_path / "a.wav"
    s.write_wav(out)
    with wave.open(str(out)) as w:
        assert (w.getframerate(), w.getnchannels(), w.getsampwidth(), w.getnframes()) == (16000, 1, 2, 1600)
        assert np.array_equal(np.frombuffer(w.readframes(1600), "<i2"), s.samples)
    f = Speech(np.full(800, 2.0, np.float32), 8000, _timing(0.1))
    assert f.as_int16().max() == 32767
    with pytest.raises(InputError, match="timing ends at 0.200 s but the audio lasts 0.100 s"):
        Speech(np.zeros(1600, np.int16), 16000, _timing(0.2))
    with pytest.raises(InputError, match="1-D int16 or float32"):
        Speech(np.zeros(1600, np.float64), 16000, _timing(0.1))
    with pytest.raises(InputError, match="rate must be positive"):
        Speech(np.zeros(1600, np.int16), 0, _timing(0.1))


def test_speech_concatenate_offsets_by_samples():
    a = Speech(np.zeros(1600, np.int16), 16000, _timing(0.1), "a")
    b = Speech(np.ones(800, np.int16), 16000, _timing(0.05), "b")
    c = Speech.concatenate([a, b])
    assert c.samples.size == 2400 and c.text == "a b"
    assert c.timing.phones == ("SIL", "AA", "SIL", "AA")
    np.testing.assert_allclose(c.timing.boundaries, [0, 0.05, 0.1, 0.125, 0.15])
    with pytest.raises(InputError, match="different rates"):
        Speech.concatenate([a, Speech(np.zeros(800, np.int16), 8000, _timing(0.1))])


# ---------------------------------------------------------------- Festival: setup errors


def test_unknown_voice_lists_the_voices():
    with pytest.raises(InputError, match="unknown Festival voice 'bob'; choose one of kal, slt"):
        Festival("bob")


def test_missing_festival_names_the_package():
    with pytest.raises(ToolError, match="apt-get install festival festvox-kallpc16k"):
        Festival("kal", binary="festival-not-installed-here")


@pytest.mark.festival
@needs_festival
def test_missing_voice_names_the_package(monkeypatch):
    monkeypatch.setitem(tts.FESTIVAL_VOICES, "nope", ("voice_not_there_diphone", "festvox-nope"))
    with pytest.raises(ToolError, match="voice_not_there_diphone.*apt-get install festvox-nope"):
        Festival("nope")


# ---------------------------------------------------------------- Festival: synthesis


@pytest.fixture(scope="module")
def kal():
    if shutil.which("festival") is None:
        pytest.skip("festival is not installed")
    f = Festival("kal")
    yield f
    f.close()


def _check_speech(sp: Speech, silent_edges: bool = True):
    assert sp.samples.dtype == np.int16 and sp.samples.ndim == 1
    assert abs(sp.timing.end - sp.samples.size / sp.rate) <= 0.010
    assert set(sp.timing.phones) <= set(phones.PHONES)
    if silent_edges:  # Festival pads with silence; espeak-ng starts speaking at once
        assert sp.timing.phones[0] == "SIL" and sp.timing.phones[-1] == "SIL"
    speech_phones = [p for p in sp.timing.phones if p != "SIL"]
    assert len(speech_phones) >= 3
    assert np.abs(sp.samples).max() > 1000  # it is not silent


@pytest.mark.festival
@needs_festival
@pytest.mark.parametrize("voice, rate", [("kal", 16000), ("slt", None)])
def test_festival_voices_give_audio_matching_the_timing(voice, rate):
    with Festival(voice) as f:
        sp = f.synthesize("Hello world, this is a test.")
    _check_speech(sp)
    if rate:
        assert sp.rate == rate
    assert sp.timing.phones[:5] == ("SIL", "HH", "AH", "L", "OW")
    assert sp.meta == {"engine": "festival", "voice": voice}


@pytest.mark.festival
def test_warm_process_is_reused_across_sentences(kal):
    pid = kal.pid
    speeches = list(kal.synthesize_sentences("One sentence here. And another one! A third?"))
    assert [s.text for s in speeches] == ["One sentence here.", "And another one!", "A third?"]
    for s in speeches:
        _check_speech(s)
    assert kal.pid == pid and pid is not None
    joined = kal.synthesize("One sentence here. And another one! A third?")
    assert joined.samples.size == sum(s.samples.size for s in speeches)
    _check_speech(joined)
    assert kal.pid == pid


@pytest.mark.festival
@pytest.mark.parametrize("text", ["", "   \n\t ", "?!", "... --- ..."])
def test_empty_or_wordless_text_is_refused(kal, text):
    with pytest.raises(InputError, match="nothing to say"):
        kal.synthesize(text)
    with pytest.raises(InputError, match="nothing to say"):
        list(kal.synthesize_sentences(text))


def _hostile(marker):
    m = str(marker)
    return [
        f'") (system "touch {m}") ("',
        f'"))) (system "touch {m}") (((("',
        '\\" (quit)',
        f'\\") (system "touch {m}") (print "',
        f'"\n(system "touch {m}")\n"',
        f"`touch {m}`",
        f"$(touch {m})",
        f"; touch {m}; echo pwned",
        f'\'(system "touch {m}") #.(system "touch {m}")',
        f'\x00") (system "touch {m}")\x1b[2J',
        "(quit)",
    ]


@pytest.mark.festival
def test_hostile_text_cannot_run_code(kal, tmp_path, monkeypatch):
    marker = tmp_path / "PWNED"
    sent = []
    real_send = kal._send
    monkeypatch.setattr(kal, "_send", lambda s: (sent.append(s), real_send(s))[1])
    pid = kal.pid
    for text in _hostile(marker):
        sp = kal.synthesize(text)
        _check_speech(sp)
        assert not marker.exists(), text
        assert kal.pid == pid, f"festival restarted (or quit) on {text!r}"
    # the text never appears in the Scheme that is sent: only paths and byte counts
    assert sent and not any("touch" in s or "quit" in s for s in sent)
    _check_speech(kal.synthesize("Still working."))
    assert kal.pid == pid


@pytest.mark.festival
@needs_festival
def test_a_grown_festival_is_restarted(monkeypatch):
    monkeypatch.setattr(tts, "GROWTH_CHECK_EVERY", 1)
    with Festival("kal") as f:
        f.synthesize_sentence("One.")
        assert f.starts == 1
        monkeypatch.setattr(tts, "MAX_GROWTH_MB", -1.0)  # as if it had grown past the limit
        _check_speech(f.synthesize_sentence("Two more words."))
        assert f.starts == 2
        monkeypatch.setattr(tts, "MAX_GROWTH_MB", 1e6)
        f.synthesize_sentence("Three.")
        assert f.starts == 2


@pytest.mark.festival
@needs_festival
def test_close_without_waiting_still_stops_festival():
    import time

    f = Festival("kal")
    pid, folder = f.pid, f._dir
    f.close(wait=False)
    assert not folder.exists()
    deadline = time.monotonic() + 10

    def gone() -> bool:  # killed: a zombie (not waited for) or reaped
        try:
            return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] in "ZX"
        except OSError:
            return True

    while not gone() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert gone()
    f.close()  # idempotent


@pytest.mark.festival
def test_crash_restarts_once(kal):
    old = kal.pid
    os.kill(old, signal.SIGKILL)
    sp = kal.synthesize("After a crash.")
    _check_speech(sp)
    assert kal.pid != old


@pytest.mark.festival
def test_hang_times_out_and_restarts(kal, monkeypatch):
    monkeypatch.setattr(kal, "timeout", 3.0)
    old = kal.pid
    os.kill(old, signal.SIGSTOP)
    _check_speech(kal.synthesize("After a hang."))
    assert kal.pid != old


@pytest.mark.festival
def test_second_failure_is_a_tool_error_and_the_next_call_recovers(kal, monkeypatch):
    starts = kal.starts

    def crash(text):
        raise tts._Crash("simulated crash")

    with monkeypatch.context() as m:
        m.setattr(kal, "_request", crash)
        with pytest.raises(ToolError, match="festival failed twice on 'Hello.': simulated crash"):
            kal.synthesize("Hello.")
    assert kal.starts == starts + 1  # restarted once between the two attempts
    _check_speech(kal.synthesize("Hello again."))


# ---------------------------------------------------------------- espeak-ng and recordings


@needs_espeak
def test_espeak_audio_and_bad_voice():
    samples, rate = Espeak("en").synthesize_audio("Hello world.")
    assert samples.dtype == np.int16 and rate > 8000 and samples.size > rate // 2
    with pytest.raises(InputError, match="unknown espeak-ng voice 'xx-nope'"):
        Espeak("xx-nope").synthesize_audio("Hello.")
    with pytest.raises(InputError, match="bad espeak-ng voice name"):
        Espeak("en; rm -rf /")
    with pytest.raises(InputError, match="nothing to say"):
        Espeak("en").synthesize_audio("  ")


def test_missing_espeak_names_the_package():
    with pytest.raises(ToolError, match="apt-get install espeak-ng"):
        Espeak("en", binary="espeak-ng-not-installed-here")


@needs_espeak
@needs_align
def test_espeak_timing_from_forced_alignment():
    sp = Espeak("en").synthesize("Hello world, this is a test.")
    _check_speech(sp, silent_edges=False)
    assert [p for p in sp.timing.phones if p != "SIL"][:4] == ["HH", "AH", "L", "OW"]


@needs_espeak
@needs_align
def test_speech_from_recording(tmp_path):
    samples, rate = Espeak("en").synthesize_audio("Please bring me the blue cup.")
    wav = tmp_path / "me.wav"
    Speech(samples, rate, PhoneTiming([("SIL", 0, samples.size / rate)])).write_wav(wav)
    sp = tts.speech_from_recording(wav, "Please bring me the blue cup.")
    _check_speech(sp, silent_edges=False)
    assert sp.rate == rate and sp.text == "Please bring me the blue cup."
    assert "B" in sp.timing.phones and "K" in sp.timing.phones
    with pytest.raises(InputError, match="nothing to say"):
        tts.speech_from_recording(wav, "  ")
    with pytest.raises(InputError, match="no such file"):
        tts.speech_from_recording(tmp_path / "none.wav", "hello")


@pytest.mark.festival
@needs_festival
def test_festival_starts_with_a_small_heap_and_falls_back_to_its_default(monkeypatch):
    with Festival("kal") as f:  # the shipped heap: a tenth of Festival's default
        assert f._heap == tts.FESTIVAL_HEAP["kal"]
        _check_speech(f.synthesize_sentence("Bin blue at f two now."))
    # Too small to load the voice (Festival crashes at start): started again with its default.
    monkeypatch.setitem(tts.FESTIVAL_HEAP, "kal", 40_000)
    with Festival("kal") as f:
        assert f._heap is None and f.starts == 2
        _check_speech(f.synthesize_sentence("Bin blue at f two now."))
    # Enough for the voice, too little for a long sentence ("ran out of storage"): the sentence
    # is synthesised by a process with the default heap.
    monkeypatch.setitem(tts.FESTIVAL_HEAP, "kal", 45_000)
    long = ("bin blue at f two now please place red by g nine again lay green with s four soon " * 20)[:1580]
    with Festival("kal") as f:
        assert f._heap == 45_000
        speech = f.synthesize_sentence(long)
        assert f._heap is None and f.starts == 2
        _check_speech(speech)
        assert len(speech.samples) / speech.rate > 60
