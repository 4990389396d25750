"""Timed phone sequences (`PhoneTiming`) and the readers and writers of phone-timing files.

A `PhoneTiming` is a sequence of ``(phone, start_s, end_s)`` in canonical phones
(`thinkhead_native.phones`) that covers time contiguously from 0 to its end. The
constructor validates and normalises what it is given:

- every phone is mapped with `phones.canonical` (an unknown one is an error);
- times are finite numbers, ``start >= 0`` and ``end > start`` (zero or negative
  durations are errors);
- segments are in time order; an overlap of more than `TOLERANCE_S` is an error;
- a gap (also before the first segment, from 0) is filled with ``SIL``; gaps and
  overlaps up to `TOLERANCE_S` are closed by moving the start;
- adjacent ``SIL`` segments are merged into one;
- limits against absurd input: at most `MAX_PHONES` segments, at most `MAX_TOTAL_S`
  seconds in all, no segment longer than `MAX_PHONE_S` seconds.

Readers (each raises `InputError` with ``FILE:LINE: what was expected``):

=============  =======================  =================================================
format         extensions               content
=============  =======================  =================================================
``seg``        ``.seg`` (``.lab``)      Festival / ESPS xlabel: header lines, a line ``#``,
                                        then ``END_TIME COLOUR PHONE`` lines; a phone
                                        starts where the previous one ended (the first at 0)
``htk``        ``.lab``                 ``START END LABEL [more fields]``. Times are HTK
                                        100 ns units if every time is an integer, seconds
                                        (MOCHA-TIMIT style) if any time has a ``.`` or an
                                        exponent. A ``.lab`` with a line ``#`` is read as
                                        ``seg``. Only the first HTK level (up to ``///``).
``textgrid``   ``.TextGrid``            Praat, long or short text format, UTF-8 or UTF-16
                                        with a BOM. The first interval tier named
                                        ``phones``, ``phone``, ``phonemes``, ``segments``
                                        or ``segment`` (any case), else the first interval
                                        tier. Empty intervals, and unlabelled time up to
                                        the tier's xmax, are silence.
``pho``        ``.pho``                 MBROLA: ``PHONE DURATION_MS [POS PITCH]...``; ``;``
                                        starts a comment, ``#`` lines are flush commands;
                                        SAMPA symbols; times accumulate from 0.
``json``       ``.json``                ``{"phones": [{"phone": "HH", "start": 0.1,
                                        "end": 0.18}, ...]}`` (other top-level keys are
                                        ignored), or the bare list of those objects, or a
                                        list of ``["HH", 0.1, 0.18]`` triples. Seconds.
=============  =======================  =================================================

`read_timing(path, format=None)` picks the reader from the extension, else from the
content. `write_seg` and `write_json` write atomically; both round-trip through the
readers.
"""

from __future__ import annotations

import bisect
import json
import json.decoder
import json.scanner
import math
import re
import stat
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import phones as _phones
from ..errors import InputError
from ..files import atomic_output, read_input

SIL = _phones.SIL

#: Gaps and overlaps up to this many seconds are closed silently (rounding in the files).
TOLERANCE_S = 1e-4
#: Limits that refuse absurd input.
MAX_PHONES = 100_000
MAX_TOTAL_S = 3600.0
MAX_PHONE_S = 20.0
#: Timing files larger than this are refused before reading.
MAX_FILE_BYTES = 64 * 1024 * 1024
#: A .lab in whole numbers (HTK 100 ns units) whose phones average less than this is refused:
#: its times are seconds or milliseconds (real phones last 30-300 ms).
HTK_MIN_MEAN_PHONE_S = 0.001
#: A timing file and its audio may end this far apart (absolute, or as a share of the audio).
MAX_AUDIO_MISMATCH_S = 1.0
MAX_AUDIO_MISMATCH_SHARE = 0.2

FORMATS = ("seg", "htk", "textgrid", "pho", "json")


class Phone(NamedTuple):
    phone: str
    start: float
    end: float

    @property
    def duration(self) -> float:
        return self.end - self.start


def _fmt_t(t: float) -> str:
    return f"{t:.6g}"


class PhoneTiming(Sequence):
    """An immutable, validated, contiguous sequence of `Phone` (canonical phone, start s, end s).

    `segments` is an iterable of ``(phone, start, end)``; see the module docstring for
    the rules. `where` (optional, one string per segment, e.g. ``"a.seg:12"``) is used
    in error messages.
    """

    __slots__ = ("_phones", "_bounds")

    def __init__(self, segments: Iterable, *, where: Sequence[str] | None = None, source: str | None = None):
        names: list[str] = []
        bounds: list[float] = [0.0]
        prefix = f"{source}: " if source else ""

        def loc(i: int) -> str:
            if where is not None and i < len(where):
                return f"{where[i]}: "
            return f"{prefix}segment {i + 1}: "

        def push(name: str, start: float, end: float) -> None:
            if names and names[-1] == SIL and name == SIL:
                bounds[-1] = end
            else:
                names.append(name)
                bounds.append(end)

        prev_end = 0.0
        count = 0
        for i, seg in enumerate(segments):
            try:
                phone, start, end = seg
            except (TypeError, ValueError):
                raise InputError(f"{loc(i)}expected (phone, start, end), got {seg!r:.60}") from None
            if not isinstance(phone, str):
                raise InputError(f"{loc(i)}expected a phone name (a string), got {phone!r:.40}")
            try:
                name = _phones.canonical(phone)
            except InputError as exc:
                raise InputError(f"{loc(i)}{exc}") from None
            try:
                start = float(start)
                end = float(end)
            except (TypeError, ValueError, OverflowError):
                raise InputError(f"{loc(i)}expected numeric times, got {seg!r:.60}") from None
            if not (math.isfinite(start) and math.isfinite(end)):
                raise InputError(f"{loc(i)}times must be finite numbers, got start {start} end {end}")
            if start < 0:
                raise InputError(f"{loc(i)}negative start time {_fmt_t(start)} s")
            if end <= start:
                raise InputError(
                    f"{loc(i)}phone {phone!r} has a duration of {_fmt_t(end - start)} s; expected end > start"
                )
            if end - start > MAX_PHONE_S:
                raise InputError(
                    f"{loc(i)}phone {phone!r} lasts {_fmt_t(end - start)} s; "
                    f"refusing segments longer than {MAX_PHONE_S:g} s"
                )
            if end > MAX_TOTAL_S:
                raise InputError(f"{loc(i)}end time {_fmt_t(end)} s; refusing timings longer than {MAX_TOTAL_S:g} s")
            count += 1
            if count > MAX_PHONES:
                raise InputError(f"{loc(i)}more than {MAX_PHONES} phones; refusing the timing")
            if start < prev_end - TOLERANCE_S:
                raise InputError(
                    f"{loc(i)}starts at {_fmt_t(start)} s, before the previous "
                    f"segment ends ({_fmt_t(prev_end)} s); expected times in order "
                    "without overlaps"
                )
            if end <= prev_end:  # within the overlap tolerance, but it would end before it starts
                raise InputError(
                    f"{loc(i)}ends at {_fmt_t(end)} s, not after the previous segment's end "
                    f"({_fmt_t(prev_end)} s); expected times in order without overlaps"
                )
            if start > prev_end + TOLERANCE_S:
                if start - prev_end > MAX_PHONE_S:
                    raise InputError(
                        f"{loc(i)}a gap of {_fmt_t(start - prev_end)} s before this "
                        f"phone; refusing pauses longer than {MAX_PHONE_S:g} s"
                    )
                push(SIL, prev_end, start)
            push(name, start, end)
            prev_end = end
        if not names:
            raise InputError(f"{prefix}no phones; expected at least one timed phone")
        self._phones = tuple(names)
        b = np.asarray(bounds, dtype=np.float64)
        b.setflags(write=False)
        self._bounds = b

    # -- construction helpers -------------------------------------------------------
    @classmethod
    def from_arrays(cls, phones: Sequence[str], starts, ends, **kw) -> PhoneTiming:
        starts = np.asarray(starts, dtype=np.float64).ravel()
        ends = np.asarray(ends, dtype=np.float64).ravel()
        if not (len(phones) == len(starts) == len(ends)):
            raise InputError(
                f"from_arrays: {len(phones)} phones, {len(starts)} starts, {len(ends)} ends; expected equal lengths"
            )
        return cls(zip(phones, starts.tolist(), ends.tolist()), **kw)

    @classmethod
    def concatenate(cls, parts: Iterable[PhoneTiming], offsets: Iterable[float] | None = None) -> PhoneTiming:
        """Join timings end to end (each part starts where the previous ended, or at `offsets`)."""
        segs: list[tuple[str, float, float]] = []
        at = 0.0
        offs = iter(offsets) if offsets is not None else None
        for part in parts:
            base = next(offs) if offs is not None else at
            segs.extend((p, s + base, e + base) for p, s, e in part)
            at = base + part.end
        return cls(segs)

    # -- sequence protocol ----------------------------------------------------------
    def __len__(self) -> int:
        return len(self._phones)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        n = len(self._phones)
        if i < 0:
            i += n
        if not 0 <= i < n:
            raise IndexError("PhoneTiming index out of range")
        return Phone(self._phones[i], float(self._bounds[i]), float(self._bounds[i + 1]))

    def __iter__(self) -> Iterator[Phone]:
        b = self._bounds.tolist()
        for i, p in enumerate(self._phones):
            yield Phone(p, b[i], b[i + 1])

    def __eq__(self, other) -> bool:
        if not isinstance(other, PhoneTiming):
            return NotImplemented
        return self._phones == other._phones and np.array_equal(self._bounds, other._bounds)

    def __hash__(self):
        return hash((self._phones, self._bounds.tobytes()))

    def __repr__(self) -> str:
        head = " ".join(self._phones[:8]) + (" ..." if len(self) > 8 else "")
        return f"PhoneTiming({len(self)} phones, {self.end:.3f} s: {head})"

    # -- views ----------------------------------------------------------------------
    @property
    def phones(self) -> tuple[str, ...]:
        return self._phones

    @property
    def boundaries(self) -> np.ndarray:
        """The n+1 boundary times (read-only): 0, end of phone 1, ..., end of the last phone."""
        return self._bounds

    @property
    def starts(self) -> np.ndarray:
        return self._bounds[:-1]

    @property
    def ends(self) -> np.ndarray:
        return self._bounds[1:]

    @property
    def durations(self) -> np.ndarray:
        return np.diff(self._bounds)

    @property
    def end(self) -> float:
        return float(self._bounds[-1])

    def to_list(self) -> list[tuple[str, float, float]]:
        return [(p.phone, p.start, p.end) for p in self]

    def shifted(self, offset: float) -> PhoneTiming:
        """The same phones `offset` seconds later (a leading SIL fills the start)."""
        return PhoneTiming((p, s + offset, e + offset) for p, s, e in self)

    def fitted_to(self, end_s: float, max_trim_s: float = 0.25) -> PhoneTiming:
        """This timing made to end exactly at `end_s` (e.g. the audio length).

        Longer: the last SIL is extended, or a SIL is appended. Shorter: the last
        segment is cut if it is SIL and keeps a positive length and the cut is at most
        `max_trim_s`; otherwise InputError.
        """
        end_s = float(end_s)
        segs = self.to_list()
        last_p, last_s, last_e = segs[-1]
        if abs(end_s - last_e) <= 1e-9:
            return self
        if end_s > last_e:
            segs.append((SIL, last_e, end_s))
            return PhoneTiming(segs)
        if last_p == SIL and end_s > last_s and last_e - end_s <= max_trim_s:
            segs[-1] = (SIL, last_s, end_s)
            return PhoneTiming(segs)
        raise InputError(
            f"the timing ends at {last_e:.4f} s, after the audio end {end_s:.4f} s, and cannot be cut there"
        )


def check_matches_audio(end_s: float, audio_s: float, timing_name, audio_name) -> None:
    """InputError when a timing file and its audio end far apart (more than MAX_AUDIO_MISMATCH_S
    and MAX_AUDIO_MISMATCH_SHARE of the audio): the face would move over silence or stop
    while the voice goes on, usually because the audio is not the timing's."""
    gap = abs(end_s - audio_s)
    if gap > max(MAX_AUDIO_MISMATCH_S, MAX_AUDIO_MISMATCH_SHARE * audio_s):
        raise InputError(
            f"{timing_name}: the phones end at {end_s:.2f} s but {audio_name} lasts {audio_s:.2f} s; "
            f"expected them within {MAX_AUDIO_MISMATCH_S:g} s or {100 * MAX_AUDIO_MISMATCH_SHARE:g}% "
            f"(is it the audio of this timing?)"
        )


# ----------------------------------------------------------------------------------
# file reading helpers


def _read_bytes(path: Path) -> bytes:
    try:
        st = path.stat()
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if stat.S_ISREG(st.st_mode) and st.st_size > MAX_FILE_BYTES:
        raise InputError(
            f"{path}: {st.st_size} bytes; refusing timing files larger than {MAX_FILE_BYTES // (1024 * 1024)} MiB"
        )
    # Devices, FIFOs and directories are refused, and the limit holds while reading too.
    return read_input(path, MAX_FILE_BYTES, "timing file")


def _decode(path: Path, data: bytes, allow_utf16: bool = False) -> str:
    if allow_utf16 and data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError as exc:
            raise InputError(f"{path}: byte {exc.start}: invalid UTF-16 text") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        off = exc.start + (3 if data.startswith(b"\xef\xbb\xbf") else 0)
        line = data.count(b"\n", 0, off) + 1
        raise InputError(
            f"{path}:{line}: byte offset {off}: invalid UTF-8 (byte 0x{data[off]:02x}); expected UTF-8 text"
        ) from None
    if "\x00" in text:
        off = text.index("\x00")
        raise InputError(f"{path}:{text.count(chr(10), 0, off) + 1}: NUL character; expected a text file")
    if not text.strip():
        raise InputError(f"{path}:1: empty file; expected phone timings")
    return text


def _float(tok: str, where: str, what: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise InputError(f"{where}: expected {what} (a number), got {tok[:40]!r}") from None
    if not math.isfinite(v):
        raise InputError(f"{where}: expected {what} as a finite number, got {tok[:40]!r}")
    return v


def _phone(tok: str, where: str, phoneset: str = "arpabet") -> str:
    try:
        return _phones.canonical(tok, phoneset)
    except InputError as exc:
        raise InputError(f"{where}: {exc}") from None


def _lines(text: str) -> Iterator[tuple[int, str]]:
    yield from enumerate(text.splitlines(), 1)


def _count_guard(n: int, where: str) -> None:
    if n > MAX_PHONES:
        raise InputError(f"{where}: more than {MAX_PHONES} phones; refusing the timing")


# ----------------------------------------------------------------------------------
# Festival .seg (ESPS xlabel)


def _parse_seg(path: Path, text: str) -> PhoneTiming:
    lines = list(_lines(text))
    hash_at = next((i for i, (_, line) in enumerate(lines) if line.strip() == "#"), None)
    if hash_at is None:
        raise InputError(
            f"{path}:1: expected a Festival/ESPS label file: header lines "
            "ending with a line '#', then 'END_TIME COLOUR PHONE' lines"
        )
    segs, where = [], []
    prev = 0.0
    for lineno, line in lines[hash_at + 1 :]:
        body = line.split(";", 1)[0].strip() if ";" in line else line.strip()
        if not body:
            continue
        loc = f"{path}:{lineno}"
        f = body.split()
        if len(f) == 3:
            t_tok, colour, phone = f
            _float(colour, loc, "a colour number in the second field")
        else:
            raise InputError(f"{loc}: expected 'END_TIME COLOUR PHONE', got {body[:60]!r}")
        end = _float(t_tok, loc, "an end time in seconds")
        segs.append((_phone(phone, loc), prev, end))
        where.append(loc)
        _count_guard(len(segs), loc)
        prev = end
    if not segs:
        raise InputError(
            f"{path}:{lines[hash_at][0]}: no phones after the '#' line; expected 'END_TIME COLOUR PHONE' lines"
        )
    return PhoneTiming(segs, where=where)


# ----------------------------------------------------------------------------------
# HTK / MOCHA .lab


def _parse_htk(path: Path, text: str) -> PhoneTiming:
    rows = []
    seconds = False
    for lineno, line in _lines(text):
        s = line.strip()
        if not s:
            continue
        if s == "///":
            break
        f = s.split()
        loc = f"{path}:{lineno}"
        if len(f) < 3:
            raise InputError(f"{loc}: expected 'START END LABEL', got {s[:60]!r}")
        for tok in f[:2]:
            if not re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", tok):
                what = "a start time" if tok is f[0] else "an end time"
                raise InputError(f"{loc}: expected {what} (a number), got {tok[:40]!r}")
            if not tok.lstrip("+-").isdigit():
                seconds = True
        rows.append((loc, f[0], f[1], _phone(f[2], loc)))
        _count_guard(len(rows), loc)
    if not rows:
        raise InputError(f"{path}:1: no labels; expected 'START END LABEL' lines")
    scale = 1.0 if seconds else 1e-7
    segs = [(p, _float(a, loc, "a start time") * scale, _float(b, loc, "an end time") * scale) for loc, a, b, p in rows]
    timing = PhoneTiming(segs, where=[r[0] for r in rows])
    if not seconds:
        # Whole numbers are HTK's 100 ns units; a mean phone shorter than HTK_MIN_MEAN_PHONE_S
        # means the file is in whole seconds or milliseconds, which would give a still face.
        span = max(e for _, _, e in segs) - min(b for _, b, _ in segs)
        if span / len(segs) < HTK_MIN_MEAN_PHONE_S:
            raise InputError(
                f"{path}:{rows[0][0].rsplit(':', 1)[1]}: whole-number times are read as HTK 100 ns units, "
                f"which makes {len(segs)} phones last {span * 1e3:.3g} ms in all; if the times are seconds "
                f"or milliseconds, write seconds with a decimal point (0.30)"
            )
    return timing


# ----------------------------------------------------------------------------------
# Praat TextGrid (long and short text formats)

_TG_TOKEN = re.compile(
    r'"(?P<str>(?:[^"]|"")*)"'  # a string; "" is an escaped quote
    r"|(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)(?![\w.])"
    r"|(?P<flag><exists>|<absent>)"
    r"|(?P<skip>\[[^\]\n]*\]|[A-Za-z_][\w?]*|!.*|[=:<>?]+|\s+)"
    r"|(?P<bad>.)",
    re.S,
)

PHONE_TIER_NAMES = ("phones", "phone", "phonemes", "phoneme", "segments", "segment")


WORD_TIER_NAMES = ("words", "word", "orthography", "ortho")


def _parse_textgrid(path: Path, text: str) -> PhoneTiming:
    tiers = _textgrid_tiers(path, text)
    picked = next((t for t in tiers if t[0].strip().lower() in PHONE_TIER_NAMES), tiers[0] if tiers else None)
    if picked is None:
        raise InputError(f"{path}:1: no interval tier; expected a tier named 'phones' or any interval tier")
    name, segs, where, cls_ln, tier_xmax = picked
    if not segs:
        raise InputError(f"{path}:{cls_ln}: tier {name!r} has no labelled intervals")
    segs = [(_phone(p, loc), a, b) for (p, a, b), loc in zip(segs, where)]
    if tier_xmax > segs[-1][2] + TOLERANCE_S:  # unlabelled time up to the tier's end: silence
        segs.append((SIL, segs[-1][2], tier_xmax))
        where.append(f"{path}:{cls_ln}")
    return PhoneTiming(segs, where=where)


def _textgrid_tiers(path: Path, text: str) -> list:
    """The interval tiers of a TextGrid as (name, [(label, start, end)], [location], line, xmax),
    labelled intervals only."""
    # A token stream of (kind, value, line) that reads the long and the short format alike:
    # the long format's 'key =' labels and '[n]' indices are skipped.
    toks: list[tuple[str, str, int]] = []
    line = 1
    for m in _TG_TOKEN.finditer(text):
        kind = m.lastgroup
        assert kind is not None  # every alternative of _TG_TOKEN is a named group
        if kind == "bad":
            raise InputError(f"{path}:{line}: unexpected character {m.group()!r} in a TextGrid")
        if kind != "skip":
            val = m.group(kind)
            toks.append((kind, val.replace('""', '"') if kind == "str" else val, line))
        line += m.group().count("\n")
    pos = 0

    def take(kind: str, what: str):
        nonlocal pos
        if pos >= len(toks):
            raise InputError(f"{path}:{line}: file ends early; expected {what}")
        k, v, ln = toks[pos]
        if k != kind:
            raise InputError(f"{path}:{ln}: expected {what}, got {v[:40]!r}")
        pos += 1
        return v, ln

    def number(what: str) -> tuple[float, int]:
        v, ln = take("num", what)
        return _float(v, f"{path}:{ln}", what), ln

    def count(what: str) -> int:
        v, ln = number(what)
        if v != int(v) or v < 0:
            raise InputError(f"{path}:{ln}: expected {what} (a whole number >= 0), got {v:g}")
        if v > MAX_PHONES:
            raise InputError(f"{path}:{ln}: {what} is {v:g}; refusing more than {MAX_PHONES}")
        return int(v)

    v, ln = take("str", 'File type = "ooTextFile"')
    if v != "ooTextFile":
        raise InputError(f'{path}:{ln}: expected File type = "ooTextFile", got {v[:40]!r}')
    v, ln = take("str", 'Object class = "TextGrid"')
    if v != "TextGrid":
        raise InputError(f'{path}:{ln}: expected Object class = "TextGrid", got {v[:40]!r}')
    number("xmin of the TextGrid")
    number("xmax of the TextGrid")
    flag, ln = take("flag", "<exists> (the TextGrid has tiers)")
    if flag != "<exists>":
        raise InputError(f"{path}:{ln}: the TextGrid has no tiers; expected a phone tier")
    n_tiers = count("the number of tiers")
    tiers = []
    for _ in range(n_tiers):
        cls, cls_ln = take("str", 'a tier class ("IntervalTier" or "TextTier")')
        name, _ = take("str", "a tier name")
        number("tier xmin")
        tier_xmax, _ = number("tier xmax")
        n = count("the number of intervals or points")
        if cls == "IntervalTier":
            segs, where = [], []
            for _ in range(n):
                a, ln = number("an interval xmin")
                b, _ = number("an interval xmax")
                label, _ = take("str", "an interval text")
                loc = f"{path}:{ln}"
                label = label.strip()
                if label:
                    segs.append((label, a, b))
                    where.append(loc)
            tiers.append((name, segs, where, cls_ln, tier_xmax))
        elif cls == "TextTier":
            for _ in range(n):
                number("a point time")
                take("str", "a point mark")
        else:
            raise InputError(f'{path}:{cls_ln}: expected a tier class "IntervalTier" or "TextTier", got {cls[:40]!r}')
    if pos < len(toks):
        raise InputError(f"{path}:{toks[pos][2]}: unexpected data after the last tier (the tier count says {n_tiers})")
    return tiers


# ----------------------------------------------------------------------------------
# MBROLA .pho


def _parse_pho(path: Path, text: str) -> PhoneTiming:
    segs, where = [], []
    t = 0.0
    for lineno, line in _lines(text):
        s = line.split(";", 1)[0].strip()
        if not s or s.startswith("#"):
            continue
        loc = f"{path}:{lineno}"
        f = s.split()
        if len(f) < 2:
            raise InputError(f"{loc}: expected 'PHONE DURATION_MS [POSITION PITCH]...', got {s[:60]!r}")
        dur = _float(f[1], loc, "a duration in milliseconds") / 1000.0
        if dur <= 0:
            raise InputError(f"{loc}: duration {f[1]} ms; expected a positive duration")
        pitch = f[2:]
        if len(pitch) % 2:
            raise InputError(f"{loc}: expected pitch targets in pairs 'POSITION_% HZ', got {len(pitch)} numbers")
        for k in range(0, len(pitch), 2):
            p = _float(pitch[k], loc, "a pitch position in percent")
            hz = _float(pitch[k + 1], loc, "a pitch in Hz")
            if not (0 <= p <= 100) or hz < 0:
                raise InputError(
                    f"{loc}: pitch target ({pitch[k]}, {pitch[k + 1]}); expected "
                    "a position 0..100 % and a pitch >= 0 Hz"
                )
        segs.append((_phone(f[0], loc, "sampa"), t, t + dur))
        where.append(loc)
        _count_guard(len(segs), loc)
        t += dur
    if not segs:
        raise InputError(f"{path}:1: no phones; expected 'PHONE DURATION_MS' lines")
    return PhoneTiming(segs, where=where)


# ----------------------------------------------------------------------------------
# JSON


class _LDict(dict):
    line = 0


class _LList(list):
    line = 0


def _located_decoder(text: str):
    """A JSON decoder whose objects and arrays remember the line they start on."""
    newlines = [m.start() for m in re.finditer("\n", text)]
    dec = json.JSONDecoder(parse_constant=lambda c: float("nan"))
    # parse_object, parse_array and scan_once are JSONDecoder's undocumented hooks, and
    # py_make_scanner the pure-Python scanner that calls them: typeshed declares none of them.
    base_obj, base_arr = dec.parse_object, dec.parse_array  # type: ignore[attr-defined]

    def line_of(idx: int) -> int:
        return bisect.bisect_left(newlines, idx) + 1

    def parse_object(s_and_end, *args):
        obj, end = base_obj(s_and_end, *args)
        out = _LDict(obj)
        out.line = line_of(s_and_end[1] - 1)
        return out, end

    def parse_array(s_and_end, *args):
        arr, end = base_arr(s_and_end, *args)
        out = _LList(arr)
        out.line = line_of(s_and_end[1] - 1)
        return out, end

    dec.parse_object = parse_object  # type: ignore[attr-defined]
    dec.parse_array = parse_array  # type: ignore[attr-defined]
    dec.scan_once = json.scanner.py_make_scanner(dec)  # type: ignore[attr-defined]
    return dec


def _json_doc(path: Path, text: str):
    try:
        return _located_decoder(text).decode(text)
    except json.JSONDecodeError as exc:
        raise InputError(
            f"{path}:{exc.lineno}: invalid JSON ({exc.msg}); expected "
            '{"phones": [{"phone": ..., "start": ..., "end": ...}, ...]}'
        ) from None
    except RecursionError:
        raise InputError(f"{path}:1: JSON nested too deeply; expected a list of phones") from None
    except ValueError as exc:  # e.g. an integer literal with too many digits
        raise InputError(f"{path}: invalid JSON number ({str(exc)[:60]})") from None


def _parse_json(path: Path, text: str) -> PhoneTiming:
    doc = _json_doc(path, text)
    items = doc
    # The decoder makes every object an _LDict and every array an _LList.
    if isinstance(doc, _LDict):
        if "phones" not in doc:
            raise InputError(f'{path}:{doc.line}: expected a key "phones" holding the list of timed phones')
        items = doc["phones"]
    if not isinstance(items, _LList):
        ln = getattr(items, "line", getattr(doc, "line", 1))
        raise InputError(f'{path}:{ln}: expected a list of phones ("phones": [...])')
    if len(items) > MAX_PHONES:
        raise InputError(f"{path}:{items.line}: {len(items)} phones; refusing more than {MAX_PHONES}")
    segs, where = [], []
    for k, item in enumerate(items):
        ln = getattr(item, "line", items.line)
        loc = f"{path}:{ln}"
        if isinstance(item, dict):
            missing = [key for key in ("phone", "start", "end") if key not in item]
            if missing:
                raise InputError(
                    f"{loc}: phone {k + 1}: missing key(s) {', '.join(missing)}; "
                    'expected {"phone": ..., "start": ..., "end": ...}'
                )
            phone, a, b = item["phone"], item["start"], item["end"]
        elif isinstance(item, list) and len(item) == 3:
            phone, a, b = item
        else:
            raise InputError(
                f'{loc}: phone {k + 1}: expected {{"phone": ..., "start": ..., '
                f'"end": ...}} or ["PHONE", START, END], got {json.dumps(item)[:60]}'
            )
        if not isinstance(phone, str):
            raise InputError(f"{loc}: phone {k + 1}: expected the phone as a string, got {json.dumps(phone)[:40]}")
        for what, v in (("start", a), ("end", b)):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError(
                    f"{loc}: phone {k + 1}: expected {what} in seconds as a number, got {json.dumps(v)[:40]}"
                )
            try:
                finite = math.isfinite(v)
            except OverflowError:
                finite = False
            if not finite:
                raise InputError(f"{loc}: phone {k + 1}: {what} must be a finite number")
        segs.append((_phone(phone, loc), a, b))
        where.append(loc)
    if not segs:
        raise InputError(f"{path}:{items.line}: the list of phones is empty")
    return PhoneTiming(segs, where=where)


# ----------------------------------------------------------------------------------
# dispatch

_PARSERS = {"seg": _parse_seg, "htk": _parse_htk, "textgrid": _parse_textgrid, "pho": _parse_pho, "json": _parse_json}
_EXT = {".seg": "seg", ".lab": "lab", ".textgrid": "textgrid", ".pho": "pho", ".json": "json"}


def _has_hash_line(text: str) -> bool:
    return re.search(r"^[ \t]*#[ \t]*\r?$", text, re.M) is not None


_NUM = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")


def _sniff(text: str) -> str | None:
    head = text.lstrip()
    if head.startswith(("{", "[")):
        return "json"
    if "ooTextFile" in head[:200]:
        return "textgrid"
    lines = [ln.split(";", 1)[0].split() for ln in text.splitlines()]
    lines = [f for f in lines if f]
    if not lines:
        return None
    hashes = [i for i, f in enumerate(lines) if f == ["#"]]
    if hashes and hashes[0] + 1 < len(lines) and _NUM.fullmatch(lines[hashes[0] + 1][0]):
        return "seg"
    first = lines[0]
    if len(first) >= 3 and _NUM.fullmatch(first[0]) and _NUM.fullmatch(first[1]):
        return "htk"
    if len(first) >= 2 and not _NUM.fullmatch(first[0]) and _NUM.fullmatch(first[1]):
        return "pho"
    return None


def read_timing(path, format: str | None = None) -> PhoneTiming:
    """Read a phone-timing file into a `PhoneTiming`.

    `format` is one of `FORMATS`; by default it comes from the extension (``.lab``: ESPS
    if the file has a ``#`` header line, else HTK/MOCHA), else from the content.
    """
    path = Path(path)
    return _phones_of(path, *_timing_source(path, format))


def read_timing_words(path, format: str | None = None) -> tuple[PhoneTiming, tuple]:
    """`read_timing` and `read_words` of one file, read and decoded once."""
    path = Path(path)
    data, fmt, text = _timing_source(path, format)
    words = _words_of(path, fmt, text)
    return _phones_of(path, data, fmt, text), words


def _timing_source(path: Path, format: str | None) -> tuple[bytes, str | None, str]:
    """(the file's bytes, its format from `format` or the extension (None: not known yet), its
    text), read once (bounded) for the phone and the word readers."""
    if format is not None and format not in _PARSERS:
        raise InputError(f"{path}: unknown timing format {format!r}; expected one of {', '.join(FORMATS)}")
    data = _read_bytes(path)
    fmt = format or _EXT.get(path.suffix.lower())
    return data, fmt, _decode(path, data, allow_utf16=fmt in (None, "textgrid"))


def _phones_of(path: Path, data: bytes, fmt: str | None, text: str) -> PhoneTiming:
    if not data.strip():
        raise InputError(f"{path}:1: empty file; expected phone timings")
    if fmt == "lab":
        fmt = "seg" if _has_hash_line(text) else "htk"
    if fmt is None:
        fmt = _sniff(text)
        if fmt is None:
            raise InputError(
                f"{path}:1: cannot tell the timing format from the name or content; "
                f"expected one of {', '.join(FORMATS)} (.seg .lab .TextGrid .pho .json)"
            )
    return _PARSERS[fmt](path, text)


# labels of a word tier or list that mark no word (pauses)
_NOT_WORDS = ("", "sil", "sp", "<sil>", "pau", "#", "<s>", "</s>")


def _json_words(path: Path, text: str) -> list:
    doc = _json_doc(path, text)
    items = doc.get("words") if isinstance(doc, _LDict) else None
    if items is None:
        return []
    if not isinstance(items, _LList):
        raise InputError(f'{path}:{doc.line}: expected "words" as a list of {{"word": ..., "start": ..., "end": ...}}')
    if len(items) > MAX_PHONES:
        raise InputError(f"{path}:{items.line}: {len(items)} words; refusing more than {MAX_PHONES}")
    out = []
    for k, item in enumerate(items):
        loc = f"{path}:{getattr(item, 'line', items.line)}"
        if isinstance(item, dict) and all(key in item for key in ("word", "start", "end")):
            w, a, b = item["word"], item["start"], item["end"]
        elif isinstance(item, list) and len(item) == 3:
            w, a, b = item
        else:
            raise InputError(
                f'{loc}: word {k + 1}: expected {{"word": ..., "start": ..., "end": ...}} or ["WORD", START, END], '
                f"got {json.dumps(item)[:60]}"
            )
        ok = all(not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v) for v in (a, b))
        if not isinstance(w, str) or not ok:
            raise InputError(f"{loc}: word {k + 1}: expected a string and start and end in seconds as finite numbers")
        out.append((w, a, b, loc))
    return out


def read_words(path, format: str | None = None) -> tuple:
    """The words of a timing file as (word, start_s, end_s): a TextGrid's word tier ("words",
    "word", "orthography"), a JSON timing's "words" list; () for other formats or none there.
    Pauses ("sil", "sp", empty) are left out; a word must lie within 0 .. its end, in order."""
    path = Path(path)
    _, fmt, text = _timing_source(path, format)
    return _words_of(path, fmt, text)


def _words_of(path: Path, fmt: str | None, text: str) -> tuple:
    fmt = fmt or _sniff(text)
    if fmt == "textgrid":
        tier = next((t for t in _textgrid_tiers(path, text) if t[0].strip().lower() in WORD_TIER_NAMES), None)
        raw = [] if tier is None else [(w, a, b, loc) for (w, a, b), loc in zip(tier[1], tier[2])]
    elif fmt == "json":
        raw = _json_words(path, text)
    else:
        return ()
    words, last = [], 0.0
    for w, a, b, loc in raw:
        w = w.strip()
        if w.lower() in _NOT_WORDS:
            continue
        if a < last - TOLERANCE_S or b < a:
            raise InputError(f"{loc}: word {w[:40]!r} at {a:g}..{b:g} s: expected words in time order, end >= start")
        words.append((w, float(a), float(b)))
        last = b
    return tuple(words)


def read_seg(path) -> PhoneTiming:
    return read_timing(path, "seg")


def read_lab(path) -> PhoneTiming:
    return read_timing(path, "htk")


def read_textgrid(path) -> PhoneTiming:
    return read_timing(path, "textgrid")


def read_pho(path) -> PhoneTiming:
    return read_timing(path, "pho")


def read_json(path) -> PhoneTiming:
    return read_timing(path, "json")


# ----------------------------------------------------------------------------------
# writers (atomic)


def write_seg(timing: PhoneTiming, path) -> None:
    """Write a Festival-style ``.seg`` (``#`` then ``END 125 PHONE``), canonical phone names."""
    lines = ["#"] + [f"{e:.6f} 125 {p}" for p, _, e in timing]
    with atomic_output(path) as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_json(timing: PhoneTiming, path) -> None:
    """Write ``{"phones": [{"phone", "start", "end"}, ...]}`` (seconds, canonical phones)."""
    doc = {
        "format": "thinkhead-phone-timing",
        "version": 1,
        "phones": [{"phone": p, "start": s, "end": e} for p, s, e in timing],
    }
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
