#!/usr/bin/env bash
# Every test: the Rust core (unit, property and integration tests), then pytest on the Python
# package, the CLI and the cross-checks against OpenCV and scipy.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh test
cargo test --workspace --exclude camgeom-py
.venv/bin/python -m pytest "$@"
