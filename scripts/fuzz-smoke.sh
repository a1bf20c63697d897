#!/usr/bin/env bash
# Short cargo-fuzz run of every target in fuzz/ (FUZZ_SECONDS each, default 10), seeded from
# small real files. Needs a nightly toolchain and cargo-fuzz; without nightly it says so and exits
# 0 (the stable hostile-input tests in core/tests/hostile_weights.rs run in every test job).
set -uo pipefail
cd "$(dirname "$0")/.."
secs=${FUZZ_SECONDS:-10}
if ! cargo +nightly --version >/dev/null 2>&1; then
  echo "fuzz-smoke: no nightly toolchain here; skipping cargo-fuzz"; exit 0
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
  echo "fuzz-smoke: installing cargo-fuzz 0.13.2"
  cargo install cargo-fuzz --version 0.13.2 --locked >/dev/null 2>&1 || { echo "fuzz-smoke: cannot install cargo-fuzz; skipping"; exit 0; }
fi
status=0
targets=$(sed -n 's/^name = "\(.*\)"$/\1/p' fuzz/Cargo.toml | grep -v '^wtw-fuzz$')
printf '%-24s %10s %8s\n' target execs result
for target in $targets; do
  corpus=fuzz/corpus/$target
  mkdir -p "$corpus"
  case $target in
    weights_blob) cp fuzz/seeds/actuator_net.wtwb fuzz/seeds/inference_mark.wtwb "$corpus/" ;;
    weights_safetensors) head -c 4096 tests/data/wtw-pretrain-v0/wtw_adaptation_module.safetensors > "$corpus/head" ;;
    weights_torchscript) cp tests/data/go1/wtw_actuator_net_unitree_go1.pt "$corpus/" ;;
    lcm_*) python3 - "$target" "$corpus" <<'PY'
import json, sys, os
target, corpus = sys.argv[1], sys.argv[2]
def put(name, hexstr):
    open(os.path.join(corpus, name), "wb").write(bytes.fromhex(hexstr))
if target == "lcm_decode":
    for v in json.load(open("tests/data/lcm/vectors.json"))["vectors"]:
        put(v["name"].replace("/", "_"), v["hex"])
elif target == "lcm_datagram":
    for i, d in enumerate(json.load(open("tests/data/lcm/udp_datagrams.json"))["datagrams"]):
        h = d.get("hex") if isinstance(d, dict) else None
        if h:
            put(f"datagram{i}", h)
elif target == "lcm_eventlog":
    open(os.path.join(corpus, "head.lcmlog"), "wb").write(open("tests/data/lcm/go1_sample.lcmlog", "rb").read()[:4096])
PY
    ;;
  esac
  [ -d "fuzz/seeds/$target" ] && cp fuzz/seeds/"$target"/* "$corpus/" 2>/dev/null
  log=$(mktemp)
  (cd fuzz && cargo +nightly fuzz run "$target" -- -max_total_time="$secs" -rss_limit_mb=1024 -timeout=5 >"$log" 2>&1)
  rc=$?
  execs=$(grep -oE '^Done [0-9]+ runs' "$log" | grep -oE '[0-9]+' | tail -1)
  if [ $rc = 0 ]; then printf '%-24s %10s %8s\n' "$target" "${execs:-?}" ok
  else
    printf '%-24s %10s %8s\n' "$target" "${execs:-?}" FAILED
    # The panic message comes before libFuzzer's (long) dump of the input; show it first.
    grep -A4 -m1 'panicked at' "$log"
    tail -30 "$log"; status=1
  fi
  rm -f "$log"
done
exit $status
