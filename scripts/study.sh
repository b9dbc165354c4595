#!/usr/bin/env bash
# Regenerate results/study/: which offline criterion predicts the bench's success rate.
# Builds the demo data (or uses NEME_DATA), benches its two policies, writes their
# autoregressive rollouts, trains two more NeME seeds and builds the policy zoo (trained,
# rolled out, scored, benched), then runs the study on the zoo (results/study/zoo) and on the
# demo's two policies alone (results/study/demo). Every step
# resumes; about 35 minutes on 2 cores the first time (the figures, HTML with plotly inside,
# are written beside the tables; only the tables are committed).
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
ZOO=(xbg_s0 xbg_s1 xbg_s2 xbg_rgb_s0 xbg_rgb_s1 xbg_rgb_s2 tf_s0 tf_s1 xbg_d25_s0 xbg_d25_s1)
.venv/bin/neme policy rollout --data "$DATA" --policy "${ZOO[@]}" --autoregressive --quiet
.venv/bin/neme study --data "$DATA" --out "$OUT/zoo" --policy "${ZOO[@]}" --quiet
.venv/bin/neme study --data "$DATA" --out "$OUT/demo" --policy xbg xbg_rgb --quiet
