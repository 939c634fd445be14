//! Sixteen workers on a two-core machine: every phase kind still finishes
//! (workers park instead of spinning, so the oversubscription costs little).

mod common;

use std::ops::Range;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::time::Duration;

use kdray_runtime::{TaskContext, TaskPool, WorkerPool};

#[test]
fn sixteen_workers_finish_every_phase_kind() {
    common::within(Duration::from_secs(60), || {
        let pool = WorkerPool::new(16).unwrap();
        assert_eq!(pool.threads(), 16);
        let tasks = TaskPool::new();
        for round in 0..40usize {
            let len = 1000 + round * 101;

            let hits = AtomicUsize::new(0);
            pool.broadcast(|_| {
                hits.fetch_add(1, Ordering::Relaxed);
            });
            assert_eq!(hits.into_inner(), 16);

            let visited = AtomicUsize::new(0);
            pool.for_each_slice(len, |_, range| {
                visited.fetch_add(range.len(), Ordering::Relaxed);
            });
            assert_eq!(visited.into_inner(), len);

            let sum = pool.map_reduce(len, |_, r| r.map(|i| i as u64).sum::<u64>(), |a, b| a + b);
            assert_eq!(sum, (len as u64) * (len as u64 - 1) / 2);

            fn split(ctx: &TaskContext<'_, Range<u64>>, mut range: Range<u64>, sum: &AtomicU64) {
                while range.end - range.start > 4 {
                    let mid = range.start + (range.end - range.start) / 2;
                    match ctx.try_push(mid..range.end) {
                        Ok(()) => {}
                        Err(right) => split(ctx, right, sum),
                    }
                    range.end = mid;
                }
                sum.fetch_add(range.sum::<u64>(), Ordering::Relaxed);
            }
            let total = AtomicU64::new(0);
            tasks.try_push(0..len as u64).unwrap();
            pool.run_tasks(&tasks, |ctx, range| split(ctx, range, &total));
            assert_eq!(total.into_inner(), (len as u64) * (len as u64 - 1) / 2);
        }
    });
}
