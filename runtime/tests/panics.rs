//! Panics inside phases: the caller sees the panic after the phase ends, the
//! pool keeps working, nothing hangs.

mod common;

use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use common::INTENTIONAL;
use kdray_runtime::{TaskContext, TaskPool, WorkerPool};

const LIMIT: Duration = Duration::from_secs(60);

/// Runs `phase` and returns the message of the panic it must raise.
fn expect_panic(phase: impl FnOnce()) -> String {
    let payload = panic::catch_unwind(AssertUnwindSafe(phase)).expect_err("the phase must panic");
    common::panic_message(&*payload)
}

/// A phase that must work after a panic.
fn check_pool_works(pool: &WorkerPool) {
    let visited = AtomicUsize::new(0);
    pool.for_each_slice(1000, |_, range| {
        visited.fetch_add(range.len(), Ordering::Relaxed);
    });
    assert_eq!(visited.into_inner(), 1000);
    let sum = pool.map_reduce(100, |_, r| r.sum::<usize>(), |a, b| a + b);
    assert_eq!(sum, 4950);
}

#[test]
fn a_panicking_slice_reaches_the_caller() {
    common::quiet_intentional_panics();
    common::within(LIMIT, || {
        for threads in [1, 2, 4] {
            let pool = WorkerPool::new(threads).unwrap();
            for panicking in 0..threads {
                let finished = AtomicUsize::new(0);
                let message = expect_panic(|| {
                    pool.for_each_slice(64, |worker, _| {
                        if worker == panicking {
                            panic!("{INTENTIONAL} on worker {worker}");
                        }
                        finished.fetch_add(1, Ordering::Relaxed);
                    });
                });
                assert_eq!(message, format!("{INTENTIONAL} on worker {panicking}"));
                // The phase still ran to its end on the other workers.
                assert_eq!(finished.into_inner(), threads - 1);
                check_pool_works(&pool);
            }
        }
    });
}

#[test]
fn every_worker_panicking_raises_one_of_them() {
    common::quiet_intentional_panics();
    common::within(LIMIT, || {
        let pool = WorkerPool::new(4).unwrap();
        for _ in 0..20 {
            let message =
                expect_panic(|| pool.broadcast(|worker| panic!("{INTENTIONAL} {worker}")));
            assert!(message.starts_with(INTENTIONAL), "{message}");
            check_pool_works(&pool);
        }
    });
}

#[test]
fn a_panicking_map_or_reduce_reaches_the_caller() {
    common::quiet_intentional_panics();
    common::within(LIMIT, || {
        for threads in [1, 3] {
            let pool = WorkerPool::new(threads).unwrap();
            let message = expect_panic(|| {
                pool.map_reduce(
                    10,
                    |worker, _| {
                        if worker == threads - 1 {
                            panic!("{INTENTIONAL} in map")
                        } else {
                            1
                        }
                    },
                    |a, b| a + b,
                );
            });
            assert_eq!(message, format!("{INTENTIONAL} in map"));
            check_pool_works(&pool);
            if threads > 1 {
                let message = expect_panic(|| {
                    pool.map_reduce(
                        10,
                        |_, _| 1,
                        |_, _| -> i32 { panic!("{INTENTIONAL} in reduce") },
                    );
                });
                assert_eq!(message, format!("{INTENTIONAL} in reduce"));
                check_pool_works(&pool);
            }
        }
    });
}

#[test]
fn a_panicking_task_ends_the_phase_and_empties_the_pool() {
    common::quiet_intentional_panics();
    common::within(LIMIT, || {
        /// A binary tree of depth 14; the task with id `bad` panics.
        fn task(
            ctx: &TaskContext<'_, (u32, u32)>,
            (depth, id): (u32, u32),
            bad: u32,
            ran: &AtomicUsize,
        ) {
            ran.fetch_add(1, Ordering::Relaxed);
            if id == bad {
                panic!("{INTENTIONAL} in task {id}");
            }
            if depth < 14 {
                for child in [2 * id + 1, 2 * id + 2] {
                    if let Err(t) = ctx.try_push((depth + 1, child)) {
                        task(ctx, t, bad, ran);
                    }
                }
            }
        }
        let tasks = TaskPool::new();
        for threads in [1, 2, 4] {
            let pool = WorkerPool::new(threads).unwrap();
            for bad in [0, 1, 500, 20_000] {
                let ran = AtomicUsize::new(0);
                tasks.try_push((0, 0)).unwrap();
                let message =
                    expect_panic(|| pool.run_tasks(&tasks, |ctx, t| task(ctx, t, bad, &ran)));
                assert_eq!(
                    message,
                    format!("{INTENTIONAL} in task {bad}"),
                    "threads {threads}"
                );
                assert!(tasks.is_empty(), "the queued tasks were dropped");
                assert!(ran.into_inner() < (1 << 15));

                // The same pool and task pool run the next phase in full.
                let ran = AtomicUsize::new(0);
                tasks.try_push((0, 0)).unwrap();
                pool.run_tasks(&tasks, |ctx, t| task(ctx, t, u32::MAX, &ran));
                assert_eq!(ran.into_inner(), (1 << 15) - 1);
                check_pool_works(&pool);
            }
        }
    });
}

#[test]
fn dropped_tasks_are_dropped_once() {
    common::quiet_intentional_panics();
    common::within(LIMIT, || {
        /// Counts its drops.
        struct Token<'a>(&'a AtomicUsize);
        impl Drop for Token<'_> {
            fn drop(&mut self) {
                self.0.fetch_add(1, Ordering::Relaxed);
            }
        }
        let pool = WorkerPool::new(2).unwrap();
        let drops = AtomicUsize::new(0);
        let tasks = TaskPool::new();
        for _ in 0..200 {
            assert!(tasks.try_push(Token(&drops)).is_ok());
        }
        let message = expect_panic(|| {
            pool.run_tasks(&tasks, |_, _token| panic!("{INTENTIONAL} with a token"))
        });
        assert!(message.starts_with(INTENTIONAL));
        assert_eq!(
            drops.load(Ordering::Relaxed),
            200,
            "every task dropped exactly once, run or not"
        );
        assert!(tasks.is_empty());
    });
}
