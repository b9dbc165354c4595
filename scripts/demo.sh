#!/usr/bin/env bash
# Set up, build what the demo data lacks (dataset, NeME, baseline policies, scores), write its
# report, and open the app on it at http://127.0.0.1:7860/ (NEME_PORT to change; Ctrl+C stops).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
DATA="${NEME_DATA:-data/demo}"
.venv/bin/neme demo --data "$DATA"
.venv/bin/neme report --data "$DATA" --out "$DATA/report" --quiet
exec .venv/bin/neme app --data "$DATA" --port "${NEME_PORT:-7860}"
