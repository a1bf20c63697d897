#!/usr/bin/env bash
# Every test: set-up, the workspace tests (unit, property, reference-vector, simulation, LCM
# interop, and the runner flying the virtual Go1 end to end), the libc-free no_std link,
# formatting, and a short fuzz smoke run.
set -euo pipefail
cd "$(dirname "$0")/.."
# A test whose tools (network namespaces, the real LCM) are missing fails here instead of
# printing SKIPPED: this command never passes a test it did not run (wtw-testkit).
export WTW_NO_SKIP=1
bash scripts/setup.sh
echo "== cargo fmt --check"
cargo fmt --all -- --check
echo "== clippy, warnings are errors (core also denies unwrap/expect/panic outside tests)"
cargo clippy -q --workspace --all-targets --features wtw-core/std -- -D warnings
echo "== workspace tests"
cargo test --workspace --features wtw-core/std
echo "== no_std builds of the LCM codec and the runner logic"
cargo build -q -p wtw-lcm --no-default-features
cargo build -q -p wtw-hal-go1 --no-default-features --lib
echo "== no_std, libc-free link"
bash scripts/nostd-link.sh
echo "== C ABI from C and C++"
bash scripts/c-abi.sh
echo "== portability check"
bash scripts/cross.sh
echo "== fuzz smoke"
FUZZ_SECONDS=${FUZZ_SECONDS:-8} bash scripts/fuzz-smoke.sh
echo "== all tests passed"
