//! kdray beside two Rust BVH crates, per `../shared/bench-protocol.md`:
//! the same meshes, the same rays, the same threads (`cargo bench --bench
//! peers`; `-- --quick` or `KDRAY_BENCH_QUICK=1` renders 256 x 256 and skips
//! bunny-1M).
//!
//! For the stanford bunny and bunny-1M (`subdivide_midpoint(&bunny, 2)`), at
//! 1 and 2 threads, each library gets
//! - **build ms**: mesh in memory to a structure ready to trace, median of 5
//!   after one warm-up. For the peers this includes turning the mesh into
//!   their triangle type (kdray's build copies the triangles too);
//! - **primary Mrays/s**: the standard view (1024 x 1024), one closest-hit
//!   query per ray, the rays split over a kdray [`WorkerPool`] of T threads
//!   with `for_each_slice` for all three libraries, median of 5 frames after
//!   one warm-up;
//! - **time to image ms**: build + the primary rays + one shadow ray per hit
//!   that faces the standard light (any-hit), median of 5 after one warm-up;
//! - **agreement %**: the fraction of primary rays whose closest triangle is
//!   the brute-force one (every ray for the bunny, an even subsample of
//!   20,000 for bunny-1M); a different triangle at the same `t` (relative
//!   1e-5) is a tie and agrees, and two misses agree. The reference runs
//!   [`BruteForce`]'s exact loop over compact clusters of the mesh whose
//!   boxes the ray crosses (see [`Reference`]), checked ray for ray against
//!   one `BruteForce` over the whole mesh on 500 of the rays first.
//!
//! What each library runs (its fastest documented builder and traversal,
//! with its own recommended settings):
//! - **kdray**: `Builder::with_pool(BuildConfig::default().with_threads(T))`
//!   (the `fast` preset: 32 min-max bins, adaptive skipping, exact SAH at 32
//!   primitives and below) on the tracing pool; `KdTree::intersect` and
//!   `KdTree::occluded`.
//! - **bvh** 0.13 (features `std`, `simd`; `rayon`, a default feature, is
//!   off): `Bvh::build` (binned SAH, one triangle per leaf) at 1 thread and
//!   `Bvh::build_with_executor` at 2, with the executor the crate documents
//!   for parallel builds ("something like rayon::join") written on
//!   `std::thread::scope`: the two subtrees under the root are built on two
//!   threads. Closest hit: `nearest_traverse_iterator` (leaves in order of
//!   box entry distance), stopping at the first leaf box that starts beyond
//!   the nearest hit so far (faster than testing every candidate of the
//!   stack-based `traverse_iterator`). It has no any-hit query: shadow rays
//!   walk the lazy `traverse_iterator` and stop at the first triangle hit
//!   inside the segment. Two rows: candidates tested with the crate's own
//!   `Ray::intersects_triangle` (Moller-Trumbore that culls back faces and
//!   rejects `det < f32::EPSILON`, an absolute bound that also drops small
//!   triangles: most of bunny-1M's), and with a two-sided Moller-Trumbore
//!   without that bound, written here, which gives the same hits as the
//!   others and so a fair speed. Its README also recommends `-C
//!   target-cpu=native`; the bench builds every library with the
//!   workspace's default flags.
//! - **obvhs** 0.4 (no features; `parallel` is rayon): it builds on one
//!   thread at every thread count, since it builds in parallel only through
//!   rayon (it traces on the pool like the others).
//!   `cwbvh::builder::build_cwbvh_from_tris` (PLOC BVH2, reinsertion, then
//!   the compressed wide BVH8), with two presets: `medium_build`, the one its
//!   crate-level example uses ("around the same build time as embree but
//!   with faster traversal"), and `fastest_build`, its fastest builder.
//!   Triangles are laid out in `primitive_indices` order as `RtTriangle`
//!   ("optimized for CPU ray intersection"), as its examples do; closest hit
//!   is `CwBvh::ray_traverse`, any-hit `CwBvh::ray_traverse_miss`. Its hit
//!   ids index `primitive_indices`; they are mapped back to mesh order.
//!
//! Shadow rays are made the same way for all three from each library's own
//! hit: the hit point moved off the surface along the geometric normal
//! (turned to face the ray) by `1e-5 * (scene diagonal + |p|max)`, as the
//! renderer does, toward the light over `(0, 1)` in units of the vector to
//! the light; hits facing away from the light send none.
//!
//! Neither peer may bring rayon into `Cargo.lock`: obvhs depends on `rdst`,
//! whose releases from 0.20.12 on list `criterion` and
//! `voracious_radix_sort` (both with rayon) under a `cfg(bench)` target, and
//! a lock file holds every target's dependencies; the root `Cargo.toml`
//! therefore pins `rdst = "=0.20.11"` as a dev-dependency.

mod util;

use std::hint::black_box;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use kdray::build::{BuildConfig, Builder};
use kdray::kdtree::BruteForce;
use kdray::metrics::{median, ms};
use kdray::render::Camera;
use kdray::runtime::WorkerPool;
use kdray::{Aabb, KdTree, Mesh, Ray, Vec3};

/// Rays of the standard view checked against brute force on bunny-1M.
const BIG_MESH_SAMPLE: usize = 20_000;
/// Timed runs after the warm-up (the protocol's 5).
const RUNS: usize = 5;
/// Relative difference in `t` under which two different triangles tie.
const TIE_REL: f32 = 1e-5;
/// How far a shadow ray starts off the surface, relative to the scene size
/// plus the largest coordinate of the hit point (as the renderer does).
const SURFACE_OFFSET_REL: f32 = 1e-5;

/// A closest hit in mesh order: triangle index and distance along the ray.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PrimHit {
    prim: u32,
    t: f32,
}

/// What every library answers, on kdray's rays.
trait Accel: Sync {
    /// The closest hit in `(ray.t_min, ray.t_max)`.
    fn intersect(&self, ray: &Ray) -> Option<PrimHit>;
    /// Any hit in `(ray.t_min, ray.t_max)`.
    fn occluded(&self, ray: &Ray) -> bool;
}

/// A library under test: how it builds.
trait Library {
    type Accel: Accel;
    /// The row label.
    fn label(&self) -> String;
    /// Build over `mesh` at `threads` threads.
    fn build(&mut self, mesh: &Mesh, threads: usize) -> Self::Accel;
}

// ---------------------------------------------------------------- kdray

/// kdray's fast builder on the tracing pool.
struct KdrayLib {
    builder: Builder,
}

impl KdrayLib {
    fn new(pool: &Arc<WorkerPool>) -> KdrayLib {
        let config = BuildConfig::default().with_threads(pool.threads());
        KdrayLib {
            builder: Builder::with_pool(config, Arc::clone(pool)),
        }
    }
}

impl Library for KdrayLib {
    type Accel = KdTree;
    fn label(&self) -> String {
        "kdray (fast preset)".to_string()
    }
    fn build(&mut self, mesh: &Mesh, _threads: usize) -> KdTree {
        self.builder.build(mesh).expect("kdray builds the mesh")
    }
}

impl Accel for KdTree {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        KdTree::intersect(self, ray).map(|h| PrimHit {
            prim: h.prim,
            t: h.t,
        })
    }
    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        KdTree::occluded(self, ray)
    }
}

// ---------------------------------------------------------------- bvh

/// A triangle as the `bvh` crate stores a shape: corners, mesh index, and
/// the node index the builder writes back.
#[derive(Clone, Copy, Debug)]
struct BvhTri {
    corners: [Vec3; 3],
    index: u32,
    node_index: usize,
}

impl bvh::aabb::Bounded<f32, 3> for BvhTri {
    fn aabb(&self) -> bvh::aabb::Aabb<f32, 3> {
        let [a, b, c] = self.corners;
        bvh::aabb::Aabb::with_bounds(
            a.min(b).min(c).to_array().into(),
            a.max(b).max(c).to_array().into(),
        )
    }
}

impl bvh::bounding_hierarchy::BHShape<f32, 3> for BvhTri {
    fn set_bh_node_index(&mut self, index: usize) {
        self.node_index = index;
    }
    fn bh_node_index(&self) -> usize {
        self.node_index
    }
}

impl BvhTri {
    /// Distance along `ray` (unit direction `dir` from `origin`), or
    /// `f32::INFINITY` for a miss: with `CRATE_TEST` the crate's own
    /// `Ray::intersects_triangle`, else [`moller_trumbore`].
    #[inline]
    fn distance<const CRATE_TEST: bool>(
        &self,
        ray: &bvh::ray::Ray<f32, 3>,
        origin: Vec3,
        dir: Vec3,
    ) -> f32 {
        let [a, b, c] = self.corners;
        if CRATE_TEST {
            ray.intersects_triangle(
                &a.to_array().into(),
                &b.to_array().into(),
                &c.to_array().into(),
            )
            .distance
        } else {
            moller_trumbore(origin, dir, a, b, c)
        }
    }
}

/// Two-sided Moller-Trumbore with no tolerance but `det != 0`: the crate's
/// test without its back-face culling and its absolute `f32::EPSILON` bound
/// on the determinant (which rejects small triangles). `f32::INFINITY` for
/// a miss; the distance may be negative.
#[inline]
fn moller_trumbore(origin: Vec3, dir: Vec3, a: Vec3, b: Vec3, c: Vec3) -> f32 {
    let (e1, e2) = (b - a, c - a);
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 {
        return f32::INFINITY;
    }
    let inv_det = 1.0 / det;
    let s = origin - a;
    let u = s.dot(p) * inv_det;
    if !(0.0..=1.0).contains(&u) {
        return f32::INFINITY;
    }
    let q = s.cross(e1);
    let v = dir.dot(q) * inv_det;
    if v < 0.0 || u + v > 1.0 {
        return f32::INFINITY;
    }
    e2.dot(q) * inv_det
}

type BvhArgs<'a> = bvh::bvh::BvhNodeBuildArgs<'a, BvhTri, f32, 3>;

/// The `bvh` build executor on scoped threads: below the root, subtrees of
/// depth `1..=LEVELS` fork (so `2^LEVELS` threads), deeper ones build in
/// place. Small subtrees never fork (the crate's rayon executor uses 64).
fn fork_executor<const LEVELS: usize>(left: BvhArgs<'_>, right: BvhArgs<'_>) {
    if left.depth() <= LEVELS && left.node_count() + right.node_count() >= 64 {
        std::thread::scope(|s| {
            s.spawn(move || left.build_with_executor(fork_executor::<LEVELS>));
            right.build_with_executor(fork_executor::<LEVELS>);
        });
    } else {
        left.build();
        right.build();
    }
}

/// The `bvh` crate, with its own triangle test (`CRATE_TEST`) or with
/// [`moller_trumbore`].
struct BvhLib<const CRATE_TEST: bool>;

/// A built `bvh` tree and the shapes it indexes.
struct BvhScene<const CRATE_TEST: bool> {
    bvh: bvh::bvh::Bvh<f32, 3>,
    shapes: Vec<BvhTri>,
}

impl<const CRATE_TEST: bool> Library for BvhLib<CRATE_TEST> {
    type Accel = BvhScene<CRATE_TEST>;
    fn label(&self) -> String {
        let test = if CRATE_TEST {
            "its intersects_triangle"
        } else {
            "two-sided Moller-Trumbore"
        };
        format!("bvh 0.13 (SAH, nearest-first, {test})")
    }
    fn build(&mut self, mesh: &Mesh, threads: usize) -> BvhScene<CRATE_TEST> {
        let mut shapes: Vec<BvhTri> = (0..mesh.len())
            .map(|i| BvhTri {
                corners: mesh.triangle(i),
                index: i as u32,
                node_index: 0,
            })
            .collect();
        let bvh = match threads {
            0 | 1 => bvh::bvh::Bvh::build(&mut shapes),
            2 => bvh::bvh::Bvh::build_with_executor(&mut shapes, fork_executor::<1>),
            3 | 4 => bvh::bvh::Bvh::build_with_executor(&mut shapes, fork_executor::<2>),
            _ => bvh::bvh::Bvh::build_with_executor(&mut shapes, fork_executor::<3>),
        };
        BvhScene { bvh, shapes }
    }
}

impl<const CRATE_TEST: bool> Accel for BvhScene<CRATE_TEST> {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        // The crate normalises the direction, so its distances are in world
        // units: scale the interval to match.
        let len = ray.dir.length();
        let dir = ray.dir / len;
        let r = bvh::ray::Ray::new(ray.origin.to_array().into(), ray.dir.to_array().into());
        let (t_min, mut best_t) = (ray.t_min * len, ray.t_max * len);
        let mut best = None;
        for shape in self.bvh.nearest_traverse_iterator(&r, &self.shapes) {
            // Leaves come in order of box entry: once a box starts beyond
            // the nearest hit, no later triangle can be nearer.
            use bvh::aabb::Bounded;
            if r.intersection_slice_for_aabb(&shape.aabb())
                .is_some_and(|(entry, _)| entry > best_t)
            {
                break;
            }
            let d = shape.distance::<CRATE_TEST>(&r, ray.origin, dir);
            if d > t_min && d < best_t {
                best_t = d;
                best = Some(shape.index);
            }
        }
        best.map(|prim| PrimHit {
            prim,
            t: best_t / len,
        })
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        let len = ray.dir.length();
        let dir = ray.dir / len;
        let r = bvh::ray::Ray::new(ray.origin.to_array().into(), ray.dir.to_array().into());
        let (t_min, t_max) = (ray.t_min * len, ray.t_max * len);
        self.bvh.traverse_iterator(&r, &self.shapes).any(|shape| {
            let d = shape.distance::<CRATE_TEST>(&r, ray.origin, dir);
            d > t_min && d < t_max
        })
    }
}

// ---------------------------------------------------------------- obvhs

/// The `obvhs` crate with one of its presets.
struct ObvhsLib {
    preset: &'static str,
    params: obvhs::BvhBuildParams,
}

/// A built CWBVH and its triangles in `primitive_indices` order.
struct ObvhsScene {
    bvh: obvhs::cwbvh::CwBvh,
    tris: Vec<obvhs::rt_triangle::RtTriangle>,
}

impl Library for ObvhsLib {
    type Accel = ObvhsScene;
    fn label(&self) -> String {
        format!("obvhs 0.4 (CWBVH, {}, 1 thread)", self.preset)
    }
    fn build(&mut self, mesh: &Mesh, _threads: usize) -> ObvhsScene {
        let tris: Vec<obvhs::triangle::Triangle> = (0..mesh.len())
            .map(|i| {
                let [a, b, c] = mesh.triangle(i);
                obvhs::triangle::Triangle {
                    v0: a.to_array().into(),
                    v1: b.to_array().into(),
                    v2: c.to_array().into(),
                }
            })
            .collect();
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            self.params,
            &mut Duration::default(),
        );
        let tris = bvh
            .primitive_indices
            .iter()
            .map(|&i| obvhs::rt_triangle::RtTriangle::from(&tris[i as usize]))
            .collect();
        ObvhsScene { bvh, tris }
    }
}

impl ObvhsScene {
    #[inline]
    fn ray(ray: &Ray) -> obvhs::ray::Ray {
        obvhs::ray::Ray::new(
            ray.origin.to_array().into(),
            ray.dir.to_array().into(),
            ray.t_min,
            ray.t_max,
        )
    }
}

impl Accel for ObvhsScene {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        let mut hit = obvhs::ray::RayHit::none();
        let found = self
            .bvh
            .ray_traverse(Self::ray(ray), &mut hit, |r, id| self.tris[id].intersect(r));
        found.then(|| PrimHit {
            prim: self.bvh.primitive_indices[hit.primitive_id as usize],
            t: hit.t,
        })
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        !self
            .bvh
            .ray_traverse_miss(Self::ray(ray), |r, id| self.tris[id].intersect(r))
    }
}

// ---------------------------------------------------------------- tracing

/// The brute-force reference, made fast enough for a million rays without
/// changing a single answer: the triangles are cut into spatially compact
/// clusters (median splits of the centroids), each packed into its own
/// [`BruteForce`] in mesh order; a ray runs the exact loop over every
/// cluster whose (slightly grown) box it crosses, nearest box first, until
/// the next box starts beyond the best hit. Ties go to the smaller mesh
/// index, as in `BruteForce`. [`Reference::assert_exact`] checks it against
/// one `BruteForce` over the whole mesh before it is used.
struct Reference {
    clusters: Vec<Cluster>,
}

struct Cluster {
    bounds: Aabb,
    brute: BruteForce,
    /// Mesh index of each of the cluster's triangles, ascending.
    prims: Vec<u32>,
}

/// Triangles per reference cluster, at most.
const CLUSTER_PRIMS: usize = 256;

impl Reference {
    fn new(mesh: &Mesh) -> Reference {
        let pad = Vec3::splat(1e-4 * mesh.bounds().extent().length().max(1e-30));
        let centroid = |i: u32| {
            let [a, b, c] = mesh.triangle(i as usize);
            (a + b + c) / 3.0
        };
        let mut order: Vec<u32> = (0..mesh.len() as u32).collect();
        // Cut the index list in halves at the median centroid of the
        // longest axis until every piece is small.
        let mut pieces = vec![&mut order[..]];
        let mut clusters = Vec::new();
        while let Some(piece) = pieces.pop() {
            if piece.len() <= CLUSTER_PRIMS {
                let mut prims = piece.to_vec();
                prims.sort_unstable();
                let triangles: Vec<[Vec3; 3]> =
                    prims.iter().map(|&i| mesh.triangle(i as usize)).collect();
                let bounds = Aabb::from_points(triangles.as_flattened());
                clusters.push(Cluster {
                    bounds: Aabb::new(bounds.min - pad, bounds.max + pad),
                    brute: BruteForce::from_triangles(triangles),
                    prims,
                });
                continue;
            }
            let boxed = piece.iter().fold(Aabb::EMPTY, |b, &i| b.grow(centroid(i)));
            let axis = boxed.longest_axis();
            let mid = piece.len() / 2;
            piece.select_nth_unstable_by(mid, |&a, &b| {
                centroid(a)[axis].total_cmp(&centroid(b)[axis])
            });
            let (left, right) = piece.split_at_mut(mid);
            pieces.push(left);
            pieces.push(right);
        }
        Reference { clusters }
    }

    /// Panics unless the clustered loop gives exactly the answers of one
    /// `BruteForce` over the whole mesh on `rays`.
    fn assert_exact(&self, mesh: &Mesh, rays: &[Ray]) {
        let whole = BruteForce::new(mesh);
        for ray in rays {
            let expected = whole.intersect(ray).map(|h| PrimHit {
                prim: h.prim,
                t: h.t,
            });
            assert_eq!(
                self.intersect(ray),
                expected,
                "reference differs on {ray:?}"
            );
        }
    }
}

impl Accel for Reference {
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        let inv_dir = ray.dir.recip();
        let mut crossed: Vec<(f32, usize)> = self
            .clusters
            .iter()
            .enumerate()
            .filter_map(|(i, c)| {
                let (t0, t1) = c.bounds.ray_interval(ray.origin, inv_dir)?;
                (t1 >= ray.t_min && t0 <= ray.t_max).then_some((t0, i))
            })
            .collect();
        crossed.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut best: Option<PrimHit> = None;
        for (t0, i) in crossed {
            if best.is_some_and(|b| t0 > b.t) {
                break;
            }
            let c = &self.clusters[i];
            if let Some(h) = c.brute.intersect(ray) {
                let hit = PrimHit {
                    prim: c.prims[h.prim as usize],
                    t: h.t,
                };
                if best.is_none_or(|b| hit.t < b.t || (hit.t == b.t && hit.prim < b.prim)) {
                    best = Some(hit);
                }
            }
        }
        best
    }
    fn occluded(&self, ray: &Ray) -> bool {
        self.intersect(ray).is_some()
    }
}

/// The closest hit of every ray, in ray order.
fn collect_hits<A: Accel>(pool: &WorkerPool, accel: &A, rays: &[Ray]) -> Vec<Option<PrimHit>> {
    let parts: Vec<Mutex<Vec<Option<PrimHit>>>> = (0..pool.threads())
        .map(|_| Mutex::new(Vec::new()))
        .collect();
    pool.for_each_slice(rays.len(), |worker, range| {
        let hits = rays[range].iter().map(|r| accel.intersect(r)).collect();
        *parts[worker].lock().unwrap() = hits;
    });
    parts
        .into_iter()
        .flat_map(|p| p.into_inner().unwrap())
        .collect()
}

/// One closest-hit query per ray; the number of hits.
fn trace_primary<A: Accel>(pool: &WorkerPool, accel: &A, rays: &[Ray]) -> u64 {
    let hits = AtomicU64::new(0);
    pool.for_each_slice(rays.len(), |_, range| {
        let n = rays[range]
            .iter()
            .filter(|r| black_box(accel.intersect(r)).is_some())
            .count();
        hits.fetch_add(n as u64, Ordering::Relaxed);
    });
    hits.into_inner()
}

/// The scene around the rays: triangles in mesh order (for normals), the
/// light, and the scale for the surface offset.
struct Shading {
    triangles: Vec<[Vec3; 3]>,
    light: Vec3,
    scale: f32,
}

/// What one image traced: hits, shadow rays, shadow rays blocked.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct ImageCounts {
    hits: u64,
    shadow: u64,
    blocked: u64,
}

/// The primary rays and one shadow ray per hit that faces the light.
fn trace_image<A: Accel>(pool: &WorkerPool, accel: &A, rays: &[Ray], s: &Shading) -> ImageCounts {
    let (hits, shadow, blocked) = (AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0));
    pool.for_each_slice(rays.len(), |_, range| {
        let mut c = ImageCounts::default();
        for ray in &rays[range] {
            let Some(h) = accel.intersect(ray) else {
                continue;
            };
            c.hits += 1;
            let p = ray.at(h.t);
            let [a, b, v2] = s.triangles[h.prim as usize];
            let mut n = (b - a).cross(v2 - a).normalize_or_zero();
            if n.dot(ray.dir) > 0.0 {
                n = -n;
            }
            let origin = p + n * (SURFACE_OFFSET_REL * (s.scale + p.abs().max_element()));
            let to_light = s.light - origin;
            if n.dot(to_light) > 0.0 {
                c.shadow += 1;
                let shadow_ray = Ray::with_interval(origin, to_light, 0.0, 1.0);
                c.blocked += u64::from(accel.occluded(&shadow_ray));
            }
        }
        hits.fetch_add(c.hits, Ordering::Relaxed);
        shadow.fetch_add(c.shadow, Ordering::Relaxed);
        blocked.fetch_add(c.blocked, Ordering::Relaxed);
    });
    ImageCounts {
        hits: hits.into_inner(),
        shadow: shadow.into_inner(),
        blocked: blocked.into_inner(),
    }
}

/// How a library's hits compare with brute force.
#[derive(Clone, Copy, Debug, Default)]
struct Agreement {
    rays: usize,
    same: usize,
    ties: usize,
    both_miss: usize,
    missed: usize,
    extra: usize,
    other: usize,
}

impl Agreement {
    fn of(reference: &[Option<PrimHit>], hits: &[Option<PrimHit>]) -> Agreement {
        let mut a = Agreement {
            rays: reference.len(),
            ..Agreement::default()
        };
        for (r, h) in reference.iter().zip(hits) {
            match (r, h) {
                (None, None) => a.both_miss += 1,
                (Some(_), None) => a.missed += 1,
                (None, Some(_)) => a.extra += 1,
                (Some(r), Some(h)) if r.prim == h.prim => a.same += 1,
                (Some(r), Some(h)) if (r.t - h.t).abs() <= TIE_REL * r.t.abs() => a.ties += 1,
                _ => a.other += 1,
            }
        }
        a
    }

    fn percent(&self) -> f64 {
        100.0 * (self.same + self.ties + self.both_miss) as f64 / self.rays.max(1) as f64
    }
}

/// One library's figures at one thread count.
struct Row {
    label: String,
    build_ms: f64,
    mrays: f64,
    image_ms: f64,
    agreement: Agreement,
    counts: ImageCounts,
}

/// The rays and reference of one mesh.
struct Case<'a> {
    mesh: &'a Mesh,
    rays: &'a [Ray],
    sample: &'a [Ray],
    reference: &'a [Option<PrimHit>],
    shading: &'a Shading,
}

fn measure<L: Library>(lib: &mut L, case: &Case<'_>, pool: &WorkerPool) -> Row {
    let threads = pool.threads();
    // Check before timing: the warm-up build against brute force.
    let accel = lib.build(case.mesh, threads);
    let agreement = Agreement::of(case.reference, &collect_hits(pool, &accel, case.sample));
    let counts = trace_image(pool, &accel, case.rays, case.shading);
    drop(accel);

    // Build + image, RUNS times: the build part alone is the build time.
    let (mut builds, mut images) = (Vec::new(), Vec::new());
    let mut accel = None;
    for _ in 0..RUNS {
        drop(accel.take());
        let start = Instant::now();
        let built = lib.build(case.mesh, threads);
        let build = start.elapsed();
        let c = trace_image(pool, &built, case.rays, case.shading);
        let image = start.elapsed();
        assert_eq!(c, counts, "{}: the image changed between runs", lib.label());
        builds.push(ms(build));
        images.push(ms(image));
        accel = Some(built);
    }
    let accel = accel.expect("RUNS > 0");
    let frame_ms = util::median_ms(RUNS, || trace_primary(pool, &accel, case.rays));
    Row {
        label: lib.label(),
        build_ms: median(&mut builds),
        mrays: case.rays.len() as f64 / frame_ms / 1e3,
        image_ms: median(&mut images),
        agreement,
        counts,
    }
}

fn print_table(rows: &[Row]) {
    println!(
        "| library | build ms | primary Mrays/s | time to image ms | agreement % \
         | build kdray/peer | Mrays/s kdray/peer | image kdray/peer |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let k = &rows[0];
    for (i, r) in rows.iter().enumerate() {
        let ratios = if i == 0 {
            "| | | |".to_string()
        } else {
            format!(
                "| {:.2} | {:.2} | {:.2} |",
                k.build_ms / r.build_ms,
                k.mrays / r.mrays,
                k.image_ms / r.image_ms
            )
        };
        println!(
            "| {} | {:.1} | {:.2} | {:.1} | {:.3} {ratios}",
            r.label,
            r.build_ms,
            r.mrays,
            r.image_ms,
            r.agreement.percent()
        );
    }
    println!();
    for r in rows {
        let a = &r.agreement;
        println!(
            "- {}: of {} rays checked, {} same triangle, {} ties, {} both miss, \
             {} missed, {} extra hits, {} other triangle; image: {} hits, {} shadow rays, {} blocked",
            r.label, a.rays, a.same, a.ties, a.both_miss, a.missed, a.extra, a.other,
            r.counts.hits, r.counts.shadow, r.counts.blocked
        );
    }
}

fn bench_mesh(name: &str, mesh: &Mesh, size: u32, sample_limit: Option<usize>) {
    let bounds = mesh.bounds();
    let camera = Camera::standard_view(bounds, size, size);
    let rays: Vec<Ray> = camera.rays().collect();
    let sample: Vec<Ray> = match sample_limit {
        Some(n) if n < rays.len() => {
            let step = rays.len() / n;
            rays.iter().step_by(step).take(n).copied().collect()
        }
        _ => rays.clone(),
    };
    let shading = Shading {
        triangles: (0..mesh.len()).map(|i| mesh.triangle(i)).collect(),
        light: Camera::standard_light(bounds).position,
        scale: bounds.extent().length(),
    };

    // The reference, on every core, checked against one brute-force loop.
    let start = Instant::now();
    let reference = Reference::new(mesh);
    let step = (sample.len() / 500).max(1);
    let spot_checks: Vec<Ray> = sample.iter().step_by(step).copied().collect();
    reference.assert_exact(mesh, &spot_checks);
    let all = WorkerPool::new(0).expect("the worker pool starts");
    let reference = collect_hits(&all, &reference, &sample);
    drop(all);
    println!(
        "\n## {name}: {} triangles, {size} x {size} = {} primary rays",
        mesh.len(),
        rays.len()
    );
    println!(
        "brute-force reference on {} rays: {:.1} s\n",
        sample.len(),
        start.elapsed().as_secs_f64()
    );

    let case = Case {
        mesh,
        rays: &rays,
        sample: &sample,
        reference: &reference,
        shading: &shading,
    };
    for threads in [1, 2] {
        let pool = Arc::new(WorkerPool::new(threads).expect("the worker pool starts"));
        let mut kdray = KdrayLib::new(&pool);
        let tree = kdray.build(mesh, threads);
        util::check(name, mesh, &tree, 500);
        drop(tree);
        let rows = vec![
            measure(&mut kdray, &case, &pool),
            measure(&mut BvhLib::<true>, &case, &pool),
            measure(&mut BvhLib::<false>, &case, &pool),
            measure(
                &mut ObvhsLib {
                    preset: "medium_build",
                    params: obvhs::BvhBuildParams::medium_build(),
                },
                &case,
                &pool,
            ),
            measure(
                &mut ObvhsLib {
                    preset: "fastest_build",
                    params: obvhs::BvhBuildParams::fastest_build(),
                },
                &case,
                &pool,
            ),
        ];
        println!(
            "### {name}, {threads} thread{}\n",
            if threads == 1 { "" } else { "s" }
        );
        print_table(&rows);
        println!();
    }
}

fn main() {
    let quick = util::quick();
    let size = if quick { 256 } else { 1024 };
    let start = Instant::now();
    println!(
        "# kdray beside bvh and obvhs{} ({} hardware threads)",
        if quick { " (quick)" } else { "" },
        util::nproc()
    );
    println!(
        "\nRatios are kdray / peer: below 1 in build and time to image, above 1 in Mrays/s, \
         mean kdray is faster."
    );
    let bunny =
        kdray::scene::obj::load_mesh("../shared/data/stanford-bunny.obj").expect("the bunny loads");
    bench_mesh("bunny", &bunny, size, None);
    if !quick {
        let (name, big) = util::bunny(2).expect("the bunny loads");
        bench_mesh(&name, &big, size, Some(BIG_MESH_SAMPLE));
    }
    println!("whole bench: {:.0} s", start.elapsed().as_secs_f64());
}
