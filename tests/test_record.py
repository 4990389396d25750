"""The recorder: takes through ffmpeg from files standing in for the camera, scripted keyboard
input, each take checked (face, speech, alignment with its prompt, clipping), the corpus layout."""

import io
import subprocess
import sys
import time

import pytest
from conftest import have

from thinkhead_native.build import recording
from thinkhead_native.errors import InputError
from thinkhead_native.record import main

pytestmark = pytest.mark.skipif(not have("ffmpeg"), reason="ffmpeg not installed")


def test_input_arguments(tmp_path):
    f = tmp_path / "s01.mp4"
    f.write_bytes(b"x")
    assert recording.input_arguments(str(tmp_path / "{id}.mp4"), "s01") == (["-i", str(f)], False)
    assert recording.input_arguments("/dev/video2", "s01", "alsa:hw:1") == (
        ["-f", "v4l2", "-i", "/dev/video2", "-f", "alsa", "-i", "hw:1"],
        True,
    )
    assert recording.input_arguments("-f avfoundation -i 0:0", "s01") == (["-f", "avfoundation", "-i", "0:0"], True)
    with pytest.raises(InputError, match="no such recording"):
        recording.input_arguments(str(tmp_path / "{id}.mp4"), "s02")
    with pytest.raises(InputError, match="FORMAT:DEVICE"):
        recording.input_arguments("/dev/video0", "s01", "pulse")
    with pytest.raises(InputError, match="need an -i"):
        recording.input_arguments("-f lavfi", "s01")
    # two inputs (camera, microphone): the sound is mapped from the second
    cmd = recording.ffmpeg_command(["-f", "v4l2", "-i", "/dev/video0", "-f", "alsa", "-i", "hw:1"], "o.mp4")
    assert cmd[cmd.index("-map", cmd.index("0:v:0")) + 1] == "1:a:0"


def test_unpronounceable_prompt_is_refused_before_any_take(tmp_path, capsys):
    script = tmp_path / "s.txt"
    script.write_text("s1\tHello there.\ns2\tThe glorptastic cat.\n")
    assert main([str(script), "-o", str(tmp_path / "c"), "--input", str(tmp_path / "{id}.mp4")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "s.txt:2" in err[0] and "'glorptastic'" in err[0]
    assert not (tmp_path / "c").exists()


@pytest.mark.corpus
@pytest.mark.slow
def test_session_with_files_for_the_camera_and_scripted_keys(corpus_dir, tmp_path, monkeypatch, capsys):
    inputs = tmp_path / "in"
    inputs.mkdir()
    for sid, src in (("one", "bbaf2n"), ("two", "bbal7s"), ("wrong", "bbaf2n")):
        subprocess.run(
            [
                "ffmpeg",
                "-v",
                "error",
                "-i",
                str(corpus_dir / "video" / f"{src}.mp4"),
                "-c",
                "copy",
                str(inputs / f"{sid}.mp4"),
            ],
            check=True,
        )
    script = tmp_path / "script.txt"
    script.write_text(
        "# three prompts\none\tBin blue at F two now.\ntwo\tBin blue at L, seven soon.\n"
        "wrong\tPlace red by Q four please.\n"
    )
    corpus = tmp_path / "corpus"
    # one: record, keep; two: record, redo, record, keep; wrong: record, its check fails, skip
    monkeypatch.setattr(sys, "stdin", io.StringIO("\n\n" + "\nr\n\n\n" + "\ns\n"))
    assert main([str(script), "-o", str(corpus), "--input", str(inputs / "{id}.mp4")]) == 0
    out = capsys.readouterr().out
    assert out.count("recording") == 4
    assert out.count("75/75 frames") == 4 and out.count(": ok") == 3
    assert "the speech does not fit the prompt" in out
    assert (corpus / "ids.txt").read_text().split() == ["one", "two"]
    assert (corpus / "text" / "two.txt").read_text() == "Bin blue at L, seven soon.\n"
    assert {p.name for p in (corpus / "video").iterdir()} == {"one.mp4", "two.mp4"}  # no take left behind
    assert recording.check_take(corpus / "video" / "one.mp4", "Bin blue at F two now.").ok
    # a take that starts in the middle of the sentence is cut off
    cut = tmp_path / "cut.mp4"
    subprocess.run(["ffmpeg", "-v", "error", "-ss", "1.2", "-i", str(inputs / "one.mp4"), str(cut)], check=True)
    check = recording.check_take(cut, "Bin blue at F two now.")
    assert not check.ok and any("cut off at the start" in p for p in check.problems), check.problems

    # resumed: the recorded prompts are skipped; the end of the keys quits
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    assert main([str(script), "-o", str(corpus), "--input", str(inputs / "{id}.mp4")]) == 0
    out = capsys.readouterr().out
    assert "[1/3]" not in out and "[3/3] wrong" in out and "2 of 3 prompts recorded" in out

    # --yes imports what passes its check and skips the rest
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    assert main([str(script), "-o", str(tmp_path / "imported"), "--input", str(inputs / "{id}.mp4"), "--yes"]) == 0
    assert (tmp_path / "imported" / "ids.txt").read_text().split() == ["one", "two"]


def test_live_input_stops_on_enter_and_a_bad_take_is_named(tmp_path):
    """A live source (lavfi test pattern and a full-scale square wave standing in for camera and
    microphone) runs until Enter; the take has no face, no words and is clipped."""
    script = tmp_path / "s.txt"
    script.write_text("s1\tHello there.\n")
    source = "-f lavfi -i testsrc=size=160x120:rate=25 -f lavfi -i aevalsrc=0.9999*sgn(sin(2*PI*220*t)):s=44100:c=mono"
    proc = subprocess.Popen(
        [sys.executable, "-m", "thinkhead_native.record", str(script), "-o", str(tmp_path / "c"), "--input", source],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdin is not None
    proc.stdin.write("\n")  # record
    proc.stdin.flush()
    take = recording.take_path(tmp_path / "c", "s1")
    deadline = time.monotonic() + 120
    while not (take.is_file() and take.stat().st_size > 100_000) and time.monotonic() < deadline:
        time.sleep(0.2)  # let the take run until ffmpeg has written some of it
    proc.stdin.write("\n")  # stop
    proc.stdin.flush()
    out, err = proc.communicate("s\n", timeout=300)  # the check fails: skip
    assert proc.returncode == 0, err
    assert "Enter: stop" in out
    assert "clipped" in out and "a face in only 0 of" in out
    assert "0 of 1 prompts recorded" in out
    assert not (tmp_path / "c" / "ids.txt").exists()
