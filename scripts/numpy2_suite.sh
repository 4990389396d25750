#!/usr/bin/env bash
# The test suite under numpy 2, in a side environment (build/venv-np2, its own C++ build in
# build/np2) with everything but the build extra: mediapipe pins numpy<2, so the database builds
# from video (and OpenCV) are left out and their tests skip. Extra arguments go to pytest.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
V=build/venv-np2/bin
if [ ! -x "$V/python" ]; then
  python3 -m venv build/venv-np2
  "$V/pip" install -q --upgrade pip
fi
"$V/pip" install -q "numpy>=2" "scipy>=1.13" "pybind11>=2.12" "scikit-build-core>=0.10" cmake ninja
"$V/pip" install -q --no-build-isolation -C build-dir=build/np2 -e ".[window,align,eval,test]"
if [ -z "${THINKHEAD_ANNY_WHEEL:-}" ]; then
  for w in .venv/anny/anny-*.whl; do [ -f "$w" ] && export THINKHEAD_ANNY_WHEEL="$ROOT/$w"; done
fi
"$V/python" -c "import numpy; print('numpy', numpy.__version__)"
exec "$V/python" -m pytest "$@"
