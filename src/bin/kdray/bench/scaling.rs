//! Thread scaling of the fast builder: the phase report of real builds at
//! each thread count, and the build time predicted for 1 to 64 workers by
//! replaying, on a simulated schedule, the task list of a build planned for
//! that many workers and timed on one (see `kdray::build::schedule`).
//!
//! The prediction for the thread counts this machine has is printed beside
//! the measured build; the bandwidth ceiling (the bytes the build streams
//! over the bandwidth the workers get) is a second bound.

use std::sync::Arc;
use std::time::{Duration, Instant};

use kdray::build::schedule::{bandwidth_floor, simulate, Prediction, ScheduleModel};
use kdray::build::{BuildConfig, BuildReport, Builder, PhaseKind};
use kdray::metrics::{median, median_time, ms};
use kdray::runtime::{TaskPool, WorkerPool};
use kdray::{Error, KdTree, Mesh};
use parking_lot::Mutex;

/// The worker counts predicted.
pub const PREDICTED: [usize; 7] = [1, 2, 4, 8, 16, 32, 64];

/// A prediction is called right when it is within this of the measured
/// build.
pub const TOLERANCE: f64 = 0.10;

/// What the machine's workers cost beyond the work itself, and its memory
/// bandwidth.
#[derive(Clone, Copy, Debug)]
pub struct Machine {
    /// The simulation's overheads.
    pub model: ScheduleModel,
    /// One core's streaming read bandwidth, bytes a second (measured).
    pub core_bandwidth: f64,
    /// The socket's bandwidth the ceiling assumes, bytes a second (stated).
    pub socket_bandwidth: f64,
}

impl Machine {
    /// Measure the overheads on `pool` (defaults on one thread) and one
    /// core's read bandwidth; `socket_gbs` is the stated socket bandwidth.
    pub fn measure(pool: &WorkerPool, socket_gbs: f64) -> Machine {
        let mut model = ScheduleModel::default();
        if pool.threads() > 1 {
            model.dispatch = dispatch_cost(pool);
            model.handoff = handoff_cost(pool);
        }
        Machine {
            model,
            core_bandwidth: read_bandwidth(),
            socket_bandwidth: socket_gbs * 1e9,
        }
    }
}

/// Median wall time of an empty broadcast: waking every worker and waiting
/// for the last.
fn dispatch_cost(pool: &WorkerPool) -> Duration {
    median_time(201, || pool.broadcast(|_| {})).0
}

/// Median time from a push to the pushed task starting on another worker
/// (in a task phase on `pool`, the pusher busy meanwhile).
fn handoff_cost(pool: &WorkerPool) -> Duration {
    let tasks: TaskPool<u8> = TaskPool::with_capacity(4).expect("a 4-entry pool");
    let mut times = Vec::with_capacity(101);
    for _ in 0..101 {
        let pushed = Mutex::new(None::<Instant>);
        let started = Mutex::new(None::<Duration>);
        tasks.try_push(0).expect("room");
        pool.run_tasks(&tasks, |ctx, kind| {
            if kind == 0 {
                *pushed.lock() = Some(Instant::now());
                ctx.try_push(1).expect("room");
                // Stay busy so another worker takes the child.
                let t = Instant::now();
                while t.elapsed() < Duration::from_micros(200) && started.lock().is_none() {
                    std::hint::spin_loop();
                }
            } else if let Some(p) = *pushed.lock() {
                *started.lock() = Some(p.elapsed());
            }
        });
        if let Some(d) = started.into_inner() {
            times.push(d);
        }
    }
    if times.is_empty() {
        return ScheduleModel::default().handoff;
    }
    median(&mut times)
}

/// How much slower a worker builds while every other worker of a pool
/// builds too (shared caches, memory bandwidth, clock): one-thread builds
/// of the mesh, alone on the caller and on every worker at once (each its
/// own builder and tree, timed by its worker). The one-worker profile cannot
/// see this; the simulation stretches every task and pass by it.
struct Corun<'a> {
    pool: &'a WorkerPool,
    builders: Vec<Builder>,
    trees: Vec<Mutex<KdTree>>,
    alone: Vec<Duration>,
    together: Vec<Duration>,
}

/// The time a round of co-run samples goes on for (small meshes take many
/// samples: their builds' times scatter most).
const CORUN_ROUND: Duration = Duration::from_millis(400);

/// The most co-run samples a round takes.
const CORUN_MAX_SAMPLES: usize = 16;

impl<'a> Corun<'a> {
    fn new(pool: &'a WorkerPool) -> Corun<'a> {
        let t = pool.threads();
        let config = BuildConfig::default().with_threads(1);
        Corun {
            pool,
            builders: (0..t).map(|_| Builder::new(config.clone())).collect(),
            trees: (0..t).map(|_| Mutex::new(KdTree::empty())).collect(),
            alone: Vec::new(),
            together: Vec::new(),
        }
    }

    /// Build on every worker at once; each worker's time.
    fn together(&self, mesh: &Mesh) -> Result<Vec<Duration>, Error> {
        let times = Mutex::new(Vec::with_capacity(self.builders.len()));
        let error = Mutex::new(None::<Error>);
        self.pool.broadcast(|w| {
            let s = Instant::now();
            match self.builders[w].rebuild(mesh, &mut self.trees[w].lock()) {
                Ok(()) => times.lock().push(s.elapsed()),
                Err(e) => {
                    error.lock().get_or_insert(e);
                }
            }
        });
        match error.into_inner() {
            Some(e) => Err(e),
            None => Ok(times.into_inner()),
        }
    }

    /// Samples of each, in turn, for about `CORUN_ROUND` (at least one;
    /// the first call also warms every builder up).
    fn sample(&mut self, mesh: &Mesh) -> Result<(), Error> {
        if self.pool.threads() == 1 {
            return Ok(());
        }
        if self.alone.is_empty() && self.together.is_empty() {
            self.together(mesh)?;
        }
        let round = Instant::now();
        for _ in 0..CORUN_MAX_SAMPLES {
            let s = Instant::now();
            self.builders[0].rebuild(mesh, &mut self.trees[0].lock())?;
            self.alone.push(s.elapsed());
            let times = self.together(mesh)?;
            self.together.extend(times);
            if round.elapsed() >= CORUN_ROUND {
                break;
            }
        }
        Ok(())
    }

    /// The median time together over the median time alone (1 on one
    /// thread).
    fn slowdown(&mut self) -> f64 {
        if self.alone.is_empty() || self.together.is_empty() {
            return 1.0;
        }
        median(&mut self.together).as_secs_f64() / median(&mut self.alone).as_secs_f64()
    }
}

/// One core's streaming read bandwidth over 256 MiB, best of 3, in bytes a
/// second.
fn read_bandwidth() -> f64 {
    let words = 32 << 20;
    let data: Vec<u64> = (0..words as u64).collect();
    let mut best = f64::INFINITY;
    let mut sink = 0u64;
    for _ in 0..3 {
        let t = Instant::now();
        sink = sink.wrapping_add(data.iter().fold(0u64, |a, &x| a.wrapping_add(x)));
        best = best.min(t.elapsed().as_secs_f64());
    }
    std::hint::black_box(sink);
    (words * 8) as f64 / best
}

/// The median (by total time) of a builder's reports.
fn median_report(mut reports: Vec<BuildReport>) -> BuildReport {
    reports.sort_by_key(|r| r.total);
    let mid = reports.len() / 2;
    reports.swap_remove(mid)
}

/// Builders measured in turn: each builds once to warm up, then every
/// round builds once with each and takes a co-run sample, so that a
/// machine that speeds up or slows down over the run (this one is shared)
/// moves every figure alike; each builder's median report is kept.
fn interleaved(
    builders: &[Builder],
    mut corun: Option<&mut Corun<'_>>,
    mesh: &Mesh,
    runs: usize,
) -> Result<Vec<BuildReport>, Error> {
    let mut trees: Vec<KdTree> = builders.iter().map(|_| KdTree::empty()).collect();
    for (b, tree) in builders.iter().zip(&mut trees) {
        b.rebuild(mesh, tree)?;
    }
    let mut reports: Vec<Vec<BuildReport>> = builders.iter().map(|_| Vec::new()).collect();
    for _ in 0..runs.max(1) {
        for ((b, tree), out) in builders.iter().zip(&mut trees).zip(&mut reports) {
            out.push(b.rebuild_reported(mesh, tree)?);
        }
        if let Some(c) = corun.as_deref_mut() {
            c.sample(mesh)?;
        }
    }
    Ok(reports.into_iter().map(median_report).collect())
}

/// The scaling figures of one mesh.
pub struct Scaling {
    /// The mesh's name.
    pub mesh: String,
    /// Its triangles.
    pub triangles: usize,
    /// Real builds, one per measured thread count (ascending).
    /// (A build below the serial threshold runs on one worker whatever the
    /// thread count: the count is the pool's.)
    pub measured: Vec<(usize, BuildReport)>,
    /// For each of [`PREDICTED`] and each measured count not in it: the
    /// one-worker profile and its prediction.
    pub predicted: Vec<(BuildReport, Prediction)>,
    /// The machine the prediction assumed.
    pub machine: Machine,
}

impl Scaling {
    /// The measured build at `threads`, if it was measured.
    pub fn measured_at(&self, threads: usize) -> Option<&BuildReport> {
        self.measured
            .iter()
            .find(|(t, _)| *t == threads)
            .map(|(_, r)| r)
    }

    /// The one-thread build the speedups are against.
    pub fn baseline(&self) -> Duration {
        self.measured_at(1)
            .or(self.measured.first().map(|(_, r)| r))
            .map_or(Duration::ZERO, |r| r.total)
    }

    /// The bandwidth ceiling at `threads` for the profile planned for it.
    pub fn floor(&self, profile: &BuildReport, threads: usize) -> Duration {
        bandwidth_floor(
            profile,
            threads,
            self.machine.core_bandwidth,
            self.machine.socket_bandwidth,
        )
    }

    /// The predictions at the measured thread counts that miss the
    /// measured build by more than [`TOLERANCE`], as `(threads, error)`.
    pub fn misses(&self) -> Vec<(usize, f64)> {
        self.predicted
            .iter()
            .filter_map(|(_, p)| {
                let m = self.measured_at(p.threads)?;
                let err = relative_error(p.total, m.total);
                (err.abs() > TOLERANCE).then_some((p.threads, err))
            })
            .collect()
    }
}

/// `(predicted - measured) / measured`.
pub fn relative_error(predicted: Duration, measured: Duration) -> f64 {
    predicted.as_secs_f64() / measured.as_secs_f64().max(1e-12) - 1.0
}

/// How many rounds each part of the scaling measurement takes.
#[derive(Clone, Copy, Debug)]
pub struct Rounds {
    /// The real builds at each measured thread count, their profiles and
    /// the co-run samples: what the validation compares.
    pub validated: usize,
    /// The profiles of the other worker counts (predicted only).
    pub predicted: usize,
}

/// Measure `mesh` on each of `pools` and predict 1 to 64 workers.
pub fn measure(
    name: &str,
    mesh: &Mesh,
    pools: &[Arc<WorkerPool>],
    rounds: Rounds,
    machine: Machine,
) -> Result<Scaling, Error> {
    let config = BuildConfig::default();
    let mut builders = Vec::new();
    for pool in pools {
        builders.push(if pool.threads() == 1 {
            Builder::new(config.clone().with_threads(1))
        } else {
            Builder::with_pool(config.clone(), pool.clone())
        });
    }
    let mut measured_counts: Vec<usize> = pools.iter().map(|p| p.threads()).collect();
    measured_counts.dedup();
    for &t in &measured_counts {
        builders.push(Builder::schedule_profiler(config.clone(), t)?);
    }
    let widest = pools.last().expect("at least one pool");
    let mut corun = Corun::new(widest);
    let mut reports = interleaved(&builders, Some(&mut corun), mesh, rounds.validated)?;
    let mut profiles: Vec<(usize, BuildReport)> = measured_counts
        .iter()
        .copied()
        .zip(reports.split_off(pools.len()))
        .collect();
    // The other counts: predicted only, fewer rounds.
    let far: Vec<usize> = PREDICTED
        .iter()
        .copied()
        .filter(|t| !measured_counts.contains(t))
        .collect();
    let far_builders = far
        .iter()
        .map(|&t| Builder::schedule_profiler(config.clone(), t))
        .collect::<Result<Vec<_>, _>>()?;
    let far_reports = interleaved(&far_builders, None, mesh, rounds.predicted)?;
    profiles.extend(far.into_iter().zip(far_reports));
    profiles.sort_by_key(|(t, _)| *t);
    let slowdown = corun.slowdown();
    let model = ScheduleModel {
        slowdown,
        ..machine.model
    };
    let mut predicted = Vec::new();
    for (t, profile) in profiles {
        let p = simulate(&profile, t, &model)?;
        predicted.push((profile, p));
    }
    let measured = measured_counts.into_iter().zip(reports).collect();
    let machine = Machine { model, ..machine };
    Ok(Scaling {
        mesh: name.to_owned(),
        triangles: mesh.len(),
        measured,
        predicted,
        machine,
    })
}

/// Print the phase report of each measured build.
pub fn print_phases(s: &Scaling) {
    println!("\n### {}: phases of the median build\n", s.mesh);
    println!(
        "| threads | total ms | serial ms | data-parallel ms | tasks ms | tasks | largest task ms (refs) | idle per worker ms |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---|");
    for (t, r) in &s.measured {
        let largest = r.largest_task().map_or("-".to_owned(), |t| {
            format!("{:.2} ({})", ms(t.duration()), t.refs)
        });
        let idle: Vec<String> = r
            .idle_per_worker()
            .iter()
            .map(|d| format!("{:.2}", ms(*d)))
            .collect();
        println!(
            "| {} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} | {} |",
            t,
            ms(r.total),
            ms(r.time_of(PhaseKind::Serial)),
            ms(r.time_of(PhaseKind::DataParallel)),
            ms(r.task_phase()),
            r.tasks.len(),
            largest,
            idle.join(" / ")
        );
    }
    let line = |r: &BuildReport| {
        let phases: Vec<String> = r
            .phases
            .iter()
            .map(|p| format!("{} {:.2}", p.name, ms(p.time)))
            .collect();
        phases.join(", ")
    };
    println!("\nPhases, ms:\n");
    for (t, r) in &s.measured {
        println!("- {t} threads: {}", line(r));
    }
    for (profile, _) in &s.predicted {
        println!(
            "- profile planned for {} workers, on one: {}",
            profile.planned_threads,
            line(profile)
        );
    }
}

/// Print measured against predicted, and the prediction to 64 workers.
pub fn print_prediction(s: &Scaling) {
    let base = s.baseline();
    let m = &s.machine;
    println!(
        "\n### {}: thread scaling, measured and predicted ({} triangles)\n",
        s.mesh,
        super::report::thousands(s.triangles)
    );
    println!(
        "Predicted: the tasks of a build planned for T workers, timed on one, replayed on T \
         (task pool {} entries; dispatch {:.1} us a data-parallel pass, hand-off {:.1} us, \
         work {:.3}x slower when all {} workers here build at once: measured here, and taken \
         for every T > 1). Ceiling: bytes streamed over min(T x {:.1} GB/s measured per core, \
         {:.0} GB/s stated socket). Speedups against the measured 1-thread build. The 1-thread \
         row compares two runs of the same serial build (a profile planned for one worker is \
         the serial builder): its error is this run's noise.\n",
        s.predicted.first().map_or(0, |(p, _)| p.task_pool_capacity),
        m.model.dispatch.as_secs_f64() * 1e6,
        m.model.handoff.as_secs_f64() * 1e6,
        m.model.slowdown,
        s.measured.last().map_or(1, |(t, _)| *t),
        m.core_bandwidth / 1e9,
        m.socket_bandwidth / 1e9,
    );
    println!(
        "| threads | regions | tasks | profile ms (1 worker) | predicted ms | measured ms | error | \
         speedup predicted | measured | serial % | idle % | refused | bytes/tri | bandwidth ceiling |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (profile, p) in &s.predicted {
        let measured = s.measured_at(p.threads);
        let (mms, err, msp) = match measured {
            Some(r) => (
                format!("{:.2}", ms(r.total)),
                format!("{:+.1}%", 100.0 * relative_error(p.total, r.total)),
                format!("{:.2}x", base.as_secs_f64() / r.total.as_secs_f64()),
            ),
            None => ("-".into(), "-".into(), "-".into()),
        };
        let floor = s.floor(profile, p.threads);
        let ceiling = base.as_secs_f64() / floor.as_secs_f64().max(1e-12);
        let busy = p.tasks.as_secs_f64() * p.threads as f64;
        println!(
            "| {} | {} | {} | {:.2} | {:.2} | {} | {} | {:.2}x | {} | {:.1} | {:.1} | {} | {:.0} | {:.1}x |",
            p.threads,
            profile.regions,
            profile.tasks.len(),
            ms(profile.total),
            ms(p.total),
            mms,
            err,
            base.as_secs_f64() / p.total.as_secs_f64(),
            msp,
            100.0 * p.serial.as_secs_f64() / p.total.as_secs_f64(),
            100.0 * p.idle.as_secs_f64() / busy.max(1e-12),
            p.refused,
            profile.bytes_per_prim(),
            ceiling,
        );
    }
    for (t, err) in s.misses() {
        println!(
            "\nwarning: at {t} threads the prediction misses the measured build by {:+.1}% (more than {:.0}%)",
            100.0 * err,
            100.0 * TOLERANCE
        );
    }
}
