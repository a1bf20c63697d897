#!/usr/bin/env bash
# Cross-builds for the robot: aarch64-unknown-linux-gnu (the Go1's Jetson: runner, C ABI) and a
# bare-metal no_std target (thumbv7em-none-eabihf: the core alone). Needs the rustup targets and,
# for aarch64, a cross linker (Debian: gcc-aarch64-linux-gnu). Where a target is missing it says
# how to add it and moves on; exit status is non-zero only if an attempted build fails.
set -uo pipefail
cd "$(dirname "$0")/.."
status=0
proven=()
unproven=()
have_target() { rustup target list --installed 2>/dev/null | grep -qx "$1"; }

t=aarch64-unknown-linux-gnu
if have_target $t && command -v aarch64-linux-gnu-gcc >/dev/null; then
  CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc \
    cargo build --release --target $t -p wtw-core -p wtw-capi -p wtw-hal-go1 && proven+=("$t") || { status=1; unproven+=("$t (build failed)"); }
else
  echo "cross: $t missing — rustup target add $t && apt-get install gcc-aarch64-linux-gnu"
  unproven+=("$t (target or linker not installed)")
fi

t=thumbv7em-none-eabihf
if have_target $t; then
  cargo build --release --target $t -p wtw-core --no-default-features && proven+=("$t") || { status=1; unproven+=("$t (build failed)"); }
else
  echo "cross: $t missing — rustup target add $t (then: cargo build -p wtw-core --target $t)"
  unproven+=("$t (target not installed)")
fi

# What CI can prove here: no target-specific code outside the cfg-gated kernels.
if grep -rnE 'core::arch|std::arch|asm!' core/src --include=*.rs | grep -v '^core/src/mlp/kernel' ; then
  echo "cross: target-specific code outside core/src/mlp/kernel*"; status=1
else
  echo "cross: core/src has target-specific code only in core/src/mlp/kernel* (cfg-gated, portable fallback tested)"
fi
# Say plainly which cross builds this run proved, so a skipped target is never read as a pass.
echo "cross: built here: ${proven[*]:-none}"
for u in "${unproven[@]}"; do echo "cross: NOT built here: $u"; done
exit $status
