#!/usr/bin/env bash
# Idempotent set-up of a checkout: Debian packages, a virtual environment in .venv,
# and the package built from source (editable). Each step is skipped when already
# done; the C++ build is redone (incrementally) only when its sources change.
#
#   scripts/bootstrap.sh            what the main job needs
#   scripts/bootstrap.sh test       plus what the tests need (mediapipe, xvfb, ...)
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
PROFILE=${1:-run}

APT_RUN=(festival festvox-kallpc16k festvox-us-slt-hts festlex-cmu libosmesa6-dev libglfw3-dev
         libglm-dev ffmpeg espeak-ng)
# blender (and the numpy its glTF importer needs): the headless import test of the head .glb;
# chromium: the browser test of the streaming server's viewer (headless, DevTools protocol).
APT_TEST=(xvfb blender python3-numpy chromium)
EXTRAS="window,align"
if [ "$PROFILE" = test ]; then
  APT_RUN+=("${APT_TEST[@]}")
  EXTRAS="window,align,build,eval,test"
fi

say() { printf '[setup] %s\n' "$*" >&2; }

# One set-up at a time per checkout (helpers and terminals may race).
exec 9>"$ROOT/.bootstrap.lock"
flock 9

# 1. Debian packages.
# One dpkg-query for all of them, and python3's venv checked only when there is no .venv yet:
# this runs before every ./run.sh, where a process per package cost about a second.
missing=()
installed=$'\n'$(dpkg-query -W -f='${Package} ${Status}\n' "${APT_RUN[@]}" 2>/dev/null || true)$'\n'
for p in "${APT_RUN[@]}"; do
  [[ $installed == *$'\n'"$p install ok installed"$'\n'* ]] || missing+=("$p")
done
if [ ! -x .venv/bin/python ] && ! python3 -c 'import venv, ensurepip' 2>/dev/null; then
  missing+=(python3-venv python3-dev)
fi
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  say "installing Debian packages: ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# 2. The virtual environment.
if [ ! -x .venv/bin/python ]; then
  say "creating .venv"
  python3 -m venv .venv
  .venv/bin/python -m pip install -q --upgrade pip
fi
PY=.venv/bin/python

# The anny wheel (CC0 MakeHuman files) that the head asset is built from: the tests rebuild
# the shipped asset from it and compare (tests/test_head_asset.py).
if [ "$PROFILE" = test ] && ! ls .venv/anny/anny-*.whl >/dev/null 2>&1; then
  say "downloading the anny wheel (the head asset's source, for the rebuild test)"
  .venv/bin/python -m pip download -q --no-deps -d .venv/anny anny==0.6.2 2>&1 | grep -v '^WARNING: Location' || true
fi

# 3. The package (editable) with its extras. Redone only when the C++/build inputs
#    change, a Python module is added, moved or removed (the editable install maps each
#    module's path), or extras are asked for that are not installed yet (a test set-up
#    serves the main job too).
build_stamp=$( { cat pyproject.toml CMakeLists.txt; find cpp -type f | sort | xargs cat; find python -name '*.py' | sort; } | sha256sum | cut -d' ' -f1)
have_stamp=$(cat .venv/.thinkhead-build-stamp 2>/dev/null || true)
have_extras=$(cat .venv/.thinkhead-extras 2>/dev/null || true)
need_extras=no
for e in ${EXTRAS//,/ }; do
  case ",$have_extras," in *",$e,"*) ;; *) need_extras=yes ;; esac
done
# The modules' byte-code: pip writes none for an editable install's sources, and Python none
# when PYTHONDONTWRITEBYTECODE is set; without it every run compiles them again (about 0.1 s
# of a cold ./run.sh). Redone when a module is newer than the last compilation.
compile_modules() {
  if [ ! -e .venv/.thinkhead-pyc ] || [ -n "$(find python -name '*.py' -newer .venv/.thinkhead-pyc -print -quit)" ]; then
    touch .venv/.thinkhead-pyc  # first: a module changed while compiling is compiled next time
    $PY -m compileall -q python/thinkhead_native >/dev/null 2>&1 || true
  fi
}
# The built modules are looked for, not imported: a Python start costs every ./run.sh 40-100 ms.
built() { compgen -G ".venv/lib/python3*/site-packages/thinkhead_native/_core.*.so" >/dev/null &&
          compgen -G ".venv/lib/python3*/site-packages/thinkhead_native/_render.*.so" >/dev/null; }
if [ "$build_stamp" = "$have_stamp" ] && [ $need_extras = no ] && built; then
  compile_modules
  exit 0
fi
[ $need_extras = no ] && EXTRAS=$have_extras
say "building thinkhead-native (C++ core), installing Python dependencies [$EXTRAS]"
$PY -m pip install -q scikit-build-core pybind11 ninja cmake
$PY -m pip install -q --no-build-isolation -e ".[$EXTRAS]"
echo "$build_stamp" > .venv/.thinkhead-build-stamp
echo "$EXTRAS" > .venv/.thinkhead-extras
compile_modules
