#!/usr/bin/env bash
# Mirror augmentation A/B (docs/training.md, "Mirror augmentation"): `small.json` from scratch for
# SECONDS of wall time each, with `ppo.mirror` off, on, and on with one epoch (the learner's cost
# of the run without it), one after another on the same machine; then a table of the training-time
# figures at equal env-steps (means over ±150 k env-steps of each log.csv).
#
#   bash scripts/mirror-ab.sh [SECONDS] [WTW_SIM]
set -euo pipefail
seconds=${1:-600}
bin=${2:-target/release/wtw-sim}
cd "$(dirname "$0")/.."
work=out/mirror-ab
mkdir -p "$work"
python3 - "$work" "$seconds" <<'P'
import json, sys
work, seconds = sys.argv[1], float(sys.argv[2])
c = json.load(open("sim-harness/configs/small.json"))
c["run"] = {"max_iterations": 100000, "max_wall_s": seconds, "checkpoint_every": 1000}
json.dump(c, open(f"{work}/off.json", "w"))
c.setdefault("ppo", {})["mirror"] = True
json.dump(c, open(f"{work}/on.json", "w"))
c["ppo"]["epochs"] = 1
json.dump(c, open(f"{work}/on-1epoch.json", "w"))
P
lscpu | grep 'Model name'
# VARIANTS="on on-1epoch" reruns only those (the others' logs are kept).
for v in ${VARIANTS:-off on on-1epoch}; do
  rm -rf "$work/$v"
  "$bin" train --config "$work/$v.json" --out "$work/$v" --no-eval >"$work/$v.txt" 2>&1
done
python3 - "$work" <<'P'
import csv, sys
work = sys.argv[1]
cols = ["reward_per_step", "episode_s", "r_tracking_lin_vel", "r_tracking_ang_vel", "learning_rate", "kl"]
print("| env-steps | run | " + " | ".join(cols) + " |")
print("|---:|---|" + "---:|" * len(cols))
logs = {v: list(csv.DictReader(open(f"{work}/{v}/log.csv"))) for v in ["off", "on", "on-1epoch"]}
for at in [0.5e6, 1e6, 2e6, 3e6]:
    for v, rows in logs.items():
        near = [r for r in rows if abs(float(r["env_steps"]) - at) <= 1.5e5]
        if not near:
            continue
        means = [sum(float(r[c]) for r in near) / len(near) for c in cols]
        print(f"| {at/1e6:.1f} M | {v} | " + " | ".join(f"{m:.4f}" for m in means) + " |")
for v, rows in logs.items():
    last = rows[-1]
    print(f"| {v}: total | {int(float(last['env_steps']))} env-steps in {float(last['wall_s']):.0f} s, "
          f"learn {sum(float(r['learn_s']) for r in rows)/len(rows):.2f} s/iteration |")
P
