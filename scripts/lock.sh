#!/usr/bin/env bash
# Refresh the lock files from the ranges in pyproject.toml (Python 3.11, Linux x86-64):
#   requirements/lock-test.txt      the package, its test extra, setuptools (every pin hashed)
#   requirements/lock-runtime.txt   the package alone, at the same versions (a subset)
# The resolver is pip-tools' pip-compile, in a throw-away environment; run this on the platform
# the locks are for, then run the suite (bash scripts/test.sh) before committing them.
#   bash scripts/lock.sh             keep today's pins where the ranges still allow them (a new
#                                    dependency or a changed range is resolved, nothing else moves)
#   bash scripts/lock.sh --upgrade   the newest versions the ranges allow, for every package
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
TOOLS="$(mktemp -d)"
trap 'rm -rf "$TOOLS"' EXIT
"$PYTHON" -m venv "$TOOLS"
"$TOOLS/bin/python" -m pip install -q --disable-pip-version-check "pip-tools==7.6.2" \
    2> >(grep -v "WARNING: Location" >&2)

UPGRADE=()
[[ "${1:-}" == "--upgrade" ]] && UPGRADE=(--upgrade)
COMPILE=("$TOOLS/bin/pip-compile" "${UPGRADE[@]}" -q --generate-hashes --allow-unsafe --strip-extras
         --no-emit-index-url --no-emit-find-links --newline LF)
echo "[lock] resolving the test environment"
"${COMPILE[@]}" --extra test -o requirements/lock-test.txt pyproject.toml \
    2> >(grep -v "WARNING: Location" >&2)
echo "[lock] resolving the runtime environment (constrained to the test lock)"
"${COMPILE[@]}" -c requirements/lock-test.txt -o requirements/lock-runtime.txt pyproject.toml \
    2> >(grep -v "WARNING: Location" >&2)
# pip-compile writes its own command line into the header; keep it free of this machine's paths.
sed -i 's|--output-file=[^ ]*/requirements/|--output-file=requirements/|' requirements/lock-*.txt
grep -c '^[a-z0-9]' requirements/lock-test.txt | xargs echo "[lock] test lock pins, packages:"
grep -c '^[a-z0-9]' requirements/lock-runtime.txt | xargs echo "[lock] runtime lock pins, packages:"
