#!/usr/bin/env bash
# Ranks a training run's exports by `wtw-sim eval` (issue 12's goals) at each policy's training
# condition: exports a few dozen iterations apart differ a lot, so the campaign picks the one it
# ships by this table, not by being the latest (docs/training.md, campaign ledger).
#
#   bash scripts/rank-exports.sh OUT_DIR EXPORT.wtwb...
# Prints one Markdown row per export: goals met; r_vx and r_cf on flat ground at the 0.5 m/s
# command, averaged over the four gaits (the goals are pass/fail and too coarse to rank by); per
# gait the mean vx and r_cf; the worst zero-command |vx|; and the mean vx of trot commanded at 1
# and 2 m/s (power.csv, seed 0): the goals are all taken at 0.5 m/s or standing, so an export
# that stops at speed would otherwise rank high; trot's body height on flat ground (a crouch
# shows here first); and per gait the fitted slope of the measured yaw rate against the yaw
# command (yaw.csv: 1 follows, 0 ignores); and how many of the five gait-switching scenarios
# (figure2, figure2-walk, leap, dance, demo) it runs through without a fall under four
# conditions (the training condition, 20 and 40 ms action delay, PD) and three seeds
# (SCENARIO_SEEDS), with the falls named:
# exports 50 iterations apart swing between falling and not (docs/training.md, legs K9-K10);
# and how many speed runs end without a fall, the falls named with their count of seeds: each
# gait commanded −1, 1, 1.5, 2 and 3.5 m/s (the remote's full stick), 10 s, at the training
# condition, 40 ms action delay and PD, seeds SPEED_SEEDS (default 0–2; 180 runs). Leg K12's
# 600 ran 20 of 20 scenario runs yet pronked into the ground at 1 m/s under PD in every seed,
# and seed 0 alone hid falls that other seeds have: K28's 750, symmetrized, bounds at 1 m/s
# under PD through in seed 0 and falls in seed 1 (docs/training.md, "Leg K29");
# and per gait the mean vx and r_cf at 2 Hz for a 1 m/s command (10 s, the training condition):
# the low end of the frequency range, where leg K19's exports bounded in place and
# `figure2-walk` fell (its bound at 2 Hz and 1 m/s).
# Each eval's files stay in OUT_DIR/<export name>/.
# POLICY_FLAGS (e.g. --symmetrize, or --as-trained for a file marked symmetrized) go to every
# wtw-sim run and eval of an export; without them each export runs as its file says.
set -euo pipefail
out=$1; shift
cd "$(dirname "$0")/.."
. scripts/scenarios.sh
mkdir -p "$out"
# Each scenario runs under each condition with these seeds (a seed other than 0 starts the
# robot perturbed: joint angles and base velocity, `RobotSim::perturb_start`). One seed let an
# export that falls in a third of the seeds pass as fall-free: leg K19's 1750 ran figure2-walk
# at the training condition through in seed 0 and fell in seeds 3 and 5.
SCENARIO_SEEDS=${SCENARIO_SEEDS:-0 1 2}
SPEED_SEEDS=${SPEED_SEEDS:-0 1 2}
echo "| export | goals met | mean r_vx | mean r_cf | trot vx / r_cf | pronk vx / r_cf | pace vx / r_cf | bound vx / r_cf | worst zero-command \|vx\| | trot vx at 1 / 2 m/s | trot height [m] | yaw slope trot / pronk / pace / bound | scenarios without a fall | speed runs without a fall | 2 Hz at 1 m/s: vx / r_cf trot, pronk, pace, bound |"
echo "|---|---:|---:|---:|---|---|---|---|---:|---|---:|---|---|---|---|"
for p in "$@"; do
  name=$(basename "$p" .wtwb)
  sim_policy eval "$p" --out "$out/$name" >/dev/null 2>&1
  : >"$out/$name/scenarios.txt"
  for s in "${GAIT_SWITCH_SCENARIOS[@]}"; do
    for c in "train:" "20ms:--action-delay-ms 20" "40ms:--action-delay-ms 40" "pd:--actuator pd"; do
      for seed in $SCENARIO_SEEDS; do
        # shellcheck disable=SC2086 # the condition's flags split on purpose
        surv=$(sim_policy run "$p" --scenario "$s" ${c#*:} --seed "$seed" --json 2>/dev/null |
          run_survival)
        echo "$s ${c%%:*} s$seed $surv" >>"$out/$name/scenarios.txt"
      done
    done
  done
  : >"$out/$name/speed.txt"
  for g in trot pronk pace bound; do
    for v in -1 1 1.5 2 3.5; do
      for c in "train:" "40ms:--action-delay-ms 40" "pd:--actuator pd"; do
        for seed in $SPEED_SEEDS; do
          # shellcheck disable=SC2086 # the condition's flags split on purpose
          surv=$(sim_policy run "$p" --scenario "$g" --vx "$v" ${c#*:} --seconds 10 --seed "$seed" \
            --json 2>/dev/null | run_survival)
          echo "$g $v ${c%%:*} $surv" >>"$out/$name/speed.txt"
        done
      done
    done
  done
  : >"$out/$name/slow.txt"
  for g in trot pronk pace bound; do
    fields=$(sim_policy run "$p" --scenario "$g" --vx 1 --freq 2 --seconds 10 --json \
      2>/dev/null | run_fields mean_vx r_cf survival)
    echo "$g $fields" >>"$out/$name/slow.txt"
  done
  python3 - "$name" "$out/$name" <<'P'
import csv, re, sys
name, d = sys.argv[1], sys.argv[2]
met = re.search(r"(\d+) of (\d+) met", open(f"{d}/eval.md").read())
rows = list(csv.DictReader(open(f"{d}/goals.csv")))
cells, rvx, rcf = [], [], []
for g in ["trot", "pronk", "pace", "bound"]:
    f = [r for r in rows if r["run"] == "flat" and r["gait"] == g]
    cells.append(f"{float(f[0]['mean_vx']):.2f} / {float(f[0]['r_cf']):.2f}" if f else "—")
    if f:
        rvx.append(float(f[0]["r_vx"]))
        rcf.append(float(f[0]["r_cf"]))
drift = [abs(float(r["mean_vx"])) for r in rows if r["run"].startswith("drift")]
mean = lambda v: sum(v) / len(v) if v else float("nan")
power = list(csv.DictReader(open(f"{d}/power.csv")))
def trot_vx(cmd):
    r = [p for p in power if p["gait"] == "trot" and float(p["vx"]) == cmd and float(p["freq"]) == 3
         and float(p["height"]) == 0]
    return f"{float(r[0]['mean_vx']):.2f}" if r else "—"
trot_flat = [r for r in rows if r["run"] == "flat" and r["gait"] == "trot"]
height = f"{float(trot_flat[0]['height_m']):.3f}" if trot_flat else "—"
yaw = list(csv.DictReader(open(f"{d}/yaw.csv")))
def slope(g):
    pts = [(float(r["yaw_cmd"]), float(r["mean_yaw_rate"])) for r in yaw if r["gait"] == g]
    if len(pts) < 2:
        return "—"
    mx, my = mean([x for x, _ in pts]), mean([y for _, y in pts])
    sxx = sum((x - mx) ** 2 for x, _ in pts)
    return f"{sum((x - mx) * (y - my) for x, y in pts) / sxx:.2f}" if sxx > 0 else "—"
runs = [l.split() for l in open(f"{d}/scenarios.txt").read().splitlines()]
falls = [f"{s} {c} {seed} {float(v):.2f}" for s, c, seed, v in runs if float(v) < 1.0]
scen = f"{len(runs) - len(falls)} of {len(runs)}" + (f" ({', '.join(falls)})" if falls else "")
speed = [tuple(l.split()) for l in open(f"{d}/speed.txt").read().splitlines()]
fell = {}
for g, v, c, x in speed:
    if float(x) < 1.0:
        fell[(g, v, c)] = fell.get((g, v, c), 0) + 1
n_fell = sum(fell.values())
fast = f"{len(speed) - n_fell} of {len(speed)}" + (
    f" ({', '.join(f'{g} {v} {c} ×{n}' for (g, v, c), n in fell.items())})" if fell else "")
slow = [l.split() for l in open(f"{d}/slow.txt").read().splitlines()]
slow = ", ".join(f"{float(v):.2f} / {float(c):.2f}" + ("" if float(x) >= 1.0 else f" (falls {float(x):.2f})")
                 for _, v, c, x in slow)
print(f"| {name} | {met.group(1)} of {met.group(2)} | {mean(rvx):.3f} | {mean(rcf):.3f} | " + " | ".join(cells)
      + f" | {max(drift) if drift else float('nan'):.2f} | {trot_vx(1)} / {trot_vx(2)} | {height} | "
      + " / ".join(slope(g) for g in ["trot", "pronk", "pace", "bound"]) + f" | {scen} | {fast} | {slow} |")
P
done
