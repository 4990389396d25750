#!/usr/bin/env bash
# The test suite. Sets everything up on first use (Debian packages, .venv with the
# test and build extras, the C++ build), then runs pytest (strict: warnings are errors).
# Extra arguments go to pytest, e.g. ./test.sh -k spline
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
"$ROOT/scripts/bootstrap.sh" test
cd "$ROOT"
# The head asset's source wheel, fetched by the set-up (see scripts/bootstrap.sh).
if [ -z "${THINKHEAD_ANNY_WHEEL:-}" ]; then
  for w in .venv/anny/anny-*.whl; do [ -f "$w" ] && export THINKHEAD_ANNY_WHEEL="$ROOT/$w"; done
fi
exec .venv/bin/python -m pytest "$@"
