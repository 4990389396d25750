"""What every command shares, through the real commands (`python -m thinkhead_native.<tool>`):
file-system faults as one line naming the path, a closed standard output, Ctrl-C while the
modules load, `--version`, exit 1 for runtime errors and 2 for usage errors, console scripts.
"""

from __future__ import annotations

import ctypes
import importlib
import os
import resource
import signal
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest
import tomllib
from conftest import have, one_line

from thinkhead_native.version import __version__

PY = sys.executable
ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ["run", "build_db", "db_info", "evaluate", "live", "render", "export", "coverage", "serve", "batch"]
SEG = "#\n0.30 100 pau\n0.38 100 b\n0.45 100 ih\n0.52 100 n\n0.80 100 uw\n1.20 100 pau\n"
needs_ffmpeg = pytest.mark.skipif(not have("ffmpeg"), reason="needs ffmpeg")


def cli(tool, *args, **kw):
    return subprocess.run(
        [PY, "-m", f"thinkhead_native.{tool}", *map(str, args)], capture_output=True, text=True, timeout=300, **kw
    )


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


# ------------------------------------------------------------------------ --version, exit codes


@pytest.mark.parametrize("tool", COMMANDS)
def test_every_command_has_version(tool):
    r = cli(tool, "--version")
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == f"thinkhead-native {__version__}"


@pytest.mark.parametrize(
    "tool, args",
    [
        ("run", ["--no-such-flag"]),
        ("run", ["hello", "--timing", "x.seg", "--audio", "x.wav"]),  # arguments that exclude each other
        ("db_info", ["a.thdb", "b.thdb"]),
        ("export", []),
        ("coverage", ["Hello.", "--voice", "nobody"]),
        ("evaluate", ["--folds", "two"]),
        ("serve", ["--port", "70000"]),
        ("serve", ["--host", "0.0.0.0"]),  # off loopback without --token
        ("batch", ["jobs.jsonl"]),  # no -o
    ],
)
def test_usage_errors_exit_2(tool, args):
    one_line(cli(tool, *args), 2)


def test_runtime_errors_exit_1(tmp_path, utt):
    seg, _ = utt
    one_line(cli("db_info", tmp_path / "missing.thdb"), 1, "missing.thdb")
    one_line(
        cli("run", "--timing", seg, "--audio", tmp_path / "missing.wav", "-o", tmp_path / "x.mp4"), 1, "missing.wav"
    )
    one_line(cli("batch", tmp_path / "missing.jsonl", "-o", tmp_path / "out"), 1, "missing.jsonl")


# ------------------------------------------------------------------------ file-system faults


def _without_dac_override():
    """In the child: give up root's right to ignore file permissions (so a 0555 folder refuses)."""
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


@needs_ffmpeg
def test_permission_denied_output_folder_is_one_line(tmp_path, utt):
    seg, wav = utt
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    out = locked / "x.mp4"
    try:
        r = cli(
            "run",
            "--timing",
            seg,
            "--audio",
            wav,
            "-o",
            out,
            "--size",
            "160x120",
            preexec_fn=_without_dac_override if os.geteuid() == 0 else None,
        )
    finally:
        locked.chmod(0o755)
    one_line(r, 1, f"{out}: Permission denied")
    assert list(locked.iterdir()) == []


def test_a_folder_as_the_audio_is_one_line(tmp_path, utt):
    seg, _ = utt
    folder = tmp_path / "recordings"
    folder.mkdir()
    one_line(cli("run", "--timing", seg, "--audio", folder, "-o", tmp_path / "x.mp4"), 1, str(folder))
    assert not (tmp_path / "x.mp4").exists()


@pytest.mark.parametrize("flag", ["-o", "--export-csv"])
def test_an_existing_folder_as_the_output_is_one_line(tmp_path, utt, flag):
    seg, wav = utt
    target = tmp_path / "taken.mp4"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    line = one_line(
        cli("run", "--timing", seg, "--audio", wav, flag, target, "--size", "160x120"), 1, str(target), "is a directory"
    )
    assert ".tmp" not in line and (target / "keep.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken.mp4", "u.seg", "u.wav"]


def _file_size_limit():
    """In the child: files may not grow past 20 kB (as on a full disk, the write fails)."""
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))


def test_a_failed_write_names_the_output_and_leaves_nothing(tmp_path, utt):
    seg, wav = utt
    out = tmp_path / "face.csv"
    r = cli("run", "--timing", seg, "--audio", wav, "--export-csv", out, preexec_fn=_file_size_limit)
    one_line(r, 1, f"{out}: File too large")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["u.seg", "u.wav"]


def test_standard_output_on_a_full_disk_is_one_line():
    with open("/dev/full", "w") as full:
        r = subprocess.run(
            [PY, "-m", "thinkhead_native.db_info", "--json"],
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    one_line(r, 1, "No space left on device")


@pytest.mark.parametrize("args", [["db_info"], ["db_info", "--json"]])
def test_closed_standard_output_exits_quietly(args):
    """`thinkhead-db-info | head -c0`: the reader has gone before the command writes."""
    read, write = os.pipe()
    os.close(read)
    try:
        r = subprocess.run(
            [PY, "-m", f"thinkhead_native.{args[0]}", *args[1:]],
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            timeout=120,
        )
    finally:
        os.close(write)
    assert r.stderr == ""
    assert r.returncode == 128 + signal.SIGPIPE


# ------------------------------------------------------------------------ Ctrl-C while loading

# Sends SIGINT to itself when the command first imports numpy, i.e. while the modules load.
INTERRUPT_WHILE_IMPORTING = """
import os, runpy, signal, sys

# Python's own Ctrl-C handler, as a terminal gives it (a shell running the tests in the
# background starts its children with SIGINT ignored, and Python then installs none).
signal.signal(signal.SIGINT, signal.default_int_handler)

class Interrupt:
    def find_spec(self, name, path=None, target=None):
        if name == "numpy":
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIGINT)
        return None

sys.meta_path.insert(0, Interrupt())
sys.argv = ["thinkhead", *sys.argv[2:]]
runpy.run_module(sys.argv_module, run_name="__main__", alter_sys=True)
"""


@pytest.mark.parametrize("tool", ["run", "db_info", "render", "export", "build_db", "evaluate", "live", "batch"])
def test_ctrl_c_while_loading_is_one_line(tool, tmp_path):
    code = INTERRUPT_WHILE_IMPORTING.replace("sys.argv_module", repr(f"thinkhead_native.{tool}"))
    r = subprocess.run([PY, "-c", code, tool, "--help"], capture_output=True, text=True, timeout=120)
    assert r.stderr.strip() == "error: interrupted", r.stderr[-3000:]
    assert r.returncode == 130


# ------------------------------------------------------------------------ console scripts


def test_console_scripts_name_callable_mains():
    """pyproject.toml's [project.scripts] (read from the file: an editable install shows new
    entry points only after reinstalling) point at each command's guarded `main`."""
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert set(scripts) == {
        "thinkhead-run",
        "thinkhead-build-db",
        "thinkhead-db-info",
        "thinkhead-evaluate",
        "thinkhead-live",
        "thinkhead-render",
        "thinkhead-export",
        "thinkhead-coverage",
        "thinkhead-serve",
        "thinkhead-batch",
    }
    for name, target in scripts.items():
        module, _, attr = target.partition(":")
        main = getattr(importlib.import_module(module), attr)
        assert callable(main), name
        assert main.__qualname__.startswith("main_guard"), (name, main)  # wrapped: one-line errors
        with pytest.raises(SystemExit) as exc:
            main(["--version"])
        assert exc.value.code == 0, name
