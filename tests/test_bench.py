"""The benchmarks run: every module imports, and `bench/run.py --quick --json` writes the rows
and the target checks as valid JSON (a smoke run: nothing here measures speed)."""

from __future__ import annotations

import importlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "bench"


@pytest.fixture(autouse=True)
def _bench_path(monkeypatch):
    monkeypatch.syspath_prepend(str(BENCH))


def test_every_benchmark_module_imports_and_has_run():
    run = importlib.import_module("run")
    assert "bench_pipeline" in run.BENCHMARKS
    for name in run.BENCHMARKS:
        assert callable(importlib.import_module(name).run), name


def test_run_writes_json_with_ratios_and_targets(tmp_path):
    out = tmp_path / "bench.json"
    res = subprocess.run(
        [sys.executable, str(BENCH / "run.py"), "--only", "spline", "--quick", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    rows = data["rows"]
    assert len(rows) == 3 and all(r["bench"] == "bench_spline" for r in rows)
    for r in rows:
        assert r["cpp_s"] > 0 and r["numpy_s"] > 0 and r["ratio"] == pytest.approx(r["numpy_s"] / r["cpp_s"])
    targets = {t["target"]: t for t in data["targets"]}
    assert len(targets) == 11
    assert all(t["met"] is None for t in targets.values())  # nothing of them measured by the spline run
    assert data["meta"]["threads_env"]["OPENBLAS_NUM_THREADS"] == "1" and data["meta"]["quick"] is True
    assert "ratio" in res.stdout and "targets (one core)" in res.stdout


def test_targets_are_checked_from_the_rows():
    run = importlib.import_module("run")
    rows = [
        {"name": "generator kbest, 10 s", "cpp_s": 0.002, "numpy_s": 0.1, "id": "motion_10s_shipped"},
        {"name": "generator dp, one minute", "cpp_s": 0.02, "numpy_s": 0.15},
        {"name": "generator kbest, 10 s, no model", "cpp_s": 0.0019, "numpy_s": 0.03, "id": "generator_10s"},
        {"name": "generator kbest, free text", "cpp_s": 0.0045, "numpy_s": 0.1, "id": "motion_free_text_shipped"},
        {"name": "generator kbest, one minute [oracle]", "cpp_s": 0.02, "numpy_s": 0.1},
        {"name": "load default database (9 MB), total", "cpp_s": 0.06, "numpy_s": 0.2},
        {"name": "first", "value": 0.1, "unit": "s", "id": "first_frame"},
        {"name": "motion", "value": 0.012, "unit": "s", "id": "first_frame_motion"},
    ]
    met = [t["met"] for t in run.targets(rows)]
    # 7.5x < 10x (the [oracle] row's 5x not counted); 1.9 ms; 2 ms; free text 4.5 ms; 60 ms; 100 ms; 12 ms
    assert met[:7] == [False, True, True, True, False, True, False]
    assert met[7:] == [None] * 4  # the fresh-process load, the cold and warm paths, the head's fps


def test_unknown_benchmark_is_refused():
    res = subprocess.run(
        [sys.executable, str(BENCH / "run.py"), "--only", "nonsense"], capture_output=True, text=True, timeout=60
    )
    assert res.returncode != 0 and "unknown benchmark" in res.stderr


@pytest.mark.skipif(not shutil.which("festival"), reason="needs festival")
def test_server_load_benchmark_runs(tmp_path):
    """bench/load_server.py starts a server, streams to N clients and writes its rows (a smoke run)."""
    out = tmp_path / "load.json"
    res = subprocess.run(
        [sys.executable, str(BENCH / "load_server.py"), "--clients", "1", "2", "--json", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    rows = json.loads(out.read_text())["rows"]
    assert [r["clients"] for r in rows] == [1, 2]
    for r in rows:
        assert r["first_audio_p50_ms"] > 0 and r["speech_s"] > 5 and r["cpu_per_session_pct"] > 0
        assert r["real_time_kept"].endswith(f"/{r['clients']}")
    assert "| clients |" in res.stdout
