//! Task phases: a fork-join tree of more than a million tasks through a
//! 256-entry pool, exactly-once execution, the bounded ring.

mod common;

use std::ops::Range;
use std::sync::atomic::{AtomicU64, AtomicU8, Ordering};
use std::time::Duration;

use kdray_runtime::{Error, TaskContext, TaskPool, WorkerPool};

const LIMIT: Duration = Duration::from_secs(60);

/// Leaves of the fork-join tree: a binary tree over `0..LEAVES` split down to
/// single indices has `2 * LEAVES - 1` tasks.
const LEAVES: usize = 1 << 19;

/// Runs the fork-join tree over `0..LEAVES` (each task one range; ranges of
/// one index are leaves) and checks every task ran exactly once.
fn fork_join_tree(pool: &WorkerPool, tasks: &TaskPool<Range<usize>>) {
    let visits: Vec<AtomicU8> = (0..LEAVES).map(|_| AtomicU8::new(0)).collect();
    let task_count = AtomicU64::new(0);
    let inline_count = AtomicU64::new(0);
    let leaf_sum = AtomicU64::new(0);

    /// Splits `range` in half until it is one index; the right halves go to
    /// the pool, or are processed here when it is full.
    fn run(
        ctx: &TaskContext<'_, Range<usize>>,
        range: Range<usize>,
        visits: &[AtomicU8],
        task_count: &AtomicU64,
        inline_count: &AtomicU64,
        leaf_sum: &AtomicU64,
    ) {
        task_count.fetch_add(1, Ordering::Relaxed);
        if range.len() == 1 {
            visits[range.start].fetch_add(1, Ordering::Relaxed);
            leaf_sum.fetch_add(range.start as u64, Ordering::Relaxed);
            return;
        }
        let mid = range.start + range.len() / 2;
        if let Err(right) = ctx.try_push(mid..range.end) {
            inline_count.fetch_add(1, Ordering::Relaxed);
            run(ctx, right, visits, task_count, inline_count, leaf_sum);
        }
        run(
            ctx,
            range.start..mid,
            visits,
            task_count,
            inline_count,
            leaf_sum,
        );
    }

    tasks.try_push(0..LEAVES).unwrap();
    pool.run_tasks(tasks, |ctx, range| {
        run(ctx, range, &visits, &task_count, &inline_count, &leaf_sum)
    });

    let n = LEAVES as u64;
    assert_eq!(
        task_count.into_inner(),
        2 * n - 1,
        "every task runs exactly once"
    );
    assert_eq!(leaf_sum.into_inner(), n * (n - 1) / 2);
    assert!(visits.iter().all(|v| v.load(Ordering::Relaxed) == 1));
    assert!(tasks.is_empty());
}

#[test]
fn a_million_task_fork_join_through_256_entries() {
    common::within(LIMIT, || {
        let tasks = TaskPool::new();
        assert_eq!(tasks.capacity(), 256);
        for threads in [1, 2, 4] {
            let pool = WorkerPool::new(threads).unwrap();
            let before: u64 = (0..threads).map(|w| pool.tasks_run(w)).sum();
            fork_join_tree(&pool, &tasks);
            // The same task pool, again: it is reusable.
            fork_join_tree(&pool, &tasks);
            let after: u64 = (0..threads).map(|w| pool.tasks_run(w)).sum();
            // Tasks popped from the pool, not the inline recursion, are counted.
            assert!(after - before >= 2, "threads {threads}: tasks_run {after}");
        }
    });
}

#[test]
fn a_full_pool_gives_the_task_back() {
    let tasks = TaskPool::new();
    for i in 0..256u32 {
        assert_eq!(tasks.try_push(i), Ok(()));
    }
    assert_eq!(tasks.len(), 256);
    assert_eq!(
        tasks.try_push(256),
        Err(256),
        "the 257th push fails and returns the task"
    );
    assert_eq!(tasks.try_pop(), Some(0));
    assert_eq!(tasks.try_push(256), Ok(()));

    let small = TaskPool::with_capacity(1).unwrap();
    small.try_push("a").unwrap();
    assert_eq!(small.try_push("b"), Err("b"));
    assert!(matches!(
        TaskPool::<u8>::with_capacity(0),
        Err(Error::Capacity { requested: 0 })
    ));
    assert_eq!(
        TaskPool::<u8>::default().capacity(),
        TaskPool::<u8>::DEFAULT_CAPACITY
    );
}

#[test]
fn an_empty_task_pool_ends_the_phase_at_once() {
    common::within(LIMIT, || {
        for threads in [1, 2, 5] {
            let pool = WorkerPool::new(threads).unwrap();
            let tasks = TaskPool::<u32>::new();
            for _ in 0..100 {
                pool.run_tasks(&tasks, |_, _| unreachable!("no task was pushed"));
            }
        }
    });
}

#[test]
fn a_flat_batch_of_tasks_is_spread_over_the_workers() {
    common::within(LIMIT, || {
        let pool = WorkerPool::new(3).unwrap();
        let tasks = TaskPool::with_capacity(64).unwrap();
        let sum = AtomicU64::new(0);
        for round in 0..50u64 {
            for i in 0..64 {
                tasks.try_push(round * 64 + i).unwrap();
            }
            pool.run_tasks(&tasks, |ctx, value| {
                assert!(ctx.worker() < 3);
                sum.fetch_add(value, Ordering::Relaxed);
            });
        }
        let n = 50 * 64;
        assert_eq!(sum.into_inner(), n * (n - 1) / 2);
        let total: u64 = (0..3).map(|w| pool.tasks_run(w)).sum();
        assert_eq!(total, n);
    });
}

#[test]
fn tasks_may_push_many_children_and_wait_for_none() {
    common::within(LIMIT, || {
        // Each task of depth d < 6 pushes 4 children; pushes that fail run
        // inline. 4^0 + ... + 4^6 tasks in all.
        let pool = WorkerPool::new(4).unwrap();
        let tasks = TaskPool::with_capacity(8).unwrap();
        let count = AtomicU64::new(0);
        fn task(ctx: &TaskContext<'_, u32>, depth: u32, count: &AtomicU64) {
            count.fetch_add(1, Ordering::Relaxed);
            if depth < 6 {
                for _ in 0..4 {
                    if let Err(child) = ctx.try_push(depth + 1) {
                        task(ctx, child, count);
                    }
                }
            }
        }
        tasks.try_push(0).unwrap();
        pool.run_tasks(&tasks, |ctx, depth| task(ctx, depth, &count));
        assert_eq!(
            count.into_inner(),
            (0..=6).map(|d| 4u64.pow(d)).sum::<u64>()
        );
    });
}
