#!/usr/bin/env bash
# Set up the project's virtual environment in .venv (idempotent; fast when nothing changed).
#   bash scripts/setup.sh            the package and its runtime dependencies
#   bash scripts/setup.sh --test     also the test extra and Chromium for the browser tests
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
VENV=.venv
WANT_TEST=0
[[ "${1:-}" == "--test" ]] && WANT_TEST=1

if [[ ! -x "$VENV/bin/python" ]]; then
    echo "[setup] creating $VENV with $("$PYTHON" --version)"
    "$PYTHON" -m venv "$VENV"
fi
PIP=("$VENV/bin/python" -m pip --disable-pip-version-check -q)

HASH="$(cat pyproject.toml scripts/setup.sh | sha256sum | cut -c1-16)"
STAMP="$VENV/.neme-setup"
up_to_date() {  # the stamp records the hash of what was installed, and whether the test extra was
    [[ -f "$STAMP" ]] || return 1
    local have; have="$(cat "$STAMP")"
    [[ "$have" == "$HASH test=1" ]] || [[ "$have" == "$HASH test=$WANT_TEST" ]]
}
if up_to_date; then
    echo "[setup] environment up to date"
else
    # torch first, pinned: the CPU build (a bare 'torch' requirement could pull a CUDA build).
    if ! "$VENV/bin/python" -c "import torch" >/dev/null 2>&1; then
        echo "[setup] installing torch 2.13.0 (CPU)"
        "${PIP[@]}" install "torch==2.13.0" 2> >(grep -v "WARNING: Location" >&2)
    fi
    EXTRA=""
    [[ $WANT_TEST == 1 ]] && EXTRA="[test]"
    echo "[setup] installing the project and its dependencies$EXTRA"
    "${PIP[@]}" install -e ".$EXTRA" 2> >(grep -v "WARNING: Location" >&2)
    "$VENV/bin/python" -c "import neme, robot_model, torch, pinocchio, mcap" \
        || { echo "[setup] the installation is incomplete" >&2; exit 1; }
    echo "$HASH test=$WANT_TEST" > "$STAMP"
fi

if [[ $WANT_TEST == 1 ]] && [[ ! -x /usr/bin/chromium ]]; then
    echo "[setup] installing Debian's chromium for the browser tests"
    if [[ $(id -u) == 0 ]]; then
        (apt-get update -qq && apt-get install -y -qq chromium >/dev/null) \
            || echo "[setup] warning: chromium could not be installed; browser tests will skip" >&2
    else
        echo "[setup] warning: not root, cannot apt-get install chromium; browser tests will skip" >&2
    fi
fi
