//! The worker pool: a fixed set of threads, spawned once and parked when idle,
//! that run the phases of every frame.
//!
//! A *phase* is one call of [`WorkerPool::broadcast`],
//! [`for_each_slice`](WorkerPool::for_each_slice),
//! [`for_each_chunk_mut`](WorkerPool::for_each_chunk_mut),
//! [`for_each_chunk_pair_mut`](WorkerPool::for_each_chunk_pair_mut),
//! [`map_reduce`](WorkerPool::map_reduce) or
//! [`run_tasks`](WorkerPool::run_tasks): every worker runs the phase's closure
//! once, and the call returns when all of them are done. The calling thread
//! takes part as worker 0; the pool owns `threads - 1` more.
//!
//! # How a phase is handed to the workers
//!
//! Without heap allocation: the caller stores a lifetime-erased pointer to its
//! closure and a new generation number in the pool's slot (under a mutex),
//! wakes the workers, runs its own part, and then waits on a [`CountLatch`]
//! until every worker has counted down. A worker counts down only after its
//! last use of the closure, so the closure outlives every use even though it
//! lives on the caller's stack. A guard does that wait even if the caller's
//! side unwinds.
//!
//! # Panics
//!
//! A panic in any worker's closure is caught there; the phase still runs to
//! its end on the other workers, and then the first payload is raised again
//! on the caller. The pool is unharmed and runs the next phase normally.
//!
//! # Concurrency
//!
//! Phases of one pool are serialized by a phase lock: a builder thread and a
//! renderer thread may share an `Arc<WorkerPool>`, and the second caller waits
//! for the first phase to end. A phase started from inside a phase of the same
//! pool (from the caller's closure or a worker's) panics instead of
//! deadlocking.
//!
//! ```
//! use kdray_runtime::WorkerPool;
//!
//! let pool = WorkerPool::new(2)?;
//! let data: Vec<u64> = (0..10_000).collect();
//! let sum = pool.map_reduce(
//!     data.len(),
//!     |_worker, range| data[range].iter().sum::<u64>(),
//!     |a, b| a + b,
//! );
//! assert_eq!(sum, data.iter().sum::<u64>());
//! # Ok::<(), kdray_runtime::Error>(())
//! ```

use std::any::Any;
use std::fmt;
use std::ops::Range;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

use crossbeam_utils::CachePadded;
use parking_lot::{Condvar, Mutex, MutexGuard};

use crate::latch::CountLatch;
use crate::tasks::{TaskContext, TaskPool};
use crate::{reentry, resolve_threads, sleep, slice_range, Error, MAX_THREADS};

/// The most workers whose [`map_reduce`](WorkerPool::map_reduce) results are
/// kept on the caller's stack instead of in a heap `Vec`.
const INLINE_RESULTS: usize = 16;

/// The largest result type, in bytes, that
/// [`map_reduce`](WorkerPool::map_reduce) keeps on the caller's stack.
const INLINE_RESULT_BYTES: usize = 1024;

/// A fixed pool of worker threads that run data-parallel and task phases.
///
/// Create it once (for example at start-up, shared by `Arc` between a builder
/// and a renderer) and reuse it for every phase of every frame: it spawns its
/// threads in [`new`](Self::new) and joins them when dropped.
///
/// - **Phases.** Each of [`broadcast`](Self::broadcast),
///   [`for_each_slice`](Self::for_each_slice),
///   [`for_each_chunk_mut`](Self::for_each_chunk_mut),
///   [`for_each_chunk_pair_mut`](Self::for_each_chunk_pair_mut),
///   [`map_reduce`](Self::map_reduce) and [`run_tasks`](Self::run_tasks) runs
///   its closure on every worker and returns when all are done. The calling
///   thread is worker 0. Starting a phase makes no heap allocation. With one
///   thread, phases run inline on the caller.
/// - **Idle workers** spin for a few microseconds (not at all when the pool
///   has more workers than hardware threads), then park on a condition
///   variable; they use no CPU between frames.
/// - **Panics** in any worker's closure are caught; the phase still runs to
///   its end on the other workers, then the first payload is raised again on
///   the caller. The pool stays usable.
/// - **Threads.** Phases from different threads on one pool are serialized
///   (the second caller waits). A phase started from inside a phase of the
///   same pool panics with a message rather than deadlocking; a phase of a
///   *different* pool inside a phase is fine.
pub struct WorkerPool {
    /// State shared with the worker threads.
    shared: Arc<Shared>,
    /// The spawned workers 1..threads (the caller is worker 0).
    handles: Vec<JoinHandle<()>>,
    /// Workers, the caller included.
    threads: usize,
}

/// What the caller and the worker threads share.
struct Shared {
    /// Tells the pool's phases apart from other pools' (nesting detection).
    id: u64,
    /// The current phase, under the lock the workers park with.
    slot: Mutex<Slot>,
    /// Idle workers park here until the generation changes.
    wake: Condvar,
    /// `slot.generation`, mirrored for workers that spin before parking.
    generation: CachePadded<AtomicU64>,
    /// Counts the spawned workers still running the current phase.
    latch: CountLatch,
    /// The first panic payload of the current phase.
    panic: Mutex<Option<Box<dyn Any + Send>>>,
    /// Serializes phases of callers on different threads.
    phase: Mutex<()>,
    /// Tasks run by each worker since the pool was created.
    tasks_run: Box<[CachePadded<AtomicU64>]>,
    /// Whether waits spin before they park (not when oversubscribed).
    spin: bool,
}

/// The phase slot.
struct Slot {
    /// Bumped once per phase; a worker runs each generation exactly once.
    generation: u64,
    /// The closure of the current generation.
    job: Option<JobRef>,
    /// Set (with a last generation bump) when the pool is dropped: workers
    /// exit.
    shutdown: bool,
}

/// The closure type every phase is reduced to: called once per worker index.
type Job<'a> = dyn Fn(usize) + Sync + 'a;

/// A lifetime-erased pointer to the current phase's closure.
#[derive(Clone, Copy)]
struct JobRef(*const Job<'static>);

// SAFETY: the pointee is `Sync`, so calling it from several threads through
// shared references is sound; the pointer itself is only dereferenced under
// `JobRef::call`'s contract (the closure is alive until the latch says every
// worker is done with it).
unsafe impl Send for JobRef {}

impl JobRef {
    /// Erases the lifetime of `job`. Creating the pointer is harmless; using
    /// it is what [`call`](Self::call) guards.
    fn new(job: &Job<'_>) -> JobRef {
        let ptr: *const Job<'_> = job;
        // SAFETY: only the trait object's lifetime bound changes; a fat raw
        // pointer's layout does not depend on it. The result is dereferenced
        // only in `call`, whose contract keeps the closure alive.
        JobRef(unsafe { std::mem::transmute::<*const Job<'_>, *const Job<'static>>(ptr) })
    }

    /// Calls the closure for `worker`.
    ///
    /// # Safety
    ///
    /// The closure this `JobRef` was made from must still be alive: the phase
    /// that published it has not returned. The pool guarantees it by calling
    /// only before the calling worker counts down the phase's latch, while the
    /// phase waits for that latch before it returns.
    unsafe fn call(self, worker: usize) {
        // SAFETY: the caller promises the closure is alive; it is `Sync`, so a
        // shared reference on this thread is fine.
        let job = unsafe { &*self.0 };
        job(worker);
    }
}

impl WorkerPool {
    /// Starts a pool of `threads` workers, the calling thread included, so it
    /// spawns `threads - 1` OS threads (named `kdray-worker-1`, ...). `0` means
    /// [`std::thread::available_parallelism`] (1 if that is unknown, at most
    /// [`MAX_THREADS`]). With 1 thread every phase runs inline on the caller.
    ///
    /// # Errors
    ///
    /// [`Error::ThreadCount`] if `threads > MAX_THREADS`; [`Error::Spawn`] if a
    /// thread cannot be started (the threads already started are joined).
    pub fn new(threads: usize) -> Result<WorkerPool, Error> {
        if threads > MAX_THREADS {
            return Err(Error::ThreadCount {
                requested: threads,
                max: MAX_THREADS,
            });
        }
        let threads = resolve_threads(threads);
        let shared = Arc::new(Shared {
            id: reentry::next_pool_id(),
            slot: Mutex::new(Slot {
                generation: 0,
                job: None,
                shutdown: false,
            }),
            wake: Condvar::new(),
            generation: CachePadded::new(AtomicU64::new(0)),
            latch: CountLatch::default(),
            panic: Mutex::new(None),
            phase: Mutex::new(()),
            tasks_run: (0..threads)
                .map(|_| CachePadded::new(AtomicU64::new(0)))
                .collect(),
            spin: sleep::should_spin(threads),
        });
        let mut pool = WorkerPool {
            shared,
            handles: Vec::with_capacity(threads - 1),
            threads,
        };
        // Wait until every worker is running, so its first park in a frame
        // finds its parking state already set up (no allocation then).
        pool.shared.latch.reset(threads - 1);
        for worker in 1..threads {
            let shared = Arc::clone(&pool.shared);
            let spawned = std::thread::Builder::new()
                .name(format!("kdray-worker-{worker}"))
                .spawn(move || worker_main(&shared, worker));
            match spawned {
                Ok(handle) => pool.handles.push(handle),
                Err(err) => {
                    // The workers not spawned will never count down.
                    for _ in worker..threads {
                        pool.shared.latch.count_down();
                    }
                    pool.shared.latch.wait(false);
                    return Err(Error::Spawn(err)); // dropping `pool` joins the others
                }
            }
        }
        pool.shared.latch.wait(false);
        Ok(pool)
    }

    /// The number of workers, the caller included.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// The number of tasks worker `worker` has run in
    /// [`run_tasks`](Self::run_tasks) phases since the pool was created (for
    /// load-balance statistics).
    ///
    /// # Panics
    ///
    /// If `worker >= threads()`.
    pub fn tasks_run(&self, worker: usize) -> u64 {
        self.shared.tasks_run[worker].load(Ordering::Relaxed)
    }

    /// Calls `f(worker)` exactly once on every worker in `0..threads()`, the
    /// caller running worker 0, and returns when all calls have returned.
    ///
    /// # Panics
    ///
    /// Re-raises the first panic of any call, after every call has ended; and
    /// panics if called from inside a phase of the same pool.
    pub fn broadcast<F: Fn(usize) + Sync>(&self, f: F) {
        let _entered = self.enter();
        self.dispatch(&f);
    }

    /// Calls `f(worker, range)` exactly once for every worker in
    /// `0..threads()`, with `range = slice_range(len, threads(), worker)`: the
    /// workers' ranges partition `0..len` in order, and some may be empty.
    /// Returns when all calls have returned.
    ///
    /// # Panics
    ///
    /// As [`broadcast`](Self::broadcast).
    pub fn for_each_slice<F: Fn(usize, Range<usize>) + Sync>(&self, len: usize, f: F) {
        let threads = self.threads;
        self.broadcast(|worker| f(worker, slice_range(len, threads, worker)));
    }

    /// Calls `f(first, chunk)` for every chunk of `data` cut in pieces of
    /// `chunk_len` items (the last may be shorter; `first` is the index of
    /// the chunk's item 0 in `data`). The workers take chunks in turn as
    /// they finish one, so chunks of uneven cost still share out evenly.
    /// Each chunk is passed to exactly one call; the calls' order is not
    /// fixed. Allocates nothing. A `chunk_len` of 0 is taken as 1.
    ///
    /// # Panics
    ///
    /// As [`broadcast`](Self::broadcast).
    pub fn for_each_chunk_mut<T, F>(&self, data: &mut [T], chunk_len: usize, f: F)
    where
        T: Send,
        F: Fn(usize, &mut [T]) + Sync,
    {
        let chunk_len = chunk_len.max(1);
        if self.threads == 1 || data.len() <= chunk_len {
            let _entered = self.enter();
            for (c, chunk) in data.chunks_mut(chunk_len).enumerate() {
                f(c * chunk_len, chunk);
            }
            return;
        }
        let chunks = Mutex::new(data.chunks_mut(chunk_len).enumerate());
        self.broadcast(|_| loop {
            let next = chunks.lock().next();
            let Some((c, chunk)) = next else { break };
            f(c * chunk_len, chunk);
        });
    }

    /// [`for_each_chunk_mut`](Self::for_each_chunk_mut) over two slices
    /// of one length cut at the same places: `f(first, a_chunk, b_chunk)`
    /// (for a pass that writes two arrays item by item).
    ///
    /// # Panics
    ///
    /// When the lengths differ; otherwise as [`broadcast`](Self::broadcast).
    pub fn for_each_chunk_pair_mut<A, B, F>(&self, a: &mut [A], b: &mut [B], chunk_len: usize, f: F)
    where
        A: Send,
        B: Send,
        F: Fn(usize, &mut [A], &mut [B]) + Sync,
    {
        assert_eq!(
            a.len(),
            b.len(),
            "for_each_chunk_pair_mut: slices of two lengths"
        );
        let chunk_len = chunk_len.max(1);
        let inline = self.threads == 1 || a.len() <= chunk_len;
        let pairs = a.chunks_mut(chunk_len).zip(b.chunks_mut(chunk_len));
        if inline {
            let _entered = self.enter();
            for (c, (a, b)) in pairs.enumerate() {
                f(c * chunk_len, a, b);
            }
            return;
        }
        let chunks = Mutex::new(pairs.enumerate());
        self.broadcast(|_| loop {
            let next = chunks.lock().next();
            let Some((c, (a, b))) = next else { break };
            f(c * chunk_len, a, b);
        });
    }

    /// Maps each worker's slice of `0..len` (as in
    /// [`for_each_slice`](Self::for_each_slice)) to a value, then folds the
    /// values on the caller **in worker order**:
    /// `reduce(reduce(m0, m1), m2)...`, so a float sum gives the same bits on
    /// every run for a given thread count.
    ///
    /// Allocation: the per-worker results are kept on the caller's stack when
    /// `threads() <= 16` and `T` is at most 1 KiB, so the call allocates
    /// nothing; otherwise it allocates one `Vec` of `threads()` slots.
    ///
    /// # Panics
    ///
    /// As [`broadcast`](Self::broadcast); a panic in `reduce` reaches the
    /// caller directly.
    pub fn map_reduce<T, M, R>(&self, len: usize, map: M, reduce: R) -> T
    where
        T: Send,
        M: Fn(usize, Range<usize>) -> T + Sync,
        R: Fn(T, T) -> T,
    {
        let _entered = self.enter();
        if self.threads == 1 {
            return map(0, 0..len);
        }
        if self.threads <= INLINE_RESULTS && std::mem::size_of::<T>() <= INLINE_RESULT_BYTES {
            self.map_reduce_inline(len, &map, reduce)
        } else {
            let slots: Vec<Mutex<Option<T>>> =
                (0..self.threads).map(|_| Mutex::new(None)).collect();
            self.map_reduce_in(&slots, len, &map, reduce)
        }
    }

    /// [`map_reduce`](Self::map_reduce) with the result slots on the stack
    /// (a separate function so that only this frame holds the array).
    fn map_reduce_inline<T, M, R>(&self, len: usize, map: &M, reduce: R) -> T
    where
        T: Send,
        M: Fn(usize, Range<usize>) -> T + Sync,
        R: Fn(T, T) -> T,
    {
        let slots: [Mutex<Option<T>>; INLINE_RESULTS] = std::array::from_fn(|_| Mutex::new(None));
        self.map_reduce_in(&slots[..self.threads], len, map, reduce)
    }

    /// [`map_reduce`](Self::map_reduce) with one result slot per worker.
    fn map_reduce_in<T, M, R>(
        &self,
        slots: &[Mutex<Option<T>>],
        len: usize,
        map: &M,
        reduce: R,
    ) -> T
    where
        T: Send,
        M: Fn(usize, Range<usize>) -> T + Sync,
        R: Fn(T, T) -> T,
    {
        let threads = self.threads;
        self.dispatch(&|worker| {
            let value = map(worker, slice_range(len, threads, worker));
            *slots[worker].lock() = Some(value);
        });
        let mut results = slots.iter().map(|slot| {
            slot.lock()
                .take()
                .expect("map_reduce: a worker stored no result")
        });
        let first = results
            .next()
            .expect("map_reduce: a pool has at least one worker");
        results.fold(first, reduce)
    }

    /// Runs a task phase: every worker takes tasks from `tasks` (seeded by the
    /// caller beforehand with [`TaskPool::try_push`]) and calls `f(ctx, task)`;
    /// `f` may push more tasks through [`TaskContext::try_push`]. Returns when
    /// the pool is empty and no worker is running a task. Idle workers spin
    /// briefly, then park until a task is pushed.
    ///
    /// # Panics
    ///
    /// If a task panics, the tasks still queued (and any pushed later in the
    /// phase) are dropped, not run; the phase ends when the running ones are
    /// done, and the first panic is re-raised here. The pool is empty
    /// afterwards either way. Also panics if called from inside a phase of
    /// the same pool, or while `tasks` is run by another pool's phase.
    pub fn run_tasks<T, F>(&self, tasks: &TaskPool<T>, f: F)
    where
        T: Send,
        F: Fn(&TaskContext<'_, T>, T) + Sync,
    {
        let _entered = self.enter();
        let _phase = tasks.begin_phase();
        self.dispatch(&|worker| {
            let (ran, payload) = tasks.work(worker, self.shared.spin, &f);
            self.shared.tasks_run[worker].fetch_add(ran, Ordering::Relaxed);
            if let Some(payload) = payload {
                panic::resume_unwind(payload);
            }
        });
    }

    /// Enters a phase on this thread: checks it is not nested in one of this
    /// pool's phases, then takes the phase lock.
    fn enter(&self) -> Entered<'_> {
        let mark = reentry::enter(self.shared.id);
        sleep::prepare_thread();
        let lock = self.shared.phase.lock();
        Entered {
            _lock: lock,
            _mark: mark,
        }
    }

    /// Runs `job` on every worker and waits for all of them; the caller must
    /// hold [`Entered`].
    fn dispatch(&self, job: &Job<'_>) {
        if self.threads == 1 {
            job(0);
            return;
        }
        let shared = &*self.shared;

        // Publish the phase and wake the workers.
        shared.latch.reset(self.threads - 1);
        {
            let mut slot = shared.slot.lock();
            slot.generation += 1;
            slot.job = Some(JobRef::new(job));
            shared.generation.store(slot.generation, Ordering::Release);
        }
        // From now on, leaving this function in any way first waits for every
        // worker (the guard), so `job` outlives all their calls.
        let completion = Completion { shared };
        shared.wake.notify_all();

        // Run worker 0's part here.
        if let Err(payload) = panic::catch_unwind(AssertUnwindSafe(|| job(0))) {
            shared.store_panic(payload);
        }
        drop(completion);

        if let Some(payload) = shared.panic.lock().take() {
            panic::resume_unwind(payload);
        }
    }
}

impl Shared {
    /// Keeps `payload` if it is the phase's first panic.
    fn store_panic(&self, payload: Box<dyn Any + Send>) {
        let mut first = self.panic.lock();
        if first.is_none() {
            *first = Some(payload);
        } else {
            // Drop the later payload outside the lock.
            MutexGuard::unlocked(&mut first, || drop(payload));
        }
    }

    /// Waits for a phase newer than `seen` (spinning briefly, then parked) and
    /// returns its closure, or `None` when the pool shuts down.
    fn next_job(&self, seen: &mut u64) -> Option<JobRef> {
        sleep::spin_until(self.spin, || {
            self.generation.load(Ordering::Acquire) != *seen
        });
        let mut slot = self.slot.lock();
        while slot.generation == *seen && !slot.shutdown {
            self.wake.wait(&mut slot);
        }
        if slot.shutdown {
            return None;
        }
        debug_assert_eq!(slot.generation, *seen + 1, "a worker missed a phase");
        *seen = slot.generation;
        Some(
            slot.job
                .expect("a new phase generation always carries its job"),
        )
    }
}

/// The body of worker thread `worker`.
fn worker_main(shared: &Shared, worker: usize) {
    // A worker that died would leave every later phase waiting for it.
    let _abort = AbortOnUnwind;
    std::mem::forget(reentry::enter(shared.id));
    sleep::prepare_thread();
    shared.latch.count_down(); // started (see `WorkerPool::new`)

    let mut seen = 0;
    while let Some(job) = shared.next_job(&mut seen) {
        // SAFETY: the phase that published `job` waits for this worker's
        // count-down below before it returns, so the closure is alive here.
        let result = panic::catch_unwind(AssertUnwindSafe(|| unsafe { job.call(worker) }));
        if let Err(payload) = result {
            shared.store_panic(payload);
        }
        // Last touch of the phase: after this the closure may be gone.
        shared.latch.count_down();
    }
}

/// Holds a phase entered: the nesting mark and the phase lock.
struct Entered<'a> {
    /// Serializes phases across calling threads.
    _lock: MutexGuard<'a, ()>,
    /// Marks this thread as inside a phase of this pool; dropped after the
    /// lock (fields drop in order), which does not matter: both only guard
    /// this thread's entry.
    _mark: reentry::Entry,
}

/// Waits for every spawned worker to finish the current phase when dropped,
/// and clears the phase slot: keeps the phase consistent even if the
/// caller's side unwinds.
struct Completion<'a> {
    /// The pool's shared state.
    shared: &'a Shared,
}

impl Drop for Completion<'_> {
    fn drop(&mut self) {
        self.shared.latch.wait(self.shared.spin);
        self.shared.slot.lock().job = None;
    }
}

/// Aborts the process if a worker thread unwinds outside a caught closure:
/// a worker that died would make the next phase wait forever.
struct AbortOnUnwind;

impl Drop for AbortOnUnwind {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kdray-runtime: a worker thread unwound outside a phase closure; aborting");
            std::process::abort();
        }
    }
}

impl Drop for WorkerPool {
    fn drop(&mut self) {
        {
            let mut slot = self.shared.slot.lock();
            slot.shutdown = true;
            // Also a new generation, so that a spinning worker stops spinning.
            slot.generation += 1;
            self.shared
                .generation
                .store(slot.generation, Ordering::Release);
        }
        self.shared.wake.notify_all();
        for handle in self.handles.drain(..) {
            // A worker only returns normally (it aborts otherwise), so a join
            // error cannot happen; there is nothing to do with one anyway.
            let _ = handle.join();
        }
    }
}

impl fmt::Debug for WorkerPool {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("WorkerPool")
            .field("threads", &self.threads)
            .finish_non_exhaustive()
    }
}

const _: () = {
    const fn send_sync<T: Send + Sync>() {}
    send_sync::<WorkerPool>();
    send_sync::<TaskPool<u32>>();
};

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicUsize;

    #[test]
    fn zero_threads_means_available_parallelism() {
        let pool = WorkerPool::new(0).unwrap();
        let expected = std::thread::available_parallelism().map_or(1, usize::from);
        assert_eq!(pool.threads(), expected.min(MAX_THREADS));
    }

    #[test]
    fn too_many_threads_is_an_error() {
        assert!(matches!(
            WorkerPool::new(MAX_THREADS + 1),
            Err(Error::ThreadCount { requested, max: MAX_THREADS }) if requested == MAX_THREADS + 1
        ));
    }

    #[test]
    fn broadcast_reaches_every_worker_once() {
        for threads in [1, 2, 5] {
            let pool = WorkerPool::new(threads).unwrap();
            let calls: Vec<AtomicUsize> = (0..threads).map(|_| AtomicUsize::new(0)).collect();
            for _ in 0..20 {
                pool.broadcast(|worker| {
                    calls[worker].fetch_add(1, Ordering::Relaxed);
                });
            }
            assert!(calls.iter().all(|c| c.load(Ordering::Relaxed) == 20));
        }
    }

    #[test]
    fn map_reduce_folds_in_worker_order() {
        for threads in [1, 2, 3] {
            let pool = WorkerPool::new(threads).unwrap();
            let order = pool.map_reduce(
                10,
                |worker, range| vec![(worker, range)],
                |mut a, b| {
                    a.extend(b);
                    a
                },
            );
            let expected: Vec<_> = (0..threads)
                .map(|w| (w, slice_range(10, threads, w)))
                .collect();
            assert_eq!(order, expected);
        }
    }

    #[test]
    fn run_tasks_runs_a_small_tree() {
        let pool = WorkerPool::new(3).unwrap();
        let tasks = TaskPool::with_capacity(2).unwrap();
        let count = AtomicUsize::new(0);
        fn visit(ctx: &TaskContext<'_, u32>, depth: u32, count: &AtomicUsize) {
            count.fetch_add(1, Ordering::Relaxed);
            if depth < 5 {
                for _ in 0..2 {
                    if let Err(child) = ctx.try_push(depth + 1) {
                        visit(ctx, child, count);
                    }
                }
            }
        }
        for _ in 0..3 {
            tasks.try_push(0).unwrap();
            pool.run_tasks(&tasks, |ctx, depth| visit(ctx, depth, &count));
        }
        assert_eq!(count.into_inner(), 3 * 63);
    }

    #[test]
    fn a_worker_panic_reaches_the_caller_and_the_pool_survives() {
        let pool = WorkerPool::new(2).unwrap();
        let result = panic::catch_unwind(AssertUnwindSafe(|| {
            pool.broadcast(|worker| {
                if worker == 1 {
                    panic::resume_unwind(Box::new("worker 1 failed"));
                }
            })
        }));
        let payload = result.expect_err("the panic reaches the caller");
        assert_eq!(payload.downcast_ref::<&str>(), Some(&"worker 1 failed"));
        let tasks = TaskPool::new();
        tasks.try_push(1u8).unwrap();
        let result = panic::catch_unwind(AssertUnwindSafe(|| {
            pool.run_tasks(&tasks, |_, _| panic::resume_unwind(Box::new(7u32)))
        }));
        assert_eq!(result.unwrap_err().downcast_ref::<u32>(), Some(&7));
        assert_eq!(pool.map_reduce(4, |_, r| r.len(), |a, b| a + b), 4);
    }

    #[test]
    fn debug_shows_threads() {
        let pool = WorkerPool::new(1).unwrap();
        assert!(format!("{pool:?}").contains("threads: 1"));
    }
}
