#!/usr/bin/env bash
# One-time set-up of everything the project needs beyond cargo, on a fresh Debian machine:
# MuJoCo 3.17.0 for wtw-sim, the real LCM (Debian + PyPI) as the wire-test peer, and the
# Python peer runtimes (numpy, onnxruntime) for benchmark ratios. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-mujoco.sh
bash scripts/setup-lcm.sh
# For the viewer test only (tests/viewer.rs): a virtual X display, xwd for its screenshot, and
# the X libraries winit loads at run time.
x_pkgs="xvfb x11-apps libxkbcommon-x11-0 libxcursor1 libxrandr2 libxi6"
if [ "${WTW_SKIP_XVFB:-0}" != 1 ] && ! dpkg -s $x_pkgs >/dev/null 2>&1; then
  echo "setup: installing Debian $x_pkgs (viewer test)"
  if [ "$(id -u)" = 0 ]; then sudo_=""; else sudo_="sudo"; fi
  $sudo_ apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo_ apt-get install -y -qq $x_pkgs >/dev/null
fi
if ! python3 -c 'import numpy, onnxruntime' >/dev/null 2>&1; then
  echo "setup: installing numpy and onnxruntime (benchmark peers)"
  python3 -m pip install -q --disable-pip-version-check numpy onnxruntime || echo "setup: peer runtimes unavailable; benchmarks will run without a peer"
fi
