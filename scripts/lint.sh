#!/usr/bin/env bash
# The format and lint gates CI runs (after scripts/test.sh, whose setup installs ruff):
# rustfmt, clippy with warnings as errors, ruff's checks and formatter.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
.venv/bin/ruff check python tests benchmarks scripts
.venv/bin/ruff format --check python tests benchmarks scripts
