"""What a careless or hostile user meets, through the real commands (`python -m thinkhead_native.X`):
special files (devices, FIFOs, directories) as inputs and outputs, bounded reads, SIGTERM while
reading, outputs that collide with the inputs or each other, lying and unusual sound files,
timing that does not fit its audio, .lab files in the wrong units, and the messages about text.
Each case asserts the exit code, one stderr line, no traceback and nothing left behind.
"""

from __future__ import annotations

import json
import os
import stat
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import have, one_line

PY = sys.executable
SEG = "#\n0.30 100 pau\n0.38 100 b\n0.45 100 ih\n0.52 100 n\n0.80 100 uw\n1.20 100 pau\n"
TONE = (3000 * np.sin(2 * np.pi * 180 * np.arange(19200) / 16000)).astype("<i2")
needs_ffmpeg = pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
needs_festival = pytest.mark.skipif(not have("festival"), reason="needs festival")
SMALL = ["--size", "64x48", "--fps", "5", "-q"]


def cli(tool, *args, timeout=300, **kw):
    return subprocess.run(
        [PY, "-m", f"thinkhead_native.{tool}", *map(str, args)], capture_output=True, text=True, timeout=timeout, **kw
    )


def names(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


def wav_bytes(samples=TONE, rate=16000, channels=1, width=2, code=1, extensible=False, data_size=None, tail=b""):
    """A RIFF/WAVE file's bytes, written by hand so that its header can lie."""
    data = samples if isinstance(samples, bytes) else np.asarray(samples).tobytes()
    align = channels * width
    fmt = struct.pack("<HHIIHH", 0xFFFE if extensible else code, channels, rate, rate * align, align, 8 * width)
    if extensible:
        guid = struct.pack("<H", code) + b"\x00\x00\x00\x00\x10\x00\x80\x00\x00\xaa\x00\x38\x9b\x71"
        fmt += struct.pack("<HHI", 22, 8 * width, 0) + guid
    size = len(data) if data_size is None else data_size
    body = b"WAVE" + b"fmt " + struct.pack("<I", len(fmt)) + fmt + b"data" + struct.pack("<I", size) + data + tail
    return b"RIFF" + struct.pack("<I", len(body)) + body


@pytest.fixture
def utt(tmp_path):
    seg = tmp_path / "u.seg"
    seg.write_text(SEG)
    wav = tmp_path / "u.wav"
    wav.write_bytes(wav_bytes())
    return seg, wav


def video_seconds(path) -> float:
    r = subprocess.run(
        ["ffprobe", "-v", "error", "-show_entries", "format=duration", "-of", "csv=p=0", str(path)],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(r.stdout)


# ------------------------------------------------------------------ special files as inputs


@pytest.fixture
def fifo(tmp_path):
    p = tmp_path / "pipe"
    os.mkfifo(p)
    return p


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/urandom"])
def test_a_device_as_the_timing_file(utt, tmp_path, device):
    seg, wav = utt
    r = cli("run", "--timing", device, "--audio", wav, "-o", tmp_path / "o.mp4", timeout=60)
    one_line(r, 1, f"{device}: is a character device, expected a timing file")
    assert names(tmp_path) == ["u.seg", "u.wav"]


def test_a_fifo_as_the_timing_file_does_not_hang(utt, tmp_path, fifo):
    seg, wav = utt
    r = cli("run", "--timing", fifo, "--audio", wav, "-o", tmp_path / "o.mp4", timeout=60)
    one_line(r, 1, "pipe: is a FIFO (named pipe), expected a timing file")


@pytest.mark.parametrize("what", ["zero", "fifo", "folder"])
def test_special_files_as_the_database(utt, tmp_path, fifo, what):
    seg, wav = utt
    db = {"zero": "/dev/zero", "fifo": fifo, "folder": tmp_path}[what]
    expect = {"zero": "is a character device", "fifo": "is a FIFO (named pipe)", "folder": "is a directory"}[what]
    one_line(cli("db_info", db, timeout=60), 1, f"{db}: {expect}, expected a database file")
    r = cli("run", "--timing", seg, "--audio", wav, "--db", db, "-o", tmp_path / "o.mp4", timeout=60)
    one_line(r, 1, f"{db}: {expect}")
    assert not (tmp_path / "o.mp4").exists()


@pytest.mark.parametrize("what", ["zero", "fifo"])
def test_special_files_as_the_audio(utt, tmp_path, fifo, what):
    seg, _ = utt
    audio = {"zero": "/dev/zero", "fifo": fifo}[what]
    r = cli("run", "--timing", seg, "--audio", audio, "-o", tmp_path / "o.mp4", timeout=60)
    one_line(r, 1, f"{audio}: is a", "expected a sound file")


@pytest.mark.parametrize("what", ["zero", "fifo"])
def test_special_files_as_the_face_description(utt, tmp_path, fifo, what):
    seg, wav = utt
    desc = {"zero": "/dev/zero", "fifo": fifo}[what]
    out = tmp_path / "o.fap"
    r = cli("run", "--timing", seg, "--audio", wav, "--export-fap", out, "--description", desc, "-q", timeout=60)
    one_line(r, 1, f"{desc}: is a", "expected a face description")
    assert not out.exists()


def test_a_device_as_the_id_list(tmp_path):
    (tmp_path / "corpus").mkdir()
    r = cli("build_db", tmp_path / "corpus", "-o", tmp_path / "x.thdb", "--exclude", "/dev/zero", timeout=60)
    one_line(r, 1, "/dev/zero: is a character device, expected an id list")


def test_a_huge_sparse_database_is_refused_before_reading(tmp_path):
    db = tmp_path / "huge.thdb"
    with open(db, "wb") as f:
        f.write(b"THDB")
        f.truncate(10 * 1024**3)  # 10 GB on paper, nothing on disk
    one_line(
        cli("db_info", db, timeout=60), 1, "huge.thdb: 10737418240 bytes; refusing a database file larger than 1 GiB"
    )


def test_reads_are_bounded_while_reading(tmp_path):
    """A file that is larger than its stat said (here: /proc files say 0 bytes) is cut off by the
    limit while it is read."""
    from thinkhead_native.errors import InputError
    from thinkhead_native.files import read_input

    assert os.stat("/proc/self/maps").st_size == 0
    with pytest.raises(InputError, match=r"/proc/self/maps: larger than 10 bytes; refusing a map this big"):
        read_input("/proc/self/maps", 10, "map")
    p = tmp_path / "ok.txt"
    p.write_bytes(b"x" * 10)
    assert read_input(p, 10, "text") == b"x" * 10


SIGTERM_WHILE_READING = """
import os, signal, sys
import thinkhead_native.files as files
files.READ_CHUNK = 4093  # an odd size: only read_input asks for it
real_read, calls = os.read, []
def read(fd, n):
    if n == files.READ_CHUNK:
        calls.append(n)
        if len(calls) == 3:  # the signal arrives in the middle of the database's read
            os.kill(os.getpid(), signal.SIGTERM)
    return real_read(fd, n)
os.read = read
from thinkhead_native.db_info import main
sys.exit(main([sys.argv[1]]))
"""


def test_sigterm_while_reading_exits_cleanly(tmp_path):
    from thinkhead_native.motion.database import default_database_path

    r = subprocess.run(
        [PY, "-c", SIGTERM_WHILE_READING, str(default_database_path())], capture_output=True, text=True, timeout=120
    )
    one_line(r, 143, "interrupted (terminated)")


# ------------------------------------------------------------------ special files as outputs


def test_an_export_onto_a_fifo_leaves_it_a_fifo(utt, tmp_path, fifo):
    seg, wav = utt
    r = cli("run", "--timing", seg, "--audio", wav, "--export-csv", fifo, "-q", timeout=60)
    one_line(r, 1, "pipe: is a FIFO (named pipe); outputs are written only to regular files or new paths")
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert names(tmp_path) == ["pipe", "u.seg", "u.wav"]


def test_outputs_onto_a_device_node_leave_it_a_device(utt, tmp_path):
    seg, wav = utt
    null = tmp_path / "null.mp4"
    try:
        os.mknod(null, 0o666 | stat.S_IFCHR, os.makedev(1, 3))  # a private /dev/null
    except (PermissionError, OSError) as exc:
        pytest.skip(f"cannot make a device node here: {exc}")
    for flag in ("--export-glb", "--export-fap", "-o"):
        r = cli("run", "--timing", seg, "--audio", wav, flag, null, *SMALL, timeout=120)
        one_line(r, 1, "null.mp4: is a character device; outputs are written only to regular files")
        assert stat.S_ISCHR(os.stat(null).st_mode)
    assert names(tmp_path) == ["null.mp4", "u.seg", "u.wav"]


# ------------------------------------------------------------------ collisions


@pytest.mark.parametrize("link", ["same", "symlink", "hardlink"])
@pytest.mark.parametrize("victim", ["timing", "audio"])
def test_an_output_onto_an_input_is_refused(utt, tmp_path, link, victim):
    seg, wav = utt
    target = seg if victim == "timing" else wav
    before = target.read_bytes()
    out = target
    if link == "symlink":
        out = tmp_path / "alias.csv"
        out.symlink_to(target)
    elif link == "hardlink":
        out = tmp_path / "alias.csv"
        os.link(target, out)
    r = cli("run", "--timing", seg, "--audio", wav, "--export-csv", out, "-q", timeout=60)
    one_line(r, 2, f"{out}: the --export-csv output is also the input --{victim}")
    assert target.read_bytes() == before


def test_the_video_onto_the_database_is_refused(utt, tmp_path):
    seg, wav = utt
    db = tmp_path / "mine.mp4"
    db.write_bytes(b"not really a database")
    r = cli("run", "--timing", seg, "--audio", wav, "--db", db, "-o", db, timeout=60)
    one_line(r, 2, "mine.mp4: the video output is also the input --db")
    assert db.read_bytes() == b"not really a database"


@pytest.mark.parametrize(
    "flags",
    [
        ["-o", "X.mp4", "--export-glb", "X.mp4"],
        ["--export-fap", "a.fap", "--export-csv", "a.fap"],
        ["--export-csv", "a.csv", "--export-blendshapes", "a.pcs.csv"],
    ],
    ids=["video-and-glb", "fap-and-csv", "csv-pcs-sibling"],
)
def test_two_outputs_onto_one_path_are_refused(utt, tmp_path, flags):
    seg, wav = utt
    r = cli("run", "--timing", seg, "--audio", wav, *flags, *SMALL, cwd=tmp_path, timeout=60)
    one_line(r, 2, "is also the output")
    assert names(tmp_path) == ["u.seg", "u.wav"]


def test_a_bad_description_writes_no_video(utt, tmp_path):
    seg, wav = utt
    video = tmp_path / "v.mp4"
    r = cli("run", "--timing", seg, "--audio", wav, "-o", video, "--export-fap", tmp_path / "v.fap",
            "--description", tmp_path / "missing.json", *SMALL, timeout=120)  # fmt: skip
    one_line(r, 1, "missing.json: no such face description")
    assert names(tmp_path) == ["u.seg", "u.wav"]


# ------------------------------------------------------------------ audio


def run_with_audio(tmp_path, audio: Path, *extra, seg=SEG):
    t = tmp_path / "t.seg"
    t.write_text(seg)
    return cli("run", "--timing", t, "--audio", audio, *extra, timeout=300)


@needs_ffmpeg
@pytest.mark.parametrize(
    "name, kind",
    [
        ("claims-37h", dict(data_size=0xFFFFFF00)),  # more than the file holds (a truncated file)
        ("claims-less", dict(data_size=len(TONE.tobytes()) - 3200, tail=b"LIST" + b"\0" * 3196)),
        ("odd-size", dict(samples=TONE.tobytes() + b"\x01")),
        ("streamed-0", dict(data_size=0)),  # a recorder writing to a pipe leaves the sizes at 0
    ],
)
def test_lying_wav_headers_give_the_real_length(tmp_path, name, kind):
    wav = tmp_path / f"{name}.wav"
    wav.write_bytes(wav_bytes(**kind))
    out = tmp_path / "o.mp4"
    r = run_with_audio(tmp_path, wav, "-o", out, *SMALL)
    assert r.returncode == 0, r.stderr
    assert 1.1 <= video_seconds(out) <= 1.5  # 1.2 s of sound, not 37 hours of padding


def _encoded(tmp_path, codec_args, name):
    src = tmp_path / "src.wav"
    src.write_bytes(wav_bytes())
    out = tmp_path / name
    subprocess.run(["ffmpeg", "-v", "error", "-y", "-i", str(src), *codec_args, str(out)], check=True)
    src.unlink()
    return out


@needs_ffmpeg
@pytest.mark.parametrize(
    "name, make",
    [
        ("extensible.wav", lambda d: (d / "extensible.wav").write_bytes(wav_bytes(extensible=True))),
        ("stereo24.wav", lambda d: _encoded(d, ["-ac", "2", "-c:a", "pcm_s24le"], "stereo24.wav")),
        ("float.wav", lambda d: _encoded(d, ["-c:a", "pcm_f32le"], "float.wav")),
        (
            "double-ext.wav",
            lambda d: (d / "double-ext.wav").write_bytes(
                wav_bytes((TONE / 32768.0).astype("<f8"), width=8, code=3, extensible=True)
            ),
        ),  # fmt: skip
        ("alaw.wav", lambda d: _encoded(d, ["-c:a", "pcm_alaw"], "alaw.wav")),
        ("speech.mp3", lambda d: _encoded(d, ["-c:a", "libmp3lame"], "speech.mp3")),
        ("speech.m4a", lambda d: _encoded(d, ["-c:a", "aac"], "speech.m4a")),
    ],
)
def test_what_recorders_write_is_read(tmp_path, name, make):
    make(tmp_path)
    out = tmp_path / "o.csv"
    r = run_with_audio(tmp_path, tmp_path / name, "--export-csv", out, "-q")
    assert r.returncode == 0, r.stderr
    assert out.is_file()
    from thinkhead_native.audio import read_wav

    samples, rate = read_wav(tmp_path / name)
    assert rate == 16000 and abs(samples.size - TONE.size) < 2200  # mp3/aac add some padding
    loud = samples[3000:15000].astype(float)
    assert np.abs(loud).max() > 2000  # the tone, not silence


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("empty.wav", wav_bytes(b""), "empty.wav: the recording has no samples"),
        ("one-hz.wav", wav_bytes(rate=1), "one-hz.wav: the wav header gives a sample rate of 1 Hz; expected 4000"),
        ("no-data.wav", wav_bytes()[:36], "no-data.wav: damaged wav file (no data chunk)"),
        (
            "many-chunks.wav",
            b"RIFF\xff\xff\xff\xffWAVE" + b"junk\0\0\0\0" * 10001,
            "many-chunks.wav: damaged wav file (more than 10000 chunks before the data)",
        ),
    ],
)
def test_wavs_that_hold_no_speech_are_refused(tmp_path, name, content, message):
    (tmp_path / name).write_bytes(content)
    r = run_with_audio(tmp_path, tmp_path / name, "-o", tmp_path / "o.mp4")
    one_line(r, 1, message)
    assert not (tmp_path / "o.mp4").exists()


def test_a_huge_sparse_wav_is_refused_before_reading(tmp_path):
    big = tmp_path / "big.wav"
    with open(big, "wb") as f:  # 64 channels of 32-bit at 384 kHz for 30 minutes, on paper
        f.write(wav_bytes(b"", rate=384000, channels=64, width=4, data_size=0xFFFFFFFF))
        f.truncate(384000 * 256 * 1800)
    r = run_with_audio(tmp_path, big, "-o", tmp_path / "o.mp4")
    one_line(r, 1, "big.wav: 64 channels of 32-bit samples, more than 2 GiB; refusing a recording this big")


@needs_ffmpeg
def test_an_unreadable_sound_file_is_one_line_from_ffmpeg(tmp_path):
    bad = tmp_path / "broken.mp3"
    bad.write_bytes(b"ID3" + os.urandom(64))
    line = one_line(run_with_audio(tmp_path, bad, "-o", tmp_path / "o.mp4"), 1, "broken.mp3: ffmpeg cannot read")
    assert "@ 0x" not in line


def test_timing_and_audio_of_very_different_lengths_are_refused(tmp_path):
    wav = tmp_path / "short.wav"
    wav.write_bytes(wav_bytes())  # 1.2 s
    long = "#\n" + "".join(f"{t:.2f} 100 {'pau' if i % 2 else 'aa'}\n" for i, t in enumerate(np.arange(0.5, 30, 0.5)))
    r = run_with_audio(tmp_path, wav, "--export-csv", tmp_path / "o.csv", seg=long)
    one_line(r, 1, "t.seg: the phones end at 29.50 s but", "short.wav lasts 1.20 s", "is it the audio of this timing?")
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize(
    "unit, scale",
    [("seconds", 1), ("milliseconds", 1000)],
)
def test_lab_files_in_whole_seconds_or_milliseconds_are_refused(tmp_path, unit, scale):
    lab = tmp_path / f"{unit}.lab"
    rows = [(0, 1, "sil"), (1, 2, "b"), (2, 3, "iy"), (3, 4, "sil")]
    lab.write_text("".join(f"{a * scale} {b * scale} {p}\n" for a, b, p in rows))
    wav = tmp_path / "w.wav"
    wav.write_bytes(wav_bytes(np.zeros(16000 * 4, "<i2")))
    r = cli("run", "--timing", lab, "--audio", wav, "--export-csv", tmp_path / "o.csv", timeout=60)
    one_line(r, 1, f"{unit}.lab:1: whole-number times are read as HTK 100 ns units", "write seconds with a decimal")


def test_lab_files_in_htk_units_and_decimal_seconds_are_read(tmp_path):
    wav = tmp_path / "w.wav"
    wav.write_bytes(wav_bytes(np.zeros(16000 * 4, "<i2")))
    rows = [(0, 1, "sil"), (1, 2, "b"), (2, 3, "iy"), (3, 4, "sil")]
    for name, fmt in (("htk.lab", lambda t: str(t * 10_000_000)), ("sec.lab", lambda t: f"{t:.1f}")):
        (tmp_path / name).write_text("".join(f"{fmt(a)} {fmt(b)} {p}\n" for a, b, p in rows))
        out = tmp_path / (name + ".json")
        r = cli("run", "--timing", tmp_path / name, "--audio", wav, "--export-csv", tmp_path / "o.csv", "-q")
        assert r.returncode == 0, r.stderr
        assert not out.exists()


# ------------------------------------------------------------------ messages


@needs_festival
@pytest.mark.parametrize(
    "text, script",
    [("Привет, мир", "Cyrillic"), ("Hello 世界", "Cjk"), ("مرحبا", "Arabic"), ("Γειά σου", "Greek")],
)
def test_text_in_other_scripts_says_what_is_supported(tmp_path, text, script):
    r = cli("run", text, "-o", tmp_path / "o.mp4", timeout=60)
    one_line(r, 1, f"letters of the {script} script", "the voices speak English", "transliterate")
    assert names(tmp_path) == []


@needs_festival
def test_rare_latin_letters_are_spoken(tmp_path):
    r = cli("run", "Straße, Søren and Łódź.", "--export-csv", tmp_path / "o.csv", "-q", timeout=120)
    assert r.returncode == 0, r.stderr


@pytest.mark.skipif(not have("espeak-ng"), reason="needs espeak-ng")
@pytest.mark.parametrize("text", ["I have 42 cats.", "Room 1005 is here.", "It is 3.5 now.", "Call 007 now."])
def test_espeak_says_digits(tmp_path, text):
    r = cli("run", text, "--tts", "espeak", "--export-csv", tmp_path / "o.csv", "-q", timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o.csv").is_file()


def test_number_words_follow_espeak():
    from thinkhead_native.speech.tts import number_words, words_of

    assert number_words("42") == ["forty", "two"]
    assert number_words("1005") == ["one", "thousand", "and", "five"]
    assert number_words("1999") == "nineteen hundred and ninety nine".split()
    assert number_words("12345") == "twelve thousand three hundred and forty five".split()
    assert number_words("007") == ["zero", "zero", "seven"]
    assert words_of("at 3.5 now") == ["at", "three", "point", "five", "now"]


def test_build_reports_keep_sentence_ids_and_file_names():
    from thinkhead_native.build.builder import BuildReport

    rep = BuildReport(
        left_out={
            "bbas2p": "bbas2p.mp4: no face found in 38 of 75 frames",
            "bbaf3s": "bbaf3s.mp4: no face found in 12 of 75 frames",
        }
    )
    d = rep.as_dict()
    assert d["left_out"]["bbas2p"] == "bbas2p.mp4: no face found in 38 of 75 frames"
    assert d["left_out_by_reason"] == {"ID.mp4: no face found in N of N frames": 2}
    assert "bbasNp" not in json.dumps(d)


def test_tool_lines_are_condensed():
    from thinkhead_native.files import one_line_reason

    said = (
        "[mp3 @ 0x55d0c0a8c2c0] Header missing\n[mp3 @ 0x55d0c0a8c2c0] Failed to read frame size\n\n"
        "broken.mp3: Invalid data found when processing input\n"
    )
    assert one_line_reason(said) == "broken.mp3: Invalid data found when processing input"
    assert one_line_reason("") == "no reason given"
    assert len(one_line_reason("x" * 1000)) == 200


@pytest.mark.parametrize("tool", ["live", "evaluate", "build_db", "export"])
def test_every_command_refuses_an_output_onto_its_input(tmp_path, tool):
    victim = tmp_path / "victim.mp4"
    victim.write_bytes(b"precious")
    (tmp_path / "corpus").mkdir()
    args = {
        "live": [victim, "-o", victim],
        "evaluate": ["--corpus", tmp_path / "corpus", "--ids", victim, "--json", victim, "--folds", "2"],
        "build_db": [tmp_path / "corpus", "--exclude", victim, "-o", victim],
        "export": ["--neutral", victim, "-o", victim],
    }[tool]
    one_line(cli(tool, *args, timeout=120), 2, f"{victim}: the", "output is also the input")
    assert victim.read_bytes() == b"precious"
