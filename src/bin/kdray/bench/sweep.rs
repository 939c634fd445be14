//! The time-against-error sweep: the fast builder with one knob changed at
//! a time from its defaults (bins, skipping, the exact-SAH threshold, the
//! clustering factor k, the task-pool capacity), the other presets, and the
//! exact builder; each point's build ms, SAH ratio, render Mrays/s and hit
//! mismatch, and whether it is on the Pareto front of build ms against SAH
//! ratio.

use std::sync::Arc;

use kdray::build::{BuildConfig, Builder};
use kdray::metrics::{pareto_front, ratio, timed_median, HitMismatch};
use kdray::runtime::WorkerPool;
use kdray::Error;

use super::figures::{Case, Row};
use super::Effort;

/// One point of the sweep.
#[derive(Clone, Debug)]
pub struct SweepPoint {
    /// Mesh name.
    pub mesh: String,
    /// Its triangles.
    pub triangles: usize,
    /// Threads of the build and the render.
    pub threads: usize,
    /// The knob changed from the fast preset (`preset` for whole presets,
    /// `builder` for the exact builder).
    pub knob: &'static str,
    /// Its value.
    pub value: String,
    /// Median build ms.
    pub build_ms: f64,
    /// SAH cost over the exact builder's.
    pub sah_ratio: f64,
    /// Mrays/s of primary plus shadow rays.
    pub mrays: f64,
    /// Hits against brute force.
    pub mismatch: HitMismatch,
    /// True when no other point of the mesh is both faster to build and
    /// better by the SAH.
    pub pareto: bool,
}

/// The binned builder's points: `(knob, value, settings)`.
fn settings(threads: usize) -> Vec<(&'static str, String, BuildConfig)> {
    let fast = BuildConfig::fast().with_threads(threads);
    let mut out = vec![("preset", "fast (default)".to_owned(), fast.clone())];
    for bins in [8, 16, 64, 128] {
        out.push(("bins", bins.to_string(), fast.clone().with_bins(bins)));
    }
    out.push((
        "skipping",
        "off".to_owned(),
        fast.clone().with_skipping(false),
    ));
    for sweep_threshold in [0, 8, 128, 512] {
        let mut c = fast.clone();
        c.sweep_threshold = sweep_threshold;
        out.push(("sweep threshold", sweep_threshold.to_string(), c));
    }
    for cluster_factor in [2, 4, 8] {
        let mut c = fast.clone();
        c.cluster_factor = cluster_factor;
        out.push(("cluster k", cluster_factor.to_string(), c));
    }
    for capacity in [1, 16, 4096] {
        let c = fast.clone().with_task_pool_capacity(capacity);
        out.push(("task pool", capacity.to_string(), c));
    }
    out.push((
        "preset",
        "balanced".to_owned(),
        BuildConfig::balanced().with_threads(threads),
    ));
    out
}

/// Sweep `case` on `pool`; `exact` is the exact builder's row of the same
/// mesh at the same thread count, the sweep's last point.
pub fn run(
    case: &mut Case,
    pool: &Arc<WorkerPool>,
    effort: &Effort,
    exact: &Row,
) -> Result<Vec<SweepPoint>, Error> {
    let threads = pool.threads();
    let mut points = Vec::new();
    for (knob, value, config) in settings(threads) {
        let builder = Builder::with_pool(config, pool.clone());
        let mut tree = builder.build(case.mesh())?;
        let (build_ms, last) =
            timed_median(effort.builds, || builder.rebuild(case.mesh(), &mut tree));
        last?;
        let (mismatch, mrays) = case.quality(pool, &tree, effort.frames)?;
        points.push(SweepPoint {
            mesh: case.name.clone(),
            triangles: case.mesh().len(),
            threads,
            knob,
            value,
            build_ms,
            sah_ratio: ratio(tree.stats().sah_cost, case.exact_sah),
            mrays,
            mismatch,
            pareto: false,
        });
    }
    points.push(SweepPoint {
        mesh: case.name.clone(),
        triangles: case.mesh().len(),
        threads,
        knob: "builder",
        value: "build_exact".to_owned(),
        build_ms: exact.build_ms,
        sah_ratio: exact.sah_ratio,
        mrays: exact.shadow_mrays,
        mismatch: exact.mismatch,
        pareto: false,
    });
    let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.build_ms, p.sah_ratio)).collect();
    for (p, on) in points.iter_mut().zip(pareto_front(&xy)) {
        p.pareto = on;
    }
    Ok(points)
}
