"""The package's shape (docs/architecture.md): imports run one way down the layers, only the
heavy optional backends are imported lazily, no private helper is used across modules."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "python" / "thinkhead_native"
ROOT = "thinkhead_native"

#: What may be imported inside a function, and why (the table in docs/architecture.md): each is
#: an optional extra, or a toolkit that must not load when the package is imported.
LAZY_ALLOWED = {
    "pocketsphinx": "forced alignment and live recognition (extra align)",
    "cv2": "video decoding for face tracking (extra build)",
    "mediapipe": "face tracking (extra build)",
    "matplotlib": "evaluation plots (extra eval)",
    "matplotlib.pyplot": "evaluation plots (extra eval)",
    "distributed": "the cluster engine, Dask (extra cluster)",
    "PIL": "image decoding, only to build the head asset from the anny wheel (extra build)",
    "wordfreq": "English word frequencies for the recording script's coverage (extra script)",
    "scipy.optimize": "the retargeting's frame-by-frame oracle only (import time on the cold path)",
    "scipy.sparse": "the retargeting's direct system, made once for its cached map",
    "scipy.sparse.linalg": "the retargeting's direct system, made once for its cached map",
    "scipy.spatial": "the retargeting's direct system, made once for its cached map",
    "thinkhead_native.face.export": "the exports' modules, by TalkingHead's exports only (not a video's cold path)",
    "fractions": "a fractional frame rate's fraction only (it imports decimal; the video's cold path)",
    "av": "the video encoder in the process, imported on its set-up thread (50-60 ms of CPU)",
}
#: The commands import the package's modules and numpy inside `main` (and its helpers), so that
#: Ctrl-C while they load is caught by `cli.main_guard` (docs/architecture.md, Conventions).
COMMAND_MODULES = {
    f"{ROOT}.{m}"
    for m in (
        "run",
        "build_db",
        "db_info",
        "render",
        "export",
        "evaluate.__main__",
        "live.__main__",
        "prompts",
        "record",
        "serve.__main__",
        "batch.__main__",
        "train_model",
    )
}
#: Never loaded by importing the package (or any module but the GLFW backend's).
HEAVY = ("glfw", "OpenGL", "mediapipe", "cv2", "pocketsphinx", "matplotlib", "av")
EXTENSIONS = {"_core", "_render"}


def _modules():
    """(dotted name, is a package __init__, parsed tree) of every module of the package."""
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        yield ".".join(parts), is_pkg, ast.parse(path.read_text(), filename=str(path))


def _imported_module(node: ast.ImportFrom, module: str, is_pkg: bool) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _in_function(tree):
    """Import nodes inside a function body."""
    for fn in ast.walk(tree):
        if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for node in ast.walk(fn):
                if isinstance(node, (ast.Import, ast.ImportFrom)):
                    yield node


def test_lint_imports_keeps_the_layer_contract():
    exe = Path(sys.executable).with_name("lint-imports")
    if not exe.exists():
        pytest.fail(f"{exe} not found: install the test extra (import-linter)")
    r = subprocess.run([str(exe), "--no-cache"], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    assert "1 kept, 0 broken" in r.stdout


def test_nothing_but_the_extensions_is_imported_from_the_package_root():
    # The layer contract cannot see the package root's imports (see pyproject.toml), so this does.
    bad = []
    for module, is_pkg, tree in _modules():
        if module == ROOT:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and _imported_module(node, module, is_pkg) == ROOT:
                bad += [
                    f"{module}:{node.lineno} {a.name}"
                    for a in node.names
                    if a.name not in EXTENSIONS
                    and not (PACKAGE / f"{a.name}.py").exists()
                    and not (PACKAGE / a.name).is_dir()
                ]
            elif isinstance(node, ast.Import):
                bad += [f"{module}:{node.lineno} {a.name}" for a in node.names if a.name == ROOT]
    assert not bad, f"imports from the package root (it re-exports everything): {bad}"


def test_only_the_heavy_optional_backends_are_imported_lazily():
    found = {}
    for module, is_pkg, tree in _modules():
        if module in COMMAND_MODULES:
            continue
        for node in _in_function(tree):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [_imported_module(node, module, is_pkg)]
            )
            for name in names:
                found.setdefault(name, []).append(f"{module}:{node.lineno}")
    unexpected = {k: v for k, v in found.items() if k not in LAZY_ALLOWED}
    assert not unexpected, f"imports inside functions (move them to the top of the module): {unexpected}"
    assert set(found) == set(LAZY_ALLOWED), "LAZY_ALLOWED lists an import that is no longer lazy"


def test_no_private_name_is_used_across_modules():
    bad = []
    for module, is_pkg, tree in _modules():
        aliases = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and _imported_module(node, module, is_pkg).startswith(ROOT):
                for a in node.names:
                    aliases.add(a.asname or a.name)
                    if a.name.startswith("_") and not a.name.startswith("__") and a.name not in EXTENSIONS:
                        bad.append(f"{module}:{node.lineno} imports {a.name}")
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                bad.append(f"{module}:{node.lineno} uses {node.value.id}.{node.attr}")
    assert not bad, bad


def test_importing_every_module_loads_no_heavy_backend():
    modules = [m for m, _, _ in _modules() if not m.endswith(".__main__") and m != f"{ROOT}.face.render.glfw"]
    code = (
        f"import importlib, sys\nfor m in {modules!r}:\n    importlib.import_module(m)\n"
        f"print([m for m in {HEAVY!r} if m in sys.modules])"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]", r.stdout
