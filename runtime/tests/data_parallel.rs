//! Data-parallel phases: every index visited exactly once, results equal to
//! the sequential ones, phases from two threads on one pool, nesting.

mod common;

use std::sync::atomic::{AtomicU32, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

use kdray_runtime::{slice_range, Error, WorkerPool, MAX_THREADS};

const LIMIT: Duration = Duration::from_secs(60);

/// Thread counts covering inline, even, odd and more-than-cores pools.
const THREADS: [usize; 5] = [1, 2, 3, 4, 7];

#[test]
fn for_each_slice_visits_every_index_once() {
    common::within(LIMIT, || {
        for threads in THREADS {
            let pool = WorkerPool::new(threads).unwrap();
            // 0, 1, fewer than the workers, a few more, and large.
            for len in [0, 1, threads.saturating_sub(1), threads + 3, 1_000_003] {
                let visits: Vec<AtomicU32> = (0..len).map(|_| AtomicU32::new(0)).collect();
                let calls: Vec<AtomicUsize> = (0..threads).map(|_| AtomicUsize::new(0)).collect();
                pool.for_each_slice(len, |worker, range| {
                    assert_eq!(range, slice_range(len, threads, worker));
                    calls[worker].fetch_add(1, Ordering::Relaxed);
                    for i in range {
                        visits[i].fetch_add(1, Ordering::Relaxed);
                    }
                });
                assert!(
                    calls.iter().all(|c| c.load(Ordering::Relaxed) == 1),
                    "threads {threads} len {len}: a worker was not called exactly once"
                );
                assert!(
                    visits.iter().all(|v| v.load(Ordering::Relaxed) == 1),
                    "threads {threads} len {len}: an index was not visited exactly once"
                );
            }
        }
    });
}

#[test]
fn for_each_chunk_mut_hands_out_every_chunk_once() {
    common::within(LIMIT, || {
        for threads in THREADS {
            let pool = WorkerPool::new(threads).unwrap();
            for (len, chunk) in [(0, 4), (1, 0), (5, 8), (1_000, 7), (100_003, 4096)] {
                let mut data = vec![u64::MAX; len];
                let calls = AtomicUsize::new(0);
                pool.for_each_chunk_mut(&mut data, chunk, |first, part| {
                    calls.fetch_add(1, Ordering::Relaxed);
                    assert!(part.len() <= chunk.max(1) && !part.is_empty());
                    assert_eq!(first % chunk.max(1), 0);
                    for (k, x) in part.iter_mut().enumerate() {
                        // Each item written once, with its own index.
                        assert_eq!(*x, u64::MAX);
                        *x = (first + k) as u64;
                    }
                });
                assert!(data.iter().enumerate().all(|(i, &x)| x == i as u64));
                assert_eq!(calls.into_inner(), len.div_ceil(chunk.max(1)));
            }
        }
    });
}

#[test]
fn for_each_chunk_pair_mut_cuts_both_slices_alike() {
    common::within(LIMIT, || {
        for threads in THREADS {
            let pool = WorkerPool::new(threads).unwrap();
            for (len, chunk) in [(0, 4), (3, 1), (10_007, 512)] {
                let mut a = vec![0u32; len];
                let mut b = vec![0u64; len];
                pool.for_each_chunk_pair_mut(&mut a, &mut b, chunk, |first, x, y| {
                    assert_eq!(x.len(), y.len());
                    for (k, (x, y)) in x.iter_mut().zip(y).enumerate() {
                        *x += (first + k) as u32;
                        *y += 2 * (first + k) as u64;
                    }
                });
                assert!(a.iter().enumerate().all(|(i, &x)| x == i as u32));
                assert!(b.iter().enumerate().all(|(i, &y)| y == 2 * i as u64));
            }
        }
    });
}

#[test]
fn for_each_slice_writes_equal_the_sequential_result() {
    common::within(LIMIT, || {
        let len = 300_001;
        let expected: Vec<u64> = (0..len as u64).map(|i| i * i % 977).collect();
        for threads in THREADS {
            let pool = WorkerPool::new(threads).unwrap();
            let out: Vec<AtomicU32> = (0..len).map(|_| AtomicU32::new(u32::MAX)).collect();
            pool.for_each_slice(len, |_, range| {
                for i in range {
                    out[i].store((i as u64 * i as u64 % 977) as u32, Ordering::Relaxed);
                }
            });
            let got: Vec<u64> = out
                .iter()
                .map(|v| u64::from(v.load(Ordering::Relaxed)))
                .collect();
            assert_eq!(got, expected, "threads {threads}");
        }
    });
}

#[test]
fn map_reduce_equals_the_sequential_result() {
    common::within(LIMIT, || {
        let values: Vec<f32> = (0..250_007)
            .map(|i| ((i * 7919) % 1000) as f32 * 0.001 + 0.3)
            .collect();
        let exact: u64 = (0..values.len() as u64).map(|i| i * 3 + 1).sum();
        for threads in THREADS {
            let pool = WorkerPool::new(threads).unwrap();

            // Integers: the exact sum.
            let sum = pool.map_reduce(
                values.len(),
                |_, range| range.map(|i| i as u64 * 3 + 1).sum::<u64>(),
                |a, b| a + b,
            );
            assert_eq!(sum, exact, "threads {threads}");

            // Floats: the same bits as folding the slices' sums in worker
            // order sequentially, on every run.
            let slice_sum = |range: std::ops::Range<usize>| values[range].iter().sum::<f32>();
            let sequential = (0..threads)
                .map(|w| slice_sum(slice_range(values.len(), threads, w)))
                .reduce(|a, b| a + b)
                .unwrap();
            for _ in 0..5 {
                let parallel =
                    pool.map_reduce(values.len(), |_, range| slice_sum(range), |a, b| a + b);
                assert_eq!(
                    parallel.to_bits(),
                    sequential.to_bits(),
                    "threads {threads}"
                );
            }

            // Worker order: concatenating the workers' ids gives 0, 1, 2, ...
            let order = pool.map_reduce(
                0,
                |w, _| vec![w],
                |mut a, b| {
                    a.extend(b);
                    a
                },
            );
            assert_eq!(order, (0..threads).collect::<Vec<_>>());
        }
    });
}

#[test]
fn map_reduce_with_large_results_or_many_workers() {
    common::within(LIMIT, || {
        // More workers than the inline result slots, and a result larger than
        // the inline limit: both take the heap path.
        for threads in [17, 3] {
            let pool = WorkerPool::new(threads).unwrap();
            let bins = pool.map_reduce(
                10_000,
                |_, range| {
                    let mut bins = [0u64; 512];
                    for i in range {
                        bins[i % 512] += 1;
                    }
                    bins
                },
                |mut a, b| {
                    a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
                    a
                },
            );
            let mut expected = [0u64; 512];
            (0..10_000).for_each(|i| expected[i % 512] += 1);
            assert_eq!(bins, expected, "threads {threads}");
        }
    });
}

#[test]
fn broadcast_runs_once_per_worker_on_named_threads() {
    common::within(LIMIT, || {
        let pool = WorkerPool::new(4).unwrap();
        let caller = std::thread::current().id();
        let seen: Vec<AtomicUsize> = (0..4).map(|_| AtomicUsize::new(0)).collect();
        pool.broadcast(|worker| {
            seen[worker].fetch_add(1, Ordering::Relaxed);
            let current = std::thread::current();
            if worker == 0 {
                assert_eq!(current.id(), caller, "worker 0 is the calling thread");
            } else {
                assert_eq!(
                    current.name(),
                    Some(format!("kdray-worker-{worker}").as_str())
                );
            }
        });
        assert!(seen.iter().all(|s| s.load(Ordering::Relaxed) == 1));
    });
}

#[test]
fn thread_counts_are_checked() {
    assert!(matches!(
        WorkerPool::new(MAX_THREADS + 1),
        Err(Error::ThreadCount { requested, max }) if requested == MAX_THREADS + 1 && max == MAX_THREADS
    ));
    let auto = WorkerPool::new(0).unwrap();
    assert!(auto.threads() >= 1);
    assert_eq!(WorkerPool::new(1).unwrap().threads(), 1);
}

#[test]
fn two_threads_share_one_pool() {
    common::within(LIMIT, || {
        // A "builder" and a "renderer" run phases on the same Arc'd pool at
        // once; phases serialize, every one completes with correct results.
        let pool = Arc::new(WorkerPool::new(3).unwrap());
        let callers: Vec<_> = (0..2u64)
            .map(|caller| {
                let pool = Arc::clone(&pool);
                std::thread::spawn(move || {
                    for round in 0..300u64 {
                        let len = (round * 37 + caller * 11) as usize % 5000;
                        let sum = pool.map_reduce(
                            len,
                            |_, r| r.map(|i| i as u64).sum::<u64>(),
                            |a, b| a + b,
                        );
                        assert_eq!(sum, (len as u64) * (len as u64).saturating_sub(1) / 2);
                        let hits = AtomicUsize::new(0);
                        pool.broadcast(|_| {
                            hits.fetch_add(1, Ordering::Relaxed);
                        });
                        assert_eq!(hits.into_inner(), 3);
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
fn nested_phases_panic_instead_of_deadlocking() {
    common::quiet_intentional_panics();
    common::within(LIMIT, || {
        for threads in [1, 3] {
            let pool = WorkerPool::new(threads).unwrap();
            // From the caller's closure (worker 0) and from a spawned worker's.
            for nesting_worker in [0, threads - 1] {
                let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    pool.broadcast(|worker| {
                        if worker == nesting_worker {
                            pool.for_each_slice(10, |_, _| {});
                        }
                    });
                }));
                let payload = result.expect_err("a nested phase must panic");
                let message = common::panic_message(&*payload);
                assert!(
                    message.contains("do not nest"),
                    "unexpected panic: {message}"
                );
                // The pool still works.
                let hits = AtomicUsize::new(0);
                pool.broadcast(|_| {
                    hits.fetch_add(1, Ordering::Relaxed);
                });
                assert_eq!(hits.into_inner(), threads);
            }
            // A phase of another pool inside a phase is allowed.
            let other = WorkerPool::new(2).unwrap();
            let inner = AtomicUsize::new(0);
            pool.broadcast(|_| {
                other.broadcast(|_| {
                    inner.fetch_add(1, Ordering::Relaxed);
                });
            });
            assert_eq!(inner.into_inner(), threads * 2);
        }
    });
}

#[test]
fn pools_are_dropped_and_joined() {
    common::within(LIMIT, || {
        for threads in [1, 2, 8] {
            for _ in 0..20 {
                let pool = WorkerPool::new(threads).unwrap();
                pool.broadcast(|_| {});
                drop(pool);
            }
        }
    });
}
