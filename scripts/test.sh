#!/usr/bin/env bash
# Set up (package, test extra, Chromium) and run the whole test suite.
# Extra arguments go to pytest, e.g.  bash scripts/test.sh -k mcap -x
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh --test
set +e
.venv/bin/python -m pytest -q "$@"
rc=$?
set -e
if [[ $rc == 5 ]]; then
    echo "pytest collected no test: treated as a failure" >&2
fi
exit $rc
