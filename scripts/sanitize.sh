#!/usr/bin/env bash
# The C++ kernels (_core) and the renderer (_render) built with AddressSanitizer and
# UndefinedBehaviorSanitizer, and the tests that call them run against that build.
#
#   scripts/sanitize.sh                 build (incrementally) and run the C++-touching tests
#   scripts/sanitize.sh -k spline       extra arguments go to pytest
#   THINKHEAD_FUZZ_EXAMPLES=2000 scripts/sanitize.sh tests/test_fuzz.py
#
# Nothing is installed: the sanitized modules are built in build/sanitize (CMake option
# THINKHEAD_SANITIZE=ON, RelWithDebInfo) and staged in build/sanitize/stage/thinkhead_native
# beside links to the package's Python files; pytest runs with .venv's Python and packages,
# the staging directory first on PYTHONPATH (stage/sitecustomize.py takes the editable
# install's import redirection out of the way). libasan is preloaded (Python is not built
# with it); leak detection is off (the interpreter keeps memory to the end by design); any
# ASan or UBSan report stops the run with a non-zero exit.
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
PY=$ROOT/.venv/bin/python
[ -x "$PY" ] || { echo "sanitize: run scripts/bootstrap.sh test first (no .venv)" >&2; exit 2; }
BUILD=$ROOT/build/sanitize
STAGE=$BUILD/stage
say() { printf '[sanitize] %s\n' "$*" >&2; }
t0=$(date +%s)

# 1. Build (serialised with the normal bootstrap: both use the two shared cores).
exec 9>"$ROOT/.bootstrap.lock"
flock 9
CMAKE=$ROOT/.venv/bin/cmake
NINJA=$ROOT/.venv/bin/ninja
[ -x "$CMAKE" ] || CMAKE=cmake
if [ ! -f "$BUILD/build.ninja" ]; then
  say "configuring $BUILD"
  "$CMAKE" -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_MAKE_PROGRAM="$NINJA" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DTHINKHEAD_SANITIZE=ON -DPython_EXECUTABLE="$PY" -Dpybind11_DIR="$("$PY" -m pybind11 --cmakedir)" >/dev/null
fi
say "building _core and _render with -fsanitize=address,undefined"
nice -n 10 "$CMAKE" --build "$BUILD" -j 2 --target _core _render >/dev/null
flock -u 9
t1=$(date +%s)

# 2. Stage: the package's Python files (links) and the sanitized modules.
mkdir -p "$STAGE/thinkhead_native"
for f in "$ROOT"/python/thinkhead_native/*; do
  case "$f" in *.so) continue ;; esac
  ln -sfn "$f" "$STAGE/thinkhead_native/$(basename "$f")"
done
find "$BUILD" -path "$STAGE" -prune -o \( -name '_core*.so' -o -name '_render*.so' \) -print |
  while read -r so; do cp -f "$so" "$STAGE/thinkhead_native/"; done
cat > "$STAGE/sitecustomize.py" <<'EOF'
# Written by scripts/sanitize.sh: import thinkhead_native from this directory, not through the
# editable install's redirecting finder.
import sys

sys.meta_path[:] = [f for f in sys.meta_path if "ScikitBuild" not in type(f).__name__]
for _m in [m for m in sys.modules if m == "thinkhead_native" or m.startswith("thinkhead_native.")]:
    del sys.modules[_m]
EOF

LIBASAN=$(g++ -print-file-name=libasan.so)
[ -f "$LIBASAN" ] || { echo "sanitize: libasan not found (g++ -print-file-name=libasan.so)" >&2; exit 2; }
# libstdc++ too: ASan's __cxa_throw interceptor needs it loaded at start-up (Python does not
# link it), else the first C++ exception stops with "CHECK failed: real___cxa_throw".
LIBSTDCXX=$(g++ -print-file-name=libstdc++.so)
export LD_PRELOAD="$LIBASAN $LIBSTDCXX"
# Reports go to files too (pytest's output capture would swallow them when the process stops).
LOGS=$BUILD/logs
rm -rf "$LOGS"
mkdir -p "$LOGS"
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=0:halt_on_error=1:allocator_may_return_null=1:log_path=$LOGS/asan
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1:log_path=$LOGS/ubsan
export PYTHONPATH=$STAGE${PYTHONPATH:+:$PYTHONPATH}

# 3. Check that the tests will really load the sanitized modules.
"$PY" - "$STAGE" <<'EOF'
import sys
from pathlib import Path

stage = Path(sys.argv[1]).resolve()
import thinkhead_native._core as core
import thinkhead_native._render as render

for m in (core, render):
    p = Path(m.__file__).resolve()
    assert p.parent == stage / "thinkhead_native", f"{m.__name__} comes from {p}, not the sanitized build"
    data = p.read_bytes()
    assert b"__asan_init" in data and b"__ubsan_handle" in data, f"{p} is not built with ASan+UBSan"
print(f"[sanitize] using {Path(core.__file__).name} and {Path(render.__file__).name} from {stage}", file=sys.stderr)
EOF

# 4. The tests that call the C++ code.
TESTS=(tests/test_spline.py tests/test_index.py tests/test_warp_blend.py tests/test_generator.py
       tests/test_options.py tests/test_stream.py tests/test_database.py tests/test_render.py tests/test_head_render.py tests/test_soft_raster.py tests/test_head_seen.py tests/test_fuzz.py
       tests/test_sliding_window_native.py tests/test_head_retarget.py tests/test_covmatch.py)
[ $# -gt 0 ] && case "$1" in tests/*) TESTS=() ;; esac
say "running pytest under ASan+UBSan: ${TESTS[*]} $*"
set +e
# --capture=sys: what the sanitizers write to file descriptor 2 is shown, not captured.
nice -n 10 "$PY" -m pytest -q -p no:cacheprovider --capture=sys "${TESTS[@]}" "$@"
rc=$?
set -e
t2=$(date +%s)
reports=$(find "$LOGS" -type f | sort)
if [ -n "$reports" ]; then
  for f in $reports; do say "report $f:"; cat "$f" >&2; done
  [ $rc -ne 0 ] || rc=1
else
  say "no ASan/UBSan reports"
fi
say "build $((t1 - t0)) s, tests $((t2 - t1)) s, exit $rc"
exit $rc
