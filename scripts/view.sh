#!/usr/bin/env bash
# Opens a relaynet recording in the Rerun viewer of the version that wrote it.
#
#   scripts/view.sh [--web | --native] RECORDING.rrd [more viewer args]
#
# Installs the matching viewer (pip package rerun-sdk, same version as the rerun crate)
# into .venv-rerun/ first if it is missing (scripts/ci-setup.sh says when it installs).
#
# The native viewer needs a display. On a Linux machine without one (no $DISPLAY and no
# $WAYLAND_DISPLAY: a server, CI, a login over SSH) the script says so and serves the
# recording to the viewer's web version instead (`rerun --web-viewer`): open the URL it
# prints in a browser. From another machine, forward both ports first, for example
#
#   ssh -L 9090:localhost:9090 -L 9876:localhost:9876 SERVER
#
# --web forces the web viewer, --native the native one. VIEW_WEB_PORT (default 9090) and
# VIEW_GRPC_PORT (default 9876) choose the web viewer's ports; it listens on 127.0.0.1
# only, unless VIEW_BIND says otherwise (e.g. 0.0.0.0).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"

usage() {
    echo "usage: scripts/view.sh [--web | --native] RECORDING.rrd [viewer args...]" >&2
    exit 2
}

mode=auto
case "${1:-}" in
    --web) mode=web; shift ;;
    --native) mode=native; shift ;;
    -h|--help) usage ;;
esac
[ $# -ge 1 ] || usage
recording="$1"
shift
if [ ! -f "$recording" ]; then
    echo "view.sh: no such recording: $recording" >&2
    exit 2
fi

if [ "$mode" = auto ]; then
    mode=native
    if [ "$(uname -s)" = Linux ] && [ -z "${DISPLAY:-}" ] && [ -z "${WAYLAND_DISPLAY:-}" ]; then
        echo "view.sh: no display here (\$DISPLAY and \$WAYLAND_DISPLAY are unset), so the" >&2
        echo "view.sh: native viewer cannot open a window; serving the recording to the web" >&2
        echo "view.sh: viewer instead (scripts/view.sh --native forces the native one)." >&2
        mode=web
    fi
fi

# ci-setup.sh says what it installs, if anything, and where.
"$root/scripts/ci-setup.sh" >&2
rerun="$root/.venv-rerun/bin/rerun"

if [ "$mode" = native ]; then
    exec "$rerun" "$recording" "$@"
fi

web_port="${VIEW_WEB_PORT:-9090}"
grpc_port="${VIEW_GRPC_PORT:-9876}"
bind="${VIEW_BIND:-127.0.0.1}"
echo "view.sh: open http://localhost:$web_port/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A$grpc_port%2Fproxy in a browser" >&2
echo "view.sh: (from another machine: ssh -L $web_port:localhost:$web_port -L $grpc_port:localhost:$grpc_port $(hostname) first); Ctrl-C stops the viewer" >&2
exec "$rerun" --web-viewer --bind "$bind" --web-viewer-port "$web_port" --port "$grpc_port" \
    "$recording" "$@"
