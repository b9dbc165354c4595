#!/usr/bin/env bash
# Set up the project's virtual environment (idempotent; fast when nothing changed).
#   bash scripts/setup.sh            .venv: the package and its runtime dependencies
#   bash scripts/setup.sh --test     .venv: also the test extra and Chromium for the browser tests
#   NEME_UNLOCKED=1 bash scripts/setup.sh --test
#                                    .venv-unlocked: the newest versions pyproject.toml's ranges
#                                    allow, instead of the lock (to try an upgrade deliberately)
# The locked environment is exactly requirements/lock-runtime.txt or requirements/lock-test.txt
# (every version pinned, every file hash-checked; refresh them with bash scripts/lock.sh).
# torch is installed first as torch==2.13.0: the CPU build where pip is configured for it.
set -euo pipefail
cd "$(dirname "$0")/.."

PYTHON="${PYTHON:-python3.11}"
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
WANT_TEST=0
[[ "${1:-}" == "--test" ]] && WANT_TEST=1
UNLOCKED="${NEME_UNLOCKED:-0}"
if [[ "$UNLOCKED" == 1 ]]; then VENV=.venv-unlocked; else VENV=.venv; fi
if [[ $WANT_TEST == 1 ]]; then LOCK=requirements/lock-test.txt; EXTRA="[test]"
else LOCK=requirements/lock-runtime.txt; EXTRA=""; fi

if [[ ! -x "$VENV/bin/python" ]]; then
    echo "[setup] creating $VENV with $("$PYTHON" --version)"
    "$PYTHON" -m venv "$VENV"
fi
PY="$VENV/bin/python"
quiet_pip() {  # pip without the warnings about the machine's empty extra indexes
    "$PY" -m pip --disable-pip-version-check -q "$@" 2> >(grep -v "WARNING: Location" >&2)
}
install_torch() {  # the CPU build, pinned, before anything can ask for a CUDA build
    if ! "$PY" -c "import torch, sys; sys.exit(not torch.__version__.startswith('2.13.0'))" \
            >/dev/null 2>&1; then
        echo "[setup] installing torch 2.13.0 (CPU)"
        quiet_pip install "torch==2.13.0"
    fi
}
check_install() {
    "$PY" -c "import neme, robot_model, torch, pinocchio, mcap" \
        || { echo "[setup] the installation is incomplete" >&2; exit 1; }
}

if [[ "$UNLOCKED" == 1 ]]; then
    # Every run asks for the newest versions again: that is the point of this mode.
    install_torch
    echo "[setup] installing the project$EXTRA at the newest versions its ranges allow"
    quiet_pip install --upgrade --upgrade-strategy eager -e ".$EXTRA"
    check_install
    "$PY" -m pip --disable-pip-version-check list --format=freeze > "$VENV/versions.txt"
    echo "[setup] unlocked versions written to $VENV/versions.txt"
else
    HASH="$(cat "$LOCK" pyproject.toml scripts/setup.sh | sha256sum | cut -c1-16)"
    STAMP="$VENV/.neme-setup"
    TEST_HASH="$(cat requirements/lock-test.txt pyproject.toml scripts/setup.sh | sha256sum | cut -c1-16)"
    # The test environment is a superset of the runtime one (same versions): it serves both.
    if [[ -f "$STAMP" ]] && { [[ "$(cat "$STAMP")" == "$HASH" ]] || [[ "$(cat "$STAMP")" == "$TEST_HASH" ]]; }; then
        echo "[setup] environment up to date ($LOCK)"
    else
        install_torch
        echo "[setup] installing the locked dependencies ($LOCK)"
        quiet_pip install --require-hashes --no-deps -r "$LOCK"
        # What an earlier lock installed and this one no longer has goes, so that the
        # environment is the lock and nothing else.
        "$PY" - "$LOCK" <<'PYEOF'
import re, subprocess, sys
from importlib import metadata
norm = lambda n: re.sub(r"[-_.]+", "-", n).lower()
locked = {norm(m.group(1)) for m in re.finditer(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==", open(sys.argv[1]).read(), re.M)}
keep = locked | {"pip", "neme"}
extra = sorted({norm(d.metadata["Name"]) for d in metadata.distributions()} - keep)
if extra:
    print(f"[setup] removing what the lock does not hold: {', '.join(extra)}")
    subprocess.run([sys.executable, "-m", "pip", "uninstall", "-y", "-q", *extra], check=True)
PYEOF
        echo "[setup] installing the project (editable)"
        quiet_pip install --no-deps --no-build-isolation -e .
        "$PY" -m pip --disable-pip-version-check check \
            || { echo "[setup] $LOCK is not consistent with pyproject.toml: refresh it with bash scripts/lock.sh" >&2; exit 1; }
        check_install
        echo "$HASH" > "$STAMP"
    fi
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
