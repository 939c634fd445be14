//! Microbenchmarks of the thread runtime (`kdray-runtime`): task pool
//! throughput, fork-join overhead against the same work done sequentially,
//! phase dispatch latency, and a data-parallel sum over 100M `f32`.
//!
//! `cargo bench --bench runtime` prints markdown tables. Every timed figure
//! is the median of several runs; every parallel result is checked against
//! the sequential reference before it is timed. Runs in well under a minute
//! on two cores.

use std::hint::black_box;
use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

use kdray::metrics::{median_time, ms};
use kdray_runtime::{TaskContext, TaskPool, WorkerPool};

/// The thread counts to report: 1, 2 and the machine's parallelism.
fn thread_counts() -> Vec<usize> {
    let available = kdray_runtime::hardware_threads();
    let mut counts = vec![1, 2, available];
    counts.sort_unstable();
    counts.dedup();
    counts
}

// ---------------------------------------------------------------------------
// Task pool throughput

/// Raw ring operations on one thread: a push and a pop per iteration.
fn ring_ops_per_second() -> f64 {
    const OPS: u64 = 4_000_000;
    let tasks = TaskPool::<u64>::new();
    let time = median_time(5, || {
        let mut sum = 0u64;
        for i in 0..OPS {
            tasks.try_push(i).unwrap();
            sum = sum.wrapping_add(tasks.try_pop().unwrap());
        }
        sum
    })
    .0;
    OPS as f64 / time.as_secs_f64()
}

/// `CHAINS` task chains of `LENGTH` tasks each: every task pushes its
/// successor, so the pool never fills and every task goes through a push
/// and a pop. Returns tasks per second.
fn chain_tasks_per_second(pool: &WorkerPool) -> f64 {
    const CHAINS: u32 = 8;
    const LENGTH: u32 = 100_000;
    let tasks = TaskPool::<u32>::new();
    let count = AtomicU64::new(0);
    let run = || {
        count.store(0, Ordering::Relaxed);
        for _ in 0..CHAINS {
            tasks.try_push(LENGTH - 1).unwrap();
        }
        pool.run_tasks(&tasks, |ctx, mut left| {
            count.fetch_add(1, Ordering::Relaxed);
            // Push the successor; should the pool be full, run it here.
            while left > 0 {
                match ctx.try_push(left - 1) {
                    Ok(()) => break,
                    Err(next) => {
                        count.fetch_add(1, Ordering::Relaxed);
                        left = next;
                    }
                }
            }
        });
    };
    run();
    assert_eq!(
        count.load(Ordering::Relaxed),
        u64::from(CHAINS * LENGTH),
        "every chain task ran"
    );
    let time = median_time(5, run).0;
    f64::from(CHAINS * LENGTH) / time.as_secs_f64()
}

// ---------------------------------------------------------------------------
// Fork-join against sequential

/// The work of one leaf: a dependent chain of `grain` floating-point
/// multiply-adds (which the compiler may not reassociate or fold).
#[inline(never)]
fn leaf_work(seed: usize, grain: u32) -> u64 {
    let mut x = seed as f64 * 1e-9 + 1.0;
    for _ in 0..grain {
        x = x * 0.999_999 + 1e-6;
    }
    x.to_bits() >> 20
}

/// The fork-join tree, sequentially: split `range` in halves down to single
/// leaves.
fn tree_sequential(range: Range<usize>, grain: u32) -> u64 {
    if range.len() == 1 {
        return leaf_work(range.start, grain);
    }
    let mid = range.start + range.len() / 2;
    tree_sequential(range.start..mid, grain).wrapping_add(tree_sequential(mid..range.end, grain))
}

/// The same tree as tasks: each split offers its right half to the pool
/// (running it inline when the pool is full) and goes on with the left.
fn tree_task(
    ctx: &TaskContext<'_, Range<usize>>,
    mut range: Range<usize>,
    grain: u32,
    sum: &AtomicU64,
) {
    let mut local = 0u64;
    while range.len() > 1 {
        let mid = range.start + range.len() / 2;
        if let Err(right) = ctx.try_push(mid..range.end) {
            local = local.wrapping_add(tree_sequential(right, grain));
        }
        range.end = mid;
    }
    local = local.wrapping_add(leaf_work(range.start, grain));
    sum.fetch_add(local, Ordering::Relaxed);
}

/// Runs the tree on `pool` and returns its checksum.
fn tree_parallel(
    pool: &WorkerPool,
    tasks: &TaskPool<Range<usize>>,
    leaves: usize,
    grain: u32,
) -> u64 {
    let sum = AtomicU64::new(0);
    tasks.try_push(0..leaves).unwrap();
    pool.run_tasks(tasks, |ctx, range| tree_task(ctx, range, grain, &sum));
    sum.into_inner()
}

// ---------------------------------------------------------------------------
// Data-parallel sum

/// A vectorizable sum with 16 independent accumulators.
fn sum_f32(values: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 16];
    let chunks = values.chunks_exact(16);
    let rest: f32 = chunks.remainder().iter().sum();
    for chunk in chunks {
        for (lane, &v) in lanes.iter_mut().zip(chunk) {
            *lane += v;
        }
    }
    lanes.iter().sum::<f32>() + rest
}

fn main() {
    let counts = thread_counts();
    let pools: Vec<WorkerPool> = counts
        .iter()
        .map(|&t| WorkerPool::new(t).expect("worker pool"))
        .collect();
    println!("# kdray-runtime benchmarks");
    println!();
    println!(
        "{} hardware threads; median of 5 to 11 runs; the calling thread is worker 0.",
        kdray_runtime::hardware_threads()
    );

    // Task pool throughput.
    println!();
    println!("## Task pool throughput");
    println!();
    println!("| workload | threads | tasks/s |");
    println!("|---|---:|---:|");
    println!(
        "| ring push + pop, one thread, no phase | 1 | {:.1} M |",
        ring_ops_per_second() / 1e6
    );
    for pool in &pools {
        let rate = chain_tasks_per_second(pool);
        println!(
            "| 8 task chains (push successor, pop) | {} | {:.2} M |",
            pool.threads(),
            rate / 1e6
        );
    }

    // Phase dispatch latency.
    println!();
    println!("## Phase dispatch (an empty phase, back to back)");
    println!();
    println!("| phase | threads | µs per phase |");
    println!("|---|---:|---:|");
    let oversubscribed = WorkerPool::new(16).expect("worker pool");
    for pool in pools.iter().chain([&oversubscribed]) {
        const PHASES: u32 = 2000;
        let time = median_time(5, || {
            for _ in 0..PHASES {
                pool.broadcast(|worker| {
                    black_box(worker);
                });
            }
        })
        .0;
        println!(
            "| broadcast | {} | {:.2} |",
            pool.threads(),
            ms(time) * 1e3 / f64::from(PHASES)
        );
        let tasks = TaskPool::<u32>::new();
        let time = median_time(5, || {
            for _ in 0..PHASES {
                tasks.try_push(1).unwrap();
                pool.run_tasks(&tasks, |_, task| {
                    black_box(task);
                });
            }
        })
        .0;
        println!(
            "| run_tasks, one task | {} | {:.2} |",
            pool.threads(),
            ms(time) * 1e3 / f64::from(PHASES)
        );
    }
    drop(oversubscribed);

    // Fork-join overhead.
    println!();
    println!("## Fork-join tree against the same work sequentially");
    println!();
    println!("Binary tree of range splits down to single leaves; each split offers its right half to a 256-entry task pool.");
    println!();
    println!("| leaves | work per leaf | sequential ms | threads | fork-join ms | overhead | speedup | tasks taken per worker |");
    println!("|---:|---:|---:|---:|---:|---:|---:|---|");
    let tasks = TaskPool::new();
    for (leaves, grain) in [(1usize << 12, 4096u32), (1 << 17, 64)] {
        let reference = tree_sequential(0..leaves, grain);
        let sequential = median_time(7, || tree_sequential(black_box(0..leaves), grain)).0;
        for pool in &pools {
            let before: Vec<u64> = (0..pool.threads()).map(|w| pool.tasks_run(w)).collect();
            assert_eq!(
                tree_parallel(pool, &tasks, leaves, grain),
                reference,
                "fork-join checksum"
            );
            let taken: Vec<String> = before
                .iter()
                .enumerate()
                .map(|(w, b)| (pool.tasks_run(w) - b).to_string())
                .collect();
            let parallel = median_time(7, || tree_parallel(pool, &tasks, leaves, grain)).0;
            let overhead = if pool.threads() == 1 {
                format!("{:+.1}%", (ms(parallel) / ms(sequential) - 1.0) * 100.0)
            } else {
                "".to_string()
            };
            println!(
                "| {leaves} | {grain} mul-adds | {:.2} | {} | {:.2} | {overhead} | {:.2}x | {} |",
                ms(sequential),
                pool.threads(),
                ms(parallel),
                ms(sequential) / ms(parallel),
                taken.join(" / ")
            );
        }
    }

    // Data-parallel sum.
    println!();
    println!("## Data-parallel sum of 100M f32 (400 MB)");
    println!();
    println!("| threads | ms | GB/s | speedup |");
    println!("|---:|---:|---:|---:|");
    const N: usize = 100_000_000;
    let values: Vec<f32> = (0..N).map(|i| (i % 1024) as f32 * (1.0 / 1024.0)).collect();
    let exact: f64 = values.iter().map(|&v| f64::from(v)).sum();
    let sequential = median_time(5, || sum_f32(black_box(&values))).0;
    let mut base = None;
    for pool in &pools {
        let sum = || {
            pool.map_reduce(
                values.len(),
                |_, range| sum_f32(&values[range]),
                |a, b| a + b,
            )
        };
        let first = sum();
        assert!(
            ((f64::from(first) - exact) / exact).abs() < 1e-3,
            "sum {first} against {exact}"
        );
        assert_eq!(
            first.to_bits(),
            sum().to_bits(),
            "the reduction is deterministic"
        );
        let time = median_time(9, sum).0;
        let base = *base.get_or_insert(time);
        println!(
            "| {} | {:.1} | {:.2} | {:.2}x |",
            pool.threads(),
            ms(time),
            (N * 4) as f64 / time.as_secs_f64() / 1e9,
            ms(base) / ms(time)
        );
    }
    println!(
        "| sequential loop | {:.1} | {:.2} | |",
        ms(sequential),
        (N * 4) as f64 / sequential.as_secs_f64() / 1e9
    );
}
