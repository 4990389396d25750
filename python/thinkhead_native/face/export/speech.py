"""The speech's own exports: its sound (WAV), its phones and words with their times (JSON, Praat
TextGrid), and Oculus/OVR visemes with times in the form met4citizen/TalkingHead's `speakAudio`
takes (`words`, `wtimes`, `wdurations`, `visemes`, `vtimes`, `vdurations`, milliseconds).

The visemes are the 15 of the Oculus Lipsync set (the same 15 as MPEG-4's FAP 1 visemes, in the
same order: `MPEG4_VISEME_NUMBER`); each canonical phone maps to one (`PHONE_VISEME`), and
consecutive phones of the same viseme are one viseme interval. Times are the phone timing's,
which covers 0 .. the end of the audio contiguously.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ... import audio, phones
from ...errors import InputError
from ...files import atomic_output

#: Oculus Lipsync visemes (TalkingHead names its morph targets viseme_<name>), in MPEG-4 order.
OVR_VISEMES = ("sil", "PP", "FF", "TH", "DD", "kk", "CH", "SS", "nn", "RR", "aa", "E", "I", "O", "U")
#: MPEG-4 FAP 1 viseme_select numbers (0 = none ... 14 = U), the same order.
MPEG4_VISEME_NUMBER = {v: i for i, v in enumerate(OVR_VISEMES)}

_GROUPS = {
    "sil": (phones.SIL,),
    "PP": ("P", "B", "M"),
    "FF": ("F", "V"),
    "TH": ("TH", "DH"),
    "DD": ("T", "D"),
    "kk": ("K", "G", "NG"),
    "CH": ("CH", "JH", "SH", "ZH"),
    "SS": ("S", "Z"),
    "nn": ("N", "L"),
    "RR": ("R", "ER"),
    "aa": ("AA", "AE", "AH", "AY", "AW"),
    "E": ("EH", "EY"),
    # HH takes the next vowel's shape; TalkingHead's English rules map it to I as well.
    "I": ("IH", "IY", "Y", "HH"),
    "O": ("AO", "OW", "OY"),
    "U": ("UH", "UW", "W"),
}
#: Canonical phone -> Oculus viseme.
PHONE_VISEME = {p: v for v, members in _GROUPS.items() for p in members}
assert set(PHONE_VISEME) == set(phones.PHONES), "every canonical phone needs an Oculus viseme"


@dataclass(frozen=True)
class Interval:
    label: str
    start: float
    end: float


def phone_intervals(timing) -> list[Interval]:
    """The timing's phones (a PhoneTiming or (phone, start, end) triples) as intervals."""
    return [Interval(str(p), float(a), float(b)) for p, a, b in timing]


def word_intervals(words) -> list[Interval]:
    """(word, start, end) triples as intervals, checked: in order, not overlapping, positive."""
    out = []
    last = 0.0
    for i, (w, a, b) in enumerate(words or ()):
        a, b = float(a), float(b)
        if not (np.isfinite(a) and np.isfinite(b)) or b <= a or a < last - 1e-6:
            raise InputError(f"word {i} ({w!r}): times {a:.3f}..{b:.3f} are not after the previous word's end")
        out.append(Interval(str(w), a, b))
        last = b
    return out


def viseme_intervals(timing) -> list[Interval]:
    """Consecutive phones of one viseme merged into one interval."""
    out: list[Interval] = []
    for ph in phone_intervals(timing):
        v = PHONE_VISEME[phones.canonical(ph.label)]
        if out and out[-1].label == v and abs(out[-1].end - ph.start) < 1e-9:
            out[-1] = Interval(v, out[-1].start, ph.end)
        else:
            out.append(Interval(v, ph.start, ph.end))
    return out


def _ms(t: float) -> int:
    return int(round(t * 1000.0))


def talkinghead_audio(timing, words, duration: float) -> dict:
    """The timing part of TalkingHead's `speakAudio` object (ms; add `audio` yourself).

    Visemes are the speech's (silence left out, as TalkingHead expects only mouth shapes);
    `words` are the spoken words (the subtitles)."""
    vis = [v for v in viseme_intervals(timing) if v.label != "sil"]
    ws = word_intervals(words)
    return {
        "words": [w.label for w in ws],
        "wtimes": [_ms(w.start) for w in ws],
        "wdurations": [_ms(w.end) - _ms(w.start) for w in ws],
        "visemes": [v.label for v in vis],
        "vtimes": [_ms(v.start) for v in vis],
        "vdurations": [_ms(v.end) - _ms(v.start) for v in vis],
        "duration_ms": _ms(duration),
    }


def speech_document(timing, words, duration: float, rate: int | None = None) -> dict:
    """Everything timed about the speech as one JSON-ready dict (seconds, and TalkingHead's ms)."""

    def rows(items, key):
        return [{key: i.label, "start": round(i.start, 6), "end": round(i.end, 6)} for i in items]

    return {
        "format": "thinkhead-speech-timing",
        "version": 1,
        "units": "s (talkinghead: ms)",
        "duration_s": round(float(duration), 6),
        "sample_rate": rate,
        "phones": rows(phone_intervals(timing), "phone"),
        "words": rows(word_intervals(words), "word"),
        "visemes": rows(viseme_intervals(timing), "viseme"),
        "viseme_set": "Oculus Lipsync (OVR): " + " ".join(OVR_VISEMES),
        "talkinghead": talkinghead_audio(timing, words, duration),
    }


def write_speech_json(path, timing, words, duration: float, rate: int | None = None):
    doc = speech_document(timing, words, duration, rate)
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return path


def _tier(name: str, items: Sequence[Interval], xmax: float, fill: str = "") -> list[Interval]:
    """Intervals covering 0..xmax without gaps (gaps become `fill` intervals), as Praat requires."""
    out, t = [], 0.0
    for it in items:
        a, b = max(it.start, t), min(it.end, xmax)
        if b <= a:
            continue
        if a > t + 1e-9:
            out.append(Interval(fill, t, a))
        out.append(Interval(it.label, a, b))
        t = b
    if t < xmax - 1e-9 or not out:
        out.append(Interval(fill, t, xmax))
    return out


def _quote(s: str) -> str:
    return '"' + s.replace('"', '""') + '"'


def write_textgrid(path, timing, words, duration: float):
    """Praat TextGrid (long text format, UTF-8): interval tiers "phones" and "words" over 0..duration."""
    xmax = max(float(duration), max((float(e) for _, _, e in timing), default=0.0))
    tiers = [
        ("phones", _tier("phones", phone_intervals(timing), xmax)),
        ("words", _tier("words", word_intervals(words), xmax)),
    ]
    lines = ['File type = "ooTextFile"', 'Object class = "TextGrid"', "", "xmin = 0", f"xmax = {xmax!r}"]
    lines += ["tiers? <exists>", f"size = {len(tiers)}", "item []:"]
    for k, (name, items) in enumerate(tiers, 1):
        lines += [f"    item [{k}]:", '        class = "IntervalTier"', f"        name = {_quote(name)}"]
        lines += ["        xmin = 0", f"        xmax = {xmax!r}", f"        intervals: size = {len(items)}"]
        for j, it in enumerate(items, 1):
            lines += [f"        intervals [{j}]:", f"            xmin = {it.start!r}", f"            xmax = {it.end!r}"]
            lines += [f"            text = {_quote(it.label)}"]
    with atomic_output(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def write_speech_wav(path, samples, rate: int):
    """The speech as 16-bit PCM mono WAV."""
    if samples is None or rate is None:
        raise InputError("this utterance has no sound to write (give --audio with --timing)")
    s = np.asarray(samples)
    if s.dtype != np.int16:
        s = np.clip(np.round(np.asarray(s, np.float64) * 32767.0), -32768, 32767).astype(np.int16)
    audio.write_wav(path, s, int(rate))
    return path
