#!/usr/bin/env bash
# Regenerate results/study/: which offline criterion predicts the bench's success rate.
# Builds the demo data (or uses NEME_DATA), benches its two policies, trains two more NeME
# seeds, writes the demo policies' autoregressive rollouts, builds the policy zoo (trained,
# rolled out, scored, benched), then runs the study. Every step resumes; about 45 minutes on
# 2 cores the first time.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
DATA="${NEME_DATA:-data/demo}"
OUT="${NEME_STUDY_OUT:-results/study}"
.venv/bin/neme demo --data "$DATA" --no-bench --quiet
for p in xbg xbg_rgb; do
  .venv/bin/neme bench --data "$DATA" --policy "$p" --workers 2 --no-episodes --quiet
done
.venv/bin/neme policy rollout --data "$DATA" --policy xbg xbg_rgb --autoregressive --quiet
.venv/bin/neme zoo --data "$DATA" --workers 2 --neme-seeds 2 --quiet
.venv/bin/neme study --data "$DATA" --out "$OUT" --quiet
