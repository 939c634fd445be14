#!/usr/bin/env bash
# Miri over the runtime's unit tests (the pool's job hand-off, the chunk
# allocators, the task pool, the latch) and its task and panic tests, on
# the nightly toolchain with the miri and rust-src components (`rustup
# component add --toolchain nightly miri rust-src`). The arena,
# data-parallel and stress suites run tens of thousands to millions of
# items, which Miri interprets for many minutes a test; they are left to
# scripts/tsan.sh.
#
#   scripts/miri.sh            # several minutes: Miri interprets every step
set -euo pipefail
cd "$(dirname "$0")/.."
export MIRIFLAGS="-Zmiri-disable-isolation"
cargo +nightly miri test -p kdray-runtime --lib
cargo +nightly miri test -p kdray-runtime --test tasks --test panics
echo "miri: no undefined behaviour found"
