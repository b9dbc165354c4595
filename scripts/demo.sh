#!/usr/bin/env bash
# Set up, build the demo data if absent, and show it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
DATA="${NEME_DATA:-data/demo}"
if [[ ! -f "$DATA/dataset.json" ]]; then
    .venv/bin/neme synth --out "$DATA"
else
    .venv/bin/neme info "$DATA"
fi
