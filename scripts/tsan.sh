#!/usr/bin/env bash
# ThreadSanitizer over the runtime's tests and kdray's parallel-build,
# animation, render and fault tests, on the nightly toolchain. std is not
# rebuilt with the sanitizer (no -Zbuild-std), so a report inside
# precompiled std or libtest is a false positive: scripts/tsan.supp
# suppresses the two the test harness makes, each with its reason. A race
# planted in runtime/tests/tsan_canary.rs must be reported, which shows the
# suppressions hide nothing of kdray's. Exits non-zero on a report (TSan
# makes the test binary fail), a failing test or a silent canary.
#
#   scripts/tsan.sh            # about 10 minutes on 2 cores
set -euo pipefail
cd "$(dirname "$0")/.."
export RUSTFLAGS="-Zsanitizer=thread -Cunsafe-allow-abi-mismatch=sanitizer"
export RUSTDOCFLAGS="$RUSTFLAGS"
export TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$PWD/scripts/tsan.supp"
target=x86_64-unknown-linux-gnu
dir=target/tsan
# One test at a time: libtest hands each test's result back over a std
# channel from the test's thread, and std's atomics are not instrumented.
cargo +nightly test --target "$target" --target-dir "$dir" -p kdray-runtime --tests \
    -- --test-threads=1
cargo +nightly test --target "$target" --target-dir "$dir" -p kdray \
    --test parallel --test animation --test render --test faults -- --test-threads=1
# The canary: a planted race must be reported, or the setup above proves
# nothing.
if cargo +nightly test --target "$target" --target-dir "$dir" -p kdray-runtime \
    --test tsan_canary -- --ignored --test-threads=1 >"$dir/canary.log" 2>&1; then
    echo "tsan: the planted race in runtime/tests/tsan_canary.rs was not reported" >&2
    exit 1
fi
grep -q "ThreadSanitizer: data race" "$dir/canary.log" || {
    echo "tsan: the canary failed without a race report (see $dir/canary.log)" >&2
    exit 1
}
echo "tsan: the planted race is reported; no other report"
