//! The bounded task pool of the paper (Shevtsov et al. 2007, section 4): a
//! fixed ring of tasks behind one lock, shared by every worker of a task
//! phase, and the loop a worker runs during [`WorkerPool::run_tasks`].
//!
//! The ring is allocated once, at construction, and never grows: when it is
//! full, [`TaskPool::try_push`] hands the task back and the pusher does the
//! work itself. That bound is what keeps the scheduling overhead small: the
//! pool only ever holds the few large tasks that idle workers need.
//!
//! Tasks are taken oldest first: in a fork-join tree the oldest task is the
//! one nearest the root, so an idle worker takes the largest piece of work.
//!
//! # Termination
//!
//! The ring, the number of tasks being run (`active`) and the number of
//! parked workers live under the same mutex. A worker that finds the ring
//! empty while `active == 0` knows no task can ever be pushed again in this
//! phase (only running tasks push), so it marks the phase finished and wakes
//! every parked worker. A worker that finds the ring empty while tasks are
//! running spins briefly on a lock-free hint, then parks; every push wakes one
//! parked worker. Because the check and the park happen under the mutex that
//! every push and every finish also take, no wake-up is lost.
//!
//! ```
//! use kdray_runtime::{TaskPool, WorkerPool};
//! use std::sync::atomic::{AtomicU64, Ordering};
//!
//! let pool = WorkerPool::new(2)?;
//! let tasks = TaskPool::new();
//! tasks.try_push(0..1000u64).unwrap();
//! let sum = AtomicU64::new(0);
//! pool.run_tasks(&tasks, |ctx, range| {
//!     let mut range = range;
//!     // Split off the upper half while the range is large; keep the lower half.
//!     while range.end - range.start > 16 {
//!         let mid = range.start + (range.end - range.start) / 2;
//!         match ctx.try_push(mid..range.end) {
//!             Ok(()) => range.end = mid,
//!             Err(_full) => break, // the pool is full: do it all here
//!         }
//!     }
//!     sum.fetch_add(range.sum::<u64>(), Ordering::Relaxed);
//! });
//! assert_eq!(sum.into_inner(), 999 * 1000 / 2);
//! assert!(tasks.is_empty());
//! # Ok::<(), kdray_runtime::Error>(())
//! ```
//!
//! [`WorkerPool::run_tasks`]: crate::WorkerPool::run_tasks

use std::any::Any;
use std::collections::VecDeque;
use std::fmt;
use std::panic::{self, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use parking_lot::{Condvar, Mutex, MutexGuard};

use crate::{sleep, Error};

/// A bounded pool of tasks of type `T`, shared by the workers of a
/// [`WorkerPool::run_tasks`](crate::WorkerPool::run_tasks) phase.
///
/// Seed it with [`try_push`](Self::try_push) before the phase; tasks push
/// more through their [`TaskContext`]. Create it once and reuse it: it
/// allocates its ring only in [`new`](Self::new) /
/// [`with_capacity`](Self::with_capacity).
///
/// Only running tasks are expected to push during a phase. A task pushed by
/// another thread after the phase found the pool empty stays queued for the
/// next phase.
pub struct TaskPool<T> {
    /// The ring and the phase's counters, under the one lock of the pool.
    state: Mutex<State<T>>,
    /// Workers with nothing to take park here.
    available: Condvar,
    /// The ring's length, written under the lock, read without it by
    /// [`len`](Self::len) and by spinning workers (a hint only).
    len_hint: AtomicUsize,
    /// `state.finished`, mirrored for spinning workers (a hint only).
    finished_hint: AtomicBool,
    /// The most tasks the ring holds.
    capacity: usize,
}

/// Everything behind the task pool's lock.
struct State<T> {
    /// The ring; its allocation holds at least `capacity` tasks and is never
    /// grown.
    queue: VecDeque<T>,
    /// Whether a task phase is running on this pool.
    running: bool,
    /// Tasks taken from the ring and not finished yet.
    active: usize,
    /// Workers parked on `available`.
    sleepers: usize,
    /// The ring was found empty with no task running: the phase is over.
    finished: bool,
    /// A task panicked: the tasks still queued are dropped instead of run.
    aborted: bool,
}

impl<T> TaskPool<T> {
    /// The ring size the paper found best (for 4 threads).
    pub const DEFAULT_CAPACITY: usize = 256;

    /// A pool of [`DEFAULT_CAPACITY`](Self::DEFAULT_CAPACITY) entries.
    ///
    /// # Panics
    ///
    /// Only if the 256-entry ring cannot be allocated.
    pub fn new() -> Self {
        match Self::with_capacity(Self::DEFAULT_CAPACITY) {
            Ok(pool) => pool,
            Err(err) => panic!("TaskPool::new: {err}"),
        }
    }

    /// A pool that holds at most `capacity` tasks; the ring is allocated now,
    /// once.
    ///
    /// # Errors
    ///
    /// [`Error::Capacity`] if `capacity` is 0 or the ring cannot be allocated.
    pub fn with_capacity(capacity: usize) -> Result<Self, Error> {
        if capacity == 0 {
            return Err(Error::Capacity { requested: 0 });
        }
        let mut queue = VecDeque::new();
        queue
            .try_reserve_exact(capacity)
            .map_err(|_| Error::Capacity {
                requested: capacity,
            })?;
        Ok(TaskPool {
            state: Mutex::new(State {
                queue,
                running: false,
                active: 0,
                sleepers: 0,
                finished: false,
                aborted: false,
            }),
            available: Condvar::new(),
            len_hint: AtomicUsize::new(0),
            finished_hint: AtomicBool::new(false),
            capacity,
        })
    }

    /// The most tasks the pool holds at once.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The number of queued tasks (a snapshot: other threads may change it at
    /// any moment during a phase).
    pub fn len(&self) -> usize {
        self.len_hint.load(Ordering::Relaxed)
    }

    /// Whether no task is queued (a snapshot, as [`len`](Self::len)).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Queues `task` and wakes a parked worker, if any.
    ///
    /// # Errors
    ///
    /// Gives `task` back when the pool is full: the caller then does the work
    /// itself.
    pub fn try_push(&self, task: T) -> Result<(), T> {
        let mut state = self.state.lock();
        if state.queue.len() >= self.capacity {
            return Err(task);
        }
        debug_assert!(
            state.queue.len() < state.queue.capacity(),
            "TaskPool ring would reallocate"
        );
        state.queue.push_back(task);
        self.len_hint.store(state.queue.len(), Ordering::Relaxed);
        let wake = state.sleepers > 0;
        drop(state);
        // The sleeper counted above is already queued on the condvar (it
        // parks atomically with releasing the lock we held), so it gets this.
        if wake {
            self.available.notify_one();
        }
        Ok(())
    }

    /// Takes the oldest queued task, if any.
    pub fn try_pop(&self) -> Option<T> {
        let mut state = self.state.lock();
        let task = state.queue.pop_front();
        self.len_hint.store(state.queue.len(), Ordering::Relaxed);
        task
    }

    /// Marks the start of a task phase; the returned guard marks its end.
    ///
    /// # Panics
    ///
    /// If a task phase is already running on this pool (two worker pools
    /// running the same task pool at once).
    pub(crate) fn begin_phase(&self) -> PhaseGuard<'_, T> {
        let mut state = self.state.lock();
        assert!(
            !state.running,
            "TaskPool is already being run by another run_tasks phase"
        );
        debug_assert!(
            state.active == 0 && state.sleepers == 0,
            "TaskPool counters not reset by the previous phase"
        );
        state.running = true;
        state.finished = false;
        state.aborted = false;
        self.finished_hint.store(false, Ordering::Relaxed);
        PhaseGuard { tasks: self }
    }

    /// One worker's part of a task phase: takes and runs tasks until the phase
    /// is over, spinning briefly before it parks if `spin`. Returns how many
    /// tasks it ran and the first panic of a task it ran (the caller re-raises
    /// it).
    ///
    /// After a task panics, the phase is aborted: every worker drops the tasks
    /// it takes instead of running them, until the ring is empty and no task
    /// is running.
    pub(crate) fn work<F>(
        &self,
        worker: usize,
        spin: bool,
        f: &F,
    ) -> (u64, Option<Box<dyn Any + Send>>)
    where
        F: Fn(&TaskContext<'_, T>, T),
    {
        let ctx = TaskContext {
            tasks: self,
            worker,
        };
        let mut ran = 0u64;
        let mut first_panic = None;
        // Whether this worker already spun since it last found work.
        let mut spun = false;
        let mut state = self.state.lock();
        loop {
            if state.finished {
                break;
            }

            // Take the oldest task and run it (or drop it, once aborted).
            if let Some(task) = state.queue.pop_front() {
                self.len_hint.store(state.queue.len(), Ordering::Relaxed);
                state.active += 1;
                let aborted = state.aborted;
                let result = MutexGuard::unlocked(&mut state, || {
                    panic::catch_unwind(AssertUnwindSafe(|| {
                        if aborted {
                            drop(task);
                        } else {
                            f(&ctx, task);
                        }
                    }))
                });
                ran += u64::from(!aborted);
                state.active -= 1;
                if let Err(payload) = result {
                    state.aborted = true;
                    if first_panic.is_none() {
                        first_panic = Some(payload);
                    } else {
                        // Later payloads are dropped, outside the lock.
                        MutexGuard::unlocked(&mut state, || drop(payload));
                    }
                }
                spun = false;
                continue;
            }

            // The ring is empty and nothing runs: nothing can be pushed any more.
            if state.active == 0 {
                state.finished = true;
                self.finished_hint.store(true, Ordering::Relaxed);
                if state.sleepers > 0 {
                    self.available.notify_all();
                }
                break;
            }

            // Tasks are running and may push: spin a little, then park.
            if !spun {
                spun = true;
                MutexGuard::unlocked(&mut state, || {
                    sleep::spin_until(spin, || {
                        self.len_hint.load(Ordering::Relaxed) > 0
                            || self.finished_hint.load(Ordering::Relaxed)
                    })
                });
                continue;
            }
            state.sleepers += 1;
            self.available.wait(&mut state);
            state.sleepers -= 1;
            spun = false;
        }
        (ran, first_panic)
    }
}

impl<T> Default for TaskPool<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T> fmt::Debug for TaskPool<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TaskPool")
            .field("len", &self.len())
            .field("capacity", &self.capacity)
            .finish_non_exhaustive()
    }
}

/// Ends a task phase on its pool when dropped (also while unwinding).
pub(crate) struct PhaseGuard<'a, T> {
    /// The pool whose phase this is.
    tasks: &'a TaskPool<T>,
}

impl<T> Drop for PhaseGuard<'_, T> {
    fn drop(&mut self) {
        let mut state = self.tasks.state.lock();
        debug_assert!(
            state.active == 0 && state.sleepers == 0,
            "task phase ended with tasks running or workers parked"
        );
        state.running = false;
        state.aborted = false;
    }
}

/// What a task sees of its phase: which worker runs it, and a way to push
/// more tasks.
pub struct TaskContext<'a, T> {
    /// The pool the phase runs.
    tasks: &'a TaskPool<T>,
    /// The worker running the task.
    worker: usize,
}

impl<T> TaskContext<'_, T> {
    /// The index of the worker running this task, in `0..threads()`; use it
    /// to pick per-worker state (arenas, counters).
    pub fn worker(&self) -> usize {
        self.worker
    }

    /// Queues `task` for any worker and wakes a parked one.
    ///
    /// # Errors
    ///
    /// Gives `task` back when the pool is full: run it inline.
    pub fn try_push(&self, task: T) -> Result<(), T> {
        self.tasks.try_push(task)
    }

    /// The number of queued tasks (a snapshot).
    pub fn queued(&self) -> usize {
        self.tasks.len()
    }
}

impl<T> fmt::Debug for TaskContext<'_, T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("TaskContext")
            .field("worker", &self.worker)
            .field("tasks", self.tasks)
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn push_pop_is_fifo_and_bounded() {
        let pool = TaskPool::with_capacity(3).unwrap();
        assert_eq!(pool.capacity(), 3);
        for i in 0..3 {
            pool.try_push(i).unwrap();
        }
        assert_eq!(pool.try_push(99), Err(99));
        assert_eq!(pool.len(), 3);
        assert_eq!(pool.try_pop(), Some(0));
        pool.try_push(3).unwrap();
        assert_eq!(
            std::iter::from_fn(|| pool.try_pop()).collect::<Vec<_>>(),
            [1, 2, 3]
        );
        assert!(pool.is_empty());
    }

    #[test]
    fn zero_capacity_is_an_error() {
        assert!(matches!(
            TaskPool::<()>::with_capacity(0),
            Err(Error::Capacity { requested: 0 })
        ));
    }

    #[test]
    fn work_on_one_thread_runs_everything() {
        let pool = TaskPool::with_capacity(4).unwrap();
        pool.try_push(10u32).unwrap();
        let total = std::cell::Cell::new(0u32);
        let _phase = pool.begin_phase();
        let (ran, panic) = pool.work(0, true, &|ctx: &TaskContext<'_, u32>, n: u32| {
            total.set(total.get() + 1);
            if n > 0 {
                if let Err(n) = ctx.try_push(n - 1) {
                    unreachable!("pool full with {n}");
                }
            }
        });
        assert_eq!((ran, panic.is_none(), total.get()), (11, true, 11));
    }

    #[test]
    #[should_panic(expected = "already being run")]
    fn two_phases_on_one_task_pool_panic() {
        let pool = TaskPool::<u32>::new();
        let _first = pool.begin_phase();
        let _second = pool.begin_phase();
    }

    #[test]
    fn debug_shows_len_and_capacity() {
        let pool = TaskPool::<u8>::new();
        pool.try_push(1).unwrap();
        let text = format!("{pool:?}");
        assert!(
            text.contains("len: 1") && text.contains("capacity: 256"),
            "{text}"
        );
    }
}
