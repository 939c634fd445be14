//! A counting global allocator shows that a second, same-sized frame of pool
//! work makes no heap allocation at all: data-parallel phases, a task phase
//! through a task pool created once, and the chunk allocators after reset.
//!
//! Its own test binary (`harness = false`), so no test-harness thread
//! allocates while a frame is counted.

use std::ops::Range;
use std::sync::atomic::{AtomicU64, Ordering};

use kdray_runtime::{ChunkPool, ChunkStack, CountingAllocator, TaskContext, TaskPool, WorkerPool};

/// Counts every allocation, on every thread: the runtime's own counter.
#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator::new();

/// Per-worker arenas, as a builder keeps them.
struct WorkerMemory {
    lists: ChunkStack<u32>,
    nodes: ChunkPool<[u32; 2]>,
}

/// A task of the fork-join tree: a range of primitive indices.
fn split(ctx: &TaskContext<'_, Range<u32>>, mut range: Range<u32>, sum: &AtomicU64) {
    while range.end - range.start > 64 {
        let mid = range.start + (range.end - range.start) / 2;
        if let Err(right) = ctx.try_push(mid..range.end) {
            split(ctx, right, sum);
        }
        range.end = mid;
    }
    sum.fetch_add(range.map(u64::from).sum::<u64>(), Ordering::Relaxed);
}

/// One frame of pool work; returns a checksum.
fn frame(
    pool: &WorkerPool,
    tasks: &TaskPool<Range<u32>>,
    memory: &[parking_lot::Mutex<WorkerMemory>],
    values: &[f32],
) -> u64 {
    // Data-parallel: a slice pass and two reductions (the results stay on the
    // stack for small types).
    let touched = AtomicU64::new(0);
    pool.for_each_slice(values.len(), |_, range| {
        touched.fetch_add(range.len() as u64, Ordering::Relaxed);
    });
    let sum = pool.map_reduce(
        values.len(),
        |_, range| values[range].iter().sum::<f32>(),
        |a, b| a + b,
    );
    let bounds = pool.map_reduce(
        values.len(),
        |_, range| {
            values[range]
                .iter()
                .fold([f32::MAX, f32::MIN], |[lo, hi], &v| [lo.min(v), hi.max(v)])
        },
        |a, b| [a[0].min(b[0]), a[1].max(b[1])],
    );
    pool.broadcast(|_| {});

    // Task phase through the task pool created once.
    let task_sum = AtomicU64::new(0);
    tasks.try_push(0..100_000).unwrap();
    pool.run_tasks(tasks, |ctx, range| split(ctx, range, &task_sum));
    assert_eq!(task_sum.load(Ordering::Relaxed), 100_000 * 99_999 / 2);

    // The arenas, after reset: a LIFO pattern of lists and nodes per worker.
    pool.broadcast(|worker| {
        let mut memory = memory[worker].lock();
        let memory = &mut *memory;
        memory.lists.reset();
        memory.nodes.reset();
        let root = memory.lists.alloc(30_000);
        for depth in 0..12 {
            let mut child = memory.lists.alloc(30_000 >> depth);
            memory.lists.shrink(&mut child, (30_000 >> depth) / 2);
            memory.nodes.push([depth, child.len() as u32]);
            memory.lists.release(child);
        }
        for i in 0..5000 {
            memory.nodes.push([i, i]);
        }
        memory.lists.release(root);
    });

    touched.into_inner() + sum as u64 + bounds[1] as u64 + task_sum.into_inner()
}

/// A worker's (list chunks, node chunks).
fn chunk_counts(memory: &parking_lot::Mutex<WorkerMemory>) -> (usize, usize) {
    let memory = memory.lock();
    (memory.lists.chunk_count(), memory.nodes.chunk_count())
}

fn main() {
    // The counter sees allocations (so a zero below means something).
    let seen = GLOBAL.allocations_during(|| drop(std::hint::black_box(Box::new(1u64))));
    assert!(seen >= 1, "the counting allocator counts nothing");

    let values: Vec<f32> = (0..200_000).map(|i| (i % 1000) as f32 * 0.5).collect();
    let mut failures = 0;
    for threads in [1, 2, 4] {
        let pool = WorkerPool::new(threads).unwrap();
        let tasks = TaskPool::new();
        let memory: Vec<parking_lot::Mutex<WorkerMemory>> = (0..threads)
            .map(|_| {
                parking_lot::Mutex::new(WorkerMemory {
                    lists: ChunkStack::new(16_384),
                    nodes: ChunkPool::new(10),
                })
            })
            .collect();

        // The first frame may allocate: chunks, parking state, thread names.
        let first = frame(&pool, &tasks, &memory, &values);
        let chunks: Vec<(usize, usize)> = memory.iter().map(chunk_counts).collect();

        // Later frames must not.
        for round in 0..5 {
            let mut checksum = 0;
            let allocations = GLOBAL.allocations_during(|| {
                checksum = frame(&pool, &tasks, &memory, &values);
            });
            assert_eq!(checksum, first);
            let after: Vec<(usize, usize)> = memory.iter().map(chunk_counts).collect();
            assert_eq!(after, chunks, "a same-sized frame added a chunk");
            println!(
                "threads {threads} frame {}: {allocations} heap allocations",
                round + 2
            );
            if allocations != 0 {
                failures += 1;
            }
        }
    }
    if failures > 0 {
        eprintln!("{failures} frames after the first allocated on the heap");
        std::process::exit(1);
    }
    println!("test zero_alloc ... ok: no heap allocation after the first frame");
}
