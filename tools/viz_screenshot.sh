#!/usr/bin/env bash
# Screenshot of a dadbench recording open in the rerun *web* viewer, on a headless machine.
#
#   tools/viz_screenshot.sh REC.rrd OUT.png [WAIT_SECONDS]
#
# How: Xvfb (a virtual X display) + Debian's chromium rendering WebGL with SwiftShader
# (CPU) + the web viewer that the installed rerun-sdk serves itself (`rerun --serve-web`,
# nothing downloaded); ImageMagick's `import` grabs the screen.
# Needs: apt-get install xvfb chromium imagemagick xdotool (Debian 12).
#
# The native viewer does not work this way here: under Xvfb with Mesa's lavapipe (Vulkan
# on the CPU) it starts but its window stays black to X screen grabs, and with
# WGPU_BACKEND=gl (llvmpipe) it exits with "Adapter does not support drawing to texture
# format R32Float".
set -euo pipefail
rec=$(realpath "$1"); out=$2; wait_s=${3:-45}
disp=:${DISPLAY_NUM:-97}; grpc=${GRPC_PORT:-9886}; web=${WEB_PORT:-9096}
tmp=$(mktemp -d)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  sleep 2; rm -rf "$tmp" 2>/dev/null || true
}
trap cleanup EXIT
Xvfb "$disp" -screen 0 1600x900x24 >"$tmp/xvfb.log" 2>&1 & pids+=($!)
rerun_bin=$(python -c "import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), 'rerun'))")
"$rerun_bin" --serve-web --port "$grpc" --web-viewer-port "$web" "$rec" >"$tmp/rerun.log" 2>&1 & pids+=($!)
sleep 4
url="http://127.0.0.1:${web}?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A${grpc}%2Fproxy"
DISPLAY=$disp chromium --no-sandbox --user-data-dir="$tmp/profile" --no-first-run \
  --use-angle=swiftshader --enable-unsafe-swiftshader --ignore-gpu-blocklist \
  --window-position=0,0 --window-size=1600,900 --kiosk "$url" >"$tmp/chromium.log" 2>&1 &
pids+=($!)
sleep "$wait_s"
# CLICKS="x,y x,y": click these screen points first (e.g. a tab), 15 s apart
for xy in ${CLICKS:-}; do
  DISPLAY=$disp xdotool mousemove "${xy%,*}" "${xy#*,}" click 1
  sleep 15
done
DISPLAY=$disp import -window root "$out"
echo "wrote $out"
