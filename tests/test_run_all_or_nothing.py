"""`run` writes its outputs all or nothing: the video and every export are renamed into place
together once the last one is written, so an export that fails late (after the video) leaves
none of them, and the files that were there before stay as they were. Through the real command
(`python -m thinkhead_native.run`), plus `files.all_or_nothing` itself.
"""

from __future__ import annotations

import ctypes
import os
import resource
import signal
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest
from conftest import have, one_line

from thinkhead_native.files import all_or_nothing, atomic_output

PY = sys.executable
SEG = "#\n0.30 100 pau\n0.38 100 b\n0.45 100 ih\n0.52 100 n\n0.80 100 uw\n1.20 100 pau\n"
SMALL = ["--size", "64x48", "--fps", "5", "-q"]
needs_ffmpeg = pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")


def cli(*args, **kw):
    return subprocess.run(
        [PY, "-m", "thinkhead_native.run", *map(str, args)], capture_output=True, text=True, timeout=300, **kw
    )


def names(d: Path) -> list[str]:
    return sorted(p.name for p in d.iterdir())


@pytest.fixture
def utt(tmp_path):
    seg = tmp_path / "u.seg"
    seg.write_text(SEG)
    wav = tmp_path / "u.wav"
    t = np.arange(19200) / 16000
    with wave.open(str(wav), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes((3000 * np.sin(2 * np.pi * 180 * t)).astype("<i2").tobytes())
    return seg, wav


def _file_size_limit(limit):
    def apply():  # in the child: files may not grow past `limit` bytes (as on a full disk)
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def _without_dac_override():
    """In the child: give up root's right to ignore file permissions (so a 0555 folder refuses)."""
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


@needs_ffmpeg
def test_all_outputs_appear_together_when_all_succeed(utt, tmp_path):
    seg, wav = utt
    out = tmp_path / "out"
    r = cli("--timing", seg, "--audio", wav, "-o", out / "v.mp4", "--export-glb", out / "v.glb",
            "--export-csv", out / "v.csv", "--export-fap", out / "v.fap", *SMALL)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert names(out) == ["v.csv", "v.fap", "v.glb", "v.mp4", "v.pcs.csv"]
    assert all((out / n).stat().st_size > 0 for n in names(out))


@needs_ffmpeg
def test_an_export_failing_on_a_full_disk_leaves_no_video(utt, tmp_path):
    """The video (a few kB at 64x48) fits under the limit, the glb (the whole head) does not: the
    glb fails after the video has been encoded, and the video, the csv and the old files stay
    as they were."""
    seg, wav = utt
    video, glb, csv = tmp_path / "v.mp4", tmp_path / "v.glb", tmp_path / "v.csv"
    video.write_bytes(b"the old video")
    r = cli("--timing", seg, "--audio", wav, "-o", video, "--export-csv", csv, "--export-glb", glb, *SMALL,
            preexec_fn=_file_size_limit(60_000))  # fmt: skip
    one_line(r, 1, f"{glb}: File too large")
    assert names(tmp_path) == ["u.seg", "u.wav", "v.mp4"]
    assert video.read_bytes() == b"the old video"
    # The same run without the limit writes them all (so the limit, not the arguments, failed).
    r = cli("--timing", seg, "--audio", wav, "-o", video, "--export-csv", csv, "--export-glb", glb, *SMALL)
    assert r.returncode == 0, r.stderr
    assert glb.stat().st_size > 60_000 and video.stat().st_size < 60_000
    assert names(tmp_path) == ["u.seg", "u.wav", "v.csv", "v.glb", "v.mp4", "v.pcs.csv"]


@needs_ffmpeg
def test_an_export_into_a_read_only_folder_leaves_no_video(utt, tmp_path):
    seg, wav = utt
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    video, csv, fap = tmp_path / "v.mp4", tmp_path / "v.csv", locked / "v.fap"
    try:
        r = cli("--timing", seg, "--audio", wav, "-o", video, "--export-csv", csv, "--export-fap", fap, *SMALL,
                preexec_fn=_without_dac_override if os.geteuid() == 0 else None)  # fmt: skip
    finally:
        locked.chmod(0o755)
    one_line(r, 1, f"{fap}: Permission denied")
    assert names(tmp_path) == ["locked", "u.seg", "u.wav"]
    assert names(locked) == []


def test_all_or_nothing_keeps_the_old_files_when_the_block_fails(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    a.write_text("old a")
    with pytest.raises(KeyboardInterrupt), all_or_nothing():
        with atomic_output(a) as tmp:
            tmp.write_text("new a")
        with atomic_output(b) as tmp:
            tmp.write_text("new b")
        assert a.read_text() == "old a" and not b.exists()  # finished, but not yet in place
        raise KeyboardInterrupt
    assert names(tmp_path) == ["a.txt"] and a.read_text() == "old a"
    with all_or_nothing():
        with atomic_output(a) as tmp:
            tmp.write_text("new a")
        with atomic_output(b) as tmp:
            tmp.write_text("new b")
    assert (a.read_text(), b.read_text()) == ("new a", "new b")
    assert names(tmp_path) == ["a.txt", "b.txt"]


def test_all_or_nothing_removes_the_rest_when_a_rename_fails(tmp_path):
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    with pytest.raises(OSError) as err, all_or_nothing():
        with atomic_output(a) as tmp:
            tmp.write_text("a")
        with atomic_output(b) as tmp:
            tmp.write_text("b")
        a.mkdir()  # the target became a folder after its write: its rename fails
    assert err.value.filename == str(a)
    assert names(tmp_path) == ["a.txt"] and a.is_dir()


def test_render_pictures_are_all_or_nothing(tmp_path):
    """`render --pictures`: when the last picture cannot be written (its path is a folder), the
    earlier ones are not left behind and an old picture stays as it was."""
    out = tmp_path / "pics"
    out.mkdir()
    (out / "face_closed.png").write_bytes(b"the old picture")
    (out / "face_textured_open.png").mkdir()  # the last picture of the shipped database
    r = subprocess.run(
        [PY, "-m", "thinkhead_native.render", "--pictures", out, "--size", "64x48"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    one_line(r, 1, "face_textured_open.png")
    assert (out / "face_closed.png").read_bytes() == b"the old picture"
    assert sorted(p.name for p in out.iterdir()) == ["face_closed.png", "face_textured_open.png"]
    (out / "face_textured_open.png").rmdir()
    r = subprocess.run(
        [PY, "-m", "thinkhead_native.render", "--pictures", out, "--size", "64x48"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    names = ["face_closed.png", "face_open.png", "face_textured_closed.png", "face_textured_open.png"]
    assert sorted(p.name for p in out.iterdir()) == names
    assert (out / "face_closed.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
