"""Bad input through the real command-line tools.

Every case runs `python -m thinkhead_native.<tool>` as a subprocess and checks what a user
sees: a non-zero exit (1 for an input error or a missing tool, 2 for a wrong command line),
exactly one line on stderr that names the file (and the line, for text files) and says what
was expected, no traceback, and no output or temporary file left beside the output.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import wave
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import have, needs_tracking, one_line

PY = sys.executable
SHIPPED_DB = Path(__file__).resolve().parents[1] / "python" / "thinkhead_native" / "data" / "grid-s1.thdb"
needs_ffmpeg = pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
needs_festival = pytest.mark.skipif(not have("festival"), reason="needs festival")

SEG = "#\n0.30 100 pau\n0.38 100 b\n0.45 100 ih\n0.52 100 n\n0.80 100 uw\n1.20 100 pau\n"


def write_wav(path, seconds=1.2, rate=16000, tone=True):
    t = np.arange(int(seconds * rate)) / rate
    x = (3000 * np.sin(2 * np.pi * 180 * t)).astype("<i2") if tone else np.zeros(len(t), "<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(x.tobytes())
    return path


def cli(tool, *args, env=None, cwd=None, stdin=None, timeout=300):
    e = dict(os.environ)
    e.update(env or {})
    return subprocess.run(
        [PY, "-m", f"thinkhead_native.{tool}", *map(str, args)],
        capture_output=True,
        env=e,
        cwd=cwd,
        input=stdin,
        timeout=timeout,
    )


def leftovers(d: Path, keep=()):
    """Files in `d` (recursively) that are neither inputs (`keep`) nor the test's own."""
    keep = {Path(k).resolve() for k in keep}
    return sorted(
        str(p.relative_to(d))
        for p in d.rglob("*")
        if p.is_file() and p.resolve() not in keep and "cache" not in p.relative_to(d).parts
    )


def assert_one_line_error(r, *must, code=1):
    """conftest.one_line for a command run with bytes output."""
    err = r.stderr.decode(errors="replace")
    return one_line(SimpleNamespace(returncode=r.returncode, stderr=err), code, *must)


# ------------------------------------------------------------------------------ timing files


@pytest.fixture
def wav(tmp_path):
    return write_wav(tmp_path / "utt.wav")


BAD_TIMING = [
    ("empty.seg", b"", "empty.seg:1: empty file"),
    ("blank.lab", b"  \n\t\n", "blank.lab:1: empty file"),
    (
        "truncated.TextGrid",
        b'File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\nxmax = 1.2\ntiers? <exists>\n'
        b'size = 1\nitem []:\n    item [1]:\n        class = "IntervalTier"\n        name = "phones"\n'
        b"        xmin = 0\n        xmax = 1.2\n        intervals: size = 3\n        intervals [1]:\n"
        b'            xmin = 0\n            xmax = 0.3\n            text = "sil"\n        intervals [2]:\n'
        b"            xmin = 0.3\n",
        "truncated.TextGrid:21: file ends early; expected an interval xmax",
    ),
    (
        "truncated.json",
        b'{"phones": [{"phone": "SIL", "start": 0, "end": 0.3}, {"phone": "B", "st',
        "truncated.json:1: invalid JSON",
    ),
    (
        "unsorted.lab",
        b"0 3000000 sil\n3000000 4000000 b\n2000000 5000000 iy\n5000000 9000000 sil\n",
        "unsorted.lab:3: starts at 0.2 s, before the previous segment ends",
    ),
    (
        "negative.lab",
        b"0 3000000 sil\n3000000 2000000 b\n",
        "negative.lab:2: phone 'B' has a duration of -0.1 s; expected end > start",
    ),
    ("zero.pho", b"_ 300\nb 0\ni: 120\n", "zero.pho:2: duration 0 ms; expected a positive duration"),
    (
        "zero.seg",
        b"#\n0.30 100 pau\n0.30 100 b\n0.6 100 pau\n",
        "zero.seg:3: phone 'B' has a duration of 0 s; expected end > start",
    ),
    ("unknown.seg", b"#\n0.30 100 pau\n0.38 100 qqq\n0.6 100 pau\n", "unknown.seg:3:"),
    (
        "latin1.seg",
        "#\n0.30 100 pau\n0.38 100 b\n0.6 100 caf\u00e9\n".encode("latin-1"),
        "latin1.seg:4: byte offset 37: invalid UTF-8 (byte 0xe9); expected UTF-8 text",
    ),
    ("nul.lab", b"0 3000000 sil\n3000000\x00 4000000 b\n", "nul.lab:2: NUL character"),
    (
        "huge_time.lab",
        b"0 3000000 sil\n3000000 99999999999999 b\n",
        "huge_time.lab:2: phone 'B' lasts 1e+07 s; refusing segments longer than 20 s",
    ),
    (
        "long_total.json",
        b'{"phones": ['
        + b", ".join(
            b'{"phone": "%s", "start": %d, "end": %d}' % (b"SIL" if i % 2 == 0 else b"AA", 10 * i, 10 * i + 10)
            for i in range(400)
        )
        + b"]}",
        "long_total.json:1: end time 3610 s; refusing timings longer than 3600 s",
    ),
    ("nan.json", b'{"phones": [{"phone": "SIL", "start": 0, "end": NaN}]}', "nan.json:1: phone 1: end must be"),
    ("words.txt", b"hello there, this is not a timing file\n", "words.txt:1: cannot tell the timing format"),
]


@pytest.mark.parametrize("name, content, message", BAD_TIMING, ids=[c[0] for c in BAD_TIMING])
def test_bad_timing_file(tmp_path, wav, name, content, message):
    f = tmp_path / name
    f.write_bytes(content)
    out = tmp_path / "out" / "video.mp4"
    r = cli("run", "--timing", f, "--audio", wav, "-o", out, "--size", "64x48")
    assert_one_line_error(r, message)
    assert leftovers(tmp_path, [f, wav]) == []


def test_oversized_timing_file_is_refused_before_reading(tmp_path, wav):
    f = tmp_path / "huge.seg"
    with open(f, "wb") as fh:  # sparse: 65 MiB on paper, nothing on disk
        fh.write(b"#\n")
        fh.truncate(65 * 1024 * 1024)
    r = cli("run", "--timing", f, "--audio", wav, "-o", tmp_path / "o.mp4")
    assert_one_line_error(r, "huge.seg: 68157440 bytes; refusing timing files larger than 64 MiB")
    assert leftovers(tmp_path, [f, wav]) == []


def test_missing_timing_file_and_directory(tmp_path, wav):
    r = cli("run", "--timing", tmp_path / "nope.seg", "--audio", wav, "-o", tmp_path / "o.mp4")
    assert_one_line_error(r, "nope.seg: no such file")
    r = cli("run", "--timing", tmp_path, "--audio", wav, "-o", tmp_path / "o.mp4")
    assert_one_line_error(r, "is a directory, expected a timing file")


def test_bad_audio_with_a_timing(tmp_path):
    seg = tmp_path / "ok.seg"
    seg.write_text(SEG)
    notwav = tmp_path / "speech.wav"
    notwav.write_bytes(b"RIFF....WAVEfmt garbage")
    r = cli("run", "--timing", seg, "--audio", notwav, "-o", tmp_path / "o.mp4")
    assert_one_line_error(r, "speech.wav: damaged wav header")
    assert leftovers(tmp_path, [seg, notwav]) == []


# ------------------------------------------------------------------------------ text


@needs_festival
@pytest.mark.parametrize("text", ["", "   \n\t  ", "... !? -- ()"], ids=["empty", "whitespace", "punctuation"])
def test_empty_text(tmp_path, text):
    r = cli("run", text, "-o", tmp_path / "o.mp4")
    assert_one_line_error(r, "nothing to say (expected at least one letter or digit)")
    assert leftovers(tmp_path) == []


def test_empty_and_non_utf8_standard_input(tmp_path):
    r = cli("run", "-o", tmp_path / "o.mp4", stdin=b"")
    assert_one_line_error(r, "nothing to say")
    r = cli("run", "-o", tmp_path / "o.mp4", stdin=b"caf\xe9 au lait")
    assert_one_line_error(r, "standard input is not UTF-8 text (byte 3)")
    assert leftovers(tmp_path) == []


@needs_festival
def test_text_beyond_the_limit_is_refused_clearly(tmp_path):
    r = cli("run", "Hello there. " * 5000, "-o", tmp_path / "o.mp4")
    assert_one_line_error(r, "64999 characters of text", "at most 50000")
    assert leftovers(tmp_path) == []


def _minutes_of_text(n_sentences=60, seed=1):
    rng = np.random.default_rng(seed)
    words = (
        "the quick brown fox jumps over a lazy dog while seven bright children read old stories "
        "about distant ships and quiet green hills"
    ).split()
    return " ".join(" ".join(rng.choice(words, rng.integers(8, 15))).capitalize() + "." for _ in range(n_sentences))


@needs_festival
@needs_ffmpeg
@pytest.mark.slow
def test_several_minutes_of_text_make_one_video(tmp_path):
    """About four and a half minutes of speech: synthesised sentence by sentence, one video."""
    text = _minutes_of_text()
    out = tmp_path / "long.mp4"
    r = cli("run", text, "-o", out, "--size", "64x48", "--fps", "5", "--export-csv", tmp_path / "long.csv", timeout=600)
    assert r.returncode == 0, r.stderr.decode()[-2000:]
    err = r.stderr.decode()
    seconds = float(err.split(" s of speech")[0].split()[-1])
    assert 180 < seconds < 400, err
    probe = subprocess.run(
        ["ffprobe", "-v", "error", "-show_entries", "format=duration", "-of", "csv=p=0", str(out)],
        capture_output=True,
        text=True,
        check=True,
    )
    assert abs(float(probe.stdout) - seconds) < 0.5
    rows = (tmp_path / "long.csv").read_text().count("\n")
    assert rows >= seconds * 5


@needs_festival
@pytest.mark.parametrize(
    "hostile",
    [
        '") (system "touch {flag}") ("',
        '(system "touch {flag}")',
        '\\") (system \\"touch {flag}\\") (\\"',
        '\'(system "touch {flag}") ; ` touch {flag} ` $(touch {flag})',
        'hello"))(quit)(system "touch {flag}")(("',
        '[ {{ }} ] \\\\ \\n #<eof> #t (define x (system "touch {flag}")) bye',
    ],
    ids=["quote-break", "bare-scheme", "escaped-quotes", "shell", "quit", "brackets"],
)
def test_hostile_text_is_only_text(tmp_path, hostile):
    """Quotes, brackets, backslashes and Scheme go to Festival as words: no Scheme runs, no shell."""
    flag = tmp_path / "PWNED"
    text = hostile.format(flag=flag)
    out = tmp_path / "o.csv"
    r = cli("run", text, "--export-csv", out, "-q", cwd=tmp_path)
    assert r.returncode == 0, r.stderr.decode()[-2000:]
    assert not flag.exists()
    assert not list(tmp_path.rglob("PWNED*"))
    assert out.is_file() and out.stat().st_size > 0


# ------------------------------------------------------------------------------ databases


@pytest.fixture(scope="module")
def bad_dbs(tmp_path_factory):
    if not SHIPPED_DB.is_file():
        pytest.skip("the shipped database is not built")
    d = tmp_path_factory.mktemp("dbs")
    good = SHIPPED_DB.read_bytes()
    (d / "truncated.thdb").write_bytes(good[: len(good) // 2])
    (d / "cut_end.thdb").write_bytes(good[:-5])
    flipped = bytearray(good)
    flipped[len(good) // 3] ^= 0x40
    (d / "flipped.thdb").write_bytes(bytes(flipped))
    wrong = bytearray(good)
    wrong[8] = 2
    (d / "version2.thdb").write_bytes(bytes(wrong))
    (d / "image.thdb").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(200))
    (d / "text.thdb").write_text("this is a text file, not a database\n")
    (d / "empty.thdb").write_bytes(b"")
    crlf = good.replace(b"\r\n", b"\n", 1)  # text-mode mangling of the magic
    (d / "mangled.thdb").write_bytes(crlf)
    return d


DB_CASES = [
    ("truncated.thdb", "truncated or damaged database file (no trailer)"),
    ("cut_end.thdb", "truncated or damaged database file"),
    ("flipped.thdb", "damaged database file (checksum mismatch)"),
    ("version2.thdb", "database format version 2; this thinkhead-native reads version 1"),
    ("image.thdb", "not a thinkhead motion database (bad magic)"),
    ("text.thdb", "not a thinkhead motion database (bad magic)"),
    ("empty.thdb", "not a thinkhead motion database (bad magic)"),
    ("mangled.thdb", "not a thinkhead motion database (bad magic)"),
    ("missing.thdb", "no such database file"),
]


@pytest.mark.parametrize("name, message", DB_CASES, ids=[c[0] for c in DB_CASES])
def test_bad_database_in_db_info(bad_dbs, name, message):
    r = cli("db_info", bad_dbs / name)
    assert_one_line_error(r, f"{bad_dbs / name}: {message}")


@pytest.mark.parametrize("name, message", DB_CASES[::2], ids=[c[0] for c in DB_CASES[::2]])
def test_bad_database_in_run(bad_dbs, tmp_path, wav, name, message):
    seg = tmp_path / "ok.seg"
    seg.write_text(SEG)
    r = cli("run", "--timing", seg, "--audio", wav, "--db", bad_dbs / name, "-o", tmp_path / "o.mp4")
    assert_one_line_error(r, f"{name}: {message}")
    assert leftovers(tmp_path, [seg, wav]) == []


def test_bad_database_in_evaluate(bad_dbs, tmp_path):
    corpus = tmp_path / "corpus"
    corpus.mkdir()
    (corpus / "ids.txt").write_text("x\n")
    r = cli("evaluate", "--corpus", corpus, "--db", bad_dbs / "flipped.thdb", "--json", tmp_path / "e.json")
    assert_one_line_error(r, "flipped.thdb: damaged database file (checksum mismatch)")
    assert leftovers(tmp_path, [corpus / "ids.txt"]) == []


# ------------------------------------------------------------------------------ missing tools


def _bare_path(tmp_path):
    """A PATH without festival, ffmpeg and espeak-ng (python itself is run by its full name)."""
    d = tmp_path / "bin"
    d.mkdir(exist_ok=True)
    return {"PATH": str(d)}


def test_missing_festival(tmp_path):
    r = cli("run", "Hello there.", "-o", tmp_path / "o.mp4", env=_bare_path(tmp_path))
    assert_one_line_error(r, "festival is not installed", "apt-get install festival")
    assert leftovers(tmp_path) == []


def test_missing_espeak(tmp_path):
    r = cli("run", "Hello there.", "--tts", "espeak", "-o", tmp_path / "o.mp4", env=_bare_path(tmp_path))
    assert_one_line_error(r, "espeak-ng is not installed")


def test_missing_ffmpeg(tmp_path, wav):
    seg = tmp_path / "ok.seg"
    seg.write_text(SEG)
    out = tmp_path / "o.mp4"
    r = cli("run", "--timing", seg, "--audio", wav, "-o", out, "--encoder", "ffmpeg", env=_bare_path(tmp_path))
    assert_one_line_error(r, "ffmpeg not found on PATH")
    assert leftovers(tmp_path, [seg, wav]) == []
    # The default encoder is in the process (PyAV): no ffmpeg program needed for a video.
    r = cli("run", "--timing", seg, "--audio", wav, "-o", out, "-q", env=_bare_path(tmp_path))
    assert r.returncode == 0, r.stderr.decode()
    assert out.stat().st_size > 0 and leftovers(tmp_path, [seg, wav]) == ["o.mp4"]
    # Exports need no ffmpeg.
    r = cli("run", "--timing", seg, "--audio", wav, "--export-fap", tmp_path / "o.fap", "-q", env=_bare_path(tmp_path))
    assert r.returncode == 0, r.stderr.decode()


# ------------------------------------------------------------------------------ corpora (videos)


def _ffmpeg(*args):
    subprocess.run(["ffmpeg", "-v", "error", "-y", *map(str, args)], check=True, capture_output=True)


def _corpus(root: Path, videos: dict, aligns: dict) -> Path:
    """A corpus in GRID layout: video/<id>.mp4 (made by the callables in `videos`), align/<id>.align."""
    (root / "video").mkdir(parents=True)
    (root / "align").mkdir()
    for sid, make in videos.items():
        make(root / "video" / f"{sid}.mp4")
        (root / "align" / f"{sid}.align").write_text(aligns[sid])
    (root / "ids.txt").write_text("\n".join(videos) + "\n")
    return root


GREY_ALIGN = "0 10000 sil\n10000 20000 bin\n20000 37500 sil\n"


def _grey_video(path, audio=True):
    args = ["-f", "lavfi", "-i", "color=c=gray:s=160x120:r=25:d=1.5"]
    if audio:
        args += ["-f", "lavfi", "-i", "sine=frequency=200:sample_rate=16000:duration=1.5", "-c:a", "aac"]
    _ffmpeg(*args, "-c:v", "libx264", "-pix_fmt", "yuv420p", "-shortest", path)


def build_db(corpus, out, tmp_path, *extra):
    return cli("build_db", corpus, "-o", out, "--jobs", "1", *extra, env={"THINKHEAD_CACHE": str(tmp_path / "cache")})


@needs_ffmpeg
def test_video_without_a_face(tmp_path):
    corpus = _corpus(tmp_path / "c", {"grey": _grey_video}, {"grey": GREY_ALIGN})
    out = tmp_path / "out" / "db.thdb"
    r = build_db(corpus, out, tmp_path)
    assert_one_line_error(r, f"{corpus}: no sentence has a face tracked", "cannot build the speaker reference")
    assert not out.exists()
    assert not (tmp_path / "out").exists() or leftovers(tmp_path / "out") == []


@needs_ffmpeg
@needs_tracking
@pytest.mark.corpus
def test_faceless_and_soundless_videos_are_left_out_with_reasons(corpus_dir, tmp_path):
    sid = corpus_dir.joinpath("ids.txt").read_text().split()[0]
    real = corpus_dir / "video" / f"{sid}.mp4"
    align = corpus_dir.joinpath("align", f"{sid}.align").read_text()
    corpus = _corpus(
        tmp_path / "c",
        {
            "grey": _grey_video,
            "good": lambda p: shutil.copy(real, p),
            "mute": lambda p: _ffmpeg("-i", real, "-an", "-c:v", "copy", p),
        },
        {"grey": GREY_ALIGN, "good": align, "mute": align},
    )
    out = tmp_path / "db.thdb"
    r = build_db(corpus, out, tmp_path)
    assert r.returncode == 0, r.stderr.decode()[-2000:]
    from thinkhead_native.motion.database import MotionDatabase

    db = MotionDatabase.load(out)
    assert db.sentence_ids == ["good"]
    left = db.meta["build_report"]["left_out"]
    assert "no face found in 38 of 38 frames" in left["grey"]
    assert "mute.mp4: the file has no sound (no audio stream)" in left["mute"]
    assert "left out" in r.stdout.decode()


@needs_ffmpeg
@needs_tracking
@pytest.mark.corpus
def test_soundless_video_alone_is_one_line(corpus_dir, tmp_path):
    sid = corpus_dir.joinpath("ids.txt").read_text().split()[0]
    real = corpus_dir / "video" / f"{sid}.mp4"
    corpus = _corpus(
        tmp_path / "c",
        {"mute": lambda p: _ffmpeg("-i", real, "-an", "-c:v", "copy", p)},
        {"mute": corpus_dir.joinpath("align", f"{sid}.align").read_text()},
    )
    out = tmp_path / "db.thdb"
    r = build_db(corpus, out, tmp_path)
    assert_one_line_error(r, f"{corpus}: no usable sentences", "mute.mp4: the file has no sound")
    assert not out.exists() and not list(tmp_path.glob("*.thdb*"))


@needs_ffmpeg
@needs_tracking
@pytest.mark.corpus
def test_transcript_that_does_not_match_the_audio(corpus_dir, tmp_path):
    sid = corpus_dir.joinpath("ids.txt").read_text().split()[0]
    real = corpus_dir / "video" / f"{sid}.mp4"
    rows = [ln.split() for ln in corpus_dir.joinpath("align", f"{sid}.align").read_text().splitlines() if ln.strip()]
    # The real words, then nine more squeezed into the trailing silence (1/25000 s units).
    t, end = int(rows[-1][0]), int(rows[-1][1])
    step = (end - t) // 10
    more = [
        [str(t + k * step), str(t + (k + 1) * step), w]
        for k, w in enumerate("please place green with seven again soon lay red".split())
    ]
    wrong = "".join(" ".join(r) + "\n" for r in rows[:-1] + more + [[str(t + 9 * step), str(end), "sil"]])
    corpus = _corpus(tmp_path / "c", {"w": lambda p: shutil.copy(real, p)}, {"w": wrong})
    out = tmp_path / "db.thdb"
    r = build_db(corpus, out, tmp_path)
    assert_one_line_error(r, f"{corpus}: no usable sentences", "w: alignment failed", "does the transcript match")
    assert not out.exists() and not list(tmp_path.glob("*.thdb*"))
    # The same with a recording and a wrong transcript through `run`.
    speech = tmp_path / "speech.wav"
    _ffmpeg("-i", real, "-vn", "-ac", "1", "-ar", "16000", speech)
    r = cli(
        "run",
        "--audio",
        speech,
        "--text",
        "please place green with seven again soon bin blue at f two now",
        "-o",
        tmp_path / "o.mp4",
    )
    assert_one_line_error(r, "speech.wav: alignment failed")
    r = cli("run", "--audio", speech, "--text", "hello", "-o", tmp_path / "o.mp4")
    assert_one_line_error(r, "speech.wav: implausible alignment")
    assert not list(tmp_path.glob("o.mp4*")) and not list(tmp_path.glob(".o.mp4*"))


# ------------------------------------------------------------------------------ interrupted writes
# An interruption (Ctrl-C, SIGTERM) in the middle of writing an output leaves the old file as it
# was and no partial or temporary file beside it.


def _long_timing(tmp_path, seconds=20.0):
    seq = "pau b ih n b l uw ae t eh f t uw n aw".split()
    t, rows = 0.0, ["#"]
    while t + 0.08 * len(seq) < seconds - 0.5:
        for p in seq:
            t += 0.08
            rows.append(f"{t:.3f} 100 {p}")
    rows.append(f"{seconds:.3f} 100 pau")
    seg = tmp_path / "long.seg"
    seg.write_text("\n".join(rows) + "\n")
    return seg, write_wav(tmp_path / "long.wav", seconds=seconds)


def _procs_mentioning(text: str) -> list:
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if text.encode() in (d / "cmdline").read_bytes():
                    found.append(int(d.name))
            except OSError:
                pass
    return found


@needs_ffmpeg
@pytest.mark.parametrize("encoder", ["av", "ffmpeg"])
@pytest.mark.parametrize("sig, code", [(15, 143), (2, 130)], ids=["SIGTERM", "SIGINT"])
def test_interrupted_video_leaves_the_old_file(tmp_path, sig, code, encoder):
    import time

    seg, wav = _long_timing(tmp_path)
    outdir = tmp_path / "out"
    outdir.mkdir()
    out = outdir / "o.mp4"
    out.write_bytes(b"the old video")
    outputs = _child_ffmpeg_outputs if encoder == "ffmpeg" else _open_video_outputs
    proc = subprocess.Popen(
        [PY, "-m", "thinkhead_native.run", "--timing", str(seg), "--audio", str(wav), "-o", str(out)]
        + ["--encoder", encoder],
        stderr=subprocess.PIPE,
        stdout=subprocess.DEVNULL,
        # SIGINT as a terminal gives it, even when the tests run in a background job (which
        # starts children with SIGINT ignored, and Python then installs no Ctrl-C handler).
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        tmp = []  # the encoder's output (in a folder of its own until it is moved beside o.mp4)
        while time.monotonic() < deadline and proc.poll() is None:
            tmp = [p for p in map(Path, outputs(proc.pid)) if p.is_file() and p.stat().st_size > 0]
            if tmp:
                break
            time.sleep(0.05)
        assert tmp, "the run ended before it wrote anything"
        time.sleep(0.3)  # well inside the writing (20 s of video take several seconds)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    err = err.decode()
    assert proc.returncode == code, err
    assert "Traceback" not in err and err.strip().splitlines() == [
        "error: interrupted (terminated)" if sig == 15 else "error: interrupted"
    ]
    assert out.read_bytes() == b"the old video"
    assert sorted(p.name for p in outdir.iterdir()) == ["o.mp4"]
    assert _procs_mentioning(str(tmp[0])) == []  # ffmpeg stopped too
    assert not tmp[0].parent.exists()  # and its folder is gone


def _open_video_outputs(pid: int) -> list:
    """The MP4s the in-process encoder of process `pid` has open (its thinkhead-video-* folder)."""
    found = []
    try:
        fds = list(Path(f"/proc/{pid}/fd").iterdir())
    except OSError:
        return found
    for fd in fds:
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if "thinkhead-video-" in target and target.endswith(".mp4"):
            found.append(target)
    return found


def _child_ffmpeg_outputs(pid: int) -> list:
    """The output files (last argument) of the ffmpeg processes whose parent is `pid`."""
    found = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
                args = (d / "cmdline").read_bytes().split(b"\0")
            except (OSError, ValueError, IndexError):
                continue
            if ppid == pid and args and args[0].endswith(b"ffmpeg") and len(args) > 1:
                found.append(os.fsdecode([a for a in args if a][-1]))
    return found


class _Interrupting:
    """A file whose writes stop with KeyboardInterrupt once `after` bytes are written."""

    def __init__(self, f, after):
        self._f, self._left = f, after

    def write(self, b):
        if self._left <= 0:
            raise KeyboardInterrupt
        self._left -= len(b)
        return self._f.write(b)

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._f.close()


def _interrupting_open(after=100):
    import builtins

    def fake_open(file, mode="r", *a, **kw):
        f = builtins.open(file, mode, *a, **kw)
        return _Interrupting(f, after) if "w" in mode else f

    return fake_open


@pytest.fixture
def face_motion():
    import synth

    from thinkhead_native.face.export import FaceMotion
    from thinkhead_native.motion.generator import Generator

    db = synth.make_db(synth.grid_sentences(6, seed=5), k=3, points=468)
    db.triangles = np.array([[0, 1, 2], [2, 3, 4]], np.int32)
    m = Generator(db).generate([("SIL", 0.0, 0.3), ("B", 0.3, 0.4), ("IH", 0.4, 0.5), ("SIL", 0.5, 0.9)])
    return db, FaceMotion(
        pcs=m.at_fps(25.0),
        fps=25.0,
        mean=db.mean,
        basis=db.basis,
        triangles=db.triangles,
        point_ids=db.point_ids,
        variance=db.variance,
        neutral=db.rest_points(),
    )


@pytest.mark.parametrize("kind, module", [("glb", "gltf"), ("fap", "fap"), ("csv", "csvout"), ("blendshapes", "arkit")])
def test_interrupted_export_leaves_the_old_file(tmp_path, monkeypatch, face_motion, kind, module):
    import importlib

    from thinkhead_native.face.export import export_all

    _, motion = face_motion
    ext = {"glb": ".glb", "fap": ".fap", "csv": ".csv", "blendshapes": ".csv"}[kind]
    out = tmp_path / f"old{ext}"
    out.write_bytes(b"old contents")
    mod = importlib.import_module(f"thinkhead_native.face.export.{module}")
    monkeypatch.setattr(mod, "open", _interrupting_open(), raising=False)
    with pytest.raises(KeyboardInterrupt):
        export_all(motion, {kind: out}, fps=25.0)
    assert out.read_bytes() == b"old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == [out.name]
    monkeypatch.undo()
    export_all(motion, {kind: out}, fps=25.0)  # and uninterrupted, the new file replaces it
    assert out.read_bytes() != b"old contents"


def test_interrupted_database_write_leaves_the_old_file(tmp_path, monkeypatch, face_motion):
    from thinkhead_native.motion import dbfile
    from thinkhead_native.motion.database import MotionDatabase

    db, _ = face_motion
    out = tmp_path / "db.thdb"
    db.save(out)
    before = out.read_bytes()
    db.meta["changed"] = True
    monkeypatch.setattr(dbfile, "open", _interrupting_open(5000), raising=False)
    with pytest.raises(KeyboardInterrupt):
        db.save(out)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["db.thdb"]
    monkeypatch.undo()
    db.save(out)
    assert MotionDatabase.load(out).meta["changed"] is True


def test_interrupted_json_write_leaves_the_old_file(tmp_path, monkeypatch):
    """evaluate --json, timing writers: Path.write_text inside atomic_output."""
    import pathlib

    from thinkhead_native.speech import timing as tm

    out = tmp_path / "t.json"
    out.write_text("old")
    real = pathlib.Path.write_text

    def write_half(self, data, *a, **kw):
        real(self, data[: len(data) // 2], *a, **kw)
        raise KeyboardInterrupt

    monkeypatch.setattr(pathlib.Path, "write_text", write_half)
    t = tm.PhoneTiming([("SIL", 0.0, 0.3), ("B", 0.3, 0.4), ("SIL", 0.4, 0.8)])
    with pytest.raises(KeyboardInterrupt):
        tm.write_json(t, out)
    assert out.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.json"]


def test_sigterm_handler_only_while_the_command_runs():
    import signal

    from thinkhead_native.cli import Terminated, main_guard

    seen = {}

    @main_guard
    def main(argv):
        seen["handler"] = signal.getsignal(signal.SIGTERM)
        raise Terminated(signal.SIGTERM)

    before = signal.getsignal(signal.SIGTERM)
    assert main([]) == 143
    assert signal.getsignal(signal.SIGTERM) == before
    if before == signal.SIG_DFL:
        assert seen["handler"] not in (signal.SIG_DFL, before)
