#!/usr/bin/env bash
# The main job: set up, then watch the simulated Go1 walk under the core controller with the
# embedded default policy (policies/go1-gaits-k30-1550, four gaits, run mirror-symmetrized as its file is marked). Without arguments: the 28 s `demo` scenario (trot
# in place; at 0.5 m/s trot → pronk → bound → pace → trot, switched while walking; 1.0 m/s, a turn,
# a stop), plots and a rendered video (out/demo/demo.gif) in out/demo/. With arguments, they replace those defaults and go to `wtw-sim run`
# (e.g. --scenario trot --vx 1.0 --seconds 20 --plot out/trot, or --policy zero).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup-mujoco.sh >/dev/null
if [ $# -eq 0 ]; then
  set -- --scenario demo --plot out/demo --video out/demo/demo.gif
fi
cargo run --release -q -p wtw-sim -- run "$@"
