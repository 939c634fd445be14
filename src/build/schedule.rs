//! A simulated schedule: the build time of a parallel build on `T` workers,
//! predicted from the task list of one run on one worker.
//!
//! The input is a [`BuildReport`] of a [`Builder::schedule_profiler`]
//! (the build planned for `T` workers, every task timed on one worker, every
//! offered child taken), and the simulation replays the paper's scheduling
//! (section 4.2) on `T` workers:
//!
//! - the task pool is a FIFO of the config's capacity, seeded with
//!   `min(regions, capacity)` region tokens; a worker that takes a token
//!   claims regions one after another until none is left;
//! - a task runs its measured time; at each of its offers (at the measured
//!   point of its own time) it pushes the child's task if the pool has room,
//!   and otherwise builds the child itself there and then, with the child's
//!   own offers, before it goes on;
//! - an idle worker takes the oldest queued task, waking `handoff` after the
//!   push that made it available.
//!
//! Serial phases keep their measured time; a data-parallel pass takes an
//! even share, `t / T`, plus the pool's `dispatch` cost (waking the workers
//! and waiting for the last). Memory bandwidth is a second, separate
//! ceiling: [`bandwidth_floor`].
//!
//! [`Builder::schedule_profiler`]: super::Builder::schedule_profiler

use std::cmp::Reverse;
use std::collections::{BinaryHeap, VecDeque};
use std::time::Duration;

use super::report::{BuildReport, PhaseKind, TaskTime};
use crate::Error;

/// The costs of running on many workers that a one-worker profile does not
/// show.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScheduleModel {
    /// What a data-parallel pass costs beyond its even share.
    pub dispatch: Duration,
    /// From a push to the task starting on an idle worker.
    pub handoff: Duration,
    /// How much slower a worker works while the others work too (shared
    /// caches and memory bandwidth; at least 1): on more than one worker,
    /// every task and every share of a data-parallel pass takes this times
    /// its one-worker time.
    pub slowdown: f64,
}

impl Default for ScheduleModel {
    /// 10 µs a pass, 2 µs a hand-off, no slowdown: the order of what an
    /// empty broadcast and a wake-up cost on a 2-core machine (`kdray
    /// bench` measures all three).
    fn default() -> Self {
        ScheduleModel {
            dispatch: Duration::from_micros(10),
            handoff: Duration::from_micros(2),
            slowdown: 1.0,
        }
    }
}

/// The predicted build on some number of workers.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Prediction {
    /// Workers.
    pub threads: usize,
    /// The serial phases (as measured).
    pub serial: Duration,
    /// The data-parallel passes (even shares plus dispatch).
    pub data_parallel: Duration,
    /// The subtree tasks' phase: from its start until the last worker is
    /// done.
    pub tasks: Duration,
    /// The whole build.
    pub total: Duration,
    /// Task work, all workers together (the profile's, the same at every
    /// worker count).
    pub work: Duration,
    /// Workers' idle time in the tasks phase, all together.
    pub idle: Duration,
    /// Offers the simulated pool refused (the offering worker built them).
    pub refused: usize,
    /// The tasks that ran on a worker of their own (taken from the pool,
    /// or a region claimed).
    pub tasks_run: usize,
}

/// One entry of the simulated task pool.
#[derive(Clone, Copy, Debug)]
enum Entry {
    /// A token that makes its worker claim regions until none is left.
    Regions,
    /// A task, by index into the profile's tasks.
    Task(usize),
}

/// A task in progress on a worker: `elapsed` of its own time done, offers
/// before `next` handled.
#[derive(Clone, Copy, Debug)]
struct Frame {
    task: usize,
    next: usize,
    elapsed: Duration,
}

impl Frame {
    /// Task `task`, not started.
    fn start(task: usize) -> Frame {
        Frame {
            task,
            next: 0,
            elapsed: Duration::ZERO,
        }
    }

    /// The index of the task's next taken offer, if any is left.
    fn next_offer(&self, tasks: &[TaskTime]) -> Option<usize> {
        let offers = &tasks[self.task].offers;
        (self.next..offers.len()).find(|&k| offers[k].taken)
    }
}

/// One simulated worker.
#[derive(Debug, Default)]
struct Worker {
    /// The task it runs and, below it, the tasks that built a refused child
    /// themselves.
    stack: Vec<Frame>,
    /// Claiming regions (it took a token).
    claiming: bool,
    /// When it last finished work.
    done_at: Duration,
}

/// Predict `profile`'s build on `threads` workers (see the module).
///
/// # Errors
///
/// [`Error::Config`] if `threads` is 0, or the profile's tasks are not a
/// task list a build made (an offer of a task that is not in it, a region
/// missing).
pub fn simulate(
    profile: &BuildReport,
    threads: usize,
    model: &ScheduleModel,
) -> Result<Prediction, Error> {
    if threads == 0 {
        return Err(Error::Config {
            field: "threads",
            message: "a schedule needs at least one worker".to_owned(),
        });
    }
    let bad = |message: String| Error::Config {
        field: "profile",
        message,
    };
    let tasks = &profile.tasks;
    // Tasks by id (burnt ids of refused offers have none).
    let top = tasks.iter().map(|t| t.id as usize + 1).max().unwrap_or(0);
    let mut index = vec![usize::MAX; top];
    for (i, t) in tasks.iter().enumerate() {
        index[t.id as usize] = i;
    }
    let regions = if tasks.is_empty() { 0 } else { profile.regions };
    for j in 0..regions {
        if index.get(j).is_none_or(|&i| i == usize::MAX) {
            return Err(bad(format!("region {j} has no task")));
        }
    }
    for t in tasks {
        for o in t.offers.iter().filter(|o| o.taken) {
            if index.get(o.child as usize).is_none_or(|&i| i == usize::MAX) {
                return Err(bad(format!(
                    "task {} offered task {}, which is not in the list",
                    t.id, o.child
                )));
            }
        }
    }

    let t = threads as u32;
    let stretch = if threads > 1 && model.slowdown.is_finite() {
        model.slowdown.max(1.0)
    } else {
        1.0
    };
    let mut serial = Duration::ZERO;
    let mut data_parallel = Duration::ZERO;
    for p in &profile.phases {
        match p.kind {
            PhaseKind::Serial => serial += p.time,
            PhaseKind::DataParallel if threads > 1 => {
                data_parallel += (p.time / t).mul_f64(stretch) + model.dispatch;
            }
            PhaseKind::DataParallel => data_parallel += p.time,
            PhaseKind::Tasks => {}
        }
    }
    let capacity = profile.task_pool_capacity.max(1);
    let run = run_tasks(
        tasks,
        &index,
        regions,
        Pool {
            threads,
            capacity,
            handoff: model.handoff,
            stretch,
        },
    );
    let work = tasks
        .iter()
        .map(|t| t.duration().mul_f64(stretch))
        .sum::<Duration>();
    let idle = (run.makespan * t).saturating_sub(work);
    Ok(Prediction {
        threads,
        serial,
        data_parallel,
        tasks: run.makespan,
        total: serial + data_parallel + run.makespan,
        work,
        idle,
        refused: run.refused,
        tasks_run: run.started,
    })
}

/// What the task phase's replay found.
struct Run {
    makespan: Duration,
    refused: usize,
    started: usize,
}

/// The simulated workers and task pool.
#[derive(Clone, Copy, Debug)]
struct Pool {
    threads: usize,
    capacity: usize,
    handoff: Duration,
    /// Every task time is multiplied by this.
    stretch: f64,
}

/// Replay the task phase: an event per worker (its next offer, the end of
/// its task, or a wake-up), taken in time order.
fn run_tasks(tasks: &[TaskTime], index: &[usize], regions: usize, pool: Pool) -> Run {
    let Pool {
        threads,
        capacity,
        handoff,
        stretch,
    } = pool;
    // A task's offers and end on the stretched clock.
    let at = |o: &super::report::Offer| o.at.mul_f64(stretch);
    let end = |t: &TaskTime| t.duration().mul_f64(stretch);
    let mut workers: Vec<Worker> = (0..threads).map(|_| Worker::default()).collect();
    let mut queue: VecDeque<Entry> = VecDeque::new();
    for _ in 0..regions.min(capacity) {
        queue.push_back(Entry::Regions);
    }
    let mut next_region = 0usize;
    let (mut refused, mut started) = (0usize, 0usize);
    // (time, sequence, worker): the sequence keeps ties in a fixed order.
    let mut events: BinaryHeap<Reverse<(Duration, u64, usize)>> = BinaryHeap::new();
    let mut seq = 0u64;
    let mut idle: VecDeque<usize> = VecDeque::new();
    for w in 0..threads {
        events.push(Reverse((Duration::ZERO, seq, w)));
        seq += 1;
    }
    // Each worker has at most one pending event, none while it is parked
    // (in `idle`).
    while let Some(Reverse((now, _, w))) = events.pop() {
        let worker = &mut workers[w];
        // Handle the event at the top frame: an offer or the task's end.
        if let Some(frame) = worker.stack.last().copied() {
            match frame.next_offer(tasks) {
                Some(k) => {
                    let o = tasks[frame.task].offers[k];
                    let top = worker.stack.last_mut().expect("a frame");
                    top.next = k + 1;
                    top.elapsed = at(&o).max(frame.elapsed);
                    let child = index[o.child as usize];
                    if queue.len() < capacity {
                        queue.push_back(Entry::Task(child));
                        if let Some(sleeper) = idle.pop_front() {
                            events.push(Reverse((now + handoff, seq, sleeper)));
                            seq += 1;
                        }
                    } else {
                        refused += 1;
                        worker.stack.push(Frame::start(child));
                    }
                }
                None => {
                    worker.stack.pop();
                    worker.done_at = now;
                }
            }
        }
        // Find work if the worker has none.
        if worker.stack.is_empty() {
            loop {
                if worker.claiming && next_region < regions {
                    worker.stack.push(Frame::start(index[next_region]));
                    next_region += 1;
                    started += 1;
                    break;
                }
                worker.claiming = false;
                match queue.pop_front() {
                    Some(Entry::Regions) => worker.claiming = true,
                    Some(Entry::Task(i)) => {
                        worker.stack.push(Frame::start(i));
                        started += 1;
                        break;
                    }
                    None => break,
                }
            }
        }
        // Schedule its next event, or park it.
        match worker.stack.last() {
            Some(frame) => {
                let task = &tasks[frame.task];
                let next_at = frame
                    .next_offer(tasks)
                    .map_or(end(task), |k| at(&task.offers[k]).min(end(task)));
                let wait = next_at.saturating_sub(frame.elapsed);
                events.push(Reverse((now + wait, seq, w)));
                seq += 1;
            }
            None => idle.push_back(w),
        }
    }
    Run {
        makespan: workers.iter().map(|w| w.done_at).max().unwrap_or_default(),
        refused,
        started,
    }
}

/// The bandwidth ceiling: the build can be no faster than the bytes it
/// streams from memory ([`BuildReport::bytes_moved`]) over the bandwidth
/// `threads` workers get, `min(threads * per_core, socket)` in bytes a
/// second.
pub fn bandwidth_floor(
    profile: &BuildReport,
    threads: usize,
    per_core: f64,
    socket: f64,
) -> Duration {
    let bandwidth = (threads as f64 * per_core).min(socket);
    if bandwidth <= 0.0 || !bandwidth.is_finite() {
        return Duration::ZERO;
    }
    Duration::from_secs_f64(profile.bytes_moved() as f64 / bandwidth)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::report::{Offer, Phase};

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    fn task(id: u32, parent: Option<u32>, dur: u64, offers: &[(u64, u32)]) -> TaskTime {
        TaskTime {
            id,
            parent,
            region: 0,
            worker: 0,
            start: Duration::ZERO,
            end: ms(dur),
            refs: 0,
            visits: 0,
            big_visits: 0,
            nodes: 0,
            leaf_refs: 0,
            offers: offers
                .iter()
                .map(|&(at, child)| Offer {
                    at: ms(at),
                    child,
                    taken: true,
                })
                .collect(),
        }
    }

    fn profile(regions: usize, capacity: usize, tasks: Vec<TaskTime>) -> BuildReport {
        BuildReport {
            threads: 1,
            planned_threads: regions,
            task_pool_capacity: capacity,
            regions,
            phases: vec![
                Phase {
                    name: "bounds",
                    kind: PhaseKind::DataParallel,
                    time: ms(40),
                },
                Phase {
                    name: "merge",
                    kind: PhaseKind::Serial,
                    time: ms(5),
                },
            ],
            tasks,
            ..BuildReport::default()
        }
    }

    fn no_overhead() -> ScheduleModel {
        ScheduleModel {
            dispatch: Duration::ZERO,
            handoff: Duration::ZERO,
            slowdown: 1.0,
        }
    }

    #[test]
    fn one_worker_runs_everything_in_turn_and_two_share_the_offered_child() {
        // Region 0 offers task 2 at 10 ms; region 1 alone.
        let p = profile(
            2,
            256,
            vec![
                task(0, None, 30, &[(10, 2)]),
                task(1, None, 20, &[]),
                task(2, Some(0), 50, &[]),
            ],
        );
        let r = simulate(&p, 1, &no_overhead()).unwrap();
        assert_eq!(r.tasks, ms(100));
        assert_eq!(r.total, ms(145));
        assert_eq!((r.refused, r.tasks_run, r.idle), (0, 3, Duration::ZERO));
        let r = simulate(&p, 2, &no_overhead()).unwrap();
        // Worker 1: region 1 (0-20), then task 2 (20-70); worker 0: region 0.
        assert_eq!(r.tasks, ms(70));
        assert_eq!(r.data_parallel, ms(20));
        assert_eq!(r.total, ms(95));
        assert_eq!(r.idle, ms(40));
    }

    #[test]
    fn a_full_pool_makes_the_offering_worker_build_the_child() {
        // One region, capacity 1: the token leaves the pool when taken, so
        // the first offer fits and the second, made before anyone took the
        // first, is refused and built inline, with its own offer.
        let p = profile(
            1,
            1,
            vec![
                task(0, None, 10, &[(2, 1), (4, 2)]),
                task(1, Some(0), 10, &[]),
                task(2, Some(0), 10, &[(1, 3)]),
                task(3, Some(2), 10, &[]),
            ],
        );
        let r = simulate(&p, 1, &no_overhead()).unwrap();
        assert_eq!(
            r.refused, 2,
            "task 2 and then its child 3 find the pool full"
        );
        assert_eq!(r.tasks, ms(40));
        let r = simulate(&p, 2, &no_overhead()).unwrap();
        // Worker 1 takes task 1 at 2 ms (2-12), so task 2 fits in the pool
        // at 4 ms; worker 0 ends region 0 at 10 and takes it (10-20), pushing
        // task 3 at 11, which worker 1 takes at 12 (12-22).
        assert_eq!(r.refused, 0);
        assert_eq!(r.tasks, ms(22));
    }

    #[test]
    fn the_handoff_delays_a_task_taken_by_an_idle_worker() {
        let p = profile(
            1,
            256,
            vec![task(0, None, 10, &[(0, 1)]), task(1, Some(0), 10, &[])],
        );
        let model = ScheduleModel {
            dispatch: ms(1),
            handoff: ms(3),
            slowdown: 1.0,
        };
        let r = simulate(&p, 2, &model).unwrap();
        assert_eq!(r.tasks, ms(13));
        assert_eq!(r.data_parallel, ms(21));
    }

    #[test]
    fn the_slowdown_stretches_work_on_more_than_one_worker() {
        let p = profile(
            1,
            256,
            vec![task(0, None, 10, &[(0, 1)]), task(1, Some(0), 10, &[])],
        );
        let model = ScheduleModel {
            slowdown: 1.5,
            ..no_overhead()
        };
        let r = simulate(&p, 2, &model).unwrap();
        assert_eq!((r.tasks, r.data_parallel, r.work), (ms(15), ms(30), ms(30)));
        // One worker runs alone: no slowdown.
        let r = simulate(&p, 1, &model).unwrap();
        assert_eq!((r.tasks, r.data_parallel), (ms(20), ms(40)));
    }

    #[test]
    fn a_broken_task_list_is_an_error() {
        let p = profile(2, 256, vec![task(0, None, 10, &[(1, 7)])]);
        assert!(simulate(&p, 2, &no_overhead()).is_err());
        let p = profile(1, 256, vec![task(0, None, 10, &[(1, 7)])]);
        assert!(simulate(&p, 2, &no_overhead()).is_err());
        assert!(simulate(&p, 0, &no_overhead()).is_err());
    }
}
