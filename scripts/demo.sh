#!/usr/bin/env bash
# The main job on data camgeom ships: map a plane from one view into another and write the mosaic.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
.venv/bin/camgeom demo --out "${1:-out/demo}"
