#!/usr/bin/env bash
# Opens a relaynet recording in the Rerun viewer of the version that wrote it.
#
#   scripts/view.sh RECORDING.rrd [more viewer args]
#
# Installs the matching viewer (pip package rerun-sdk, same version as the rerun crate)
# into .venv-rerun/ first if it is missing (scripts/ci-setup.sh).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"

if [ $# -lt 1 ]; then
    echo "usage: scripts/view.sh RECORDING.rrd [viewer args...]" >&2
    exit 2
fi
recording="$1"
shift
if [ ! -f "$recording" ]; then
    echo "view.sh: no such recording: $recording" >&2
    exit 2
fi

"$root/scripts/ci-setup.sh" >/dev/null
exec "$root/.venv-rerun/bin/rerun" "$recording" "$@"
