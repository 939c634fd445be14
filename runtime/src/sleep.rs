//! How an idle thread waits: a short spin, then a park.
//!
//! Every wait in the runtime (a worker between phases, a worker with no task
//! to take, the caller waiting for its workers) first spins with
//! [`crossbeam_utils::Backoff`] for a few microseconds, so back-to-back
//! phases and quick task hand-offs need no futex round trip, and then parks
//! on a `parking_lot::Condvar`, so nothing burns a core while it waits for
//! long.

use std::cell::Cell;
use std::time::Duration;

use crossbeam_utils::Backoff;
use parking_lot::{Condvar, Mutex};

/// Spins with exponential backoff (ending in a few `yield_now`s) until
/// `ready` returns true or the backoff is exhausted; returns the last answer
/// of `ready`.
///
/// `ready` is only a hint read without the lock; the caller confirms it under
/// the lock before it acts, and parks if the spin gave up.
#[inline]
pub(crate) fn spin_until(mut ready: impl FnMut() -> bool) -> bool {
    let backoff = Backoff::new();
    loop {
        if ready() {
            return true;
        }
        if backoff.is_completed() {
            return false;
        }
        backoff.snooze();
    }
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
        assert!(spin_until(|| {
            calls += 1;
            true
        }));
        assert_eq!(calls, 1);
    }

    #[test]
    fn spin_until_gives_up() {
        let mut calls = 0;
        assert!(!spin_until(|| {
            calls += 1;
            false
        }));
        assert!(calls > 1);
    }

    #[test]
    fn prepare_thread_is_idempotent() {
        prepare_thread();
        prepare_thread();
        assert!(PREPARED.get());
    }
}
