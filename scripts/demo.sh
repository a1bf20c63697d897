#!/usr/bin/env bash
# The main job: set up, then watch the simulated Go1 under the core controller.
# Without arguments: 20 s standing scenario, plots in out/demo/. With arguments, they replace
# those defaults and go to `wtw-sim run` (e.g. --scenario trot --seconds 10 --plot out/trot).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-mujoco.sh >/dev/null
if [ $# -eq 0 ]; then
  set -- --scenario stand --seconds 20 --plot out/demo
fi
cargo run --release -q -p wtw-sim -- run "$@"
