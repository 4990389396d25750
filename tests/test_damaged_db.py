"""A database that loads but cannot speak: the shipped database with its arrays made to disagree
(segments pointing past the phones, phone tables that do not fit the motion, NaN or 1e38 in the
PCA, no segments, no monophone to stand in), written with a correct checksum so that the checks
behind it are reached, through `run --db`. Each is refused at load with one line naming the file
and what is wrong; a property test over random damage checks that `run` either refuses the file
in one such line or writes a finite face of the right length, never a traceback.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import wave
from pathlib import Path

import numpy as np
import pytest
from conftest import FUZZ_CASES, fuzz_profile
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from thinkhead_native import run
from thinkhead_native.motion import dbfile
from thinkhead_native.motion.database import default_database_path

PY = sys.executable
SEG = "#\n0.30 100 pau\n0.38 100 b\n0.45 100 ih\n0.52 100 n\n0.80 100 uw\n1.20 100 pau\n"
FRAMES = 30  # 1.2 s at 25 fps


class Shipped(tuple):
    """(arrays, meta) of the shipped database, with a short repr for hypothesis' reports."""

    def __repr__(self) -> str:
        return "<the shipped database>"


@pytest.fixture(scope="module")
def shipped():
    arrays, meta = dbfile.read_container(default_database_path())
    return Shipped(({k: np.array(v) for k, v in arrays.items()}, meta))


@pytest.fixture(scope="module")
def work(tmp_path_factory):
    d = tmp_path_factory.mktemp("damaged")
    (d / "u.seg").write_text(SEG)
    t = np.arange(19200) / 16000
    with wave.open(str(d / "u.wav"), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(16000)
        w.writeframes((3000 * np.sin(2 * np.pi * 180 * t)).astype("<i2").tobytes())
    return d


def damaged(shipped, path: Path, change) -> Path:
    arrays, meta = shipped
    a = {k: v.copy() for k, v in arrays.items()}
    change(a)
    dbfile.write_container(path, a, dict(meta))
    return path


def face_rows(csv: Path) -> np.ndarray:
    lines = [ln for ln in csv.read_text().splitlines() if not ln.startswith("#")][1:]
    return np.array([[float(x) for x in ln.split(",")] for ln in lines])


def _set(name, index, value):
    def change(a):
        a[name].reshape(-1)[index] = value

    return change


def _keep_segments(which):
    def change(a):
        keep = which(a)
        for k in ("seg_level", "seg_first", "seg_vector"):
            a[k] = a[k][keep]

    return change


def _only_phone(a):
    a["phone_id"][:] = a["phone_id"][0]  # silence: every phone's segments gone but silence's


def _scale(name, factor):
    def change(a):
        a[name] = (a[name] * factor).astype(a[name].dtype)

    return change


def _swap_phone_starts(a):
    a["phone_start"][2:4] = a["phone_start"][2:4][::-1].copy()


CASES = {
    "segment-past-the-phones": (_set("seg_first", 5, 10**7), "segment phones"),
    "segment-across-sentences": (_set("seg_first", 0, -1), "segment phones"),
    "no-segments": (_keep_segments(lambda a: a["seg_level"] > 9), "no segments"),
    "triphones-only": (_keep_segments(lambda a: a["seg_level"] == 3), "no monophone segment of silence"),
    "silence-only": (_only_phone, "no monophone segment of any speech phone"),
    "phone-after-the-motion": (_set("phone_end", 3, 1e4), "after the sentence's motion"),
    "phone-before-the-sentence": (_set("phone_start", 0, -5.0), "before the start of their sentence"),
    "phones-out-of-order": (_swap_phone_starts, "phone durations"),
    "segment-durations": (_scale("seg_vector", -1), "segment durations differ from the phone table"),
    "nan-in-the-basis": (_set("basis", 7, np.nan), "non-finite values"),
    "basis-not-orthonormal": (_scale("basis", 10), "not orthonormal"),
    "basis-zero": (_scale("basis", 0), "not orthonormal"),
    "negative-variance": (_set("variance", 2, -1.0), "negative PCA variance"),
    "huge-pcs": (_set("pcs_src", 100, 3e38), "pcs_src values beyond"),
    "huge-mean": (_set("mean", 0, 3e38), "mean values beyond"),
    "inf-in-the-uv": (_set("uv", 3, np.inf), "non-finite values"),
}


@pytest.mark.parametrize("name", list(CASES))
def test_a_database_that_cannot_speak_is_refused_at_load(shipped, work, tmp_path, name):
    change, what = CASES[name]
    db = damaged(shipped, tmp_path / f"{name}.thdb", change)
    out = tmp_path / "face.csv"
    r = subprocess.run(
        [PY, "-m", "thinkhead_native.run", "--timing", work / "u.seg", "--audio", work / "u.wav", "--db", db,
         "--export-csv", out, "-q"],
        capture_output=True, text=True, timeout=120, env={**os.environ, "THINKHEAD_CACHE": str(tmp_path / "cache")},
    )  # fmt: skip
    assert r.returncode == 1, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr[-2000:]
    assert lines[0].startswith(f"error: {db}: inconsistent database (") and what in lines[0], lines[0]
    assert not out.exists()


def test_the_undamaged_copy_speaks(shipped, work, tmp_path):
    """The same round trip without damage loads and speaks (so the cases above test the damage)."""
    db = damaged(shipped, tmp_path / "copy.thdb", lambda a: None)
    out = tmp_path / "face.csv"
    r = subprocess.run(
        [PY, "-m", "thinkhead_native.run", "--timing", work / "u.seg", "--audio", work / "u.wav", "--db", db,
         "--export-csv", out, "-q"],
        capture_output=True, text=True, timeout=120, env={**os.environ, "THINKHEAD_CACHE": str(tmp_path / "cache")},
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    rows = face_rows(out)
    assert rows.shape == (FRAMES, 1 + 3 * 468) and np.isfinite(rows).all()


# ----------------------------------------------------------------------- random damage

_ARRAYS = ["pcs_src", "src_offsets", "phone_id", "phone_start", "phone_end", "phone_offsets", "seg_level",
           "seg_first", "seg_vector", "mean", "basis", "variance", "triangles", "point_ids", "uv", "pose"]  # fmt: skip
_VALUES = st.one_of(
    st.sampled_from([0, -1, 1, 2, 255, 2**31 - 1, -(2**31), 1e4, -1e4, 3e38, np.nan, np.inf, 0.5]),
    st.floats(width=32),
    st.integers(-(2**31), 2**31 - 1),
)
_DAMAGE = st.one_of(
    st.tuples(st.just("set"), st.sampled_from(_ARRAYS), st.integers(0, 10**7), _VALUES),
    st.tuples(
        st.just("scale"),
        st.sampled_from(["pcs_src", "mean", "basis", "variance", "phone_start", "phone_end", "seg_vector"]),
        st.just(0),
        st.sampled_from([0.0, -1.0, 0.5, 2.0, 1e30]),
    ),  # fmt: skip
    st.tuples(
        st.just("drop"),
        st.sampled_from(["level1", "level2", "level3", "phone", "half"]),
        st.integers(0, 39),
        st.just(0),
    ),  # fmt: skip
    st.tuples(st.just("shorten"), st.sampled_from(_ARRAYS), st.integers(1, 5), st.just(0)),
    st.tuples(
        st.just("shift"),
        st.sampled_from(["phone_start", "phone_end"]),
        st.integers(0, 10**6),
        st.sampled_from([-1.0, -0.01, 0.01, 0.2, 5.0]),
    ),  # fmt: skip
)


def _apply(a, op, name, n, value):
    if op == "set":
        flat = a[name].reshape(-1)
        if flat.size == 0:
            return
        with np.errstate(over="ignore", invalid="ignore"):
            if flat.dtype.kind == "f":
                flat[n % flat.size] = np.float64(value)
            else:
                info = np.iinfo(flat.dtype)
                v = int(value) if np.isfinite(value) else 0
                flat[n % flat.size] = min(max(v, info.min), info.max)
    elif op == "scale":
        with np.errstate(over="ignore", invalid="ignore"):
            a[name] = (a[name] * value).astype(a[name].dtype)
    elif op == "drop":
        level, first = a["seg_level"], a["seg_first"]
        if not (len(level) == len(first) == len(a["seg_vector"])) or first.max(initial=0) >= len(a["phone_id"]):
            return  # already damaged otherwise
        if name == "phone":
            keep = a["phone_id"][first] != n
        elif name == "half":
            keep = np.arange(len(level)) % 2 == 0
        else:
            keep = level != int(name[-1])
        for k in ("seg_level", "seg_first", "seg_vector"):
            a[k] = a[k][keep]
    elif op == "shorten":
        a[name] = a[name][: max(len(a[name]) - n, 0)]
    elif op == "shift":
        i = n % len(a[name])
        a[name][i:] = a[name][i:] + np.float32(value)


def _profile():
    """The fuzz profile, with 60 cases by default (each is a `run`); THINKHEAD_FUZZ_EXAMPLES=N: N."""
    base = fuzz_profile()
    n = base.max_examples if os.environ.get("THINKHEAD_FUZZ_EXAMPLES") else min(base.max_examples, 60)
    return settings(base, max_examples=n, suppress_health_check=[HealthCheck.function_scoped_fixture,
                    HealthCheck.too_slow])  # fmt: skip


@_profile()
@given(damage=st.lists(_DAMAGE, min_size=1, max_size=3))
def test_run_on_randomly_damaged_databases(shipped, work, capsys, monkeypatch, damage):
    FUZZ_CASES["run --db, damaged shipped database"] = FUZZ_CASES.get("run --db, damaged shipped database", 0) + 1
    arrays, meta = shipped
    cache = work / "cache"
    shutil.rmtree(cache, ignore_errors=True)  # the 300 Hz motion of each damaged file: not kept
    monkeypatch.setenv("THINKHEAD_CACHE", str(cache))
    a = {k: v.copy() for k, v in arrays.items()}
    for op, name, n, value in damage:
        _apply(a, op, name, n, value)
    db, out = work / "random.thdb", work / "face.csv"
    out.unlink(missing_ok=True)
    dbfile.write_container(db, a, dict(meta))
    capsys.readouterr()
    code = run.main(["--timing", str(work / "u.seg"), "--audio", str(work / "u.wav"), "--db", str(db),
                     "--export-csv", str(out), "-q"])  # fmt: skip
    err = capsys.readouterr().err
    assert "Traceback" not in err
    if os.environ.get("THINKHEAD_DAMAGED_LOG"):  # how many were served, when exploring
        with open(os.environ["THINKHEAD_DAMAGED_LOG"], "a") as log:
            log.write(f"{code} {damage!r} {err.strip()[:150]}\n")
    if code == 0:  # served: a finite face of the utterance's length
        rows = face_rows(out)
        assert rows.shape[0] == FRAMES and np.isfinite(rows).all(), damage
    else:
        assert code == 1, (code, err)
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {db}: "), (damage, err)
        assert not out.exists()
