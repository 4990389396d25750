"""Type stubs of the C++ modules, made by pybind11-stubgen from the built modules and committed
beside the package (python/thinkhead_native/_core.pyi, _render.pyi; py.typed marks the package).

    .venv/bin/python scripts/stubs.py           # regenerate them (after changing a binding)
    .venv/bin/python scripts/stubs.py --check   # exit 1, naming them, when they are out of date

tests/test_stubs.py runs the check. The stubs follow the pybind11 and pybind11-stubgen versions
(pyproject.toml pins the latter in the test extra); numpy.bool is left as written (numpy 2's
name; the numpy < 2 that mediapipe needs does not have it).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "thinkhead_native"
MODULES = ("_core", "_render")


def generate(out: Path) -> dict[str, str]:
    """{module: stub text} of the built modules, generated into `out`."""
    cmd = [
        sys.executable,
        "-m",
        "pybind11_stubgen",
        *(f"thinkhead_native.{m}" for m in MODULES),
        "-o",
        str(out),
        "--exit-code",
        "--ignore-unresolved-names",
        r"numpy\.bool",
    ]
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    res = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if res.returncode:
        raise SystemExit(f"pybind11-stubgen failed ({res.returncode}):\n{res.stdout}{res.stderr}")
    return {m: (out / "thinkhead_native" / f"{m}.pyi").read_text() for m in MODULES}


def stale() -> list[str]:
    """The modules whose committed stub differs from what the built module gives."""
    with tempfile.TemporaryDirectory() as tmp:
        made = generate(Path(tmp))
    return [
        m
        for m, text in made.items()
        if not (PACKAGE / f"{m}.pyi").exists() or (PACKAGE / f"{m}.pyi").read_text() != text
    ]


def main(argv: list[str]) -> int:
    if argv == ["--check"]:
        bad = stale()
        if bad:
            print(f"out of date: {', '.join(f'{m}.pyi' for m in bad)} (run scripts/stubs.py)", file=sys.stderr)
        return 1 if bad else 0
    if argv:
        print(__doc__, file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        for m, text in generate(Path(tmp)).items():
            (PACKAGE / f"{m}.pyi").write_text(text)
            print(f"wrote {PACKAGE / f'{m}.pyi'}")
    (PACKAGE / "py.typed").touch()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
