//! Many short phases with random task trees on several thread counts, and two
//! callers at once: catches lost wake-ups and termination races, and must end
//! by itself in seconds.

mod common;

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use common::Rng;
use kdray_runtime::{TaskContext, TaskPool, WorkerPool};

const LIMIT: Duration = Duration::from_secs(90);

/// A random task tree: a task with budget `n` spends a little work and
/// splits `n - 1` among 0 to 3 children.
fn random_task(ctx: &TaskContext<'_, (u64, u64)>, (budget, seed): (u64, u64), count: &AtomicU64) {
    count.fetch_add(1, Ordering::Relaxed);
    let mut rng = Rng::new(seed);
    let mut spin = rng.below(64);
    while spin > 0 {
        spin = std::hint::black_box(spin - 1);
    }
    let mut left = budget - 1;
    let children = rng.below(4).min(left);
    for c in 0..children {
        let share = if c + 1 == children {
            left
        } else {
            1 + rng.below(left - (children - c - 1))
        };
        left -= share;
        let child = (share, rng.next_u64());
        if let Err(child) = ctx.try_push(child) {
            random_task(ctx, child, count);
        }
    }
    debug_assert!(children == 0 || left == 0);
}

/// The number of tasks a tree of `budget` runs: exactly `budget` when every
/// budget is handed down, which the splitting guarantees unless a task has no
/// children (then the rest of its budget is dropped). Computed by a
/// sequential replay.
fn sequential_count(budget: u64, seed: u64) -> u64 {
    let mut rng = Rng::new(seed);
    let _spin = rng.below(64);
    let mut left = budget - 1;
    let children = rng.below(4).min(left);
    let mut total = 1;
    for c in 0..children {
        let share = if c + 1 == children {
            left
        } else {
            1 + rng.below(left - (children - c - 1))
        };
        left -= share;
        total += sequential_count(share, rng.next_u64());
    }
    total
}

#[test]
fn many_short_phases_with_random_task_trees() {
    common::within(LIMIT, || {
        let mut rng = Rng::new(7);
        for threads in [1, 2, 3, 4, 8] {
            let pool = WorkerPool::new(threads).unwrap();
            let tasks = TaskPool::with_capacity(1 + rng.below(32) as usize).unwrap();
            for phase in 0..3000 {
                match phase % 4 {
                    0 | 1 => {
                        let (budget, seed) = (1 + rng.below(300), rng.next_u64());
                        let count = AtomicU64::new(0);
                        tasks.try_push((budget, seed)).unwrap();
                        pool.run_tasks(&tasks, |ctx, task| random_task(ctx, task, &count));
                        assert_eq!(
                            count.into_inner(),
                            sequential_count(budget, seed),
                            "threads {threads} phase {phase}"
                        );
                        assert!(tasks.is_empty());
                    }
                    2 => {
                        let len = rng.below(5000) as usize;
                        let sum = pool.map_reduce(
                            len,
                            |_, r| r.map(|i| i as u64).sum::<u64>(),
                            |a, b| a + b,
                        );
                        assert_eq!(sum, (len as u64) * (len as u64).saturating_sub(1) / 2);
                    }
                    _ => {
                        let hits = AtomicU64::new(0);
                        pool.broadcast(|_| {
                            hits.fetch_add(1, Ordering::Relaxed);
                        });
                        assert_eq!(hits.into_inner(), threads as u64);
                    }
                }
            }
        }
    });
}

#[test]
fn tiny_task_pools_under_contention() {
    common::within(LIMIT, || {
        // Capacity 1 and many workers: pushes fail constantly and workers park
        // and wake all the time.
        let pool = WorkerPool::new(6).unwrap();
        let tasks = TaskPool::with_capacity(1).unwrap();
        let mut rng = Rng::new(99);
        for _ in 0..2000 {
            let (budget, seed) = (1 + rng.below(2000), rng.next_u64());
            let count = AtomicU64::new(0);
            tasks.try_push((budget, seed)).unwrap();
            pool.run_tasks(&tasks, |ctx, task| random_task(ctx, task, &count));
            assert_eq!(count.into_inner(), sequential_count(budget, seed));
        }
    });
}

#[test]
fn two_callers_run_task_phases_on_one_pool() {
    common::within(LIMIT, || {
        let pool = Arc::new(WorkerPool::new(3).unwrap());
        let callers: Vec<_> = (0..2u64)
            .map(|caller| {
                let pool = Arc::clone(&pool);
                std::thread::spawn(move || {
                    // Each caller has its own task pool.
                    let tasks = TaskPool::with_capacity(16).unwrap();
                    let mut rng = Rng::new(1000 + caller);
                    for _ in 0..2000 {
                        let (budget, seed) = (1 + rng.below(500), rng.next_u64());
                        let count = AtomicU64::new(0);
                        tasks.try_push((budget, seed)).unwrap();
                        pool.run_tasks(&tasks, |ctx, task| random_task(ctx, task, &count));
                        assert_eq!(count.into_inner(), sequential_count(budget, seed));
                        pool.for_each_slice(100, |_, _| {});
                    }
                })
            })
            .collect();
        for caller in callers {
            caller.join().unwrap();
        }
    });
}

#[test]
fn pools_created_and_dropped_in_a_loop() {
    common::within(LIMIT, || {
        let mut rng = Rng::new(5);
        for _ in 0..200 {
            let threads = 1 + rng.below(6) as usize;
            let pool = WorkerPool::new(threads).unwrap();
            let tasks = TaskPool::new();
            let count = AtomicU64::new(0);
            tasks.try_push((50, rng.next_u64())).unwrap();
            pool.run_tasks(&tasks, |ctx, task| random_task(ctx, task, &count));
            assert!(count.into_inner() >= 1);
        }
    });
}
