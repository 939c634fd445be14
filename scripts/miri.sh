#!/usr/bin/env bash
# Miri over the runtime's unit tests and its arena, task and panic tests
# (every unsafe block of the runtime: the pool's job hand-off, the chunk
# allocators, the counting allocator), on the nightly toolchain with the
# miri and rust-src components (`rustup component add --toolchain nightly
# miri rust-src`). The data-parallel and stress suites run millions of
# items and are left to scripts/tsan.sh.
#
#   scripts/miri.sh            # several minutes: Miri interprets every step
set -euo pipefail
cd "$(dirname "$0")/.."
export MIRIFLAGS="-Zmiri-disable-isolation"
cargo +nightly miri test -p kdray-runtime --lib
cargo +nightly miri test -p kdray-runtime --test arena --test tasks --test panics
echo "miri: no undefined behaviour found"
