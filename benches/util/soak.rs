//! The soak run, shared by `cargo bench --bench soak` (2,000 frames a
//! scene) and `tests/soak.rs` (100): a dynamic scene animated frame after
//! frame, each frame's update and rebuild counted by the process's
//! [`CountingAllocator`], the live heap bytes watched after a warm-up,
//! every `check_every`-th tree validated and a sample of rays compared with
//! brute force over the frame's merged mesh.

use std::sync::Arc;
use std::time::{Duration, Instant};

use kdray::build::{BuildConfig, Builder};
use kdray::kdtree::{BruteForce, Traceable};
use kdray::runtime::{CountingAllocator, WorkerPool};
use kdray::scene::animation::frame_time;
use kdray::scene::dynamic::DynamicScene;

/// How a soak run goes.
pub struct Soak {
    /// Frames in all.
    pub frames: usize,
    /// Frames of one pass through the animation (it plays forward, then
    /// again from the start).
    pub period: usize,
    /// Frames before the live heap must stay flat and frames allocate
    /// nothing.
    pub warm_up: usize,
    /// Validate the tree and compare rays every this many frames.
    pub check_every: usize,
    /// Rays compared with brute force at each check.
    pub rays: usize,
    /// Worker threads.
    pub threads: usize,
}

/// What a soak run saw.
#[derive(Debug)]
pub struct SoakReport {
    pub frames: usize,
    /// Heap allocations of the updates and rebuilds after the warm-up.
    pub allocations_after_warm_up: usize,
    /// The most live heap bytes at any point of the run.
    pub peak_live_bytes: usize,
    /// The least and most live heap bytes at the end of a frame after the
    /// warm-up (equal when the heap stays flat).
    pub live_after_warm_up: (usize, usize),
    pub validations: usize,
    pub rays_checked: usize,
    pub mismatches: usize,
    /// Mean update + rebuild time of a frame.
    pub mean_frame: Duration,
}

impl SoakReport {
    /// The run's failures, if any: a frame after the warm-up allocated, the
    /// live heap moved, a ray differed from brute force.
    pub fn failures(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.allocations_after_warm_up > 0 {
            out.push(format!(
                "{} heap allocations after the warm-up",
                self.allocations_after_warm_up
            ));
        }
        let (lo, hi) = self.live_after_warm_up;
        if lo != hi {
            out.push(format!(
                "the live heap moved from {lo} to {hi} bytes after the warm-up"
            ));
        }
        if self.mismatches > 0 {
            out.push(format!("{} rays differ from brute force", self.mismatches));
        }
        out
    }

    /// One line of figures.
    pub fn line(&self, name: &str) -> String {
        let (lo, hi) = self.live_after_warm_up;
        format!(
            "{name}: {} frames, {:.1} ms a frame (update + rebuild); heap allocations after the warm-up {}; \
             live heap after the warm-up {lo}..{hi} bytes ({:.1} MiB), peak {:.1} MiB; \
             {} trees validated, {} rays against brute force, {} mismatches",
            self.frames,
            self.mean_frame.as_secs_f64() * 1e3,
            self.allocations_after_warm_up,
            hi as f64 / (1 << 20) as f64,
            self.peak_live_bytes as f64 / (1 << 20) as f64,
            self.validations,
            self.rays_checked,
            self.mismatches,
        )
    }
}

/// Animate `scene` as `soak` says; panics on an error from the library
/// (an update, a build, a validation).
pub fn soak(mut scene: DynamicScene, soak: &Soak, heap: &CountingAllocator) -> SoakReport {
    let pool = Arc::new(WorkerPool::new(soak.threads).expect("a pool"));
    let builder = Builder::with_pool(BuildConfig::default(), pool.clone());
    heap.reset_peak();
    let mut report = SoakReport {
        frames: soak.frames,
        allocations_after_warm_up: 0,
        peak_live_bytes: 0,
        live_after_warm_up: (usize::MAX, 0),
        validations: 0,
        rays_checked: 0,
        mismatches: 0,
        mean_frame: Duration::ZERO,
    };
    let mut busy = Duration::ZERO;
    for f in 0..soak.frames {
        let time = frame_time(f % soak.period, soak.period);
        let start = Instant::now();
        let allocations = heap.allocations_during(|| {
            scene.set_time_on(&pool, time).expect("the update");
            scene.rebuild(&builder).expect("the rebuild");
        });
        busy += start.elapsed();
        if f >= soak.warm_up {
            report.allocations_after_warm_up += allocations;
        }
        if f % soak.check_every == soak.check_every - 1 {
            check(&scene, soak, f, &mut report);
        }
        if f >= soak.warm_up {
            let live = heap.live_bytes();
            let (lo, hi) = &mut report.live_after_warm_up;
            *lo = (*lo).min(live);
            *hi = (*hi).max(live);
        }
    }
    report.peak_live_bytes = heap.peak_bytes();
    report.mean_frame = busy / soak.frames.max(1) as u32;
    if report.live_after_warm_up.0 == usize::MAX {
        report.live_after_warm_up = (0, 0);
    }
    report
}

/// Validate frame `f`'s dynamic tree and compare rays with brute force over
/// the merged mesh (what it allocates is freed before the frame ends).
fn check(scene: &DynamicScene, soak: &Soak, f: usize, report: &mut SoakReport) {
    scene
        .dynamic_tree()
        .validate(scene.dynamic_mesh())
        .unwrap_or_else(|e| panic!("frame {f}: {e}"));
    report.validations += 1;
    let merged = scene.merged_mesh().expect("the merged mesh");
    let reference = BruteForce::new(&merged);
    let layers = scene.layers();
    for ray in kdray::generate::rays_at(merged.bounds(), soak.rays, f as u64) {
        report.rays_checked += 1;
        if layers.intersect(&ray) != reference.intersect(&ray)
            || layers.occluded(&ray) != reference.occluded(&ray)
        {
            report.mismatches += 1;
        }
    }
}

/// Soak every scene in turn (each made when its turn comes), printing each
/// report's line; when any failed, print the failures and exit with status
/// 1 once all have run. Returns the reports.
pub fn soak_all<'a>(
    scenes: impl IntoIterator<Item = (&'a str, DynamicScene)>,
    run: &Soak,
    heap: &CountingAllocator,
) -> Vec<SoakReport> {
    let mut failures = Vec::new();
    let mut reports = Vec::new();
    for (name, scene) in scenes {
        let report = soak(scene, run, heap);
        println!("{}", report.line(name));
        failures.extend(
            report
                .failures()
                .into_iter()
                .map(|f| format!("{name}: {f}")),
        );
        reports.push(report);
    }
    if !failures.is_empty() {
        for f in &failures {
            eprintln!("FAILED: {f}");
        }
        std::process::exit(1);
    }
    reports
}
