#!/usr/bin/env bash
# Set up (package, test extra, Chromium) and run the whole test suite, doctests included.
# Extra arguments go to pytest, e.g.  bash scripts/test.sh -k mcap -x   or   -m "not slow".
# NEME_UNLOCKED=1 runs it on the newest versions pyproject.toml's ranges allow (.venv-unlocked).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --test
if [[ "${NEME_UNLOCKED:-0}" == 1 ]]; then VENV=.venv-unlocked; else VENV=.venv; fi
set +e
"$VENV/bin/python" -m pytest -q "$@"
rc=$?
set -e
if [[ $rc == 5 ]]; then
    echo "pytest collected no test: treated as a failure" >&2
fi
exit $rc
