//! The thread runtime of kdray: a fixed worker pool, a bounded task pool and
//! chunk allocators, as the parallel kd-tree builder of Shevtsov, Soupikov and
//! Kapustin (Eurographics 2007) schedules its work. Nothing here knows about
//! graphics.
//!
//! - [`WorkerPool`]: `threads - 1` OS threads spawned once, parked when idle,
//!   plus the calling thread as worker 0. It runs *phases*: a data-parallel
//!   split of a range ([`for_each_slice`](WorkerPool::for_each_slice),
//!   [`map_reduce`](WorkerPool::map_reduce)), a call on every worker
//!   ([`broadcast`](WorkerPool::broadcast)), and a task phase
//!   ([`run_tasks`](WorkerPool::run_tasks)) driven by a [`TaskPool`].
//!   Starting a phase allocates nothing.
//! - [`TaskPool`]: a fixed ring of tasks (256 by default) behind one lock.
//!   [`try_push`](TaskPool::try_push) fails when the ring is full, and the
//!   caller then does the work itself; a task phase ends when the ring is
//!   empty and no worker holds a task.
//! - [`ChunkStack`] and [`ChunkPool`]: per-worker memory in large chunks that
//!   are kept across frames, so a rebuild after the first frame makes no heap
//!   allocation; a [`ChunkReserve`] shares pools' chunks between workers, so
//!   that they follow the work.
//! - [`prefetch`]: ask for a value's cache line ahead of a loop that will
//!   read it through an index.
//! - The builder's SIMD kernels, with AVX2 where the CPU has it:
//!   [`count_sides`] (a node's candidate planes against its boxes),
//!   [`cheapest_planes`] (those counts costed by the surface-area
//!   heuristic, the cheapest plane kept), [`cheapest_bin_planes`] (the same
//!   over min-max bins), [`truncate4`], [`triangle_bounds`] (a triangle's
//!   box in three loads, for the passes that read a mesh's boxes from its
//!   triangles).
//!
//! A fork-join sum over a binary tree of ranges, and a data-parallel sum:
//!
//! ```
//! use kdray_runtime::{TaskPool, WorkerPool};
//! use std::ops::Range;
//! use std::sync::atomic::{AtomicU64, Ordering};
//!
//! let pool = WorkerPool::new(2)?;
//!
//! // Data-parallel: each worker sums its own slice; partial sums are folded
//! // in worker order.
//! let values: Vec<u64> = (1..=1000).collect();
//! let total = pool.map_reduce(values.len(), |_, range| values[range].iter().sum::<u64>(), |a, b| a + b);
//! assert_eq!(total, 500_500);
//!
//! // Task phase: split ranges in half, push the right half, keep the left.
//! let tasks: TaskPool<Range<u64>> = TaskPool::new();
//! tasks.try_push(1..1001).unwrap();
//! let sum = AtomicU64::new(0);
//! pool.run_tasks(&tasks, |ctx, mut range| {
//!     while range.end - range.start > 8 {
//!         let mid = range.start + (range.end - range.start) / 2;
//!         match ctx.try_push(mid..range.end) {
//!             Ok(()) => range.end = mid,
//!             Err(right) => {
//!                 // The pool is full: do the right half here too.
//!                 sum.fetch_add(right.sum::<u64>(), Ordering::Relaxed);
//!                 range.end = mid;
//!             }
//!         }
//!     }
//!     sum.fetch_add(range.sum::<u64>(), Ordering::Relaxed);
//! });
//! assert_eq!(sum.into_inner(), 500_500);
//! # Ok::<(), kdray_runtime::Error>(())
//! ```

// Every `pub` item is part of the public face; the rest says `pub(crate)`.
#![warn(unreachable_pub)]

mod arena;
mod counting;
mod error;
mod lanes;
mod latch;
mod planes;
mod pool;
mod prefetch;
mod reentry;
mod sleep;
mod stack;
mod tasks;

pub use arena::{ChunkPool, ChunkReserve, ChunkStack, Span};
pub use counting::CountingAllocator;
pub use error::Error;
pub use lanes::{count_sides, triangle_bounds, truncate4, truncate4_shl, Splat8};
pub use planes::{
    cheapest_bin_planes, cheapest_planes, AxisPlaneCost, BinBests, BinPlaneCosts, CheapestPlane,
};
pub use pool::WorkerPool;
pub use prefetch::prefetch;
pub use stack::FixedStack;
pub use tasks::{TaskContext, TaskPool};

use std::ops::Range;

/// The most workers a [`WorkerPool`] may have.
pub const MAX_THREADS: usize = 1024;

/// The machine's hardware threads ([`std::thread::available_parallelism`],
/// 1 if that is unknown).
pub fn hardware_threads() -> usize {
    std::thread::available_parallelism().map_or(1, usize::from)
}

/// The worker count a `threads` setting means: `0` is every hardware thread
/// ([`hardware_threads`], at most [`MAX_THREADS`]); any other count is
/// itself (checked against [`MAX_THREADS`] where a pool is made).
///
/// ```
/// use kdray_runtime::{hardware_threads, resolve_threads};
/// assert_eq!(resolve_threads(3), 3);
/// assert_eq!(resolve_threads(0), hardware_threads().min(kdray_runtime::MAX_THREADS));
/// ```
pub fn resolve_threads(threads: usize) -> usize {
    match threads {
        0 => hardware_threads().min(MAX_THREADS),
        n => n,
    }
}

/// Part `index` of the equal, contiguous partition of `0..len` into `parts`
/// ranges: the ranges follow each other in order, cover `0..len` exactly, and
/// their sizes differ by at most one (the first `len % parts` are one longer).
/// Ranges are empty when `len < parts`.
///
/// ```
/// use kdray_runtime::slice_range;
///
/// let parts: Vec<_> = (0..3).map(|i| slice_range(10, 3, i)).collect();
/// assert_eq!(parts, [0..4, 4..7, 7..10]);
/// assert_eq!(slice_range(1, 2, 1), 1..1);
/// ```
///
/// # Panics
///
/// If `parts == 0` or `index >= parts`.
pub fn slice_range(len: usize, parts: usize, index: usize) -> Range<usize> {
    assert!(
        index < parts,
        "slice_range: part {index} of {parts} does not exist"
    );
    let (base, longer) = (len / parts, len % parts);
    let start = index * base + index.min(longer);
    let end = start + base + usize::from(index < longer);
    start..end
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slice_range_partitions_in_order() {
        for len in [0, 1, 2, 3, 7, 64, 1000, 1001] {
            for parts in [1, 2, 3, 4, 7, 16, 1500] {
                let mut next = 0;
                let (mut smallest, mut largest) = (usize::MAX, 0);
                for index in 0..parts {
                    let range = slice_range(len, parts, index);
                    assert_eq!(range.start, next, "len {len} parts {parts} index {index}");
                    assert!(range.start <= range.end);
                    next = range.end;
                    smallest = smallest.min(range.len());
                    largest = largest.max(range.len());
                }
                assert_eq!(next, len, "len {len} parts {parts}");
                assert!(largest - smallest <= 1, "len {len} parts {parts}");
            }
        }
    }

    #[test]
    fn slice_range_longer_parts_come_first() {
        assert_eq!(slice_range(10, 4, 0), 0..3);
        assert_eq!(slice_range(10, 4, 1), 3..6);
        assert_eq!(slice_range(10, 4, 2), 6..8);
        assert_eq!(slice_range(10, 4, 3), 8..10);
    }

    #[test]
    fn slice_range_huge_len_does_not_overflow() {
        let len = usize::MAX;
        assert_eq!(slice_range(len, 3, 2).end, len);
        assert_eq!(slice_range(len, 1, 0), 0..len);
    }

    #[test]
    #[should_panic(expected = "does not exist")]
    fn slice_range_rejects_zero_parts() {
        let _ = slice_range(5, 0, 0);
    }

    #[test]
    #[should_panic(expected = "part 3 of 3")]
    fn slice_range_rejects_index_past_the_end() {
        let _ = slice_range(5, 3, 3);
    }
}
