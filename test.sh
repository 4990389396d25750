#!/usr/bin/env bash
# The test suite. Sets everything up on first use (Debian packages, .venv with the
# test and build extras, the C++ build), then runs pytest (strict: warnings are errors).
# Extra arguments go to pytest, e.g. ./test.sh -k spline
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
"$ROOT/scripts/bootstrap.sh" test
cd "$ROOT"
exec .venv/bin/python -m pytest "$@"
