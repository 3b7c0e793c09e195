#!/usr/bin/env bash
# Set up a virtual environment (first time only) and run `ergoprobe run` on the default scene.
# Extra arguments are passed to `ergoprobe run`, e.g. `scripts/run.sh circle --duration 20`.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
if [ ! -x .venv/bin/ergoprobe ]; then
  "$PY" -m venv .venv
  .venv/bin/python -m pip install --quiet --upgrade pip
  .venv/bin/python -m pip install --quiet -e .
fi
exec .venv/bin/ergoprobe run "$@"
