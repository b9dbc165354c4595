#!/usr/bin/env bash
# The quality gates: ruff's lint rules and its formatting check (configured in pyproject.toml).
#   bash scripts/lint.sh           check
#   bash scripts/lint.sh --fix     apply ruff's safe fixes and format the code
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --test
RUFF=.venv/bin/ruff
if [[ "${1:-}" == "--fix" ]]; then
    "$RUFF" check --fix .
    "$RUFF" format .
else
    "$RUFF" check .
    "$RUFF" format --check .
fi
