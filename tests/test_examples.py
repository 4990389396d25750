"""Every script in examples/ runs as a newcomer would run it, and does what it says."""

import subprocess
import sys

import pytest
from conftest import REPO, have

EXAMPLES = REPO / "examples"
needs_festival = pytest.mark.skipif(not have("festival"), reason="needs festival")


def run_example(name: str, *args) -> str:
    r = subprocess.run(
        [sys.executable, str(EXAMPLES / name), *map(str, args)], capture_output=True, text=True, timeout=300, cwd=REPO
    )
    assert r.returncode == 0, f"{name} failed:\n{r.stdout}\n{r.stderr}"
    return r.stdout


def test_every_example_is_tested():
    tested = {"say.py", "own_timing.py", "motion_stream.py", "live_from_wav.py", "export.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} == tested


@needs_festival
def test_say(tmp_path):
    out = run_example("say.py", tmp_path)
    video = tmp_path / "say.mp4"
    assert video.stat().st_size > 10_000
    assert "468 points" in out and "phones served by" in out


def test_own_timing(tmp_path):
    out = run_example("own_timing.py", tmp_path)
    lines = (tmp_path / "own_timing_pcs.csv").read_text().splitlines()
    assert lines[0].startswith("time_s,pc1,pc2")
    n = int(out.split("->")[1].split()[0])
    assert len(lines) == n + 1 and n > 10


@needs_festival
def test_motion_stream():
    out = run_example("motion_stream.py")
    finals = [line for line in out.splitlines() if line.startswith("after")]
    assert len(finals) >= 3  # frames come out while phones are still arriving
    total = int(out.rsplit(";", 1)[1].split()[0])
    # frames are handed out once each, in order, from frame 0
    starts = [int(line.split("frames ")[1].split("..")[0]) for line in finals]
    assert starts[0] == 0 and starts == sorted(starts) and total > starts[-1]


@needs_festival
def test_live_from_wav():
    out = run_example("live_from_wav.py")
    assert "frames; phones heard:" in out
    heard = out.split("phones heard:")[1].split()
    assert len([p for p in heard if p != "SIL"]) >= 5


@needs_festival
def test_export(tmp_path):
    out = run_example("export.py", tmp_path)
    for name in ("export.glb", "export.fap", "export_blendshapes.csv", "export_points.csv"):
        assert (tmp_path / name).stat().st_size > 100, name
    assert "glb" in out and "fap" in out
