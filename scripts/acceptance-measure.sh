#!/usr/bin/env bash
# Measures the runs of a policy folder's acceptance.json (or a default list) the way
# sim-harness/tests/default_policy_acceptance.rs runs them (the trot scenario with gait, vx and
# frequency overridden, seed 0, the policy's training condition), so bands can be set from
# measurements. Prints one line per run. A run may add a yaw-rate command (gait:vx:freq:yaw);
# the writer then guards the measured yaw rate too.
#
#   bash scripts/acceptance-measure.sh POLICY.wtwb [SECONDS] [gait:vx:freq[:yaw] ...]
set -euo pipefail
policy=$1 seconds=${2:-10}
shift $(( $# >= 2 ? 2 : 1 ))
runs=("$@")
[ ${#runs[@]} -gt 0 ] || runs=(trot:0.5:3 pronk:0.5:3 pace:0.5:3 bound:0.5:3 trot:0:3 trot:1.0:3 trot:0.5:2 trot:0.5:4)
cd "$(dirname "$0")/.."
for r in "${runs[@]}"; do
  IFS=: read -r gait vx freq yaw <<<"$r"
  yaw=${yaw:-0}
  target/release/wtw-sim run --policy "$policy" --scenario trot --gait "$gait" --vx "$vx" \
    --yaw "$yaw" --freq "$freq" --seconds "$seconds" --json 2>/dev/null | python3 -c "
import json, sys
t = sys.stdin.read(); m = json.loads(t[t.index('{'):])
m = m.get('metrics', m)
print(f\"$gait vx $vx yaw $yaw $freq Hz: survival {m['survival']:.3f}, vx {m['mean_vx']:.3f}, yaw rate {m['mean_yaw_rate']:.3f}, {m['step_frequency_hz']:.2f} Hz, r_cf {m['r_cf']:.3f}\")"
done
