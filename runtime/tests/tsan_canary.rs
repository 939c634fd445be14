//! A data race planted on purpose, for `scripts/tsan.sh` to prove that
//! ThreadSanitizer, run as the script runs it (with its suppressions),
//! reports races in this crate's code: the script runs this ignored test and
//! fails unless TSan reports it. Never run otherwise.

use std::cell::UnsafeCell;
use std::sync::Arc;

/// A counter shared without synchronisation.
struct Racy(UnsafeCell<u64>);

// SAFETY: deliberately unsound: the two threads below write the cell at the
// same time, which is the data race this canary exists to have reported. It
// runs only under `scripts/tsan.sh`, as an ignored test.
unsafe impl Sync for Racy {}

#[test]
#[ignore = "a planted data race, run only by scripts/tsan.sh"]
fn planted_data_race() {
    let shared = Arc::new(Racy(UnsafeCell::new(0)));
    let other = shared.clone();
    let writer = std::thread::spawn(move || {
        for _ in 0..1000 {
            // SAFETY: none: the race is the point (see `Racy`).
            unsafe { *other.0.get() += 1 };
        }
    });
    for _ in 0..1000 {
        // SAFETY: none: the race is the point (see `Racy`).
        unsafe { *shared.0.get() += 1 };
    }
    writer.join().unwrap();
}
