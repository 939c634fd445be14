//! The benchmark protocol and the figures of it that are worth more than
//! one benchmark: the SAH ratio of a tree to the exact builder's, the hit
//! mismatch of a tree against brute force over a ray set, medians and the
//! median time of repeated runs, the peak heap bytes of a build, and the
//! Pareto front of a time-against-error sweep.
//!
//! # The protocol
//! Every figure kdray reports (`cargo bench`, `kdray bench`) is measured
//! one way, so that it can be set beside any other builder measured the
//! same way:
//! - **Meshes**: the real models of [`PROTOCOL_MESHES`], and scaled ones made
//!   by 1-to-4 midpoint subdivision applied `k` times
//!   ([`generate::subdivide_midpoint`](crate::generate::subdivide_midpoint)):
//!   the bunny at `k = 2` is *bunny-1M* (1,111,216 triangles), at `k = 3`
//!   *bunny-4M* (4,444,864).
//! - **The standard view**: `c` the centre of the mesh's box, `r` half its
//!   diagonal; the eye at `c + normalize(0.3, 0.4, 1) * 2.2 r` looking at
//!   `c`, up +Y, 45 degrees vertical field of view, a square image (1024 x
//!   1024 by default), primary rays through pixel centres; one white point
//!   light of intensity 1 at `eye + (r, 2r, 0)`, one shadow ray per hit
//!   ([`Camera::standard_view`](crate::render::Camera::standard_view),
//!   [`Camera::standard_light`](crate::render::Camera::standard_light)).
//! - **Build figures**: wall time from the triangles in memory to a tree
//!   ready to trace, the median of at least 5 builds after one warm-up, at 1
//!   thread and at all threads; the tree's SAH cost with `C_trav` = 1 and
//!   `C_isect` = 1.5 ([`CostModel::PAPER`](crate::geometry::CostModel::PAPER))
//!   and its ratio to the exact builder's ([`sah_ratio`]); the build's peak
//!   heap memory beyond the input, in bytes per triangle ([`peak_bytes`]).
//! - **Render figures**: Mrays/s of primary rays, and of primary plus shadow
//!   rays, at all threads, median of 5 frames after one warm-up; time to
//!   image (one build and one 1024 x 1024 frame with shadows).
//! - **Error**: the hit mismatch of the standard view's primary rays
//!   against a brute-force loop over every triangle ([`hit_mismatch`]; the
//!   target is 0), and the SAH ratio, the price of a fast build.
//!
//! ```
//! use kdray::build::{build_exact, BuildConfig, Builder};
//! use kdray::kdtree::BruteForce;
//! use kdray::metrics::{hit_mismatch, sah_ratio};
//! use kdray::render::Camera;
//!
//! let mesh = kdray::generate::icosphere(2);
//! let fast = Builder::new(BuildConfig::fast().with_threads(1)).build(&mesh)?;
//! let exact = build_exact(&mesh, &BuildConfig::default())?;
//! // The price of the fast build in tree quality: 1 is the exact builder's.
//! assert_eq!(sah_ratio(&exact, &exact), 1.0);
//! assert!(sah_ratio(&fast, &exact) >= 0.9);
//! // Its error: primary rays of the standard view that hit something else.
//! let rays: Vec<_> = Camera::standard_view(mesh.bounds(), 16, 16).rays().collect();
//! let mismatch = hit_mismatch(&fast, &BruteForce::new(&mesh), &rays);
//! assert_eq!((mismatch.rays, mismatch.count()), (256, 0));
//! # Ok::<(), kdray::Error>(())
//! ```

use std::hint::black_box;
use std::ops::{Add, AddAssign};
use std::time::{Duration, Instant};

use kdray_runtime::CountingAllocator;

use crate::geometry::{Hit, Ray};
use crate::kdtree::BruteForce;
use crate::KdTree;

/// The real models of the benchmark protocol, by path under its data
/// folder ([`PROTOCOL_DATA`]): a scanned bunny (69,451 triangles), a
/// textured cow, a teapot with cracks and overlaps, a quad-heavy monkey
/// head, three more characters and a CAD part with large flat faces.
pub const PROTOCOL_MESHES: [&str; 8] = [
    "stanford-bunny.obj",
    "spot/spot.obj",
    "teapot.obj",
    "suzanne.obj",
    "cow.obj",
    "fandisk.obj",
    "cheburashka.obj",
    "alligator.obj",
];

/// Where the protocol's meshes are, relative to a kdray checkout (the
/// repository's root): a folder beside it, which kdray's own tests and
/// benchmarks read in place.
pub const PROTOCOL_DATA: &str = "../shared/data";

/// Two hits at distances within this fraction of the reference distance are
/// at the same distance (the protocol's relative 1e-5).
pub const DISTANCE_REL_TOLERANCE: f32 = 1e-5;

/// The SAH cost of `tree` over that of `exact`, the tree of
/// [`build_exact`](crate::build::build_exact) over the same mesh, both with
/// the protocol's costs (`C_trav` = 1, `C_isect` = 1.5): 1 is the exact
/// builder's quality, 1.05 a tree 5% more costly to trace by the SAH's
/// estimate. An empty reference (cost 0) gives 1 when `tree` is empty too.
pub fn sah_ratio(tree: &KdTree, exact: &KdTree) -> f64 {
    ratio(tree.stats().sah_cost, exact.stats().sah_cost)
}

/// `cost / reference_cost`, with `0 / 0 = 1`.
pub fn ratio(cost: f64, reference_cost: f64) -> f64 {
    if reference_cost == 0.0 && cost == 0.0 {
        1.0
    } else {
        cost / reference_cost
    }
}

/// How the closest hits of a tree differ from the reference's over a ray
/// set, ray by ray. A ray counts once, in the first field that applies.
/// Sums of parts (`+`) are the figure of the whole ray set, so a ray set can
/// be split over threads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[non_exhaustive]
pub struct HitMismatch {
    /// Rays compared.
    pub rays: usize,
    /// The reference hits, the tree misses.
    pub missed: usize,
    /// The tree hits, the reference misses.
    pub extra: usize,
    /// Both hit, another triangle.
    pub other_prim: usize,
    /// Both hit the same triangle at distances more than
    /// [`DISTANCE_REL_TOLERANCE`] apart.
    pub distance: usize,
}

impl HitMismatch {
    /// Compare `hits` with `reference`, ray by ray (both in ray order, of
    /// the same length).
    pub fn between(reference: &[Option<Hit>], hits: &[Option<Hit>]) -> HitMismatch {
        assert_eq!(reference.len(), hits.len(), "one hit of each side per ray");
        let mut m = HitMismatch {
            rays: reference.len(),
            ..HitMismatch::default()
        };
        for (r, h) in reference.iter().zip(hits) {
            m.record(r.as_ref(), h.as_ref());
        }
        m
    }

    /// Count one ray whose reference hit is `reference` and tree hit `hit`.
    fn record(&mut self, reference: Option<&Hit>, hit: Option<&Hit>) {
        match (reference, hit) {
            (None, None) => {}
            (Some(_), None) => self.missed += 1,
            (None, Some(_)) => self.extra += 1,
            (Some(r), Some(h)) if r.prim != h.prim => self.other_prim += 1,
            (Some(r), Some(h)) if (r.t - h.t).abs() > DISTANCE_REL_TOLERANCE * r.t.abs() => {
                self.distance += 1;
            }
            _ => {}
        }
    }

    /// Rays whose hit differs in any way (0 for a correct tree).
    pub fn count(&self) -> usize {
        self.missed + self.extra + self.other_prim + self.distance
    }

    /// The protocol's figure: the fraction of rays that differ (0 with no ray).
    pub fn fraction(&self) -> f64 {
        if self.rays == 0 {
            0.0
        } else {
            self.count() as f64 / self.rays as f64
        }
    }
}

impl AddAssign for HitMismatch {
    fn add_assign(&mut self, o: HitMismatch) {
        self.rays += o.rays;
        self.missed += o.missed;
        self.extra += o.extra;
        self.other_prim += o.other_prim;
        self.distance += o.distance;
    }
}

impl Add for HitMismatch {
    type Output = HitMismatch;
    fn add(mut self, o: HitMismatch) -> HitMismatch {
        self += o;
        self
    }
}

/// The hit mismatch of `tree` against the brute-force loop `reference` (over
/// the same mesh) on `rays`. It costs `rays.len()` times the triangle count
/// in triangle tests: for a big mesh, pass a subsample, or compute the
/// reference hits once and compare each tree's with [`HitMismatch::between`].
pub fn hit_mismatch(tree: &KdTree, reference: &BruteForce, rays: &[Ray]) -> HitMismatch {
    let mut m = HitMismatch::default();
    for ray in rays {
        m.rays += 1;
        m.record(
            reference.intersect(ray).as_ref(),
            tree.intersect(ray).as_ref(),
        );
    }
    m
}

/// Milliseconds of `d`.
#[inline]
pub fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// The median of `values` (the upper one of the middle two for an even
/// count), reordering them; NaNs sort last. Panics on an empty slice.
pub fn median<T: PartialOrd + Copy>(values: &mut [T]) -> T {
    assert!(!values.is_empty(), "the median of nothing");
    // A NaN is the value that is not equal to itself.
    let nan = |x: &T| x.partial_cmp(x).is_none();
    values.sort_by(|a, b| {
        (nan(a).cmp(&nan(b))).then(a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal))
    });
    values[values.len() / 2]
}

/// The median wall time of `runs` (at least 1) calls of `f`, after one
/// untimed warm-up call, and what the last call returned.
pub fn median_time<T>(runs: usize, mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut last = black_box(f());
    let mut times: Vec<Duration> = (0..runs.max(1))
        .map(|_| {
            let t = Instant::now();
            last = black_box(f());
            t.elapsed()
        })
        .collect();
    (median(&mut times), last)
}

/// [`median_time`] in milliseconds, and what the last call returned.
pub fn timed_median<T>(runs: usize, f: impl FnMut() -> T) -> (f64, T) {
    let (time, last) = median_time(runs, f);
    (ms(time), last)
}

/// Median wall-clock milliseconds of `runs` (at least 1) calls of `f`, after
/// one untimed warm-up call.
pub fn median_ms<T>(runs: usize, f: impl FnMut() -> T) -> f64 {
    timed_median(runs, f).0
}

/// Run `f` and return its result with the most heap bytes that were live
/// during the call beyond those live before it, as counted by `alloc`, which
/// must be the program's `#[global_allocator]` (the count is process-wide,
/// so other threads' allocations during the call count too). What `f`
/// returns stays counted: for a build, the finished tree is part of its peak.
pub fn peak_bytes<T>(alloc: &CountingAllocator, f: impl FnOnce() -> T) -> (T, usize) {
    let before = alloc.live_bytes();
    alloc.reset_peak();
    let out = f();
    (out, alloc.peak_bytes().saturating_sub(before))
}

/// The Pareto-optimal points of a sweep in which both coordinates are to be
/// minimised (build time and SAH ratio, say): `front[i]` is true when no
/// other point is at least as good in both and better in one. NaN
/// coordinates are never optimal.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<bool> {
    let dominates =
        |a: &(f64, f64), b: &(f64, f64)| a.0 <= b.0 && a.1 <= b.1 && (a.0 < b.0 || a.1 < b.1);
    points
        .iter()
        .map(|p| !(p.0.is_nan() || p.1.is_nan() || points.iter().any(|q| dominates(q, p))))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::{build_exact, BuildConfig, Builder};
    use crate::generate;
    use crate::kdtree::Node;
    use crate::render::Camera;
    use crate::Mesh;

    fn standard_rays(mesh: &crate::Mesh, size: u32) -> Vec<Ray> {
        Camera::standard_view(mesh.bounds(), size, size)
            .rays()
            .collect()
    }

    #[test]
    fn exact_tree_to_itself_is_exactly_one() {
        for mesh in [generate::icosphere(3), generate::random_soup(500, 3)] {
            let exact = build_exact(&mesh, &BuildConfig::default()).unwrap();
            assert_eq!(sah_ratio(&exact, &exact), 1.0);
            let fast = Builder::new(BuildConfig::fast().with_threads(1))
                .build(&mesh)
                .unwrap();
            let r = sah_ratio(&fast, &exact);
            assert!(r.is_finite() && r > 0.5, "fast/exact = {r}");
        }
        let empty = KdTree::empty();
        assert_eq!(sah_ratio(&empty, &empty), 1.0);
    }

    #[test]
    fn correct_trees_have_no_mismatch() {
        let mesh = Mesh::concat(&[
            &generate::icosphere(3),
            &generate::random_soup(300, 5)
                .transformed(2.0, crate::Vec3::X)
                .unwrap(),
        ])
        .unwrap();
        let brute = BruteForce::new(&mesh);
        let mut rays = standard_rays(&mesh, 32);
        rays.extend(generate::rays_at(mesh.bounds(), 1000, 7));
        for tree in [
            Builder::new(BuildConfig::fast().with_threads(1))
                .build(&mesh)
                .unwrap(),
            build_exact(&mesh, &BuildConfig::default()).unwrap(),
        ] {
            let m = hit_mismatch(&tree, &brute, &rays);
            assert_eq!(m.rays, rays.len());
            assert_eq!((m.count(), m.fraction()), (0, 0.0), "{m:?}");
        }
    }

    /// A tree with the primitives of its fullest leaf dropped, or with a
    /// split plane moved, traces wrong: the mismatch count must see it.
    #[test]
    fn corrupted_trees_are_caught() {
        let mesh = generate::icosphere(3);
        let brute = BruteForce::new(&mesh);
        let rays = standard_rays(&mesh, 48);
        let good = Builder::new(BuildConfig::fast().with_threads(1))
            .build(&mesh)
            .unwrap();
        assert_eq!(hit_mismatch(&good, &brute, &rays).count(), 0);

        // Empty the leaf the centre ray's hit lies in.
        let centre = Camera::standard_view(mesh.bounds(), 48, 48).primary_ray(24, 24);
        let target = brute.intersect(&centre).unwrap().prim;
        let mut emptied = good.clone();
        let (nodes, prims, _) = emptied.topo.parts_mut();
        let mut hit_leaves = 0;
        for node in nodes.iter_mut().filter(|n| n.is_leaf()) {
            let start = node.prim_offset() as usize;
            if prims[start..start + node.prim_count() as usize].contains(&target) {
                *node = Node::leaf(node.prim_offset(), 0);
                hit_leaves += 1;
            }
        }
        assert!(hit_leaves > 0);
        let m = hit_mismatch(&emptied, &brute, &rays);
        assert!(m.count() > 0, "emptied leaves went unseen: {m:?}");
        assert!(m.missed + m.other_prim > 0, "{m:?}");

        // Move the root's split plane a quarter of the box.
        let mut moved = good.clone();
        let (nodes, _, bounds) = moved.topo.parts_mut();
        let root = nodes[0];
        assert!(!root.is_leaf());
        let axis = root.axis();
        let shift = 0.25 * (bounds.max[axis] - bounds.min[axis]);
        nodes[0] = Node::inner(axis, root.split_pos() + shift, root.right_child());
        let m = hit_mismatch(&moved, &brute, &rays);
        assert!(m.count() > 0, "a moved split went unseen: {m:?}");

        // The same figure from hits computed apart, in two halves.
        let reference: Vec<_> = rays.iter().map(|r| brute.intersect(r)).collect();
        let hits: Vec<_> = rays.iter().map(|r| moved.intersect(r)).collect();
        let half = rays.len() / 2;
        let parts = HitMismatch::between(&reference[..half], &hits[..half])
            + HitMismatch::between(&reference[half..], &hits[half..]);
        assert_eq!(parts, m);
    }

    #[test]
    fn mismatch_kinds_and_tolerance() {
        let hit = |prim, t| {
            Some(Hit {
                t,
                prim,
                u: 0.0,
                v: 0.0,
            })
        };
        let reference = [
            None,
            hit(1, 1.0),
            None,
            hit(1, 1.0),
            hit(1, 1.0),
            hit(2, 100.0),
        ];
        let hits = [
            None,
            None,
            hit(1, 1.0),
            hit(3, 1.0),
            hit(1, 1.1),
            hit(2, 100.0005),
        ];
        let m = HitMismatch::between(&reference, &hits);
        assert_eq!(
            (m.rays, m.missed, m.extra, m.other_prim, m.distance),
            (6, 1, 1, 1, 1)
        );
        assert_eq!(m.count(), 4);
        assert!((m.fraction() - 4.0 / 6.0).abs() < 1e-12);
        assert_eq!(HitMismatch::default().fraction(), 0.0);
    }

    #[test]
    fn pareto_front_keeps_the_undominated() {
        let points = [
            (10.0, 1.10), // fast, worse
            (20.0, 1.00), // slow, best
            (15.0, 1.10), // dominated by the first
            (10.0, 1.20), // dominated by the first
            (12.0, 1.05), // in between
            (f64::NAN, 0.5),
        ];
        assert_eq!(
            pareto_front(&points),
            [true, true, false, false, true, false]
        );
        // Equal points do not dominate each other.
        assert_eq!(pareto_front(&[(1.0, 1.0), (1.0, 1.0)]), [true, true]);
    }

    #[test]
    fn median_and_ratio() {
        let mut calls = 0;
        let t = median_ms(3, || calls += 1);
        assert_eq!(calls, 4, "one warm-up and three timed runs");
        assert!(t >= 0.0);
        assert_eq!(ratio(0.0, 0.0), 1.0);
        assert_eq!(ratio(3.0, 2.0), 1.5);
        assert_eq!(median(&mut [3.0, f64::NAN, 1.0, f64::NAN, 2.0]), 3.0);
        assert_eq!(median(&mut [5, 1, 3]), 3);
        assert_eq!(ms(Duration::from_micros(1500)), 1.5);
    }
}
