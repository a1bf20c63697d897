#!/usr/bin/env bash
# The main job: set up, then watch the simulated Go1 under the core controller.
# Extra arguments go to `wtw-sim run` (e.g. --scenario trot --gait pronk --seconds 20).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-mujoco.sh >/dev/null
cargo run --release -q -p wtw-sim -- run --scenario stand --seconds 20 --plot out/demo "$@"
