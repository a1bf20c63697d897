#!/usr/bin/env bash
# Builds examples/nostd-link as a static, libc-free executable, checks it has no undefined
# symbols (nothing from libc or std), and runs it. Exit status is the example's.
set -euo pipefail
cd "$(dirname "$0")/../examples/nostd-link"
target=x86_64-unknown-linux-gnu
# Naming --target keeps these flags away from build scripts (the blob packer runs on the host).
RUSTFLAGS='-C link-arg=-nostartfiles -C link-arg=-static -C link-arg=-nostdlib -C relocation-model=static -C target-cpu=x86-64' \
  cargo build --release --target "$target" --target-dir ../../target/nostd-link
bin=../../target/nostd-link/$target/release/wtw-nostd-link
undefined=$(nm -u "$bin" || true)
if [ -n "$undefined" ]; then
  echo "nostd-link: undefined symbols (something pulled in libc/std):"; echo "$undefined"; exit 1
fi
file "$bin" 2>/dev/null || true
size "$bin" 2>/dev/null || true
# The marked slot must have been read as marked (the example exits non-zero if a slot's ticks fail).
out=$("$bin")
echo "$out"
if ! grep -q 'trot-small marked symmetrized: symmetrized, 50 ticks, ok=true' <<<"$out"; then
  echo "nostd-link: the blob marked meta.inference = 1 did not run symmetrized"; exit 1
fi
# The embedded default's file is marked symmetrized (policies/go1-gaits-k30-1550): the firmware
# must fly it so, as every other runner does.
if ! grep -q 'default policy: symmetrized, 50 ticks, ok=true' <<<"$out"; then
  echo "nostd-link: the embedded default (marked meta.inference = 1) did not run symmetrized"; exit 1
fi
