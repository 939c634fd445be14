//! Detects a phase started from inside a phase of the same pool.
//!
//! Phases do not nest: the pool's workers are all busy with the outer phase,
//! and the outer caller holds the phase lock, so an inner phase would wait
//! forever. Instead of deadlocking, [`enter`] panics with a message that says
//! what happened. Each thread keeps a small stack of the pools whose phase it
//! is running: a caller pushes its pool for the length of a phase, and a
//! worker thread pushes its own pool for its whole life.

use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

/// How many nested pools (of different ids) a thread tracks; deeper entries
/// are counted but not checked.
const TRACKED: usize = 8;

thread_local! {
    /// The ids of the pools this thread is in a phase of, innermost last.
    static ACTIVE: Cell<[u64; TRACKED]> = const { Cell::new([0; TRACKED]) };
    /// How many entries of `ACTIVE` are in use (may exceed `TRACKED`).
    static DEPTH: Cell<usize> = const { Cell::new(0) };
}

/// A fresh pool id; 0 is never returned.
pub(crate) fn next_pool_id() -> u64 {
    static NEXT: AtomicU64 = AtomicU64::new(1);
    NEXT.fetch_add(1, Ordering::Relaxed)
}

/// Marks this thread as inside a phase of pool `id` until the returned guard
/// is dropped.
///
/// # Panics
///
/// If this thread is already inside a phase of pool `id` (as its caller or as
/// one of its workers).
pub(crate) fn enter(id: u64) -> Entry {
    let depth = DEPTH.get();
    let active = ACTIVE.get();
    if active[..depth.min(TRACKED)].contains(&id) {
        panic!(
            "kdray-runtime: a WorkerPool phase was started from inside a phase of the same pool; \
             phases do not nest (do the inner work inline, or push it as a task)"
        );
    }
    if depth < TRACKED {
        let mut active = active;
        active[depth] = id;
        ACTIVE.set(active);
    }
    DEPTH.set(depth + 1);
    Entry {
        _not_send: std::marker::PhantomData,
    }
}

/// Keeps this thread marked as inside a phase; dropping it (also while
/// unwinding) removes the mark.
#[must_use = "the mark is removed when the entry is dropped"]
pub(crate) struct Entry {
    /// The mark belongs to the thread that made it.
    _not_send: std::marker::PhantomData<*const ()>,
}

impl Drop for Entry {
    fn drop(&mut self) {
        let depth = DEPTH.get();
        debug_assert!(depth > 0, "reentry::Entry dropped with no phase entered");
        DEPTH.set(depth - 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn different_pools_may_nest_the_same_may_not() {
        let (a, b) = (next_pool_id(), next_pool_id());
        let outer = enter(a);
        let inner = enter(b);
        let again = std::panic::catch_unwind(|| enter(a));
        assert!(again.is_err());
        drop(inner);
        drop(outer);
        // Leaving the phase makes the pool enterable again.
        drop(enter(a));
        assert_eq!(DEPTH.get(), 0);
    }

    #[test]
    fn deep_nesting_beyond_the_tracked_depth_is_counted() {
        let ids: Vec<u64> = (0..TRACKED + 3).map(|_| next_pool_id()).collect();
        let entries: Vec<Entry> = ids.iter().map(|&id| enter(id)).collect();
        assert_eq!(DEPTH.get(), TRACKED + 3);
        drop(entries);
        assert_eq!(DEPTH.get(), 0);
    }
}
