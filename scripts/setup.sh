#!/usr/bin/env bash
# Create .venv, install the build and run-time (or test) dependencies, build camgeom in release
# mode into it. Usage: scripts/setup.sh [test]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip "maturin>=1.5,<2"
extras=()
[ "${1:-}" = test ] && extras=(--extras test)
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" .venv/bin/maturin develop --release -q "${extras[@]}"
