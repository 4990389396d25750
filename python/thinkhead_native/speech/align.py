"""Forced alignment of recorded speech with its transcript: canonical phones with their times.

`force_align` runs pocketsphinx (the ``align`` extra, imported on first use) in alignment mode
over the transcript's words: phones at 10 ms resolution covering the audio from 0 to its end,
SIL where no word is. Pronunciations, the rule that stops the first and last phones from
swallowing the silence around them, and the plausibility checks are described in
docs/alignment.md.
"""

from __future__ import annotations

import tempfile
from functools import lru_cache
from pathlib import Path

import numpy as np

from .. import audio
from .. import phones as ph
from ..errors import InputError, ToolError

RATE = 16000
FRAME_S = 0.01

MAX_PHONE_S = 0.5
MIN_PHONE_S = 0.03
#: How long before the detected speech onset the first phone may start: stops (silent closure,
#: a burst too short for the detector), fricatives and /h/ (weak, may be below the threshold), others.
LEAD_STOP_S = 0.10
LEAD_WEAK_S = 0.20
LEAD_S = 0.06
#: How long after the detected offset the last phone may end: vowels, other phones.
TAIL_VOWEL_S = 0.12
TAIL_S = 0.20
ONSET_BELOW_PEAK_DB = 12.0
ONSET_MIN_DB = 10.0
ONSET_FRAMES = 5
STOPS = frozenset("B P D T K G".split())
WEAK = frozenset("F V TH DH S Z SH ZH HH CH JH".split())

#: Spelled letters as spoken in GRID (British English: "z" is "zed"). GRID has no "w".
GRID_LETTERS = {
    "a": "EY",
    "b": "B IY",
    "c": "S IY",
    "d": "D IY",
    "e": "IY",
    "f": "EH F",
    "g": "JH IY",
    "h": "EY CH",
    "i": "AY",
    "j": "JH EY",
    "k": "K EY",
    "l": "EH L",
    "m": "EH M",
    "n": "EH N",
    "o": "OW",
    "p": "P IY",
    "q": "K Y UW",
    "r": "AA R",
    "s": "EH S",
    "t": "T IY",
    "u": "Y UW",
    "v": "V IY",
    "w": "D AH B AH L Y UW",
    "x": "EH K S",
    "y": "W AY",
    "z": "Z EH D",
}


# ----------------------------------------------------------------------------------------------
# audio


def speech_span(samples: np.ndarray, rate: int):
    """(onset_s, offset_s) of speech by frame energy (docs/alignment.md), or None."""
    x = np.asarray(samples, np.float64)
    x = np.append(x[0], x[1:] - 0.97 * x[:-1]) if x.size > 1 else x
    win, hop = int(0.025 * rate), int(FRAME_S * rate)
    if x.size < win + 3 * hop:
        return None
    nfr = 1 + (x.size - win) // hop
    idx = np.arange(win)[None, :] + hop * np.arange(nfr)[:, None]
    e = 10 * np.log10(np.mean(x[idx] ** 2, axis=1) + 1.0)
    floor, peak = np.percentile(e, 10), np.percentile(e, 95)
    thr = max(peak - ONSET_BELOW_PEAK_DB, floor + ONSET_MIN_DB)
    above = e > thr
    k = ONSET_FRAMES
    run = np.convolve(above.astype(int), np.ones(k, int), "valid") == k  # k consecutive frames
    hits = np.flatnonzero(run)
    if hits.size == 0:
        return None
    onset = hits[0] * hop / rate
    # the offset with the lower threshold: sentence-final sounds fade out (a falling diphthong,
    # a final nasal); frames after the last loud stretch that are still clearly above the floor
    low = e > floor + ONSET_MIN_DB
    run_low = np.convolve(low.astype(int), np.ones(k, int), "valid") == k
    tail = np.flatnonzero(run_low[hits[-1] :])
    last = hits[-1] + (tail[-1] if tail.size else 0)
    offset = ((last + k - 1) * hop + win) / rate
    return onset, offset


# ----------------------------------------------------------------------------------------------
# lexicon


def pocketsphinx():
    """The pocketsphinx package (the ``align`` extra), imported on first use: a ToolError without it."""
    try:
        import pocketsphinx
    except ImportError:
        raise ToolError("pocketsphinx is not installed: pip install 'thinkhead-native[align]'") from None
    return pocketsphinx


@lru_cache(maxsize=1)
def _cmudict() -> dict:
    d: dict[str, str] = {}
    with open(Path(pocketsphinx().get_model_path()) / "en-us" / "cmudict-en-us.dict", encoding="utf-8") as f:
        for line in f:
            parts = line.split()
            if len(parts) >= 2 and "(" not in parts[0]:  # first pronunciation only
                d.setdefault(parts[0].lower(), " ".join(parts[1:]))
    return d


def pronunciation(word: str, letters: dict | None = GRID_LETTERS) -> list:
    """Canonical phones of one word: spelled letter (GRID_LETTERS), else cmudict's first entry."""
    w = word.strip().lower()
    if letters and w in letters:
        pron = letters[w]
    else:
        pron = _cmudict().get(w)
    if pron is None:
        raise InputError(f"unknown word {word!r}: not in the pronunciation dictionary")
    return [_arpabet(p) for p in pron.split()]


def _arpabet(symbol: str) -> str:
    """pocketsphinx/cmudict phone -> canonical. ARPAbet is matched first: `phones.canonical` reads
    single upper-case letters as SAMPA ("S" -> SH, "T" -> TH), which is wrong for ARPAbet input."""
    up = symbol.strip().upper().rstrip("012")
    return up if up in ph.PHONE_ID else ph.canonical(symbol)


# ----------------------------------------------------------------------------------------------
# alignment


def _decode(samples16: np.ndarray, words: list, prons: list):
    Decoder = pocketsphinx().Decoder
    with tempfile.TemporaryDirectory(prefix="thinkhead-align-") as tmp:
        dic = Path(tmp) / "words.dict"
        # one pronunciation per distinct word; the decoder sees no alternates
        seen: dict[str, list[str]] = {}
        for w, p in zip(words, prons):
            seen.setdefault(w, p)
        dic.write_text("".join(f"{w} {' '.join(p)}\n" for w, p in seen.items()))
        dec = Decoder(samprate=RATE, bestpath=False, dict=str(dic), loglevel="FATAL")
    raw = np.ascontiguousarray(samples16, np.int16).tobytes()
    try:
        dec.set_align_text(" ".join(words))
        dec.start_utt()
        dec.process_raw(raw, full_utt=True)
        dec.end_utt()
        # Fails ("Failed to set up sub-word alignment") when the words do not fit the audio.
        dec.set_alignment()
        dec.start_utt()
        dec.process_raw(raw, full_utt=True)
        dec.end_utt()
        al = dec.get_alignment()
    except RuntimeError:
        return None
    if al is None:
        return None
    out = []
    for w in al:
        for p in w:
            out.append((p.name, p.start, p.start + p.duration))
    return out


def _merge(segs):
    """Join neighbouring SIL segments and drop empty ones."""
    out = []
    for p, s, e in segs:
        if e <= s + 1e-9:
            continue
        if out and p == ph.SIL and out[-1][0] == ph.SIL:
            out[-1] = (ph.SIL, out[-1][1], e)
        else:
            out.append((p, s, e))
    return out


def trim_edges(segs, span):
    """The initial/final phone rule (docs/alignment.md): the first and last speech phones cut back to
    the detected speech `span` (onset_s, offset_s) within their allowances; returns new segments."""
    if span is None:
        return segs
    onset, offset = span
    segs = list(segs)
    speech = [i for i, (p, _, _) in enumerate(segs) if p != ph.SIL]
    if not speech:
        return segs
    i = speech[0]
    p, s, e = segs[i]
    allow = LEAD_STOP_S if p in STOPS else LEAD_WEAK_S if p in WEAK else LEAD_S
    new_s = round(min(max(s, onset - allow), e - MIN_PHONE_S) / FRAME_S) * FRAME_S
    if new_s > s + 1e-9:
        segs[i] = (p, new_s, e)
        segs.insert(i, (ph.SIL, s, new_s))
    speech = [i for i, (p, _, _) in enumerate(segs) if p != ph.SIL]
    j = speech[-1]
    p, s, e = segs[j]
    tail = TAIL_VOWEL_S if p in ph.VOWELS else TAIL_S
    new_e = round(max(min(e, offset + tail), s + MIN_PHONE_S) / FRAME_S) * FRAME_S
    if new_e < e - 1e-9:
        segs[j] = (p, s, new_e)
        segs.insert(j + 1, (ph.SIL, new_e, e))
    return _merge(segs)


def force_align(samples, rate: int, words, fix_edges: bool = True, pronounce=None):
    """Align speech `samples` (int16 mono at `rate` Hz) with `words` -> [(phone, start_s, end_s)]
    (`force_align_words` without the words)."""
    return force_align_words(samples, rate, words, fix_edges, pronounce)[0]


def word_spans(segs, words, prons) -> list[tuple[str, float, float]]:
    """Each word's (word, start_s, end_s) from aligned phones `segs` whose speech phones are the
    words' pronunciations `prons` in order: a word spans its first phone's start to its last's end."""
    speech = [(s, e) for p, s, e in segs if p != ph.SIL]
    if len(speech) != sum(len(p) for p in prons):
        raise ValueError("the aligned phones are not the words' pronunciations")
    out, k = [], 0
    for w, pr in zip(words, prons):
        if pr:
            out.append((w, speech[k][0], speech[k + len(pr) - 1][1]))
            k += len(pr)
    return out


def force_align_words(samples, rate: int, words, fix_edges: bool = True, pronounce=None):
    """Align speech `samples` (int16 mono at `rate` Hz) with `words` -> (phones, words):
    [(phone, start_s, end_s)] and each word's [(word, start_s, end_s)] (lower case).

    Canonical phones, 10 ms resolution, covering [0, len/rate] without gaps (SIL where no word).
    pronounce: word -> canonical phones (default `pronunciation`: GRID's letters, then
    pocketsphinx's cmudict); plain transcripts pass the CMU lexicon's (`speech.lexicon`).
    Raises InputError for an unknown word, empty input, or a failed or implausible alignment.
    """
    words = [str(w).strip().lower() for w in words if str(w).strip()]
    words = [w for w in words if w not in ("sil", "sp", "<sil>")]
    if not words:
        raise InputError("nothing to align: the transcript has no words")
    samples = np.asarray(samples)
    if samples.ndim != 1 or samples.size == 0:
        raise InputError("nothing to align: the audio is empty or not mono")
    prons = [list(pronounce(w)) if pronounce else pronunciation(w) for w in words]
    x16 = audio.resample(samples, int(rate), RATE)
    dur = x16.size / RATE
    raw = _decode(x16, words, prons)
    if not raw:
        text = " ".join(words)
        text = text if len(text) <= 60 else text[:57] + "..."
        raise InputError(
            f"alignment failed: pocketsphinx found no alignment of {text!r} (does the transcript match the speech?)"
        )
    segs, t = [], 0.0
    for name, fs, fe in raw:
        s, e = fs * FRAME_S, min(fe * FRAME_S, dur)
        if s > t + 1e-9:
            segs.append((ph.SIL, t, s))
        segs.append((_arpabet(name), s, e))
        t = e
    if t < dur - 1e-9:
        segs.append((ph.SIL, t, dur))
    segs = _merge(segs)
    if fix_edges:
        segs = trim_edges(segs, speech_span(x16, RATE))
    # the end is exact (the audio's length), everything else on the 10 ms grid
    segs[-1] = (segs[-1][0], segs[-1][1], dur)
    got = [p for p, _, _ in segs if p != ph.SIL]
    want = [p for pr in prons for p in pr]
    if got != want:
        raise InputError(f"alignment failed: phones {' '.join(got)} do not match the transcript's {' '.join(want)}")
    for p, s, e in segs:
        if p != ph.SIL and e - s > MAX_PHONE_S:
            raise InputError(f"implausible alignment: {p} lasts {e - s:.2f} s at {s:.2f} s (more than {MAX_PHONE_S} s)")
    segs = [(p, float(round(s, 6)), float(round(e, 6))) for p, s, e in segs]
    return segs, word_spans(segs, words, prons)
