#!/usr/bin/env bash
# Set up, build what the demo data lacks (dataset, NeME, baseline policies, scores), report.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
DATA="${NEME_DATA:-data/demo}"
.venv/bin/neme demo --data "$DATA"
.venv/bin/neme report --data "$DATA" --out "$DATA/report" --quiet
