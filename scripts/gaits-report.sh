#!/usr/bin/env bash
# Everything docs/results.md's multi-gait section quotes, for one policy: `wtw-sim eval` at the
# policy's training condition and under PD (issue 12: every table under both), and the gait-
# switching scenarios (figure2 in place, figure2-walk at 1 m/s, leap, dance, demo) with their
# plots (contacts.png, velocity.png) and a one-line summary table.
#
#   bash scripts/gaits-report.sh POLICY.wtwb OUT_DIR
set -euo pipefail
policy=$1 out=$2
cd "$(dirname "$0")/.."
. scripts/scenarios.sh
sim=target/release/wtw-sim
mkdir -p "$out"
"$sim" eval --policy "$policy" --out "$out/eval"
"$sim" eval --policy "$policy" --actuator pd --out "$out/eval-pd"
echo "| scenario | survival | r_vx | r_wz | r_cf | r_cv | mean vx [m/s] | mean yaw rate [rad/s] |" >"$out/scenarios.md"
echo "|---|---|---|---|---|---|---|---|" >>"$out/scenarios.md"
for s in "${GAIT_SWITCH_SCENARIOS[@]}"; do
  "$sim" run --policy "$policy" --scenario "$s" --plot "$out/$s" --json 2>/dev/null | scenario_metrics >"$out/$s.json"
  python3 - "$s" "$out/$s.json" >>"$out/scenarios.md" <<'P'
import json, sys
name, path = sys.argv[1], sys.argv[2]
m = json.load(open(path))
print(f"| {name} | {m['survival']:.3f} | {m['r_vx']:.3f} | {m['r_wz']:.3f} | {m['r_cf']:.3f} "
      f"| {m['r_cv']:.3f} | {m['mean_vx']:.2f} | {m['mean_yaw_rate']:+.3f} |")
P
done
cat "$out/scenarios.md"
