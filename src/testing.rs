//! A property-testing kit (feature `proptest`): strategies for hostile
//! triangle soups, rays aimed at a mesh, valid `BuildConfig`s, and the
//! brute-force oracle with a one-call check.
//!
//! ```
//! use kdray::testing::{assert_tree_matches_brute_force, rays_for, soup};
//! use kdray::build::{Builder, BuildConfig};
//! use proptest::prelude::*;
//! use proptest::test_runner::{Config, TestRunner};
//!
//! let mut runner = TestRunner::new(Config { cases: 4, ..Config::default() });
//! runner.run(&soup(1..200).prop_flat_map(|m| (Just(m.clone()), rays_for(m, 50))), |(mesh, rays)| {
//!     let tree = Builder::new(BuildConfig::default().with_threads(1)).build(&mesh).unwrap();
//!     assert_tree_matches_brute_force(&mesh, &tree, &rays);
//!     Ok(())
//! }).unwrap();
//! ```

use std::ops::Range;

use glam::Vec3;
use proptest::prelude::*;

use crate::build::BuildConfig;
use crate::geometry::{Mesh, Ray};
use crate::kdtree::{BruteForce, KdTree};
use crate::rng::Rng;

pub use crate::kdtree::{brute_force_intersect, brute_force_occluded};

/// The kinds of triangles a soup mixes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TriangleKind {
    /// Random triangles of random size.
    Random,
    /// Zero-area: a point or three collinear points.
    ZeroArea,
    /// Lying in an axis-aligned plane at a grid coordinate (split planes).
    AxisFlat,
    /// Copies of one triangle.
    Coincident,
    /// Far longer than wide.
    Needle,
    /// All in one common plane.
    Coplanar,
}

const KINDS: [TriangleKind; 6] = [
    TriangleKind::Random,
    TriangleKind::ZeroArea,
    TriangleKind::AxisFlat,
    TriangleKind::Coincident,
    TriangleKind::Needle,
    TriangleKind::Coplanar,
];

/// A soup of `count` triangles mixing every [`TriangleKind`], scaled by a
/// factor from 1e-6 to 1e7 and moved far from the origin at times.
pub fn soup(count: Range<usize>) -> impl Strategy<Value = Mesh> {
    (
        count,
        any::<u64>(),
        -6i32..=7,
        prop::bool::ANY,
        prop::collection::vec(0usize..KINDS.len(), 1..4),
    )
        .prop_map(|(n, seed, exp, far, kinds)| {
            let scale = 10f32.powi(exp);
            let offset = if far {
                Vec3::new(1e6, -2.5e5, 3e4) * scale.min(1.0)
            } else {
                Vec3::ZERO
            };
            make_soup(
                n,
                seed,
                &kinds.iter().map(|&k| KINDS[k]).collect::<Vec<_>>(),
                scale,
                offset,
            )
        })
}

/// A soup of `n` triangles of the given kinds, deterministic in `seed`.
pub fn make_soup(n: usize, seed: u64, kinds: &[TriangleKind], scale: f32, offset: Vec3) -> Mesh {
    let mut r = Rng::new(seed);
    let base = [r.vec3(), r.vec3(), r.vec3()];
    let plane_z = (r.below(8) as f32) / 8.0;
    let mut positions = Vec::with_capacity(3 * n);
    for i in 0..n {
        let kind = kinds[i % kinds.len().max(1)];
        let tri = match kind {
            TriangleKind::Random => {
                let c = r.vec3();
                let s = 10f32.powf(r.range(-3.0, -0.3));
                [c, c + r.direction() * s, c + r.direction() * s]
            }
            TriangleKind::ZeroArea => {
                let c = r.vec3();
                let d = r.direction() * 0.1;
                if r.below(2) == 0 {
                    [c; 3]
                } else {
                    [c, c + d, c + d * 3.0]
                }
            }
            TriangleKind::AxisFlat => {
                let axis = r.below(3);
                let at = r.below(9) as f32 / 8.0;
                let mut pts = [r.vec3(), r.vec3(), r.vec3()];
                for p in &mut pts {
                    p[axis] = at;
                }
                pts
            }
            TriangleKind::Coincident => base,
            TriangleKind::Needle => {
                let c = r.vec3();
                let d = r.direction();
                [
                    c - d * 0.4,
                    c + d * 0.4,
                    c + d.any_orthonormal_vector() * 1e-6,
                ]
            }
            TriangleKind::Coplanar => {
                let mut p = || Vec3::new(r.f32(), r.f32(), plane_z);
                [p(), p(), p()]
            }
        };
        positions.extend(tri.iter().map(|&p| p * scale + offset));
    }
    let triangles = (0..n as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    Mesh::new(positions, triangles).expect("generated coordinates are finite")
}

/// `count` rays aimed at `mesh`: through vertices and edge midpoints (shared
/// edges), through random points of triangles, along axis-aligned planes
/// through vertex coordinates (split planes), and from inside its box.
pub fn rays_for(mesh: Mesh, count: usize) -> impl Strategy<Value = Vec<Ray>> {
    any::<u64>().prop_map(move |seed| aimed_rays(&mesh, count, seed))
}

/// The rays of [`rays_for`], deterministic in `seed`.
pub fn aimed_rays(mesh: &Mesh, count: usize, seed: u64) -> Vec<Ray> {
    let mut r = Rng::new(seed);
    let b = mesh.bounds();
    let diag = if b.is_empty() {
        1.0
    } else {
        b.extent().length().max(1e-30)
    };
    let center = if b.is_empty() { Vec3::ZERO } else { b.center() };
    (0..count)
        .map(|i| {
            let target = if mesh.is_empty() {
                center
            } else {
                let [a, bb, c] = mesh.triangle(r.below(mesh.len()));
                match i % 4 {
                    0 => [a, bb, c][r.below(3)],
                    1 => (a + bb) * 0.5,
                    _ => {
                        let (u, v) = (r.f32(), r.f32());
                        let (u, v) = if u + v > 1.0 {
                            (1.0 - u, 1.0 - v)
                        } else {
                            (u, v)
                        };
                        a + (bb - a) * u + (c - a) * v
                    }
                }
            };
            match i % 5 {
                // Along an axis-aligned plane through the target.
                0 => {
                    let axis = r.below(3);
                    let mut dir = r.direction();
                    dir[axis] = 0.0;
                    let dir = if dir == Vec3::ZERO { Vec3::X } else { dir };
                    Ray::new(target - dir * diag, dir)
                }
                // Axis-aligned, with -0.0 components.
                1 => {
                    let mut dir = Vec3::splat(-0.0);
                    dir[r.below(3)] = if r.below(2) == 0 { 1.0 } else { -1.0 };
                    Ray::new(target - dir * diag, dir)
                }
                // From inside the box.
                2 => {
                    let o = b.min + r.vec3() * b.extent().max(Vec3::ZERO);
                    let d = target - o;
                    Ray::new(o, if d == Vec3::ZERO { Vec3::Y } else { d })
                }
                _ => {
                    let o = center + r.direction() * diag * 1.5;
                    let d = target - o;
                    Ray::new(o, if d == Vec3::ZERO { Vec3::Z } else { d })
                }
            }
        })
        .collect()
}

/// Any valid `BuildConfig` for one to four threads.
pub fn build_config() -> impl Strategy<Value = BuildConfig> {
    (
        1usize..=4,
        2usize..=128,
        any::<bool>(),
        0usize..=64,
        1usize..=4,
        0.0f32..0.9,
        1usize..=4,
        1usize..=300,
        0usize..=6,
    )
        .prop_map(
            |(threads, bins, skipping, exact, leaf, bonus, k, cap, spawn)| {
                let mut c = BuildConfig::default()
                    .with_threads(threads)
                    .with_bins(bins)
                    .with_skipping(skipping);
                c.sweep_threshold = exact;
                c.max_leaf_prims = leaf;
                c.empty_bonus = bonus;
                c.cluster_factor = k;
                c.task_pool_capacity = cap;
                c.spawn_depth = spawn;
                c.serial_threshold = 0;
                c
            },
        )
}

/// The first ray on which `tree` and the brute-force loop disagree (closest
/// hit: same triangle and same `t` bits; any hit: same answer), or `None`.
pub fn first_mismatch(mesh: &Mesh, tree: &KdTree, rays: &[Ray]) -> Option<String> {
    let reference = BruteForce::new(mesh);
    rays.iter().find_map(|ray| {
        let want = reference.intersect(ray);
        let got = tree.intersect(ray);
        let same = match (want, got) {
            (None, None) => true,
            (Some(a), Some(b)) => a.prim == b.prim && a.t.to_bits() == b.t.to_bits(),
            _ => false,
        };
        let occluded = tree.occluded(ray);
        (!same || occluded != want.is_some())
            .then(|| format!("{ray:?}: brute force {want:?}, tree {got:?} (occluded {occluded})"))
    })
}

/// Panic unless `tree` validates against `mesh` and answers every ray as the
/// brute-force loop does.
pub fn assert_tree_matches_brute_force(mesh: &Mesh, tree: &KdTree, rays: &[Ray]) {
    if let Err(e) = tree.validate(mesh) {
        panic!("the tree is invalid: {e}");
    }
    if let Some(m) = first_mismatch(mesh, tree, rays) {
        panic!("the tree disagrees with brute force: {m}");
    }
}
