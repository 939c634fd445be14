//! Everything that makes a tree: the paper's fast parallel builder
//! ([`Builder`]) and the exact O(N log N) SAH builder ([`build_exact`]).
//!
//! ```
//! use kdray::build::{Builder, BuildConfig};
//! use kdray::{Mesh, Vec3};
//! let mesh = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
//! let builder = Builder::new(BuildConfig::default().with_threads(1));
//! let mut tree = builder.build(&mesh).unwrap();
//! builder.rebuild(&mesh, &mut tree).unwrap(); // reuses every buffer
//! assert_eq!(tree.stats().prims, 1);
//! ```

mod binning;
mod blocks;
mod cluster;
mod config;
mod direct;
mod memory;
mod parallel;
mod prims;
mod report;
pub mod schedule;
mod small;
mod split;
mod subtree;
mod sweep;
mod wald_havran;

pub use crate::geometry::CostModel;
pub use config::{BuildConfig, MAX_BINS};
pub use report::{BuildReport, Offer, Phase, PhaseKind, TaskTime, BIG_NODE};
pub(crate) use wald_havran::build_exact_in;
pub use wald_havran::{build_exact, build_exact_on};

use std::sync::Arc;

use glam::Vec3;

use kdray_runtime::WorkerPool;
use parking_lot::Mutex;

use crate::geometry::{Aabb, Mesh};
use crate::kdtree::{KdTree, NodeTree};
use crate::Error;
use memory::{reserve_in_tree, Charged, MemoryMeter};
use prims::{with_source, BoxSource, Input, PrimBoxes};
use report::{lap, Clock};
use split::{Geom, Params};
use subtree::{NoSpawn, SharedChunks, Subtree, Workspace};

/// The fast builder of the paper. It keeps its working memory between
/// builds, so [`Builder::rebuild`] of a mesh of the same size allocates
/// nothing, and of a mesh that moves nothing once its memory has grown to
/// the scene's larger frames (a few frames; it keeps half again as much as
/// the largest frame it has seen). It is `Sync`: one builder can be shared,
/// builds then take turns.
///
/// With more than one thread it runs every stage on a [`WorkerPool`]: its
/// own, made at the first build that needs it, or one shared with a renderer
/// through [`Builder::with_pool`].
#[derive(Debug)]
pub struct Builder {
    config: BuildConfig,
    state: Mutex<State>,
    /// A schedule profiler's planned thread count (see
    /// [`Builder::schedule_profiler`]).
    profile_for: Option<usize>,
}

/// Memory kept from one build to the next.
#[derive(Debug, Default)]
struct State {
    boxes: PrimBoxes,
    serial: Option<Box<SerialMemory>>,
    pool: Option<Arc<WorkerPool>>,
    parallel: parallel::ParallelState,
}

/// The workspace of builds on the caller alone, and its chunks.
#[derive(Debug)]
struct SerialMemory {
    chunks: SharedChunks,
    ws: Workspace,
}

impl SerialMemory {
    fn new() -> SerialMemory {
        let chunks = SharedChunks::default();
        let ws = chunks.workspace();
        SerialMemory { chunks, ws }
    }

    /// Forget the last frame, keeping its memory, and grow the memory where
    /// that frame passed the room kept (see `Workspace::reset`): when the
    /// next frame starts, so a one-off build keeps no room it will not use
    /// (see `ParallelState::recycle`).
    fn recycle(&mut self, params: &Params) -> Result<(), Error> {
        self.chunks.prepare(self.ws.made(), 1)?;
        let peak = self.ws.stack_peak();
        self.ws.reset(params.bins, params.sweep_threshold, peak)
    }
}

impl Builder {
    /// A builder with these settings (checked when a build starts).
    pub fn new(config: BuildConfig) -> Builder {
        Builder {
            config,
            state: Mutex::new(State::default()),
            profile_for: None,
        }
    }

    /// A builder that times the tasks of a build for `threads` workers on
    /// one: the clustering is planned for `threads` workers (`threads *
    /// cluster_factor` regions, `cluster_bins_per_thread * threads` bins),
    /// but one worker runs every task, and the task pool holds every task
    /// the frame can make, so every offered child is taken and timed as a
    /// task of its own. Its [`Builder::rebuild_reported`] gives the task
    /// list a [`schedule`] simulation replays on any number of workers with
    /// the config's real task-pool capacity. The tree is the one a
    /// `threads`-worker build makes.
    ///
    /// # Errors
    ///
    /// [`Error::Config`] if `threads` is 0 or more than
    /// [`MAX_THREADS`](crate::runtime::MAX_THREADS); the pool's errors.
    pub fn schedule_profiler(config: BuildConfig, threads: usize) -> Result<Builder, Error> {
        if !(1..=kdray_runtime::MAX_THREADS).contains(&threads) {
            return Err(Error::Config {
                field: "threads",
                message: format!(
                    "a schedule profile plans for 1 to {} workers, not {threads}",
                    kdray_runtime::MAX_THREADS
                ),
            });
        }
        let pool = Arc::new(WorkerPool::new(1)?);
        let mut builder = Builder::with_pool(config, pool);
        builder.profile_for = Some(threads);
        Ok(builder)
    }

    /// A builder that runs on `pool` (its thread count wins over
    /// `config.threads`), for sharing one set of workers with a renderer.
    ///
    /// Rebuilding every frame on a shared pool:
    /// ```
    /// use std::sync::Arc;
    /// use kdray::build::{Builder, BuildConfig};
    /// use kdray::runtime::WorkerPool;
    /// use kdray::{generate, KdTree, Ray, Vec3};
    ///
    /// let pool = Arc::new(WorkerPool::new(2)?);
    /// let builder = Builder::with_pool(BuildConfig::default(), pool.clone());
    /// let rest = generate::icosphere(3);
    /// let mut mesh = rest.clone();
    /// let mut tree = KdTree::empty();
    /// for frame in 0..3 {
    ///     // Move the vertices, then build the tree from scratch.
    ///     let s = 1.0 + 0.1 * frame as f32;
    ///     mesh.update_positions(|p| {
    ///         for (q, r) in p.iter_mut().zip(rest.positions()) {
    ///             *q = *r * s;
    ///         }
    ///     })?;
    ///     builder.rebuild(&mesh, &mut tree)?;
    ///     // Trace on the same workers.
    ///     pool.for_each_slice(4, |_, range| {
    ///         for i in range {
    ///             let ray = Ray::new(Vec3::new(0.0, 0.0, 5.0), Vec3::new(0.01 * i as f32, 0.0, -1.0));
    ///             assert!(tree.intersect(&ray).is_some());
    ///         }
    ///     });
    /// }
    /// tree.validate(&mesh)?;
    /// # Ok::<(), kdray::Error>(())
    /// ```
    pub fn with_pool(config: BuildConfig, pool: Arc<WorkerPool>) -> Builder {
        Builder {
            config,
            state: Mutex::new(State {
                pool: Some(pool),
                ..State::default()
            }),
            profile_for: None,
        }
    }

    /// The settings.
    pub fn config(&self) -> &BuildConfig {
        &self.config
    }

    /// The worker pool the builder runs on (made now if it has none yet and
    /// more than one thread is asked for).
    pub fn pool(&self) -> Result<Option<Arc<WorkerPool>>, Error> {
        self.config.validate()?;
        let mut state = self.state.lock();
        Ok(state.pool(&self.config)?.cloned())
    }

    /// Build a node tree over any primitives: the paper's "kd-trees as
    /// primitives" (a top-level tree over object trees) or a user's own
    /// spheres or boxes. Trace it with [`NodeTree::intersect_with`].
    pub fn build_prims<P: Primitives + ?Sized>(&self, prims: &P) -> Result<NodeTree, Error> {
        let mut tree = NodeTree::empty();
        self.rebuild_prims(prims, &mut tree)?;
        Ok(tree)
    }

    /// [`Builder::build_prims`] into an existing tree, reusing its memory.
    /// Every box must be finite or empty (an empty box is never referenced),
    /// with no NaN coordinate: otherwise [`Error::Geometry`] names the first
    /// that is not.
    pub fn rebuild_prims<P: Primitives + ?Sized>(
        &self,
        prims: &P,
        tree: &mut NodeTree,
    ) -> Result<(), Error> {
        self.config.validate()?;
        let n = prims.len();
        if n > crate::geometry::MAX_TRIANGLES {
            return Err(Error::Geometry(format!(
                "{n} primitives, more than {}",
                crate::geometry::MAX_TRIANGLES
            )));
        }
        // A NaN anywhere is an error, even in a box empty on another axis.
        if let Some(i) = (0..n).find(|&i| {
            let b = prims.bounds(i);
            b.min.is_nan() || b.max.is_nan() || (!b.is_empty() && !b.is_finite())
        }) {
            return Err(Error::Geometry(format!(
                "primitive {i} has a box that is neither finite nor empty: {:?}",
                prims.bounds(i)
            )));
        }
        let mut state = self.state.lock();
        let state = &mut *state;
        let bounds = |i: usize| prims.bounds(i);
        let source = Source::Boxes { n, bounds: &bounds };
        self.build_locked(state, source, tree, None)
    }

    /// Build a tree over the triangles of `mesh`. A triangle whose box
    /// straddles a split goes only to the children its triangle reaches
    /// (a conservative separating-axis test, [`triangle_touches_box`]), so
    /// a mesh's tree holds fewer references than the same boxes given to
    /// [`Builder::build_prims`].
    ///
    /// [`triangle_touches_box`]: crate::geometry::triangle_touches_box
    pub fn build(&self, mesh: &Mesh) -> Result<KdTree, Error> {
        let mut tree = KdTree::empty();
        self.rebuild(mesh, &mut tree)?;
        Ok(tree)
    }

    /// Build a tree over `mesh` into `tree`, reusing its buffers and the
    /// builder's own: after the first frame of a given size this makes no
    /// heap allocation, and for a mesh that moves none after its first few
    /// frames (see [`Builder`]).
    pub fn rebuild(&self, mesh: &Mesh, tree: &mut KdTree) -> Result<(), Error> {
        self.rebuild_clocked(mesh, tree, None)
    }

    /// [`Builder::rebuild`], timed: the wall time of each phase, and each
    /// subtree task's worker, start, end, work and offers (see
    /// [`BuildReport`]). The tree is the same as `rebuild`'s; the cost is a
    /// clock read at each phase, task and offered child, and the report's
    /// own memory.
    ///
    /// ```
    /// use kdray::build::{Builder, BuildConfig, PhaseKind};
    /// let mesh = kdray::generate::icosphere(6); // 81,920 triangles
    /// let builder = Builder::new(BuildConfig::default().with_threads(2));
    /// let mut tree = kdray::KdTree::empty();
    /// let report = builder.rebuild_reported(&mesh, &mut tree)?;
    /// assert_eq!((report.threads, report.regions), (2, 2));
    /// assert!(report.tasks.len() >= 2);
    /// assert!(report.time_of(PhaseKind::Tasks) <= report.total);
    /// # Ok::<(), kdray::Error>(())
    /// ```
    pub fn rebuild_reported(&self, mesh: &Mesh, tree: &mut KdTree) -> Result<BuildReport, Error> {
        let mut clock = Clock::start();
        self.rebuild_clocked(mesh, tree, Some(&mut clock))?;
        let mut report = clock.finish();
        report.prims = mesh.len();
        report.tree_nodes = tree.topo.nodes.len();
        report.tree_refs = tree.topo.prim_indices.len();
        Ok(report)
    }

    fn rebuild_clocked(
        &self,
        mesh: &Mesh,
        tree: &mut KdTree,
        mut clock: Option<&mut Clock>,
    ) -> Result<(), Error> {
        self.config.validate()?;
        let mut state = self.state.lock();
        let state = &mut *state;
        let n = mesh.len();
        // The scene box as the triangles are copied.
        let scene = match self.parallel_pool(state, n)? {
            Some(pool) => {
                let scene = parallel::parallel_triangles(&pool, mesh, &mut tree.triangles);
                lap(&mut clock, "triangles", report::PhaseKind::DataParallel);
                scene
            }
            None => {
                tree.triangles.resize(n, [Vec3::ZERO; 3]);
                let scene = copy_triangles(mesh, 0, &mut tree.triangles);
                lap(&mut clock, "triangles", report::PhaseKind::Serial);
                scene
            }
        };
        // The boxes from the copied triangles, read in order, not through
        // the mesh's index list again: a third less time on bunny-1M.
        let source = Source::Triangles {
            tris: &tree.triangles,
            scene,
        };
        self.build_locked(state, source, &mut tree.topo, clock)
    }

    /// The pool to build `n` primitives on, or `None` to build on the
    /// caller alone (one thread, or fewer primitives than the threshold).
    fn parallel_pool(&self, state: &mut State, n: usize) -> Result<Option<Arc<WorkerPool>>, Error> {
        let pool = state.pool(&self.config)?;
        Ok(pool
            .filter(|p| self.planned_threads(p) > 1 && n >= self.config.serial_threshold.max(1))
            .cloned())
    }

    /// The workers a build on `pool` is planned for: the pool's, or a
    /// schedule profiler's count.
    fn planned_threads(&self, pool: &WorkerPool) -> usize {
        self.profile_for.unwrap_or(pool.threads())
    }

    /// The build proper, with the state locked.
    fn build_locked(
        &self,
        state: &mut State,
        source: Source<'_>,
        out: &mut NodeTree,
        clock: Option<&mut Clock>,
    ) -> Result<(), Error> {
        // The input's boxes (24 bytes a primitive) are the first charge.
        let meter = MemoryMeter::new(self.config.memory_budget);
        meter.charge(source.len().saturating_mul(24))?;
        let result = self.build_metered(state, source, &meter, out, clock);
        if result.is_err() {
            // Never leave a half-built tree behind.
            *out = NodeTree::empty();
        }
        result
    }

    fn build_metered(
        &self,
        state: &mut State,
        source: Source<'_>,
        meter: &MemoryMeter,
        out: &mut NodeTree,
        mut clock: Option<&mut Clock>,
    ) -> Result<(), Error> {
        let n = source.len();
        let pool = self.parallel_pool(state, n)?;
        let (scene, input) = source.boxes(pool.as_deref(), &mut state.boxes);
        match pool {
            // Every stage on the workers: bounds, clustering, subtrees, merge.
            Some(pool) => {
                lap(&mut clock, "bounds", report::PhaseKind::DataParallel);
                let plan = parallel::Plan {
                    threads: self.planned_threads(&pool),
                    take_every_offer: self.profile_for.is_some(),
                };
                parallel::build_parallel(
                    &pool,
                    &self.config,
                    plan,
                    input,
                    scene,
                    &mut state.parallel,
                    meter,
                    out,
                    clock,
                )
            }
            // Small or single-threaded: one worker, no hand-off.
            None => {
                lap(&mut clock, "bounds", report::PhaseKind::Serial);
                let serial = state
                    .serial
                    .get_or_insert_with(|| Box::new(SerialMemory::new()));
                build_node_tree(&self.config, input, scene, serial, meter, out, clock)
            }
        }
    }
}

/// A set of primitives the builder can build over: a count and a box for
/// each. Meshes are one; object trees with transforms (instances) and a
/// user's own spheres or boxes are others.
///
/// ```
/// use kdray::build::{Builder, BuildConfig, Primitives};
/// use kdray::{Aabb, Hit, Ray, Vec3};
///
/// /// Unit cubes at integer positions.
/// struct Cubes(Vec<Vec3>);
/// impl Primitives for Cubes {
///     fn len(&self) -> usize { self.0.len() }
///     fn bounds(&self, i: usize) -> Aabb { Aabb::new(self.0[i], self.0[i] + Vec3::ONE) }
/// }
///
/// let cubes = Cubes((0..100).map(|i| Vec3::new(2.0 * i as f32, 0.0, 0.0)).collect());
/// let tree = Builder::new(BuildConfig::default()).build_prims(&cubes)?;
/// tree.validate_with(cubes.len(), |i| cubes.bounds(i))?;
/// // Trace: the closure intersects one primitive (here: its box).
/// let ray = Ray::new(Vec3::new(-1.0, 0.5, 0.5), Vec3::X);
/// let hit = tree.intersect_with(&ray, |i| {
///     let b = cubes.bounds(i as usize);
///     b.ray_interval(ray.origin, ray.dir.recip())
///         .filter(|&(t0, _)| t0 > ray.t_min)
///         .map(|(t0, _)| Hit { t: t0, prim: i, u: 0.0, v: 0.0 })
/// });
/// assert_eq!(hit.map(|h| (h.prim, h.t)), Some((0, 1.0)));
/// # Ok::<(), kdray::Error>(())
/// ```
pub trait Primitives: Sync {
    /// How many primitives there are.
    fn len(&self) -> usize;
    /// True when there is none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The box of primitive `i` (finite, or empty for a primitive that can
    /// never be hit).
    fn bounds(&self, i: usize) -> Aabb;
}

impl Primitives for Mesh {
    fn len(&self) -> usize {
        Mesh::len(self)
    }
    fn bounds(&self, i: usize) -> Aabb {
        self.triangle_bounds(i)
    }
}

impl Primitives for [Aabb] {
    fn len(&self) -> usize {
        <[Aabb]>::len(self)
    }
    fn bounds(&self, i: usize) -> Aabb {
        self[i]
    }
}

impl State {
    /// The pool to build on: the shared one, or a new one when the config
    /// asks for more than one thread; `None` for one thread.
    fn pool(&mut self, config: &BuildConfig) -> Result<Option<&Arc<WorkerPool>>, Error> {
        if self.pool.is_none() && kdray_runtime::resolve_threads(config.threads) > 1 {
            self.pool = Some(Arc::new(WorkerPool::new(config.threads)?));
        }
        Ok(self.pool.as_ref())
    }
}

/// What a build reads its primitives from.
#[derive(Clone, Copy)]
enum Source<'a> {
    /// `n` primitives, each one's box from `bounds`.
    Boxes {
        n: usize,
        bounds: &'a (dyn Fn(usize) -> Aabb + Sync),
    },
    /// A mesh's triangles (copied), each one's box its triangle's, and
    /// their scene box (found as they were copied).
    Triangles { tris: &'a [[Vec3; 3]], scene: Aabb },
}

impl Source<'_> {
    /// How many primitives there are.
    fn len(&self) -> usize {
        match *self {
            Source::Boxes { n, .. } => n,
            Source::Triangles { tris, .. } => tris.len(),
        }
    }

    /// The boxes of every primitive as the build reads them, and the scene
    /// box: a mesh's boxes are its triangles' (made as they are read, so
    /// there is nothing to do here), other primitives' boxes are filled
    /// into `stored`, on `pool`'s workers if given.
    fn boxes<'s>(self, pool: Option<&WorkerPool>, stored: &'s mut PrimBoxes) -> (Aabb, Input<'s>)
    where
        Self: 's,
    {
        match self {
            Source::Boxes { n, bounds } => {
                let scene = match pool {
                    Some(pool) => parallel::parallel_bounds(pool, n, bounds, stored),
                    None => stored.fill(n, bounds),
                };
                (scene, Input::stored(stored))
            }
            Source::Triangles { tris, scene } => (scene, Input::triangles(tris)),
        }
    }
}

/// Copy the triangles of `mesh` from its triangle `first` on into `out`;
/// returns their scene box, the union of their boxes (none is empty: the
/// mesh types reject non-finite vertices).
pub(crate) fn copy_triangles(mesh: &Mesh, first: usize, out: &mut [[Vec3; 3]]) -> Aabb {
    let (mut lo, mut hi) = (glam::Vec3A::INFINITY, glam::Vec3A::NEG_INFINITY);
    for (k, t) in out.iter_mut().enumerate() {
        let tri = mesh.triangle(first + k);
        // From the corners in registers: loading the triangle just written
        // with `PrimBox::of_triangle`'s wide loads would wait on the stores.
        for v in tri {
            let v = glam::Vec3A::from(v);
            (lo, hi) = (lo.min(v), hi.max(v));
        }
        *t = tri;
    }
    if out.is_empty() {
        Aabb::EMPTY
    } else {
        Aabb::new(lo.into(), hi.into())
    }
}

/// Write the primitives among the first `n` of `boxes` whose box is not
/// empty to `list`, in order; returns how many.
#[inline(always)]
fn live_prims(boxes: impl BoxSource, n: usize, list: &mut [u32]) -> usize {
    let mut live = 0;
    for i in 0..n {
        if !boxes.get(i).is_empty() {
            list[live] = i as u32;
            live += 1;
        }
    }
    live
}

/// Build the node tree over `input` on one worker into `out`.
fn build_node_tree(
    config: &BuildConfig,
    input: Input<'_>,
    scene: Aabb,
    memory: &mut SerialMemory,
    meter: &MemoryMeter,
    out: &mut NodeTree,
    mut clock: Option<&mut Clock>,
) -> Result<(), Error> {
    let n = input.boxes.len();
    if let Some(c) = &mut clock {
        let r = &mut c.report;
        (r.threads, r.planned_threads, r.regions) = (1, 1, 1);
        r.task_pool_capacity = config.task_pool_capacity;
    }
    out.nodes.clear();
    out.prim_indices.clear();
    out.bounds = scene;
    out.prim_count = n;
    if n == 0 {
        out.nodes.push(crate::kdtree::Node::leaf(0, 0));
        out.bounds = Aabb::EMPTY;
        return Ok(());
    }
    let params = Params::new(config, n);
    // The last frame's memory, kept and grown where that frame passed the
    // room kept.
    memory.recycle(&params)?;
    let SerialMemory { chunks, ws } = &mut *memory;
    let ws_bytes = ws.capacity_bytes();
    // Every primitive but those with an empty box, which no node refers to.
    let mut root = ws.lists.alloc(n);
    let list = ws.lists.get_mut(root);
    let live = with_source!(input.boxes, |b| live_prims(b, n, list));
    ws.lists.shrink(&mut root, live);
    let mut sub = Subtree {
        params: &params,
        input,
        ws,
        spawn: NoSpawn,
        node_base: 0,
        prim_base: 0,
        memory: Charged::new(meter, ws_bytes)?,
        visits: 0,
        big_visits: 0,
        kept_bins: None,
    };
    let task_start = clock.as_ref().map(|c| c.phase_start());
    sub.build(scene, Geom::new(scene), root, 0, 1, 1.0)?;
    let (visits, big_visits) = (sub.visits, sub.big_visits);
    ws.lists.release(root);
    if let (Some(c), Some(start)) = (&mut clock, task_start) {
        c.report.tasks.push(report::TaskTime {
            id: 0,
            parent: None,
            region: 0,
            worker: 0,
            start: std::time::Duration::ZERO,
            end: start.elapsed(),
            refs: live,
            visits,
            big_visits,
            nodes: ws.nodes.len(),
            leaf_refs: ws.leaf_prims.len(),
            offers: Vec::new(),
        });
        c.lap("build", report::PhaseKind::Tasks);
    }
    meter.charge(ws.nodes.len() * 8 + ws.leaf_prims.len() * 4)?;
    let [node_room, prim_room] = chunks.room();
    // A chunk at a time, not element by element.
    reserve_in_tree(&mut out.nodes, ws.nodes.len(), node_room);
    for chunk in ws.nodes.slices() {
        out.nodes.extend_from_slice(chunk);
    }
    reserve_in_tree(&mut out.prim_indices, ws.leaf_prims.len(), prim_room);
    for chunk in ws.leaf_prims.slices() {
        out.prim_indices.extend_from_slice(chunk);
    }
    lap(&mut clock, "copy", report::PhaseKind::Serial);
    Ok(())
}
