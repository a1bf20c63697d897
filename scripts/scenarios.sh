# Sourced by scripts/gaits-report.sh, scripts/rank-exports.sh and scripts/screen-exports.sh: issue 12's gait-switching
# scenarios (the same five as the campaign folders' acceptance.json `scenarios`), and one reader
# of `wtw-sim run --json`'s metrics, so the two scripts cannot drift apart.
GAIT_SWITCH_SCENARIOS=(figure2 figure2-walk leap dance demo)

# scenario_metrics < RUN_JSON: the run's metrics object as one JSON line.
scenario_metrics() {
  python3 -c "import json, sys; t = sys.stdin.read(); m = json.loads(t[t.index('{'):]); print(json.dumps(m.get('metrics', m)))"
}

# run_fields FIELD... < RUN_JSON: those metrics of the run, space-separated on one line.
run_fields() {
  scenario_metrics | python3 -c "import json, sys; m = json.load(sys.stdin); print(*(m[k] for k in sys.argv[1:]))" "$@"
}

# run_survival < RUN_JSON: the run's survival (the fraction of its time before a fall).
run_survival() {
  run_fields survival
}

# survived SURVIVAL: true when a run went to its end without a fall (survival 1).
survived() {
  python3 -c "import sys; sys.exit(0 if float(sys.argv[1]) >= 1.0 else 1)" "$1"
}

# sim_policy SUBCOMMAND EXPORT ARGS...: `wtw-sim SUBCOMMAND --policy EXPORT` with POLICY_FLAGS (e.g.
# --symmetrize, the way the export is run) and ARGS: the one place the screen and the rank add them.
sim_policy() {
  # shellcheck disable=SC2086 # POLICY_FLAGS splits on purpose
  target/release/wtw-sim "$1" --policy "$2" ${POLICY_FLAGS:-} "${@:3}"
}
