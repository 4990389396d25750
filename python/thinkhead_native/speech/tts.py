"""Text to speech with phone timing: Festival (warm process), espeak-ng and recorded speech.

`Festival(voice)` keeps one ``festival --pipe`` process and reads each utterance's ``.seg``
timing; `Espeak(voice)` and `speech_from_recording` get their timing by forced alignment.
The text never enters Scheme source (it reaches Festival as a string datum read from a private
file): docs/tts.md explains why that keeps text from running code, and how crashes and long
text are handled.
"""

from __future__ import annotations

import collections
import os
import re
import secrets
import select
import shutil
import subprocess
import tempfile
import threading
import time
import unicodedata
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import audio
from ..errors import InputError, ToolError
from .align import force_align_words
from .timing import PhoneTiming, read_timing

#: Festival voices: short name -> (Scheme voice function, Debian package).
FESTIVAL_VOICES = {
    "kal": ("voice_kal_diphone", "festvox-kallpc16k"),
    "slt": ("voice_cmu_us_slt_arctic_hts", "festvox-us-slt-hts"),
}
#: Festival's Lisp heap (cells) per voice, instead of its default of 10,000,000 (about 330 MB,
#: every page touched at start: 0.4-0.5 s of its start-up). The longest sentence Festival is
#: given (4 x MAX_SENTENCE_CHARS) needs about 1.2 M cells with the HTS voice (slt) and far fewer
#: with the diphone voice (kal: 4,000 characters in 250,000). Out of heap, Festival crashes; the
#: retry after a crash starts it with its default heap.
FESTIVAL_HEAP = {"kal": 1_000_000, "slt": 3_000_000}
#: Sentences longer than this are split at commas/semicolons/spaces before synthesis.
MAX_SENTENCE_CHARS = 400
#: `synthesize` refuses more text than this (about an hour of speech); stream it instead.
MAX_TEXT_CHARS = 50_000
#: The .seg may end this much after the audio (the last SIL is cut) or before it (padded).
MAX_TIMING_MISMATCH_S = 0.25
#: Allowed difference between a Speech's timing end and its audio length.
SPEECH_END_TOLERANCE_S = 0.010

_SAFE_PATH = re.compile(r"[A-Za-z0-9_./-]+")
_PUNCT_MAP = {
    "\u2018": "'",
    "\u2019": "'",
    "\u201a": "'",
    "\u201b": "'",
    "\u2032": "'",
    "\u201c": '"',
    "\u201d": '"',
    "\u201e": '"',
    "\u2033": '"',
    "\u00ab": '"',
    "\u00bb": '"',
    "\u2013": "-",
    "\u2014": " - ",
    "\u2212": "-",
    "\u2026": "...",
    "\u00a0": " ",
    # Latin letters that have no accent to drop (NFKD leaves them whole):
    "\u00df": "ss",
    "\u00e6": "ae",
    "\u00c6": "Ae",
    "\u0153": "oe",
    "\u0152": "Oe",
    "\u00f8": "o",
    "\u00d8": "O",
    "\u0142": "l",
    "\u0141": "L",
    "\u0111": "d",
    "\u0110": "D",
    "\u00fe": "th",
    "\u00de": "Th",
    "\u00f0": "d",
    "\u00d0": "D",
    "\u0131": "i",
}


# ----------------------------------------------------------------------------------
# text


def clean_text(text) -> str:
    """Text as Festival/espeak get it: printable ASCII, single spaces, no control characters.

    Accents are dropped (``café`` -> ``cafe``), typographic quotes and dashes become ASCII,
    other characters outside printable ASCII (including all control and format characters,
    newlines and tabs) become spaces. Raises InputError for a non-string.
    """
    if not isinstance(text, str):
        raise InputError(f"expected text as a string, got {type(text).__name__}")
    text = "".join(_PUNCT_MAP.get(c, c) for c in text)
    text = unicodedata.normalize("NFKD", text)
    out = []
    for c in text:
        if " " <= c <= "~":
            out.append(c)
        elif unicodedata.combining(c):
            continue
        else:
            out.append(" ")
    return " ".join("".join(out).split())


def _scripts_not_spoken(text: str) -> list[str]:
    """The scripts (CYRILLIC, CJK, ARABIC, GREEK, ...) of the letters in `text` that are not Latin
    letters once their accents are dropped: the voices (English) cannot say them."""
    scripts: dict[str, None] = {}
    for c in text:
        if c.isalpha() and not unicodedata.normalize("NFKD", _PUNCT_MAP.get(c, c)).encode("ascii", "ignore").strip():
            script = unicodedata.name(c, "UNKNOWN").split()[0]
            if script != "LATIN":  # a rare Latin letter is dropped like an accent
                scripts.setdefault(script, None)
    return list(scripts)


def _require_speakable(cleaned: str, original: str) -> None:
    scripts = _scripts_not_spoken(original)
    if scripts:
        raise InputError(
            f"text {original[:40]!r}: letters of the {', '.join(s.title() for s in scripts[:3])} script; the "
            "voices speak English: Latin letters (accents are dropped), digits and punctuation; transliterate it"
        )
    if not re.search(r"[A-Za-z0-9]", cleaned):
        what = "empty text" if not original.strip() else f"text {original[:40]!r}"
        raise InputError(f"{what}: nothing to say (expected at least one letter or digit)")


_SENT_END = re.compile(r"""(?<=[.!?])["')\]]*\s+(?=\S)""")


def split_sentences(text: str, max_chars: int = MAX_SENTENCE_CHARS) -> Iterator[str]:
    """Cleaned sentences of `text`, lazily: split after ``. ! ?`` followed by space; a
    sentence longer than `max_chars` is split at the last ``, ; :`` or space before the limit.
    Pieces with nothing to say (no letter or digit) are dropped."""
    cleaned = clean_text(text)
    start = 0
    for m in _SENT_END.finditer(cleaned):
        yield from _chunks(cleaned[start : m.start() + len(m.group().rstrip())].strip(), max_chars)
        start = m.end()
    yield from _chunks(cleaned[start:].strip(), max_chars)


def _chunks(sentence: str, max_chars: int) -> Iterator[str]:
    while len(sentence) > max_chars:
        cut = max(sentence.rfind(p, 0, max_chars) for p in (",", ";", ":"))
        cut = cut + 1 if cut > max_chars // 4 else sentence.rfind(" ", 0, max_chars)
        if cut <= 0:
            cut = max_chars
        piece, sentence = sentence[:cut].strip(), sentence[cut:].strip()
        if re.search(r"[A-Za-z0-9]", piece):
            yield piece
    if re.search(r"[A-Za-z0-9]", sentence):
        yield sentence


_ONES = (
    "zero one two three four five six seven eight nine ten "
    "eleven twelve thirteen fourteen fifteen sixteen seventeen eighteen nineteen"
).split()
_TENS = "_ _ twenty thirty forty fifty sixty seventy eighty ninety".split()
_GROUPS = ["", "thousand", "million", "billion", "trillion"]


def _below_thousand(n: int, and_first: bool) -> list[str]:
    words = []
    if n >= 100:
        words += [_ONES[n // 100], "hundred"]
        n %= 100
        if n:
            words.append("and")
    elif n and and_first:
        words.append("and")
    if n >= 20:
        words.append(_TENS[n // 10])
        n %= 10
        if n:
            words.append(_ONES[n])
    elif n or not words:
        words.append(_ONES[n])
    return words


def number_words(digits: str) -> list[str]:
    """A run of digits as words, as espeak-ng's English voice says them (so that its speech can
    be aligned to them): 42 -> forty two, 1005 -> one thousand and five, 1999 -> nineteen hundred
    and ninety nine; a leading zero or more than 15 digits digit by digit (007 -> zero zero seven)."""
    if len(digits) > 15 or (len(digits) > 1 and digits[0] == "0"):
        return [_ONES[int(d)] for d in digits]
    n = int(digits)
    if 1901 <= n <= 1999:
        return ["nineteen", "hundred", *_below_thousand(n % 100, True)]
    if n < 1000:
        return _below_thousand(n, False)
    groups = []
    while n:
        groups.append(n % 1000)
        n //= 1000
    words: list[str] = []
    for i in range(len(groups) - 1, -1, -1):
        g = groups[i]
        if g:
            words += _below_thousand(g, and_first=(i == 0 and g < 100))
            if _GROUPS[i]:
                words.append(_GROUPS[i])
    return words


def words_of(transcript: str) -> list[str]:
    """The words of a transcript for forced alignment: lower case, letters, apostrophes; numbers
    spelled out as espeak-ng says them (3.5 -> three point five)."""
    text = clean_text(transcript).lower()
    text = re.sub(r"(\d)\.(\d+)", lambda m: m.group(1) + " point " + " ".join(m.group(2)), text)
    words = []
    for w in re.findall(r"[a-z']+|\d+", text):
        if w[0].isdigit():
            words += number_words(w)
        elif w.strip("'"):
            words.append(w.strip("'"))
    return words


# ----------------------------------------------------------------------------------
# Speech


@dataclass(frozen=True)
class Speech:
    """Mono speech samples (int16 or float32 in [-1, 1]) at `rate` Hz with its phone timing."""

    samples: np.ndarray
    rate: int
    timing: PhoneTiming
    text: str = ""
    meta: dict = field(default_factory=dict, compare=False)
    #: The spoken words as (word, start_s, end_s), when the engine tells them (Festival does).
    words: tuple = field(default=(), compare=False)

    def __post_init__(self):
        s = np.asarray(self.samples)
        if s.ndim != 1 or s.dtype not in (np.int16, np.float32):
            raise InputError(f"Speech samples must be 1-D int16 or float32, got {s.dtype} with shape {s.shape}")
        if int(self.rate) <= 0:
            raise InputError(f"Speech rate must be positive, got {self.rate}")
        object.__setattr__(self, "samples", s)
        object.__setattr__(self, "rate", int(self.rate))
        if not isinstance(self.timing, PhoneTiming):
            raise InputError("Speech timing must be a PhoneTiming")
        if abs(self.timing.end - self.duration) > SPEECH_END_TOLERANCE_S:
            raise InputError(f"the timing ends at {self.timing.end:.3f} s but the audio lasts {self.duration:.3f} s")

    @property
    def duration(self) -> float:
        return self.samples.size / self.rate

    def as_int16(self) -> np.ndarray:
        if self.samples.dtype == np.int16:
            return self.samples
        return np.clip(np.round(self.samples * 32767.0), -32768, 32767).astype(np.int16)

    def as_float32(self) -> np.ndarray:
        if self.samples.dtype == np.float32:
            return self.samples
        return (self.samples.astype(np.float32) / 32768.0).astype(np.float32)

    def write_wav(self, path) -> None:
        """Write a 16-bit PCM mono .wav, atomically."""
        audio.write_wav(path, self.as_int16(), self.rate)

    @classmethod
    def concatenate(cls, parts: Sequence[Speech]) -> Speech:
        """One Speech of several, end to end (same rate)."""
        parts = list(parts)
        if not parts:
            raise InputError("nothing to join: no speech")
        if len(parts) == 1:
            return parts[0]
        rates = {p.rate for p in parts}
        if len(rates) != 1:
            raise InputError(f"cannot join speech at different rates {sorted(rates)}")
        rate = rates.pop()
        if all(p.samples.dtype == np.int16 for p in parts):
            samples = np.concatenate([p.samples for p in parts])
        else:
            samples = np.concatenate([p.as_float32() for p in parts])
        offsets = np.cumsum([0] + [p.samples.size for p in parts[:-1]]) / rate
        timing = PhoneTiming.concatenate([p.timing for p in parts], offsets.tolist())
        timing = timing.fitted_to(samples.size / rate, max_trim_s=SPEECH_END_TOLERANCE_S)
        words = tuple((w, float(a + off), float(b + off)) for p, off in zip(parts, offsets) for w, a, b in p.words)
        return cls(samples, rate, timing, " ".join(p.text for p in parts if p.text), words=words)


def _read_tool_wav(path: Path, what: str) -> tuple[np.ndarray, int]:
    """The wav an external program wrote (its fault, a ToolError, if it cannot be read)."""
    try:
        return audio.read_wav(path)
    except InputError as exc:
        raise ToolError(f"{what} wrote an unreadable wav: {exc}") from None


def _fit_timing(timing: PhoneTiming, n_samples: int, rate: int, what: str) -> PhoneTiming:
    dur = n_samples / rate
    if abs(timing.end - dur) > MAX_TIMING_MISMATCH_S:
        raise ToolError(f"{what}: the phone timing ends at {timing.end:.3f} s but the audio lasts {dur:.3f} s")
    try:
        return timing.fitted_to(dur, max_trim_s=MAX_TIMING_MISMATCH_S)
    except InputError as exc:
        raise ToolError(f"{what}: {exc}") from None


# ----------------------------------------------------------------------------------
# Festival


def _read_festival_words(path: Path, end_s: float) -> tuple:
    """Festival's words file ("start end word" lines) as (word, start, end), within the audio."""
    try:
        text = path.read_text(encoding="latin-1")
    except OSError:
        return ()
    out = []
    for line in text.splitlines():
        parts = line.split(maxsplit=2)
        if len(parts) != 3:
            continue
        try:
            a, b = min(float(parts[0]), end_s), min(float(parts[1]), end_s)
        except ValueError:
            raise ToolError(f"festival wrote a words line that cannot be read: {line[:60]!r}") from None
        if b > a:
            out.append((parts[2], a, b))
    return tuple(out)


class _Crash(Exception):
    """The festival process died or did not answer in time."""


_PRELUDE = """\
(define (thinkhead_synth infile nbytes wavfile segfile)
  (let ((fd (fopen infile "rb")) (text nil) (utt nil))
    (set! text (fread nbytes fd))
    (fclose fd)
    (set! utt (utt.synth (eval (list 'Utterance 'Text text))))
    (utt.save.wave utt wavfile 'riff)
    (utt.save.segs utt segfile)
    (thinkhead_words utt (string-append segfile ".words"))
    t))
(define (thinkhead_words utt file)
  (let ((fd (fopen file "w")))
    (mapcar
     (lambda (w)
       (format fd "%f %f %s\n" (item.feat w "word_start") (item.feat w "word_end") (item.name w)))
     (utt.relation.items utt 'Word))
    (fclose fd)))
"""


#: Festival is restarted when its process has grown by more than this since its start (MB),
#: checked every GROWTH_CHECK_EVERY sentences.
MAX_GROWTH_MB = 96.0
GROWTH_CHECK_EVERY = 16


class Festival:
    """A warm Festival process (``festival --pipe``) for one voice.

    ``voice``: ``"kal"`` (voice_kal_diphone, 16 kHz) or ``"slt"`` (voice_cmu_us_slt_arctic_hts).
    The process starts in the constructor (so a missing program or voice fails early) and is
    reused for every call; use as a context manager or call `close`.
    """

    def __init__(self, voice: str = "kal", *, timeout: float = 60.0, binary: str = "festival"):
        if voice not in FESTIVAL_VOICES:
            raise InputError(f"unknown Festival voice {voice!r}; choose one of {', '.join(sorted(FESTIVAL_VOICES))}")
        self.voice = voice
        self._voice_fn, self._package = FESTIVAL_VOICES[voice]
        self.timeout = float(timeout)
        exe = shutil.which(binary)
        if exe is None:
            raise ToolError(
                f"festival is not installed ({binary!r} not found): apt-get install festival {self._package}"
            )
        self._exe = exe
        self._dir = Path(tempfile.mkdtemp(prefix="thinkhead-festival-"))
        if not _SAFE_PATH.fullmatch(str(self._dir)):
            shutil.rmtree(self._dir, ignore_errors=True)
            raise ToolError(
                f"the temporary directory {str(self._dir)!r} has characters that are "
                "unsafe in Scheme source; set TMPDIR to a plain path"
            )
        self._nonce = secrets.token_hex(8)
        self._proc: subprocess.Popen | None = None
        self._stderr: collections.deque = collections.deque(maxlen=200)
        self._out = b""
        self._count = 0
        self.starts = 0  # processes started so far (a restart increments it)
        self._base_rss: float | None = None  # MB resident after start-up
        self._lock = threading.Lock()
        self._heap: int | None = FESTIVAL_HEAP.get(voice)  # None: Festival's default
        self._start()

    # -- process management ---------------------------------------------------------
    @property
    def pid(self) -> int | None:
        return self._proc.pid if self._proc is not None else None

    def _start(self) -> None:
        self._kill()
        try:
            proc = subprocess.Popen(
                [self._exe, "--pipe", *(["--heap", str(self._heap)] if self._heap else [])],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                bufsize=0,
                cwd=self._dir,
            )
        except OSError as exc:
            raise ToolError(f"festival could not be started: {exc}") from None
        self._proc = proc
        self._out = b""
        self._stderr.clear()
        self.starts += 1
        threading.Thread(target=self._drain, args=(proc, self._stderr), daemon=True).start()
        ready = f"thinkhead-ready-{self._nonce}-{self.starts}"
        novoice = f"thinkhead-novoice-{self._nonce}-{self.starts}"
        fn = self._voice_fn
        try:
            self._send(
                _PRELUDE + f'(if (symbol-bound? \'{fn}) (begin ({fn}) (print "{ready}")) '
                f'(print "{novoice}"))\n(fflush nil)\n'
            )
            got = self._wait((ready, novoice), self.timeout)
        except _Crash as exc:
            self._kill()
            if self._heap is not None:  # too small a heap for the voice: Festival's default
                self._heap = None
                return self._start()
            raise ToolError(f"festival did not start: {exc}") from None
        self._base_rss = self._rss_mb()
        if got == novoice:
            self._kill()
            raise ToolError(
                f"the Festival voice {self.voice!r} ({fn}) is not installed: apt-get install {self._package}"
            )

    @staticmethod
    def _drain(proc, sink) -> None:
        """Collect festival's stderr (in a thread, so that a full pipe never blocks it)."""
        try:
            for line in iter(proc.stderr.readline, b""):
                sink.append(line.decode("latin-1").rstrip())
        except (OSError, ValueError):  # pragma: no cover - the pipe went away
            pass
        finally:
            try:
                proc.stderr.close()
            except OSError:  # pragma: no cover
                pass

    def _send(self, scheme: str) -> None:
        proc = self._proc
        assert proc is not None and proc.stdin is not None  # started (with stdin=PIPE), not killed
        try:
            proc.stdin.write(scheme.encode("ascii"))
            proc.stdin.flush()
        except (BrokenPipeError, OSError, ValueError) as exc:
            raise _Crash(f"festival exited (exit code {proc.poll()}): {exc}") from None

    def _wait(self, markers, timeout: float) -> str:
        """Read stdout until a line is one of `markers` (printed by Scheme `print`); return it."""
        markers = (markers,) if isinstance(markers, str) else tuple(markers)
        want = {f'"{m}"'.encode(): m for m in markers}
        deadline = time.monotonic() + timeout
        proc = self._proc
        assert proc is not None and proc.stdout is not None  # started (with stdout=PIPE), not killed
        fd = proc.stdout.fileno()
        while True:
            lines = self._out.split(b"\n")
            for i, line in enumerate(lines[:-1]):
                if line.strip() in want:
                    self._out = b"\n".join(lines[i + 1 :])
                    return want[line.strip()]
            left = deadline - time.monotonic()
            if left <= 0:
                raise _Crash(f"no answer within {timeout:g} s")
            ready, _, _ = select.select([fd], [], [], left)
            if ready:
                chunk = os.read(fd, 65536)
                if not chunk:
                    try:
                        proc.wait(timeout=5)
                    except subprocess.TimeoutExpired:
                        pass
                    raise _Crash(
                        f"festival exited (exit code {proc.returncode})"
                        + (f": {self._errors()}" if self._errors() else "")
                    )
                self._out = (self._out + chunk)[-65536:]

    def _rss_mb(self) -> float | None:
        try:
            for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
        except (OSError, ValueError, IndexError):
            pass
        return None

    def _grown_too_much(self) -> bool:
        """Festival's process grows (about 1 MB a sentence, never given back): every
        GROWTH_CHECK_EVERY requests its resident size is compared with its size after start-up."""
        if self._count % GROWTH_CHECK_EVERY or self._base_rss is None:
            return False
        rss = self._rss_mb()
        return rss is not None and rss > self._base_rss + MAX_GROWTH_MB

    def _out_of_heap(self) -> bool:
        """Festival said it ran out of its Lisp heap (SIOD's "ran out of storage")."""
        time.sleep(0.05)  # let the stderr reader catch up
        return any("ran out of storage" in ln for ln in self._stderr)

    def _errors(self) -> str:
        errs = [ln for ln in self._stderr if "ERROR" in ln or "rror" in ln]
        return "; ".join(errs[-3:])[:300]

    def _kill(self, wait: bool = True) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.kill()
        if not wait:  # reaped on a thread, while the kernel frees it, instead of here
            threading.Thread(target=proc.wait, name="festival-reaper", daemon=True).start()
        try:
            if wait:
                proc.wait(timeout=5)
        except subprocess.TimeoutExpired:  # pragma: no cover
            pass
        for f in (proc.stdin, proc.stdout):  # stderr is closed by its reader thread
            assert f is not None  # started with stdin and stdout pipes
            try:
                f.close()
            except OSError:  # pragma: no cover
                pass

    def close(self, wait: bool = True) -> None:
        """Stop the festival process and remove the temporary directory.

        The process is killed, not asked to quit: it holds nothing that needs a clean exit (its
        outputs are read and deleted per request), and `(quit)` made every caller wait about
        70 ms for Festival to tear itself down. wait=False does not wait for the killed process
        to be gone (the kernel freeing its few hundred MB): for a caller that exits next."""
        self._kill(wait)
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass

    # -- synthesis --------------------------------------------------------------------
    def _request(self, text: str) -> tuple[Path, Path]:
        self._count += 1
        n = self._count
        src, wav, seg = (self._dir / f"{n}.{ext}" for ext in ("txt", "wav", "seg"))
        for p in (wav, seg):
            p.unlink(missing_ok=True)
        data = text.encode("ascii")
        src.write_bytes(data)
        marker = f"thinkhead-done-{self._nonce}-{n}"
        self._stderr.clear()
        self._send(f'(thinkhead_synth "{src}" {len(data)} "{wav}" "{seg}")\n(print "{marker}")\n(fflush nil)\n')
        try:
            self._wait(marker, self.timeout)
        finally:
            src.unlink(missing_ok=True)
        return wav, seg

    def synthesize_sentence(self, sentence: str) -> Speech:
        """One utterance (no sentence splitting): the text as Festival's ``Utterance Text``."""
        cleaned = clean_text(sentence)
        _require_speakable(cleaned, sentence)
        if len(cleaned) > 4 * MAX_SENTENCE_CHARS:
            raise InputError(
                f"a sentence of {len(cleaned)} characters; use synthesize or synthesize_sentences for long text"
            )
        with self._lock:
            last = None
            for _ in range(2):  # a crash or hang: restart once and retry
                try:
                    if self._proc is not None and self._grown_too_much():
                        self._kill()  # a fresh process instead of one that keeps growing
                    if self._proc is None or self._proc.poll() is not None:
                        self._start()
                    wav, seg = self._request(cleaned)
                except _Crash as exc:
                    last = exc
                    self._kill()
                    # Out of its Lisp heap, Festival may crash (SIGSEGV): the retry gets its
                    # default heap.
                    self._heap = None
                    continue
                if self._heap is not None and not (wav.is_file() and seg.is_file()) and self._out_of_heap():
                    last = _Crash("ran out of its Lisp heap")
                    self._heap = None
                    self._kill()
                    continue
                break
            else:
                raise ToolError(f"festival failed twice on {cleaned[:40]!r}: {last}")
            if not (wav.is_file() and seg.is_file()):
                time.sleep(0.05)  # let the stderr reader catch up
                raise ToolError(f"festival could not synthesise {cleaned[:40]!r}: {self._errors() or 'no output'}")
            words_file = seg.with_name(seg.name + ".words")
            try:
                samples, rate = _read_tool_wav(wav, "festival")
                try:
                    timing = read_timing(seg, "seg")
                except InputError as exc:
                    raise ToolError(f"festival wrote phone timings that cannot be read: {exc}") from None
                words = _read_festival_words(words_file, samples.size / rate)
            finally:
                wav.unlink(missing_ok=True)
                seg.unlink(missing_ok=True)
                words_file.unlink(missing_ok=True)
        if samples.size == 0:
            raise ToolError(f"festival produced no audio for {cleaned[:40]!r}")
        timing = _fit_timing(timing, samples.size, rate, "festival")
        return Speech(samples, rate, timing, cleaned, {"engine": "festival", "voice": self.voice}, words)

    def synthesize_sentences(self, text: str) -> Iterator[Speech]:
        """One `Speech` per sentence of `text` (see `split_sentences`), lazily."""
        _require_speakable(clean_text(text), text)
        for sentence in split_sentences(text):
            yield self.synthesize_sentence(sentence)

    def synthesize(self, text: str) -> Speech:
        """Speech for the whole text (sentence by sentence, joined)."""
        cleaned = clean_text(text)
        _require_speakable(cleaned, text)
        if len(cleaned) > MAX_TEXT_CHARS:
            raise InputError(
                f"{len(cleaned)} characters of text; one utterance takes at most "
                f"{MAX_TEXT_CHARS} (about 50 minutes of speech): split the text, or "
                "stream it sentence by sentence (TalkingHead.stream)"
            )
        return Speech.concatenate(list(self.synthesize_sentences(text)))


# ----------------------------------------------------------------------------------
# espeak-ng and recorded speech (timing by forced alignment)


def _aligned(samples: np.ndarray, rate: int, transcript: str, what: str) -> tuple[PhoneTiming, tuple]:
    """The forced alignment's phone timing and its words' (word, start_s, end_s)."""
    words = words_of(transcript)
    if not words:
        raise InputError(f"{what}: the transcript has no words to align")
    try:
        segs, spans = force_align_words(samples, rate, words)
    except InputError as exc:
        raise InputError(f"{what}: {exc}") from None
    timing = PhoneTiming(segs, source=what).fitted_to(samples.size / rate, max_trim_s=MAX_TIMING_MISMATCH_S)
    return timing, tuple((w, a, min(b, timing.end)) for w, a, b in spans)


class Espeak:
    """espeak-ng speech; its phone timing comes from forced alignment of its own audio."""

    def __init__(self, voice: str = "en", *, binary: str = "espeak-ng", timeout: float = 120.0):
        exe = shutil.which(binary)
        if exe is None:
            raise ToolError(f"espeak-ng is not installed ({binary!r} not found): apt-get install espeak-ng")
        if not re.fullmatch(r"[A-Za-z0-9_+\-]+", voice or ""):
            raise InputError(f"bad espeak-ng voice name {voice!r}; expected e.g. en, en-us, en+f3")
        self._exe, self.voice, self.timeout = exe, voice, float(timeout)

    def synthesize_audio(self, text: str) -> tuple[np.ndarray, int]:
        """espeak-ng's audio for `text` -> (int16 samples, rate). The text goes in on stdin."""
        cleaned = clean_text(text)
        _require_speakable(cleaned, text)
        cleaned = cleaned.replace("[[", "[ [")  # no espeak phoneme-mnemonic input
        with tempfile.TemporaryDirectory(prefix="thinkhead-espeak-") as tmp:
            wav = Path(tmp) / "out.wav"
            try:
                run = subprocess.run(
                    [self._exe, "-v", self.voice, "-w", str(wav), "--stdin"],
                    input=cleaned.encode("ascii"),
                    capture_output=True,
                    timeout=self.timeout,
                )
            except subprocess.TimeoutExpired:
                raise ToolError(f"espeak-ng did not finish within {self.timeout:g} s") from None
            except OSError as exc:
                raise ToolError(f"espeak-ng could not be run: {exc}") from None
            msg = run.stderr.decode(errors="replace").strip()
            if run.returncode != 0 or not wav.is_file():
                if "voice does not exist" in msg:
                    raise InputError(f"unknown espeak-ng voice {self.voice!r} (espeak-ng --voices lists them)")
                raise ToolError(
                    f"espeak-ng failed (exit code {run.returncode}): {msg.splitlines()[-1] if msg else 'no message'}"
                )
            samples, rate = _read_tool_wav(wav, "espeak-ng")
        if samples.size == 0:
            raise ToolError(f"espeak-ng produced no audio for {cleaned[:40]!r}")
        return samples, rate

    def synthesize(self, text: str) -> Speech:
        samples, rate = self.synthesize_audio(text)
        timing, words = _aligned(samples, rate, text, "espeak-ng speech")
        return Speech(samples, rate, timing, clean_text(text), {"engine": "espeak-ng", "voice": self.voice}, words)

    def synthesize_sentences(self, text: str) -> Iterator[Speech]:
        _require_speakable(clean_text(text), text)
        for sentence in split_sentences(text):
            yield self.synthesize(sentence)


def speech_from_recording(wav_path, transcript: str) -> Speech:
    """A person's recorded speech (a PCM .wav) with its transcript -> Speech, by forced alignment."""
    samples, rate = audio.read_wav(wav_path)
    audio.check_recording(samples, rate, wav_path)
    cleaned = clean_text(transcript)
    _require_speakable(cleaned, transcript)
    timing, words = _aligned(samples, rate, transcript, str(wav_path))
    return Speech(samples, rate, timing, cleaned, {"engine": "recording", "path": str(wav_path)}, words)
