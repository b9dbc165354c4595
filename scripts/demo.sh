#!/usr/bin/env bash
# Set up, build what the demo data lacks (dataset, NeME, baseline policies, scores, report),
# and open the app on it at http://127.0.0.1:7860/ (NEME_PORT to change; Ctrl+C stops). The
# bench of the demo policies (about 10 minutes) runs in the background once the page is up:
# the page shows its progress and its success rates as checkpoints land, and the report in
# $DATA/report is rewritten when it is done. A restarted demo resumes the bench.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
DATA="${NEME_DATA:-data/demo}"
.venv/bin/neme demo --data "$DATA" --no-bench
exec .venv/bin/neme app --data "$DATA" --port "${NEME_PORT:-7860}" --bench
