#!/usr/bin/env bash
# One-time set-up of everything the project needs beyond cargo, on a fresh Debian machine:
# MuJoCo 3.17.0 for wtw-sim, the real LCM (Debian + PyPI) as the wire-test peer, and the
# Python peer runtimes (numpy, onnxruntime) for benchmark ratios. Idempotent.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-mujoco.sh
bash scripts/setup-lcm.sh
if ! python3 -c 'import numpy, onnxruntime' >/dev/null 2>&1; then
  echo "setup: installing numpy and onnxruntime (benchmark peers)"
  python3 -m pip install -q --disable-pip-version-check numpy onnxruntime || echo "setup: peer runtimes unavailable; benchmarks will run without a peer"
fi
