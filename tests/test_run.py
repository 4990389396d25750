"""The `run` command end to end: timing file + sound -> MP4, and its errors."""

import json
import os
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest
from conftest import have, one_line

from thinkhead_native.run import main

SEG = """#
0.30 100 pau
0.38 100 b
0.45 100 ih
0.52 100 n
0.60 100 b
0.66 100 l
0.80 100 uw
1.20 100 pau
"""


def _wav(path, seconds=1.2, rate=16000):
    t = np.arange(int(seconds * rate)) / rate
    x = (3000 * np.sin(2 * np.pi * 180 * t)).astype("<i2")
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(x.tobytes())


@pytest.fixture
def seg_and_wav(tmp_path):
    seg = tmp_path / "utt.seg"
    seg.write_text(SEG)
    wav = tmp_path / "utt.wav"
    _wav(wav)
    return seg, wav


def _probe(path):
    r = subprocess.run(
        [
            "ffprobe",
            "-v",
            "error",
            "-show_entries",
            "stream=codec_name,codec_type,nb_frames,duration",
            "-show_entries",
            "format=duration",
            "-of",
            "json",
            str(path),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(r.stdout)


@pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
def test_timing_and_audio_to_video(seg_and_wav, tmp_path, capsys):
    seg, wav = seg_and_wav
    out = tmp_path / "out.mp4"
    assert main(["--timing", str(seg), "--audio", str(wav), "-o", str(out), "--size", "320x240"]) == 0
    info = _probe(out)
    streams = {s["codec_type"]: s for s in info["streams"]}
    assert streams["video"]["codec_name"] == "h264" and streams["audio"]["codec_name"] == "aac"
    frames = int(streams["video"]["nb_frames"])
    # The video lasts as long as the sound to within one frame (25 fps).
    assert abs(frames / 25.0 - 1.2) <= 1 / 25.0 + 1e-6
    err = capsys.readouterr().err
    assert "served by triphones" in err and f"{frames} frames" in err
    line = next(ln for ln in err.splitlines() if ln.startswith("time: "))
    for stage in ("start-up", "motion", "life", "render", "encode", "other"):
        assert f"{stage} " in line
    assert "Festival start" not in line  # a timing file: the TTS was never started


def test_the_summary_stages_add_up_to_the_total():
    from thinkhead_native.run import process_seconds, time_line

    line = time_line(0.30, {"tts start": 0.05, "tts": 0.01, "motion": 0.002, "render": 0.2, "encode": 0.1}, 0.7)
    assert line.startswith("start-up 300 ms, Festival start 50 ms, synthesis 10 ms, motion 2 ms, render 200 ms")
    assert line.endswith("encode 100 ms, other 38 ms; total 0.70 s")
    assert "TTS start" in time_line(0.1, {"tts start": 0.01}, 0.2, festival=False)
    assert 0 < process_seconds() < 24 * 3600  # this process's age, interpreter start included


@pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
def test_exports_only(seg_and_wav, tmp_path):
    seg, wav = seg_and_wav
    glb, fap = tmp_path / "x.glb", tmp_path / "x.fap"
    assert (
        main(["--timing", str(seg), "--audio", str(wav), "--export-glb", str(glb), "--export-fap", str(fap), "-q"]) == 0
    )
    assert glb.read_bytes()[:4] == b"glTF"
    assert "2.1" in fap.read_text()
    assert not (tmp_path / "thinkhead.mp4").exists()


@pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
def test_export_options_reach_the_files(seg_and_wav, tmp_path):
    from thinkhead_native.face.export.fap import MPEG4_EXPRESSIONS, read_fap

    seg, wav = seg_and_wav
    glb, fap = tmp_path / "x.glb", tmp_path / "x.fap"
    argv = ["--timing", str(seg), "--audio", str(wav), "--export-glb", str(glb), "--export-fap", str(fap)]
    assert main([*argv, "--fap-expression", "joy:40+surprise", "--glb-correctives", "2", "-q"]) == 0
    *_, expr = read_fap(fap, expressions=True)
    joy, surprise = MPEG4_EXPRESSIONS.index("joy"), MPEG4_EXPRESSIONS.index("surprise")
    assert (expr == [joy, 40, surprise, 63, 0, 0]).all()
    # The glTF's JSON chunk names the 52 ARKit targets and then the 2 corrective pairs.
    head = json.loads(glb.read_bytes()[20 : 20 + int.from_bytes(glb.read_bytes()[12:16], "little")])
    names = head["meshes"][0]["extras"]["targetNames"]
    assert len(names) == 56 and names[52:] == [f"corrective{c:02d}_{s}" for c in (1, 2) for s in ("pos", "neg")]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--timing", "x.seg"], "--timing needs --audio"),
        (["hello", "--fap-expression", "joy"], "--fap-expression needs --export-fap"),
        (["hello", "--export-fap", "x.fap", "--fap-expression", "glee"], "unknown expression 'glee'"),
        (["hello", "--export-fap", "x.fap", "--fap-expression", "joy:99"], "0..63"),
        (["hello", "--export-fap", "x.fap", "--fap-expression", "joy:lots"], "integer 0..63"),
        (["hello", "--glb-correctives", "2"], "--glb-correctives needs --export-glb"),
        (["hello", "--export-glb", "x.glb", "--glb-correctives", "-1"], "0 or more"),
        (["--text", "hello"], "--text needs --audio"),
        (["hello", "-o", "x.avi"], "must be an .mp4"),
    ],
)
def test_argument_errors_are_one_line(argv, message, capsys, tmp_path):
    assert main(argv) == 2  # a usage error
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


def test_bad_timing_file_leaves_no_video(tmp_path, seg_and_wav):
    _, wav = seg_and_wav
    bad = tmp_path / "bad.seg"
    bad.write_text("#\n0.3 100 pau\n0.2 100 b\n")
    out = tmp_path / "out.mp4"
    r = subprocess.run(
        [sys.executable, "-m", "thinkhead_native.run", "--timing", str(bad), "--audio", str(wav), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 1  # a runtime error (the file is bad, the command line is not)
    assert "bad.seg" in one_line(r, 1)
    assert not out.exists() and list(tmp_path.glob("*.mp4*")) == []


@pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")
def test_window_playback(display, seg_and_wav, capsys):
    """--window plays the face live in a GLFW window (here on Xvfb), with no video file."""
    seg, wav = seg_and_wav
    assert main(["--timing", str(seg), "--audio", str(wav), "--window", "--size", "320x240"]) == 0
    err = capsys.readouterr().err
    assert "served by triphones" in err and "wrote" not in err


def _festival_children() -> list[int]:
    """Festival processes started by this test process."""
    me, found = os.getpid(), []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)
            name = fields[0].split("(", 1)[1]
            ppid = int(fields[1].split()[1])
        except (OSError, IndexError, ValueError):
            continue
        if ppid == me and name.startswith("festival"):
            found.append(int(stat.parent.name))
    return found


@pytest.mark.festival
@pytest.mark.skipif(not (have("ffmpeg") and have("festival")), reason="needs ffmpeg and festival")
def test_text_to_video_with_festival_started_early_leaves_no_process(tmp_path, capsys):
    out = tmp_path / "t.mp4"
    assert main(["Bin blue at f two now.", "-o", str(out), "--face", "mask", "--size", "160x120"]) == 0
    assert out.stat().st_size > 0 and not _festival_children()
    line = next(ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("time: "))
    assert "synthesis" in line and "start-up" in line
    # A command line that is refused after Festival was started: it is closed all the same.
    assert main(["Hello.", "--size", "nonsense", "-o", str(tmp_path / "u.mp4")]) == 2
    assert not _festival_children() and not (tmp_path / "u.mp4").exists()


def test_numpy_is_imported_before_the_gl_warm_up_thread_starts(tmp_path):
    """numpy's import sets and unsets an environment variable while Mesa, on the warm-up thread,
    calls getenv: run in parallel they crashed the process (a SIGSEGV in getenv, about 1 run in
    600). The warm-up thread must start with numpy already imported."""
    code = (
        "import sys, threading\n"
        "from thinkhead_native import run\n"
        "assert 'numpy' not in sys.modules\n"
        "seen = []\n"
        "start = threading.Thread.start\n"
        "def spy(self):\n"
        "    seen.append((self.name, 'numpy.core.multiarray' in sys.modules))\n"
        "    start(self)\n"
        "threading.Thread.start = spy\n"
        "thread = run._warm_up_gl(run._early_args(['Hello.', '-o', 'x.mp4']))\n"
        "if thread is not None:\n"
        "    thread.join()\n"
        "print(seen)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.strip() == "[('gl-warm-up', True)]"
