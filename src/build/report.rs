//! What one build did and when: the wall time of each phase and, for each
//! subtree task, its worker, start, end, work and the children it offered
//! ([`BuildReport`], from [`Builder::rebuild_reported`](super::Builder::rebuild_reported)).
//!
//! Recording costs a clock read at each phase, task and offer (a few hundred
//! a frame); a build that does not ask for a report reads no clock.

use std::time::{Duration, Instant};

/// How a phase shares out over the workers.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhaseKind {
    /// On the caller alone.
    Serial,
    /// Every worker takes an even share of one pass over the primitives.
    DataParallel,
    /// The subtree tasks, on the task pool (see [`BuildReport::tasks`]).
    Tasks,
}

/// One phase of a build and its wall time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phase {
    /// What it does: `triangles` (copy the mesh's triangles into the tree),
    /// `bounds` (the primitives' boxes), `prepare` (the last frame's memory
    /// kept, and grown where that frame passed its room), `cluster` (the
    /// clustering's bins), `plan` (the clustering planes, the top levels,
    /// the workers' memory), `subtrees` (the tasks), `merge` (lay the
    /// blocks out in one tree), and on one thread `build` (the whole tree
    /// as one task, after the last frame's memory is kept) and `copy`
    /// (into the tree).
    pub name: &'static str,
    /// How it runs.
    pub kind: PhaseKind,
    /// Its wall time.
    pub time: Duration,
}

/// A right child a task offered to the task pool.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Offer {
    /// When, counted from the task's start.
    pub at: Duration,
    /// The id the child's task got (also when it was refused: the id is
    /// then burnt, and the offering task built the child itself).
    pub child: u32,
    /// The pool took it (false: it was full).
    pub taken: bool,
}

/// One subtree task: a region of the clustering or an offered child.
#[derive(Clone, Debug, PartialEq)]
pub struct TaskTime {
    /// Its id: regions are `0..regions`, offered children count on from
    /// there in the order offered.
    pub id: u32,
    /// The task that offered it (`None` for a region).
    pub parent: Option<u32>,
    /// The region its subtree is in.
    pub region: u32,
    /// The worker that ran it.
    pub worker: u32,
    /// Start and end, counted from the start of the `subtrees` phase.
    pub start: Duration,
    /// See `start`.
    pub end: Duration,
    /// References in its root's list.
    pub refs: usize,
    /// References visited: the sum of the list lengths of every node it
    /// split or made a leaf (a subtree handed to the small-node builder
    /// counts once, at its root).
    pub visits: u64,
    /// The part of `visits` in nodes of at least
    /// [`BIG_NODE`] references, whose lists and boxes do not fit a core's
    /// cache: what a build streams from memory.
    pub big_visits: u64,
    /// Nodes it made.
    pub nodes: usize,
    /// Leaf references it made.
    pub leaf_refs: usize,
    /// The right children it offered, in order.
    pub offers: Vec<Offer>,
}

impl TaskTime {
    /// Its wall time.
    pub fn duration(&self) -> Duration {
        self.end.saturating_sub(self.start)
    }
}

/// Nodes with at least this many references count as streamed from memory
/// in [`TaskTime::big_visits`]: their index list and boxes (36 bytes a
/// reference) pass 1 MiB, more than a core's L2 cache.
pub const BIG_NODE: usize = 1 << 15;

/// What one build did and when.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BuildReport {
    /// Workers that ran it.
    pub threads: usize,
    /// Workers the clustering was planned for: `threads`, except in a
    /// schedule profile (see
    /// [`Builder::schedule_profiler`](super::Builder::schedule_profiler)),
    /// which runs the tasks of a build for many workers on one.
    pub planned_threads: usize,
    /// The task pool's capacity the build was configured with.
    pub task_pool_capacity: usize,
    /// Primitives built over.
    pub prims: usize,
    /// Regions of the clustering (1 on one thread).
    pub regions: usize,
    /// The whole build's wall time.
    pub total: Duration,
    /// The phases, in order.
    pub phases: Vec<Phase>,
    /// The subtree tasks, by id (refused offers' burnt ids left out).
    pub tasks: Vec<TaskTime>,
    /// Nodes and leaf references of the finished tree.
    pub tree_nodes: usize,
    /// See `tree_nodes`.
    pub tree_refs: usize,
}

impl BuildReport {
    /// The summed time of the phases of `kind`.
    pub fn time_of(&self, kind: PhaseKind) -> Duration {
        self.phases
            .iter()
            .filter(|p| p.kind == kind)
            .map(|p| p.time)
            .sum()
    }

    /// The time of the `subtrees` phase (the task pool's), zero if none.
    pub fn task_phase(&self) -> Duration {
        self.time_of(PhaseKind::Tasks)
    }

    /// Each worker's idle time in the `subtrees` phase: the phase's wall
    /// time less the time the worker spent in tasks.
    pub fn idle_per_worker(&self) -> Vec<Duration> {
        let mut busy = vec![Duration::ZERO; self.threads];
        for t in &self.tasks {
            if let Some(b) = busy.get_mut(t.worker as usize) {
                *b += t.duration();
            }
        }
        let phase = self.task_phase();
        busy.into_iter().map(|b| phase.saturating_sub(b)).collect()
    }

    /// The longest task.
    pub fn largest_task(&self) -> Option<&TaskTime> {
        self.tasks.iter().max_by_key(|t| t.duration())
    }

    /// Bytes the build streams from memory, by the model of
    /// [`BuildReport::bytes_per_prim`].
    pub fn bytes_moved(&self) -> u64 {
        let n = self.prims as u64;
        let mut bytes = 0u64;
        for p in &self.phases {
            bytes += match p.name {
                // Read three indices and three vertices, write 36 bytes (and
                // find the scene box on the way).
                "triangles" => n * (12 + 36 + 36),
                // A mesh's boxes are made from its triangles as the passes
                // read them: nothing to stream here.
                "bounds" => 0,
                // Read every triangle (its box).
                "cluster" => n * 36,
                // Every region reads every triangle and writes its list.
                "subtrees" => self.regions as u64 * n * 36 + n * 4,
                // Read and write every node and leaf reference.
                "merge" | "copy" => 2 * (self.tree_nodes as u64 * 8 + self.tree_refs as u64 * 4),
                "build" => n * 36,
                _ => 0,
            };
        }
        // A large node is read twice (binning, splitting: index and
        // triangle) and its children's lists written.
        let big: u64 = self.tasks.iter().map(|t| t.big_visits).sum();
        bytes + big * (2 * (4 + 36) + 4)
    }

    /// [`BuildReport::bytes_moved`] a primitive. The model, for a mesh,
    /// whose boxes are made from its triangles as they are read: each pass
    /// over the whole input reads and writes its arrays once (triangle copy
    /// 84 bytes, clustering bins 36, each region's gather 36 a primitive per
    /// region, the merge 16 a node and 8 a leaf reference), and every node
    /// of at least [`BIG_NODE`] references reads its list and triangles
    /// twice and writes its children's lists (84 bytes a reference);
    /// smaller nodes are taken to stay in cache.
    pub fn bytes_per_prim(&self) -> f64 {
        self.bytes_moved() as f64 / self.prims.max(1) as f64
    }
}

/// The clock of a recorded build: laps for phases, marks for tasks.
#[derive(Debug)]
pub(crate) struct Clock {
    start: Instant,
    last: Instant,
    pub(crate) report: BuildReport,
}

impl Clock {
    /// A clock started now.
    pub(crate) fn start() -> Clock {
        let now = Instant::now();
        Clock {
            start: now,
            last: now,
            report: BuildReport::default(),
        }
    }

    /// End a phase now: the time since the last lap.
    pub(crate) fn lap(&mut self, name: &'static str, kind: PhaseKind) {
        let now = Instant::now();
        self.report.phases.push(Phase {
            name,
            kind,
            time: now - self.last,
        });
        self.last = now;
    }

    /// The start of the current phase.
    pub(crate) fn phase_start(&self) -> Instant {
        self.last
    }

    /// Close the report.
    pub(crate) fn finish(mut self) -> BuildReport {
        self.report.total = self.start.elapsed();
        self.report.tasks.sort_by_key(|t| t.id);
        self.report
    }
}

/// End phase `name` on the clock, if there is one.
pub(crate) fn lap(clock: &mut Option<&mut Clock>, name: &'static str, kind: PhaseKind) {
    if let Some(c) = clock {
        c.lap(name, kind);
    }
}
