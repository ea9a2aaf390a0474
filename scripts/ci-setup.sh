#!/usr/bin/env bash
# Sets up .venv-rerun/ with the rerun-sdk Python package that matches the rerun crate
# (Cargo.toml). tests/viz.rs reads recordings back with it (scripts/read_rrd.py) and runs
# its `rerun rrd verify`. Idempotent: a venv that already has the right version is left
# alone, so a second run takes well under a second.
set -euo pipefail
cd "$(dirname "$0")/.."

RERUN_VERSION="0.36.3"
VENV=".venv-rerun"

have_version() {
    [ -x "$VENV/bin/python" ] || return 1
    "$VENV/bin/python" - "$RERUN_VERSION" <<'PY' 2>/dev/null
import sys
from importlib.metadata import version
sys.exit(0 if version("rerun-sdk") == sys.argv[1] else 1)
PY
}

if have_version && [ -x "$VENV/bin/rerun" ]; then
    echo "ci-setup: $VENV has rerun-sdk $RERUN_VERSION"
    exit 0
fi

PYTHON="${PYTHON:-$(command -v python3 || command -v python)}"
if [ -z "$PYTHON" ]; then
    echo "ci-setup: python3 not found; install it (apt-get install -y python3 python3-venv)" >&2
    exit 1
fi
if [ ! -x "$VENV/bin/python" ]; then
    echo "ci-setup: creating $VENV with $PYTHON"
    "$PYTHON" -m venv "$VENV"
fi
echo "ci-setup: installing rerun-sdk==$RERUN_VERSION into $VENV"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "rerun-sdk==$RERUN_VERSION"
have_version
echo "ci-setup: $VENV has rerun-sdk $RERUN_VERSION"
