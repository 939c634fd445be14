//! Completion counting: the caller of a phase waits on a [`CountLatch`] until
//! every worker it handed the phase to has finished.
//!
//! # Memory ordering
//!
//! The counter is the only thing that tells the caller a worker is done, so it
//! must also carry everything that worker wrote during the phase (results in
//! per-worker slots, stored panics, bins) back to the caller, and it must
//! mark the last moment the worker touches the phase's closure, which lives
//! on the caller's stack and dies when the phase returns.
//!
//! - [`reset`](CountLatch::reset) stores the worker count with `Relaxed`: the
//!   caller resets before it publishes the phase under the pool's slot mutex,
//!   and a worker reads the phase under that same mutex before it can count
//!   down, so the mutex orders the reset before every decrement.
//! - [`count_down`](CountLatch::count_down) is a `Release` read-modify-write,
//!   executed after the worker's last access to the phase's closure and data.
//! - [`wait`](CountLatch::wait) returns only after an `Acquire` load has read
//!   zero. Read-modify-writes extend a release sequence, so the load that
//!   reads the final zero synchronizes with *every* worker's decrement, not
//!   only the last one's: all their writes happen before the caller returns.
//!
//! No wake-up is lost: the waiter re-checks the counter while it holds the
//! latch's mutex and parks atomically with releasing it, and the last worker
//! takes that mutex before it notifies. A stale notification from an earlier
//! phase only causes a spurious wake, after which the waiter re-checks.

use std::sync::atomic::{AtomicUsize, Ordering};

use crossbeam_utils::CachePadded;
use parking_lot::{Condvar, Mutex};

use crate::sleep;

/// Counts the workers of a phase that have not finished yet.
#[derive(Debug, Default)]
pub(crate) struct CountLatch {
    /// Workers still running the current phase. Padded: every worker writes it
    /// at the end of a phase while the caller spins on it.
    remaining: CachePadded<AtomicUsize>,
    /// Held by the waiter while it checks `remaining` and parks, and by the
    /// last worker while it notifies.
    lock: Mutex<()>,
    /// The waiter parks here.
    done: Condvar,
}

impl CountLatch {
    /// Arms the latch for `count` workers. Must not be called while a previous
    /// count is still running down.
    pub(crate) fn reset(&self, count: usize) {
        debug_assert_eq!(
            self.remaining.load(Ordering::Relaxed),
            0,
            "CountLatch::reset while workers of the previous phase are still running"
        );
        self.remaining.store(count, Ordering::Relaxed);
    }

    /// Records that one worker has finished. The worker must not touch the
    /// phase's closure or data after this call.
    pub(crate) fn count_down(&self) {
        let before = self.remaining.fetch_sub(1, Ordering::Release);
        debug_assert!(before > 0, "CountLatch::count_down below zero");
        if before == 1 {
            // Taking the lock orders this notification after the waiter's
            // check-then-park, so the wake-up cannot fall between the two.
            let _guard = self.lock.lock();
            self.done.notify_one();
        }
    }

    /// Whether every worker has counted down (an `Acquire` load).
    pub(crate) fn is_done(&self) -> bool {
        self.remaining.load(Ordering::Acquire) == 0
    }

    /// Blocks until every worker has counted down: spins briefly (if `spin`),
    /// then parks.
    pub(crate) fn wait(&self, spin: bool) {
        if sleep::spin_until(spin, || self.is_done()) {
            return;
        }
        let mut guard = self.lock.lock();
        while !self.is_done() {
            self.done.wait(&mut guard);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn a_zero_count_is_done_at_once() {
        let latch = CountLatch::default();
        latch.reset(0);
        latch.wait(true);
        assert!(latch.is_done());
    }

    #[test]
    fn wait_returns_after_every_count_down() {
        for _ in 0..50 {
            let latch = Arc::new(CountLatch::default());
            latch.reset(3);
            let handles: Vec<_> = (0..3)
                .map(|_| {
                    let latch = Arc::clone(&latch);
                    std::thread::spawn(move || latch.count_down())
                })
                .collect();
            latch.wait(true);
            assert!(latch.is_done());
            for handle in handles {
                handle.join().unwrap();
            }
        }
    }
}
