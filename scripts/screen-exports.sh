#!/usr/bin/env bash
# A quick screen of a training run's exports (~10 s each), before the full rank
# (scripts/rank-exports.sh, ~45 s each) of the few that pass it: the run that separates the
# campaign's exports most is `figure2-walk` (the gait switch while walking at 1 m/s), and most
# exports run it through in all seeds or in none (docs/training.md, "Legs K20–K22").
#
#   bash scripts/screen-exports.sh EXPORT.wtwb...
# Prints one Markdown row per export: how many of SCREEN_SEEDS (default 0–5) run figure2-walk
# through at the training condition, under 40 ms action delay and under PD, and `leap` at the
# training condition (its pronk at 2 Hz after the run-up is where the faster exports of K21–K23
# fall); and the bound and pronk at 2 Hz for a 1 m/s command (10 s, the training condition) and
# at 3 Hz for 0.5 m/s: mean vx / r_cf, the two gaits whose clock and forward speed the legs
# K19–K24 trade against each other; and at a zero command (10 s, the training condition, each
# gait at its default frequency) the largest |mean vx| and |mean yaw rate| over the four gaits,
# the zero-command creep leg K26 trains against.
# POLICY_FLAGS (e.g. --symmetrize, or --as-trained for a file marked symmetrized) go to every
# wtw-sim run and eval of an export; without them each export runs as its file says.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/scenarios.sh
SCREEN_SEEDS=${SCREEN_SEEDS:-0 1 2 3 4 5}
n_seeds=$(wc -w <<<"$SCREEN_SEEDS")
echo "| export | figure2-walk through: training condition / 40 ms / PD (of $n_seeds) | leap through (of $n_seeds) | bound 2 Hz, 1 m/s: vx / r_cf | bound 3 Hz, 0.5 m/s | pronk 2 Hz, 1 m/s | pronk 3 Hz, 0.5 m/s | zero command: worst \\|vx\\| / \\|ωz\\| |"
echo "|---|---|---|---|---|---|---|---|"
for p in "$@"; do
  through=()
  for sc in "figure2-walk:" "figure2-walk:--action-delay-ms 40" "figure2-walk:--actuator pd" "leap:"; do
    c=${sc#*:}
    n=0
    for seed in $SCREEN_SEEDS; do
      # shellcheck disable=SC2086 # the condition's flags split on purpose
      surv=$(sim_policy run "$p" --scenario "${sc%%:*}" $c --seed "$seed" --json 2>/dev/null | run_survival)
      if survived "$surv"; then
        n=$((n + 1))
      fi
    done
    through+=("$n")
  done
  cells=()
  for g in bound pronk; do
    for vf in "1 2" "0.5 3"; do
      read -r v f <<<"$vf"
      read -r vx cf surv < <(sim_policy run "$p" --scenario "$g" --vx "$v" --freq "$f" --seconds 10 --json \
        2>/dev/null | run_fields mean_vx r_cf survival)
      cell=$(printf "%.2f / %.2f" "$vx" "$cf")
      survived "$surv" || cell+=" (falls)"
      cells+=("$cell")
    done
  done
  zero=$(for g in trot pronk pace bound; do
    sim_policy run "$p" --scenario "$g" --vx 0 --seconds 10 --json 2>/dev/null | run_fields mean_vx mean_yaw_rate
  done | python3 -c "import sys; r = [list(map(float, l.split())) for l in sys.stdin]; print('%.3f / %.3f' % (max(abs(v) for v, _ in r), max(abs(w) for _, w in r)))")
  echo "| $(basename "$p" .wtwb) | ${through[0]} / ${through[1]} / ${through[2]} | ${through[3]} | ${cells[0]} | ${cells[1]} | ${cells[2]} | ${cells[3]} | $zero |"
done
