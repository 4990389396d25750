import atexit
import importlib.util
import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

# The tests track and align into a cache of their own (removed at exit), not the user's
# ~/.cache/thinkhead-native: a run never depends on, or changes, what a user has cached.
# THINKHEAD_CACHE set by the caller wins (e.g. to reuse a filled cache).
if "THINKHEAD_CACHE" not in os.environ:
    _cache = tempfile.mkdtemp(prefix="thinkhead-test-cache-")
    os.environ["THINKHEAD_CACHE"] = _cache
    atexit.register(shutil.rmtree, _cache, ignore_errors=True)

REPO = Path(__file__).resolve().parents[1]
# The shared corpus lives beside the checkout (../shared/corpus); THINKHEAD_CORPUS overrides.
CORPUS = Path(os.environ.get("THINKHEAD_CORPUS", REPO.parent / "shared" / "corpus" / "grid-s1"))


@pytest.fixture(scope="session")
def corpus_dir() -> Path:
    if not (CORPUS / "ids.txt").is_file():
        pytest.skip(f"shared corpus not found at {CORPUS}")
    return CORPUS


@pytest.fixture
def rng():
    import numpy as np

    return np.random.default_rng(1234)


def have(tool: str) -> bool:
    return shutil.which(tool) is not None


FIRST_RUN_NOTICE = re.compile(r"thinkhead-native: .+ \(once; kept in .+\)")


def one_line(r, code, *must):
    """The command `r` (a CompletedProcess) failed with exit `code` and one line `error: ...`,
    no traceback, that holds every string in `must`; that line."""
    assert r.returncode == code, (r.returncode, r.stderr[-2000:])
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    # A first run's notices of one-time work (cache.cached_arrays) may come before the error.
    lines = [ln for ln in r.stderr.strip().splitlines() if not FIRST_RUN_NOTICE.fullmatch(ln)]
    assert len(lines) == 1 and lines[0].startswith("error: "), r.stderr[-3000:]
    for m in must:
        assert m in lines[0], (m, lines[0])
    return lines[0]


#: Building a database from video tracks faces with mediapipe and OpenCV (the build extra);
#: mediapipe pins numpy<2, so a numpy 2 environment has neither and these tests skip there.
needs_tracking = pytest.mark.skipif(
    importlib.util.find_spec("mediapipe") is None or importlib.util.find_spec("cv2") is None,
    reason="needs mediapipe and OpenCV (the build extra)",
)


# ---------------------------------------------------------------- fuzzing (tests/test_fuzz.py)
# Hypothesis profiles: "fuzz-ci" runs a fixed, reproducible number of cases per test
# (derandomize: the same cases every run); THINKHEAD_FUZZ_EXAMPLES=N selects "fuzz-long" with
# N random cases per test. The number of cases each fuzz test ran is counted in FUZZ_CASES and
# reported at the end of the session.
FUZZ_CASES: dict = {}


@pytest.fixture(scope="module")
def head():
    """The shipped head asset (face.head.load_head_asset)."""
    from thinkhead_native.face.head.asset import load_head_asset

    return load_head_asset()


@pytest.fixture(scope="module")
def renderer(head, request):
    """The shipped head's video renderer (face.head.renderer.HeadRenderer, its defaults) at the
    test module's W x H."""
    from thinkhead_native.face.head.renderer import HeadRenderer

    with HeadRenderer(head, request.module.W, request.module.H) as r:
        yield r


def render_with_hidden(renderer, name: str, vertices):
    """A HeadRenderer's frame with its mesh `name` hidden (then shown again)."""
    from thinkhead_native.face.head.renderer import PARTS

    r = renderer.native()
    r.set_visible(PARTS.index(name), False)
    try:
        return renderer.render(vertices).copy()
    finally:
        r.set_visible(PARTS.index(name), True)


def _register_fuzz_profiles():
    from hypothesis import HealthCheck, settings

    common = dict(
        deadline=None,
        database=None,
        print_blob=True,
        suppress_health_check=[
            HealthCheck.function_scoped_fixture,
            HealthCheck.too_slow,
            HealthCheck.data_too_large,
            HealthCheck.filter_too_much,
        ],
    )
    settings.register_profile("fuzz-ci", max_examples=200, derandomize=True, **common)
    n = int(os.environ.get("THINKHEAD_FUZZ_EXAMPLES", "0") or 0)
    settings.register_profile("fuzz-long", max_examples=max(n, 1), derandomize=False, **common)


_register_fuzz_profiles()


def fuzz_profile():
    from hypothesis import settings

    return settings.get_profile("fuzz-long" if os.environ.get("THINKHEAD_FUZZ_EXAMPLES") else "fuzz-ci")


def pytest_terminal_summary(terminalreporter):
    if FUZZ_CASES:
        total = sum(FUZZ_CASES.values())
        terminalreporter.write_line(f"fuzz: {total} cases in {len(FUZZ_CASES)} fuzz tests")
        for name, n in sorted(FUZZ_CASES.items()):
            terminalreporter.write_line(f"  {n:6d}  {name}")


@pytest.fixture(scope="session")
def display():
    """A display for GLFW: $DISPLAY if set, else a private Xvfb we start (and stop)."""
    if os.environ.get("DISPLAY"):
        yield os.environ["DISPLAY"]
        return
    if not shutil.which("Xvfb"):
        pytest.skip("no DISPLAY and no Xvfb (Debian package xvfb)")
    r, w = os.pipe()
    proc = subprocess.Popen(
        # -noreset: by default the server resets when its last client leaves, and a window
        # opened during the reset fails ("Failed to open display"), as one did in CI.
        ["Xvfb", "-displayfd", str(w), "-screen", "0", "640x480x24", "-nolisten", "tcp", "-noreset"],
        pass_fds=(w,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(w)
    with os.fdopen(r) as f:
        number = f.readline().strip()
    if not number:
        proc.kill()
        proc.wait()
        pytest.skip("Xvfb did not start")
    os.environ["DISPLAY"] = f":{number}"
    try:
        yield os.environ["DISPLAY"]
    finally:
        del os.environ["DISPLAY"]
        proc.terminate()
        proc.wait()
