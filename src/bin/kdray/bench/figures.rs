//! The protocol's figures of one mesh: for the fast builder at each thread
//! count and for the exact builder, build ms, speedup, SAH cost and ratio,
//! Mrays/s (primary; primary + shadow), time to image, peak build bytes per
//! triangle and the hit mismatch against brute force.

use std::sync::Arc;
use std::time::Instant;

use kdray::build::{build_exact, BuildConfig, Builder};
use kdray::kdtree::BruteForce;
use kdray::metrics::{peak_bytes, ratio, timed_median, HitMismatch};
use kdray::render::{Camera, RenderSettings, Renderer};
use kdray::runtime::WorkerPool;
use kdray::scene::{PointLight, Scene};
use kdray::{Error, Hit, KdTree, Mesh, Ray};

use super::Effort;

/// A mesh ready to measure: its scene, the standard view and light, the
/// brute-force hits of a subsample of the primary rays, and the SAH cost of
/// the exact builder's tree, the reference of every SAH ratio.
pub struct Case {
    /// The mesh's name in the tables.
    pub name: String,
    /// The scene (default material, smooth normals); its lights are set per
    /// frame.
    scene: Scene,
    /// The standard view at the bench's image size.
    camera: Camera,
    /// The standard light.
    light: PointLight,
    /// The primary rays whose hits are checked: every `stride`-th pixel.
    sample: Vec<Ray>,
    /// Pixels between two checked rays (1: every ray).
    pub stride: usize,
    /// Brute-force closest hits of `sample`.
    reference: Vec<Option<Hit>>,
    /// Seconds the brute-force reference took.
    pub reference_seconds: f64,
    /// The SAH cost of the tree of `build_exact` (NaN until
    /// [`measure`] has built it).
    pub exact_sah: f64,
}

/// One row of the figures table.
#[derive(Clone, Debug)]
pub struct Row {
    /// Mesh name.
    pub mesh: String,
    /// Its triangles.
    pub triangles: usize,
    /// `fast` (the paper's builder, default settings) or `exact`.
    pub builder: &'static str,
    /// Threads of the build and the render.
    pub threads: usize,
    /// Median build ms.
    pub build_ms: f64,
    /// Build time at the smallest thread count over this one (fast only).
    pub speedup: Option<f64>,
    /// SAH cost of the tree.
    pub sah_cost: f64,
    /// Its ratio to the exact builder's.
    pub sah_ratio: f64,
    /// Mrays/s of primary rays alone.
    pub primary_mrays: f64,
    /// Mrays/s of primary plus shadow rays (the standard light).
    pub shadow_mrays: f64,
    /// Build + one frame with shadows, median ms.
    pub image_ms: f64,
    /// Peak heap bytes of a first build, per triangle.
    pub peak_bytes_per_triangle: f64,
    /// Hits against brute force on the case's ray subsample.
    pub mismatch: HitMismatch,
}

impl Case {
    /// Prepare `mesh`: the brute-force hits of the ray subsample, on `pool`.
    pub fn new(
        name: String,
        mesh: Mesh,
        effort: &Effort,
        pool: &WorkerPool,
    ) -> Result<Case, Error> {
        let bounds = mesh.bounds();
        let camera = Camera::standard_view(bounds, effort.size, effort.size);
        let pixels = camera.width as usize * camera.height as usize;
        let wanted = (effort.brute_force_tests / mesh.len().max(1) as u64).max(256) as usize;
        let stride = pixels.div_ceil(wanted.min(pixels));
        let sample: Vec<Ray> = camera.rays().step_by(stride).collect();

        let start = Instant::now();
        let brute = BruteForce::new(&mesh);
        let reference = closest_hits(pool, &sample, |r| brute.intersect(r));
        drop(brute);
        let reference_seconds = start.elapsed().as_secs_f64();
        Ok(Case {
            name,
            exact_sah: f64::NAN,
            light: Camera::standard_light(bounds),
            scene: Scene::from_mesh(mesh),
            camera,
            sample,
            stride,
            reference,
            reference_seconds,
        })
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        self.scene.mesh()
    }

    /// Rays whose hits are checked.
    pub fn checked_rays(&self) -> usize {
        self.sample.len()
    }

    /// Check `tree` (built over this mesh) before it is timed: its
    /// invariants, and its hits on the sample against brute force.
    pub fn check(&self, pool: &WorkerPool, tree: &KdTree) -> Result<HitMismatch, Error> {
        tree.validate(self.mesh())?;
        let hits = closest_hits(pool, &self.sample, |r| tree.intersect(r));
        Ok(HitMismatch::between(&self.reference, &hits))
    }

    /// The brute-force hits' mismatch of `tree` and its tracing speed
    /// (primary + shadow Mrays/s) at the pool's threads: what each sweep
    /// point reports besides its build time.
    pub fn quality(
        &mut self,
        pool: &Arc<WorkerPool>,
        tree: &KdTree,
        frames: usize,
    ) -> Result<(HitMismatch, f64), Error> {
        let mismatch = self.check(pool, tree)?;
        let mut renderer = Renderer::with_pool(pool.clone(), RenderSettings::default());
        Ok((mismatch, self.mrays(&mut renderer, tree, true, frames)?))
    }

    /// Mrays/s of a median frame of `tree`, with the standard light when
    /// `shadows`, else primary rays alone.
    pub fn mrays(
        &mut self,
        renderer: &mut Renderer,
        tree: &KdTree,
        shadows: bool,
        frames: usize,
    ) -> Result<f64, Error> {
        self.light_up(shadows);
        let (ms, frame) = timed_median(frames, || renderer.render(tree, &self.scene, &self.camera));
        Ok(frame?.counts.rays() as f64 / ms / 1e3)
    }

    /// Median ms of a build by `rebuild` then one frame with the standard
    /// light: the protocol's time to image.
    fn time_to_image(
        &mut self,
        renderer: &mut Renderer,
        runs: usize,
        rebuild: &Rebuild<'_>,
    ) -> Result<f64, Error> {
        self.light_up(true);
        let mut tree = KdTree::empty();
        let (ms, frame) = timed_median(runs, || {
            rebuild(self.scene.mesh(), &mut tree)?;
            renderer.render(&tree, &self.scene, &self.camera)
        });
        frame?;
        Ok(ms)
    }

    fn light_up(&mut self, on: bool) {
        self.scene.lights = if on { vec![self.light] } else { Vec::new() };
    }
}

/// A build into an existing tree: the fast builder's `rebuild`, or a fresh
/// exact tree.
type Rebuild<'a> = dyn Fn(&Mesh, &mut KdTree) -> Result<(), Error> + 'a;

/// The exact builder's settings (the protocol's costs, as every preset).
pub fn exact_config(threads: usize) -> BuildConfig {
    BuildConfig::default().with_threads(threads)
}

/// The closest hit of each ray, in ray order, on the pool's workers.
fn closest_hits(
    pool: &WorkerPool,
    rays: &[Ray],
    intersect: impl Fn(&Ray) -> Option<Hit> + Sync,
) -> Vec<Option<Hit>> {
    pool.map_reduce(
        rays.len(),
        |_, range| rays[range].iter().map(&intersect).collect::<Vec<_>>(),
        |mut a, b| {
            a.extend(b);
            a
        },
    )
}

/// How many timed runs each figure of a row gets.
struct Runs {
    builds: usize,
    frames: usize,
    images: usize,
}

/// The figures of one builder on `pool`, whose first tree `first` took
/// `peak` heap bytes (the row's speedup is left for the caller).
fn measure_builder(
    case: &mut Case,
    builder: &'static str,
    pool: &Arc<WorkerPool>,
    (first, peak): (KdTree, usize),
    runs: Runs,
    rebuild: &Rebuild<'_>,
) -> Result<Row, Error> {
    let triangles = case.mesh().len();
    let mismatch = case.check(pool, &first)?;
    let mut tree = first;
    let (build_ms, last) = timed_median(runs.builds, || rebuild(case.mesh(), &mut tree));
    last?;
    let sah_cost = tree.stats().sah_cost;
    let mut renderer = Renderer::with_pool(pool.clone(), RenderSettings::default());
    let primary_mrays = case.mrays(&mut renderer, &tree, false, runs.frames)?;
    let shadow_mrays = case.mrays(&mut renderer, &tree, true, runs.frames)?;
    drop(tree);
    let image_ms = case.time_to_image(&mut renderer, runs.images, rebuild)?;
    Ok(Row {
        mesh: case.name.clone(),
        triangles,
        builder,
        threads: pool.threads(),
        build_ms,
        speedup: None,
        sah_cost,
        sah_ratio: ratio(sah_cost, case.exact_sah),
        primary_mrays,
        shadow_mrays,
        image_ms,
        peak_bytes_per_triangle: peak as f64 / triangles.max(1) as f64,
        mismatch,
    })
}

/// Every row of one mesh: the fast builder on each pool, then the exact
/// builder on the last (the largest); sets `case.exact_sah`.
pub fn measure(
    case: &mut Case,
    pools: &[Arc<WorkerPool>],
    effort: &Effort,
) -> Result<Vec<Row>, Error> {
    // The exact builder first: every SAH ratio needs its cost.
    let pool = pools.last().expect("at least one thread count");
    let config = exact_config(pool.threads());
    let first = peak_bytes(&crate::ALLOC, || build_exact(case.mesh(), &config));
    let first = (first.0?, first.1);
    case.exact_sah = first.0.stats().sah_cost;
    let runs = Runs {
        builds: effort.exact_builds,
        frames: effort.frames,
        images: effort.exact_builds.min(effort.frames),
    };
    let exact = measure_builder(case, "exact", pool, first, runs, &|mesh, tree| {
        *tree = build_exact(mesh, &config)?;
        Ok(())
    })?;

    let mut rows: Vec<Row> = Vec::new();
    for pool in pools {
        let config = BuildConfig::fast().with_threads(pool.threads());
        // Peak memory of a first build, by a builder that has kept nothing.
        let first = peak_bytes(&crate::ALLOC, || {
            Builder::with_pool(config.clone(), pool.clone()).build(case.mesh())
        });
        let first = (first.0?, first.1);
        let builder = Builder::with_pool(config, pool.clone());
        let runs = Runs {
            builds: effort.builds,
            frames: effort.frames,
            images: effort.frames,
        };
        let mut row = measure_builder(case, "fast", pool, first, runs, &|mesh, tree| {
            builder.rebuild(mesh, tree)
        })?;
        row.speedup = Some(
            rows.first()
                .map_or(1.0, |r: &Row| r.build_ms / row.build_ms),
        );
        rows.push(row);
    }
    rows.push(exact);
    Ok(rows)
}
