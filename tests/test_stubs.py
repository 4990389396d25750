"""The committed type stubs (python/thinkhead_native/_core.pyi, _render.pyi) are those of the
built modules: regenerated with pybind11-stubgen and compared (scripts/stubs.py)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _stubs_script():
    spec = importlib.util.spec_from_file_location("stubs_script", ROOT / "scripts" / "stubs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_committed_stubs_match_the_built_modules():
    pytest.importorskip("pybind11_stubgen")
    stubs = _stubs_script()
    assert (stubs.PACKAGE / "py.typed").exists()
    assert stubs.stale() == [], "the stubs are out of date: run .venv/bin/python scripts/stubs.py"


def test_the_stubs_describe_the_options_type():
    text = (ROOT / "python" / "thinkhead_native" / "_core.pyi").read_text()
    assert "class GeneratorOptions:" in text and "def validate(self" in text
    assert "options: GeneratorOptions" in text  # generate() and the stream take the object
