#!/usr/bin/env bash
# AddressSanitizer over the packet kernels' tests (the unsafe SIMD code in
# src/kdtree/packet/) and the traversal and stress suites that drive them,
# on the nightly toolchain (std not rebuilt, as in scripts/tsan.sh). Exits
# non-zero on a report or a failing test.
#
#   scripts/asan.sh            # a few minutes on 2 cores
set -euo pipefail
cd "$(dirname "$0")/.."
export RUSTFLAGS="-Zsanitizer=address -Cunsafe-allow-abi-mismatch=sanitizer"
export RUSTDOCFLAGS="$RUSTFLAGS"
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1"
target=x86_64-unknown-linux-gnu
dir=target/asan
cargo +nightly test --target "$target" --target-dir "$dir" -p kdray --lib packet
cargo +nightly test --target "$target" --target-dir "$dir" -p kdray \
    --test kdtree --test stress --test render
echo "asan: no report"
