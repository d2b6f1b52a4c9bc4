#!/usr/bin/env bash
# Create .venv, install the build and run-time (or test) dependencies, build camgeom in release
# mode into it. Usage: scripts/setup.sh [test]
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip "maturin>=1.5,<2"
extras=()
if [ "${1:-}" = test ]; then
  extras=(--extras test)
  # Open3D (a test-only peer of the renderer) loads libusb, a Debian package.
  if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1\.0\.so'; then
    if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
      apt-get update -qq && apt-get install -y -qq libusb-1.0-0 >/dev/null
    else
      echo "setup.sh: Debian's libusb-1.0-0 is missing (Open3D needs it): apt-get install libusb-1.0-0" >&2
    fi
  fi
fi
VIRTUAL_ENV="$PWD/.venv" PATH="$PWD/.venv/bin:$PATH" .venv/bin/maturin develop --release -q "${extras[@]}"
