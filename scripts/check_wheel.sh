#!/usr/bin/env bash
# A non-editable wheel, built and installed into a fresh virtual environment, then imported
# and used from outside the checkout: catches files that the editable install finds in the
# source tree but the wheel leaves out (data, stubs, the extension modules).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
PY=$ROOT/.venv/bin/python
OUT=$ROOT/build/wheel-check
say() { printf '[wheel] %s\n' "$*" >&2; }
rm -rf "$OUT"
mkdir -p "$OUT/dist"
say "building the wheel"
nice -n 10 "$PY" -m pip wheel -q --no-deps --no-build-isolation -w "$OUT/dist" . \
  --config-settings=build-dir="$OUT/cmake"
WHEEL=$(ls "$OUT"/dist/thinkhead_native-*.whl)
say "installing $(basename "$WHEEL") into a fresh venv"
"$PY" -m venv "$OUT/venv"
# numpy from the project's own environment's pip cache / index, nothing else.
"$OUT/venv/bin/python" -m pip install -q "$WHEEL" 2>&1 | grep -v '^WARNING: Location' || true
cd "$OUT"
"$OUT/venv/bin/python" - <<'PYEOF'
import importlib.resources as r
import pathlib

import thinkhead_native as th
from thinkhead_native import _core, _render  # noqa: F401

pkg = pathlib.Path(th.__file__).parent
assert "site-packages" in str(pkg), f"imported from the checkout, not the wheel: {pkg}"
for name in ("_core.pyi", "_render.pyi", "py.typed", "data/grid-s1.thdb", "data/face_description.json",
             "data/head.thha", "data/free_text.txt", "data/arctic_prompts.txt", "data/recording_script.txt",
             "data/grid-s1.swm", "serve/static/index.html",
             "serve/static/viewer.js"):
    assert (pkg / name).is_file(), f"the wheel lacks {name}"
db = th.MotionDatabase.load()
m = th.Generator(db).generate([("SIL", 0.0, 0.2), ("B", 0.2, 0.3), ("AA", 0.3, 0.5), ("SIL", 0.5, 0.7)])
assert m.pcs300.shape[0] > 100
print(f"wheel ok: thinkhead_native {th.__version__} from {pkg}")
PYEOF
