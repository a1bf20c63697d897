#!/usr/bin/env bash
# `wtw-go1 run --policy default` as an ordinary thread against `--rt-priority 20`, alternating,
# against the loopback fake bridge (examples/loopback_peer, itself on SCHED_FIFO 10 so that its
# own timing is the same in both arms), with LOAD busy loops on the cores beside them (the
# robot's other work: cameras, logging, a build). Needs root (network namespace, SCHED_FIFO).
#
#   bash scripts/rt-ab.sh [SECONDS=30] [ROUNDS=2] [LOAD=2]
# Prints one Markdown row per run: the peer's datagram-in → targets-out latency p50 / p99 / max,
# the runner's tick period σ and max, and ticks that ran without fresh state.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-30}
rounds=${2:-2}
load=${3:-2}
cargo build -q --release -p wtw-hal-go1 --examples --bins
out=$(mktemp -d)
hogs=()
for _ in $(seq "$load"); do
  (while :; do :; done) &
  hogs+=($!)
done
trap 'kill "${hogs[@]}" 2>/dev/null || true' EXIT
echo "| run | runner | latency p50 / p99 / max [µs] | period σ / max [µs] | untriggered ticks |"
echo "|---|---|---|---|---|"
for r in $(seq "$rounds"); do
  for arm in ${ARMS:-ordinary rt}; do
    flags=()
    [ "$arm" = rt ] && read -r -a flags <<<"${RT_FLAGS:---rt-priority 20}"
    unshare -n bash -c 'ip link set lo up; ip route add 239.0.0.0/8 dev lo; U="udpm://239.255.76.67:7667?ttl=0"
      target/release/wtw-go1 run --url "$U" --policy default --no-status --report-json "$1/runner.json" \
        --seconds "$(($2 + 2))" "${@:3}" 2>/dev/null &
      sleep 0.3; chrt -f 10 target/release/examples/loopback_peer "$2" "$U" > "$1/peer.json"; wait' \
      _ "$out" "$seconds" "${flags[@]}"
    python3 - "$out" "$r" "$arm" <<'PY'
import json, sys
d, r, arm = sys.argv[1:]
p = json.loads(open(f"{d}/peer.json").read().strip().splitlines()[-1])
q = json.load(open(f"{d}/runner.json"))
lat = p.get("latency_us", p)
def g(o, *ks):
    for k in ks:
        if k in o:
            return o[k]
    return float("nan")
per = q["period"]
print(f"| {r} | {arm} (sched_fifo_priority {q.get('sched_fifo_priority')}) | "
      f"{g(lat, 'p50_us', 'p50'):.0f} / {g(lat, 'p99_us', 'p99'):.0f} / {g(lat, 'max_us', 'max'):.0f} | "
      f"{per['std_us']:.0f} / {per['max_us']} | {q['untriggered']} |")
PY
  done
done
