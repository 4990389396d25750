#!/usr/bin/env bash
# The main job: text to a video of the talking face, on the shipped default database.
# Sets everything up on first use (Debian packages, .venv, the C++ build), then runs
#   python -m thinkhead_native.run "$@"
# Example: ./run.sh "Bin blue at f two now." -o hello.mp4
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
"$ROOT/scripts/bootstrap.sh" run
exec "$ROOT/.venv/bin/python" -m thinkhead_native.run "$@"
