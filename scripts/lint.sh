#!/usr/bin/env bash
# Static checks, as CI runs them (and pre-commit, hook by hook):
#   ruff (lint and format), clang-format, the import layers (import-linter), mypy.
# Run after scripts/bootstrap.sh test (the tools come with the test extra).
#   scripts/lint.sh          check
#   scripts/lint.sh --fix    apply ruff's fixes and both formatters, then check
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$ROOT"
BIN=$ROOT/.venv/bin
say() { printf '[lint] %s\n' "$*" >&2; }
mapfile -t CXX < <(git ls-files 'cpp/*.cpp' 'cpp/*.h')
if [ "${1:-}" = --fix ]; then
  "$BIN/ruff" check --fix .
  "$BIN/ruff" format .
  "$BIN/clang-format" -i "${CXX[@]}"
fi
say "ruff check";     "$BIN/ruff" check .
say "ruff format";    "$BIN/ruff" format --check .
say "clang-format";   "$BIN/clang-format" --dry-run --Werror "${CXX[@]}"
say "import layers";  "$BIN/lint-imports"
say "mypy";           "$BIN/mypy"
say "all clean"
