#!/usr/bin/env bash
# Builds the C ABI (staticlib + cdylib), records a session with the Rust controller, and
# replays it from C (gcc) and C++ (g++) programs that embed the weights blob and link the
# static library; both must reproduce every target exactly.
set -euo pipefail
cd "$(dirname "$0")/.."
out=target/capi
mkdir -p "$out"
cargo build --release -q -p wtw-capi
lib=target/release/libwtw_capi.a
# The stand-in policy also has an outside reference for its first targets (numpy float64, case
# "zeros" of the full-step fixture), checked by replay.c through an action map written in C.
python3 - "$out/zero_history_actions.h" <<'PY'
import json, sys
case = json.load(open("tests/data/wtw-standin-body/reference_vectors_full_step.json"))["cases"][8]
assert case["name"] == "zeros"
vals = ", ".join(repr(v) for v in case["actions_f64"])
open(sys.argv[1], "w").write(f"static const double zero_history_actions[12] = {{{vals}}};\n")
PY
# Every policy shape: the published one (stand-in body), the 5-frame trot-small (the first
# default), the 15-frame campaign export.
for policy in standin trot-small gaits; do
  dir="$out/$policy"
  mkdir -p "$dir"
  cargo run --release -q -p wtw-capi --example record -- "$dir" "$policy"
  reference=()
  if [ "$policy" = standin ]; then reference=(-DWTW_ZERO_HISTORY_H="\"$PWD/$out/zero_history_actions.h\""); fi
  gcc -std=c11 -O2 -Wall -Wextra -Werror -Icapi/include -DWTW_BLOB="\"$dir/policy.wtwb\"" "${reference[@]}" \
    capi/examples/c/replay.c "$lib" -lpthread -ldl -lm -o "$dir/replay_c"
  g++ -std=c++17 -O2 -Wall -Wextra -Werror -Icapi/include -DWTW_BLOB="\"$dir/policy.wtwb\"" \
    capi/examples/c/replay.cpp "$lib" -lpthread -ldl -lm -o "$dir/replay_cpp"
  echo "c-abi: $policy policy"
  "$dir/replay_c" "$dir/ticks.bin"
  "$dir/replay_cpp" "$dir/ticks.bin"
done
# The shared library exports exactly the header's functions.
exported=$(nm -D --defined-only target/release/libwtw_capi.so | awk '{print $3}' | grep '^wtw_' | sort | tr '\n' ' ')
declared=$(grep -oE '\bwtw_[a-z_]+\(' capi/include/wtw.h | tr -d '(' | sort -u | tr '\n' ' ')
if [ "$exported" != "$declared" ]; then
  echo "c-abi: header and library disagree"; echo " exported: $exported"; echo " declared: $declared"; exit 1
fi
echo "c-abi: header declares exactly the $(echo $declared | wc -w) exported functions"
