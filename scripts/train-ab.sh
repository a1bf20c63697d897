#!/usr/bin/env bash
# Trainer throughput A/B (docs/training.md, "Throughput"): two wtw-sim binaries trained on the
# same config (small.json cut to 10 iterations, overlap off and on for the second), alternating
# ROUNDS times on one machine; prints env-steps/s over iterations 3..10 from each log.csv.
#
#   bash scripts/train-ab.sh OLD_WTW_SIM NEW_WTW_SIM [ROUNDS]
#
# Build OLD from an earlier commit with `git worktree add /tmp/old <commit>` and
# `CARGO_TARGET_DIR=target cargo build --release -p wtw-sim` there (copy the binary out first).
set -euo pipefail
old=$1 new=$2 rounds=${3:-3}
cd "$(dirname "$0")/.."
work=$(mktemp -d)
python3 - "$work" <<'P'
import json, sys
c = json.load(open("sim-harness/configs/small.json"))
c["run"] = {"max_iterations": 10, "max_wall_s": 0, "checkpoint_every": 1000}
json.dump(c, open(f"{sys.argv[1]}/seq.json", "w"))
c.setdefault("ppo", {})["overlap"] = True
json.dump(c, open(f"{sys.argv[1]}/overlap.json", "w"))
P
lscpu | grep 'Model name'
echo "| round | old | new | new, overlap on |"
echo "|---|---:|---:|---:|"
rate() {
  "$1" train --config "$2" --out "$work/out" --no-eval >/dev/null 2>&1
  python3 - "$work/out/log.csv" <<'P'
import csv, sys
r = list(csv.DictReader(open(sys.argv[1])))
a, b = r[1], r[-1]
print(round((float(b["env_steps"]) - float(a["env_steps"])) / (float(b["wall_s"]) - float(a["wall_s"]))))
P
  rm -rf "$work/out"
}
for round in $(seq "$rounds"); do
  a=$(rate "$old" "$work/seq.json")
  b=$(rate "$new" "$work/seq.json")
  c=$(rate "$new" "$work/overlap.json")
  echo "| $round | $a | $b ($(python3 -c "print(f'{$b/$a:.2f}')")×) | $c ($(python3 -c "print(f'{$c/$a:.2f}')")×) |"
done
rm -rf "$work"
