#!/usr/bin/env bash
# Miri over the runtime's unit tests (the pool's job hand-off and its
# panics, the chunk allocators, the task pool, the latch, the sleep
# protocol: every unsafe block of the runtime), on the nightly toolchain
# with the miri and rust-src components (`rustup component add --toolchain
# nightly miri rust-src`). The integration suites are left to
# scripts/tsan.sh: under Miri their workloads (tens of thousands of items,
# task phases whose idle workers spin and park) take many minutes a test;
# one task-phase panic test ran over 20 minutes without finishing.
#
#   scripts/miri.sh            # about 2 minutes: Miri interprets every step
set -euo pipefail
cd "$(dirname "$0")/.."
export MIRIFLAGS="-Zmiri-disable-isolation"
cargo +nightly miri test -p kdray-runtime --lib
echo "miri: no undefined behaviour found"
