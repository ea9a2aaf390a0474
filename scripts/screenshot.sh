#!/usr/bin/env bash
# Headless screenshot of a recording in the real Rerun viewer (no X server needed).
#
#   scripts/screenshot.sh RECORDING.rrd OUT.png [WIDTHxHEIGHT]
#
# Renders on the CPU through Mesa's Vulkan driver (lavapipe), which it installs with
# apt-get if missing, and uses the viewer from .venv-rerun/ (scripts/ci-setup.sh). This
# is how docs/levine.png is made:
#
#   relaynet run worlds/levine.toml --save runs/levine.rrd
#   scripts/screenshot.sh runs/levine.rrd docs/levine.png
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"

if [ $# -lt 2 ]; then
    echo "usage: scripts/screenshot.sh RECORDING.rrd OUT.png [WIDTHxHEIGHT]" >&2
    exit 2
fi
recording="$1"
out="$2"
size="${3:-1600x1000}"
if [ ! -f "$recording" ]; then
    echo "screenshot.sh: no such recording: $recording" >&2
    exit 2
fi

if ! dpkg -s mesa-vulkan-drivers libvulkan1 >/dev/null 2>&1; then
    echo "screenshot.sh: installing mesa-vulkan-drivers libvulkan1 (CPU Vulkan)" >&2
    if [ "$(id -u)" -eq 0 ]; then sudo=""; else sudo="sudo"; fi
    $sudo apt-get update -qq
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
fi
"$root/scripts/ci-setup.sh" >/dev/null

mkdir -p "$(dirname "$out")"
rm -f "$out"
out_abs="$(cd "$(dirname "$out")" && pwd)/$(basename "$out")"
# The viewer runs headless on a free loopback port (--bind keeps it off other interfaces).
# Its start-up notifications fade after a few seconds, so the screenshot is requested
# over gRPC once they are gone, rather than with --screenshot-to right away.
port="$("$root/.venv-rerun/bin/python" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
env -u DISPLAY -u WAYLAND_DISPLAY WGPU_BACKEND=vulkan \
    "$root/.venv-rerun/bin/rerun" --headless --bind 127.0.0.1 --port "$port" \
    --hide-welcome-screen --window-size "$size" "$recording" >/dev/null 2>&1 &
viewer=$!
trap 'kill "$viewer" 2>/dev/null || true' EXIT
"$root/.venv-rerun/bin/python" - "$port" "$out_abs" "${SCREENSHOT_DELAY_SECS:-12}" <<'PY'
import sys, time
from rerun.experimental import ViewerClient
port, out, delay = sys.argv[1], sys.argv[2], float(sys.argv[3])
deadline = time.time() + 60
while True:
    try:
        client = ViewerClient.connect(f"rerun+http://127.0.0.1:{port}/proxy")
        break
    except Exception:
        if time.time() > deadline:
            raise
        time.sleep(0.5)
time.sleep(delay)
client.save_screenshot(out)
for _ in range(100):
    try:
        import os
        if os.path.getsize(out) > 0:
            break
    except OSError:
        pass
    time.sleep(0.2)
PY
if [ ! -s "$out" ]; then
    echo "screenshot.sh: the viewer wrote no screenshot to $out" >&2
    exit 1
fi
echo "screenshot.sh: wrote $out"
