//! How an idle thread waits: a short spin, then a park.
//!
//! Every wait in the runtime (a worker between phases, a worker with no task
//! to take, the caller waiting for its workers) first spins with
//! [`crossbeam_utils::Backoff`] for a few microseconds, so back-to-back
//! phases and quick task hand-offs need no futex round trip, and then parks
//! on a `parking_lot::Condvar`, so nothing burns a core while it waits for
//! long.
//!
//! The spin never yields: on a loaded machine `sched_yield` hands the core to
//! another process for a whole time slice. On two loaded cores, a spin that
//! ended in `yield_now`s made the stress test of short phases about 75 times
//! slower (56 s against 0.7 s) than this bounded spin. And a pool with more
//! workers than hardware threads does not spin at all (see [`should_spin`]):
//! the thread it waits for may need the very core it spins on.

use std::cell::Cell;
use std::time::Duration;

use crossbeam_utils::Backoff;
use parking_lot::{Condvar, Mutex};

/// Rounds of [`Backoff::spin`] before a wait parks: 1, 2, 4, ..., 64 spin-loop
/// hints, 127 in all (a few microseconds).
const SPIN_ROUNDS: u32 = 7;

/// Whether the waits of a pool of `threads` workers should spin before they
/// park: only when every worker can have a hardware thread of its own.
pub(crate) fn should_spin(threads: usize) -> bool {
    threads <= crate::hardware_threads()
}

/// Spins with exponential backoff, without yielding, until `ready` returns
/// true or [`SPIN_ROUNDS`] are done; returns the last answer of `ready`. With
/// `spin == false` it only asks `ready` once.
///
/// `ready` is only a hint read without the lock; the caller confirms it under
/// the lock before it acts, and parks if the spin gave up.
#[inline]
pub(crate) fn spin_until(spin: bool, mut ready: impl FnMut() -> bool) -> bool {
    if spin {
        let backoff = Backoff::new();
        for _ in 0..SPIN_ROUNDS {
            if ready() {
                return true;
            }
            backoff.spin();
        }
    }
    ready()
}

thread_local! {
    /// Whether [`prepare_thread`] already ran on this thread.
    static PREPARED: Cell<bool> = const { Cell::new(false) };
}

/// Makes parking_lot set up this thread's parking state now (it allocates it
/// lazily, on a thread's first park), so that the first real park in a later
/// frame makes no heap allocation. Cheap after the first call on a thread.
pub(crate) fn prepare_thread() {
    if PREPARED.get() {
        return;
    }
    PREPARED.set(true);
    let lock = Mutex::new(());
    let condvar = Condvar::new();
    let mut guard = lock.lock();
    // A wait that times out at once: it parks (creating the thread's parking
    // data) and returns immediately; the result is of no interest.
    let _ = condvar.wait_for(&mut guard, Duration::ZERO);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spin_until_returns_true_at_once_when_ready() {
        let mut calls = 0;
        assert!(spin_until(true, || {
            calls += 1;
            true
        }));
        assert_eq!(calls, 1);
    }

    #[test]
    fn spin_until_gives_up() {
        let mut calls = 0;
        assert!(!spin_until(true, || {
            calls += 1;
            false
        }));
        assert_eq!(calls, SPIN_ROUNDS + 1);
        calls = 0;
        assert!(!spin_until(false, || {
            calls += 1;
            false
        }));
        assert_eq!(calls, 1);
    }

    #[test]
    fn prepare_thread_is_idempotent() {
        prepare_thread();
        prepare_thread();
        assert!(PREPARED.get());
    }
}
