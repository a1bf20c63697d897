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
# Both policy shapes: the published one (stand-in body) and the trained default policy.
for policy in standin default; do
  dir="$out/$policy"
  mkdir -p "$dir"
  cargo run --release -q -p wtw-capi --example record -- "$dir" "$policy"
  gcc -std=c11 -O2 -Wall -Wextra -Werror -Icapi/include -DWTW_BLOB="\"$dir/policy.wtwb\"" \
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
