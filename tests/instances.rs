//! Crowds and two-level instancing over five frames each:
//! (a) the flattened crowd's tree equals brute force over the flattened mesh
//!     bit for bit;
//! (b) the two-level structure equals its own brute force (every instance,
//!     the same ray transform, every triangle) bit for bit;
//! (c) the two-level structure against brute force over the flattened mesh:
//!     the same triangle with `t` within relative 1e-5, except where float
//!     rounding of the transform decides (see `Comparison::add`), and those
//!     exceptions are rare.

mod common;

use std::ops::Add;

use common::*;
use glam::{Affine3A, Mat3A};
use kdray::build::{BuildConfig, Builder};
use kdray::generate::{self, Rng};
use kdray::kdtree::BruteForce;
use kdray::render::Camera;
use kdray::runtime::WorkerPool;
use kdray::scene::{crowd::Crowd, instance::Instances};
use kdray::{Aabb, Error, Hit, KdTree, Mesh, Ray, Vec3};

/// How closely the two-level structure's `t` must agree with the flattened
/// mesh's on the same triangle: the two hit points `o + t d` may lie this
/// fraction of the computation's scale apart across the triangle's plane
/// (see `t_rel`). They differ by the rounding of the transformed vertices,
/// of the transformed ray and of the two intersection tests, a few units in
/// the last place (`2^-24`) of the coordinates' and the distance's sizes
/// (measured: under 1e-6), far below 1e-5. Plain `|t1 - t2| / t` would not
/// do: a ray starting next to a surface has a tiny `t` but the same
/// absolute rounding, and a ray grazing a triangle turns a rounding across
/// its plane into a long way along the ray (both occur among the test
/// rays: relative `t` differences up to about 3e-4).
const T_REL: f32 = 1e-5;

/// A hit this close to an edge of its triangle (relative to the size of the
/// hit point's coordinates plus the distance the ray travelled) may land on
/// the neighbouring triangle, or miss a silhouette, once the vertices or the
/// ray are rounded differently: the two computations' rounding is a few
/// `2^-24` of those same sizes, this is about 80 of them.
const EDGE_REL: f32 = 1e-5;

/// The most exceptions allowed among ordinary rays: one in a thousand.
const MAX_EXCEPTIONS: f64 = 1e-3;

/// The two-level structure's reference with each object packed for the
/// fast exact loop ([`BruteForce`]), the same answers as
/// [`Instances::brute_force_intersect`] (checked below).
struct TwoLevelBruteForce(Vec<BruteForce>);

impl TwoLevelBruteForce {
    fn new(scene: &Instances) -> TwoLevelBruteForce {
        TwoLevelBruteForce(
            scene
                .objects()
                .iter()
                .map(|o| BruteForce::from_triangles(o.triangles().to_vec()))
                .collect(),
        )
    }

    fn intersect(&self, scene: &Instances, ray: &Ray) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for inst in scene.instances() {
            if let Some(h) = self.0[inst.object()].intersect(&inst.ray_to_object(ray)) {
                let h = Hit {
                    prim: inst.prim_base() + h.prim,
                    ..h
                };
                if best.is_none_or(|b| h.is_before(&b)) {
                    best = Some(h);
                }
            }
        }
        best
    }

    fn occluded(&self, scene: &Instances, ray: &Ray) -> bool {
        scene
            .instances()
            .iter()
            .any(|inst| self.0[inst.object()].occluded(&inst.ray_to_object(ray)))
    }
}

/// Rays at random points inside random triangles, from around the box.
fn rays_into_triangles(mesh: &Mesh, n: usize, seed: u64) -> Vec<Ray> {
    let mut r = Rng::new(seed);
    let b = mesh.bounds();
    (0..n)
        .map(|_| {
            let [a, bb, c] = mesh.triangle(r.below(mesh.len()));
            let (u, v) = (r.f32(), r.f32());
            let (u, v) = if u + v > 1.0 {
                (1.0 - u, 1.0 - v)
            } else {
                (u, v)
            };
            let target = a + (bb - a) * u + (c - a) * v;
            let origin = b.center() + r.direction() * b.extent().length() * r.range(0.6, 1.5);
            Ray::new(origin, target - origin)
        })
        .collect()
}

/// The ray sets of one frame: ordinary (random, into triangles, the
/// standard camera's) and hostile (through vertices and edges, along split
/// planes, axis-aligned with -0 components).
fn frame_rays(flat: &Mesh, n: usize, camera: u32, seed: u64) -> (Vec<Ray>, Vec<Ray>) {
    let b = flat.bounds();
    let mut ordinary = generate::rays_at(b, n, seed);
    ordinary.extend(rays_into_triangles(flat, n, seed + 1));
    ordinary.extend(Camera::standard_view(b, camera, camera).rays());
    (ordinary, kdray::testing::aimed_rays(flat, n / 2, seed + 2))
}

/// What one frame's comparison found.
#[derive(Clone, Copy, Debug, Default)]
struct Comparison {
    rays: usize,
    /// (a): flattened tree against flattened brute force.
    flat_mismatches: usize,
    /// (b): two-level against its brute force.
    two_level_mismatches: usize,
    /// (c): rays where both hit the same triangle, and the largest
    /// difference of their `t`: by `t_rel` and plain relative.
    same_triangle: usize,
    max_t_rel: f32,
    max_plain_t_rel: f32,
    /// Same triangle, `t` beyond `T_REL` (must be 0).
    t_disagreements: usize,
    /// Different answers explained by a near-tie or a hit near an edge.
    near_ties: usize,
    near_edges: usize,
    /// Different answers with neither excuse (must be 0).
    unexplained: usize,
    /// Shortened rays whose occlusion differs (must be 0).
    occlusion_mismatches: usize,
    first_failure: Option<(Ray, Option<Hit>, Option<Hit>)>,
}

impl Comparison {
    fn exceptions(&self) -> usize {
        self.near_ties + self.near_edges
    }

    fn failures(&self) -> usize {
        self.flat_mismatches
            + self.two_level_mismatches
            + self.t_disagreements
            + self.unexplained
            + self.occlusion_mismatches
    }

    fn fail(&mut self, ray: &Ray, want: Option<Hit>, got: Option<Hit>) {
        self.first_failure.get_or_insert((*ray, want, got));
    }
}

impl Add for Comparison {
    type Output = Comparison;
    fn add(self, o: Comparison) -> Comparison {
        Comparison {
            rays: self.rays + o.rays,
            flat_mismatches: self.flat_mismatches + o.flat_mismatches,
            two_level_mismatches: self.two_level_mismatches + o.two_level_mismatches,
            same_triangle: self.same_triangle + o.same_triangle,
            max_t_rel: self.max_t_rel.max(o.max_t_rel),
            max_plain_t_rel: self.max_plain_t_rel.max(o.max_plain_t_rel),
            t_disagreements: self.t_disagreements + o.t_disagreements,
            near_ties: self.near_ties + o.near_ties,
            near_edges: self.near_edges + o.near_edges,
            unexplained: self.unexplained + o.unexplained,
            occlusion_mismatches: self.occlusion_mismatches + o.occlusion_mismatches,
            first_failure: self.first_failure.or(o.first_failure),
        }
    }
}

/// How far apart hits `a` and `b` of `ray` lie across the plane of `a`'s
/// triangle `tri` (the distance between them along the ray, times the
/// cosine to the plane's normal), relative to the scale of the computation:
/// the largest coordinate of `a`'s point plus the distance the ray
/// travelled to it (the sizes that rounding is relative to). At most
/// `T_REL` counts as agreement.
fn t_rel(ray: &Ray, tri: [Vec3; 3], a: &Hit, b: &Hit) -> f32 {
    let [p0, p1, p2] = tri;
    let normal = (p1 - p0).cross(p2 - p0).normalize_or_zero();
    let scale = ray.at(a.t).abs().max_element() + a.t.abs() * ray.dir.length();
    (a.t - b.t).abs() * ray.dir.dot(normal).abs() / scale.max(f32::MIN_POSITIVE)
}

/// The plain relative difference of two distances (reported only).
fn plain_t_rel(a: f32, b: f32) -> f32 {
    (a - b).abs() / a.abs().max(b.abs()).max(f32::MIN_POSITIVE)
}

/// True when `ray` passes within `EDGE_REL` of an edge of triangle `tri`,
/// which it hits in `hit`: the distance between the ray's line and the edge
/// (closest points, the edge's clamped to the segment), relative to the hit
/// point's largest coordinate plus the distance travelled. The distance
/// between the lines, not the hit point's distance to the edge in the
/// triangle's plane: a ray grazing a silhouette passes close to an edge
/// while its hit point lies well inside the triangle.
fn near_edge(tri: [Vec3; 3], ray: &Ray, hit: &Hit) -> bool {
    let eps = EDGE_REL * (ray.at(hit.t).abs().max_element() + hit.t.abs() * ray.dir.length());
    let (o, d) = (ray.origin.as_dvec3(), ray.dir.as_dvec3());
    let [a, b, c] = tri.map(|p| p.as_dvec3());
    [(a, b), (b, c), (c, a)].iter().any(|&(p, q)| {
        let (e, w) = (q - p, o - p);
        let (dd, de, ee) = (d.dot(d), d.dot(e), e.dot(e));
        let denom = dd * ee - de * de;
        // The edge's point nearest the ray's line, then the line's nearest.
        let s = if ee == 0.0 || denom <= 1e-12 * dd * ee {
            0.0
        } else {
            ((dd * e.dot(w) - de * d.dot(w)) / denom).clamp(0.0, 1.0)
        };
        let x = p + e * s;
        let t = (x - o).dot(d) / dd;
        (o + d * t - x).length() <= f64::from(eps)
    })
}

struct Frame<'a> {
    flat: &'a Mesh,
    flat_tree: &'a KdTree,
    flat_bf: &'a BruteForce,
    scene: &'a Instances,
    oracle: &'a TwoLevelBruteForce,
}

impl Frame<'_> {
    /// Compare everything on one ray.
    fn check(&self, ray: &Ray, out: &mut Comparison) {
        out.rays += 1;
        // (a) The flattened tree, exactly.
        let flat = self.flat_bf.intersect(ray);
        let flat_tree = self.flat_tree.intersect(ray);
        if !same_hit(flat, flat_tree) || self.flat_tree.occluded(ray) != flat.is_some() {
            out.flat_mismatches += 1;
            out.fail(ray, flat, flat_tree);
        }
        // (b) The two-level structure, exactly (every field of the hit).
        let want = self.oracle.intersect(self.scene, ray);
        let got = self.scene.intersect(ray);
        if want != got || !same_hit(want, got) || self.scene.occluded(ray) != want.is_some() {
            out.two_level_mismatches += 1;
            out.fail(ray, want, got);
        }
        // (b) on shortened rays: ending halfway to the first hit (nothing
        // in between) and past it.
        if let Some(h) = want {
            for t_max in [0.5 * h.t, 1.5 * h.t] {
                let short = Ray { t_max, ..*ray };
                let occluded = self.scene.occluded(&short);
                if occluded != self.oracle.occluded(self.scene, &short) || occluded != (t_max > h.t)
                {
                    out.occlusion_mismatches += 1;
                    out.fail(&short, want, got);
                }
            }
        }
        // (c) Against the flattened mesh.
        self.compare_to_flat(ray, flat, got, out);
    }

    /// The two-level answer `got` against the flattened mesh's `flat`: the
    /// same triangle with `t` within `T_REL`; or, where they differ, a
    /// near-tie (both hit, at `t` within `T_REL` by `t_rel`: which is nearer is
    /// decided by rounding) or a hit near an edge (one of the two answers
    /// passes within `EDGE_REL` of an edge of its triangle: a shared edge or
    /// a silhouette, which rounding of the vertices and the ray moves).
    fn compare_to_flat(
        &self,
        ray: &Ray,
        flat: Option<Hit>,
        got: Option<Hit>,
        out: &mut Comparison,
    ) {
        match (flat, got) {
            (None, None) => {}
            (Some(f), Some(g)) if f.prim == g.prim => {
                out.same_triangle += 1;
                let rel = t_rel(ray, self.flat.triangle(f.prim as usize), &f, &g);
                out.max_t_rel = out.max_t_rel.max(rel);
                out.max_plain_t_rel = out.max_plain_t_rel.max(plain_t_rel(f.t, g.t));
                if rel > T_REL {
                    out.t_disagreements += 1;
                    out.fail(ray, flat, got);
                }
            }
            _ => {
                let edge = |h: Option<Hit>| {
                    h.is_some_and(|h| near_edge(self.flat.triangle(h.prim as usize), ray, &h))
                };
                if let (Some(f), Some(g)) = (flat, got) {
                    if t_rel(ray, self.flat.triangle(f.prim as usize), &f, &g) <= T_REL {
                        out.near_ties += 1;
                        return;
                    }
                }
                if edge(flat) || edge(got) {
                    out.near_edges += 1;
                } else {
                    out.unexplained += 1;
                    out.fail(ray, flat, got);
                }
            }
        }
    }

    fn check_all(&self, pool: &WorkerPool, rays: &[Ray]) -> Comparison {
        pool.map_reduce(
            rays.len(),
            |_, range| {
                let mut c = Comparison::default();
                for ray in &rays[range] {
                    self.check(ray, &mut c);
                }
                c
            },
            Comparison::add,
        )
    }
}

/// Run the crowd for five frames through both structures and compare.
/// `rays` ordinary rays of each kind per frame and a `camera`-square view;
/// at most `max_exceptions` of the ordinary rays may be exceptions to (c).
fn run_crowd(what: &str, crowd: &Crowd, rays: usize, camera: u32, max_exceptions: f64) {
    let pool = WorkerPool::new(0).unwrap();
    let flat_builder = Builder::new(BuildConfig::default().with_threads(2));
    let top_builder = Builder::new(BuildConfig::default().with_threads(1));
    let mut scene = Instances::from_crowd(crowd, 0.0, top_builder).unwrap();
    let oracle = TwoLevelBruteForce::new(&scene);
    let (mut flat, mut flat_tree) = (Mesh::default(), KdTree::empty());
    let mut transforms = Vec::new();
    let (mut ordinary_total, mut hostile_total) = (Comparison::default(), Comparison::default());
    for frame in 0..5 {
        let time = 0.25 * frame as f32;
        crowd.transforms_at(time, &mut transforms).unwrap();
        scene.update(&transforms).unwrap();
        scene
            .validate()
            .unwrap_or_else(|e| panic!("{what} frame {frame}: {e}"));
        crowd.flatten_at(time, &mut flat).unwrap();
        flat_builder.rebuild(&flat, &mut flat_tree).unwrap();
        flat_tree
            .validate(&flat)
            .unwrap_or_else(|e| panic!("{what} frame {frame}: {e}"));
        // The two-level structure's triangles are the flattened mesh's, and
        // each lies in its instance's box.
        assert_eq!(scene.prim_count(), flat.len());
        for prim in 0..flat.len() {
            let tri = scene.triangle(prim as u32);
            assert_eq!(tri, flat.triangle(prim), "{what}: triangle {prim}");
            let b = scene.world_boxes()[scene.locate(prim as u32).0];
            assert!(
                tri.iter().all(|&p| b.contains(p)),
                "{what}: triangle {prim} outside {b:?}"
            );
        }
        let flat_bf = BruteForce::new(&flat);
        let f = Frame {
            flat: &flat,
            flat_tree: &flat_tree,
            flat_bf: &flat_bf,
            scene: &scene,
            oracle: &oracle,
        };
        let (ordinary, hostile) = frame_rays(&flat, rays, camera, 100 + frame);
        let (o, h) = (f.check_all(&pool, &ordinary), f.check_all(&pool, &hostile));
        for (kind, c) in [("ordinary", &o), ("hostile", &h)] {
            assert_eq!(c.failures(), 0, "{what} frame {frame}, {kind} rays: {c:?}");
        }
        ordinary_total = ordinary_total + o;
        hostile_total = hostile_total + h;
    }
    for (kind, c) in [("ordinary", &ordinary_total), ("hostile", &hostile_total)] {
        eprintln!(
            "{what}, {kind} rays: {} rays, {} same triangle (t difference at most {:.1e} by t_rel, {:.1e} plain relative), exceptions {} near-ties + {} near edges",
            c.rays, c.same_triangle, c.max_t_rel, c.max_plain_t_rel, c.near_ties, c.near_edges
        );
    }
    let fraction = ordinary_total.exceptions() as f64 / ordinary_total.rays as f64;
    assert!(
        fraction < max_exceptions,
        "{what}: {} of {} ordinary rays are exceptions",
        ordinary_total.exceptions(),
        ordinary_total.rays
    );
}

#[test]
fn icosphere_crowd_matches_brute_force_in_both_structures() {
    let crowd = Crowd::new(generate::icosphere(2), 30, 15.0, 1).unwrap();
    run_crowd("30 icospheres", &crowd, 1500, 40, MAX_EXCEPTIONS);
}

#[test]
fn cube_crowd_matches_brute_force_in_both_structures() {
    let crowd = Crowd::new(generate::cube(), 30, 8.0, 2).unwrap();
    run_crowd("30 cubes", &crowd, 1500, 40, MAX_EXCEPTIONS);
}

/// Cells narrower than a cube: copies overlap and their bottoms lie in one
/// plane, so many rays meet two faces at the same `t` and rounding picks
/// one: (a) and (b) stay exact, (c) has many near-ties (all explained).
#[test]
fn overlapping_cube_crowd_matches_brute_force_in_both_structures() {
    let crowd = Crowd::new(generate::cube(), 30, 2.0, 3)
        .unwrap()
        .with_bob(0.0)
        .unwrap();
    run_crowd("30 overlapping cubes", &crowd, 1500, 40, 0.5);
}

#[test]
fn bunny_crowd_matches_brute_force_in_both_structures() {
    let bunny = load_shared("stanford-bunny.obj");
    let size = bunny.bounds().extent().max_element();
    let crowd = Crowd::new(bunny, 6, 2.0 * size, 4).unwrap();
    run_crowd(
        "6 bunnies",
        &crowd,
        campaign(150, 300),
        campaign(16, 24),
        MAX_EXCEPTIONS,
    );
}

/// A crowd of `count` copies of `model` (seed 5), its two-level structure
/// at `time` (top-level tree on one worker) and that structure's reference.
fn crowd_scene(
    model: Mesh,
    count: usize,
    radius: f32,
    time: f32,
) -> (Crowd, Instances, TwoLevelBruteForce) {
    let crowd = Crowd::new(model, count, radius, 5).unwrap();
    let builder = Builder::new(BuildConfig::default().with_threads(1));
    let scene = Instances::from_crowd(&crowd, time, builder).unwrap();
    let oracle = TwoLevelBruteForce::new(&scene);
    (crowd, scene, oracle)
}

#[test]
fn packed_reference_equals_the_library_brute_force() {
    let (crowd, scene, oracle) = crowd_scene(generate::icosphere(1), 12, 6.0, 0.7);
    let mut flat = Mesh::default();
    crowd.flatten_at(0.7, &mut flat).unwrap();
    let (ordinary, hostile) = frame_rays(&flat, 400, 16, 9);
    for ray in ordinary.iter().chain(&hostile) {
        assert_eq!(
            oracle.intersect(&scene, ray),
            scene.brute_force_intersect(ray)
        );
    }
}

/// Rays from far away: the box margin's reach (see `PAD_REACH`) keeps the
/// two-level structure exact from up to 50 scene extents, grazing
/// silhouettes included.
#[test]
fn far_and_grazing_rays_stay_exact() {
    let (_, scene, oracle) = crowd_scene(generate::icosphere(3), 16, 10.0, 1.3);
    let extent = scene.bounds().extent().max_element();
    let mut r = Rng::new(7);
    let mut hits = 0;
    for k in 0..4000 {
        let prim = r.below(scene.prim_count()) as u32;
        let [a, b, c] = scene.triangle(prim);
        // A point on an edge (a silhouette for some direction) or inside.
        let s = r.f32();
        let target = if k % 2 == 0 {
            a + (b - a) * s
        } else {
            (a + b + c) / 3.0
        };
        let origin = target + r.direction() * extent * r.range(1.0, 50.0);
        let ray = Ray::new(origin, target - origin);
        let want = oracle.intersect(&scene, &ray);
        assert_eq!(scene.intersect(&ray), want, "{ray:?}");
        assert_eq!(scene.occluded(&ray), want.is_some(), "{ray:?}");
        hits += usize::from(want.is_some());
    }
    assert!(hits > 3000, "{hits} of 4000 rays hit");
}

/// Rays that pass a hair outside or inside a copy's world box on its `x` or
/// `z` side, parallel to that side, where the turned cube's extreme edge
/// touches it, from one to 50 scene extents away: the ray transform's
/// rounding moves the ray by about a hair (2.5e-7 of the distance) in
/// object space, so it may graze the cube there though the world ray
/// misses the exact box. Without the margin the top-level tree skips those
/// instances and misses hits its brute force finds (checked when written:
/// with no margin at all it fails at ray 92; with only `PAD_MAGNITUDE`, at
/// ray 16,285, from 46 extents away).
#[test]
fn rays_skimming_box_sides_stay_exact() {
    let (_, scene, oracle) = crowd_scene(generate::cube(), 25, 10.0, 0.9);
    let extent = scene.bounds().extent().max_element();
    let object = scene.objects()[0].bounds();
    let mut r = Rng::new(8);
    let mut hits = 0;
    for k in 0..20_000 {
        let target = r.below(25);
        let inst = &scene.instances()[target];
        // The copy's box without the margin: its cube's corners moved.
        let corners: Vec<Vec3> = (0..8)
            .map(|c| {
                let pick = |bit, axis: usize| {
                    if c & bit == 0 {
                        object.min[axis]
                    } else {
                        object.max[axis]
                    }
                };
                inst.to_world()
                    .transform_point3(Vec3::new(pick(1, 0), pick(2, 1), pick(4, 2)))
            })
            .collect();
        let b = Aabb::from_points(&corners);
        // Along z past the max-x (or min-x) side, or along x past a z side.
        let (side, along) = if k % 2 == 0 { (0, 2) } else { (2, 0) };
        // From one to 50 scene extents away, the hair growing with it.
        let away = extent * if k % 8 < 4 { 1.0 } else { r.range(1.0, 50.0) };
        let mut origin = b.center();
        let hair = 2.5e-7 * away * r.range(-1.0, 1.0);
        origin[side] = if k % 4 < 2 { b.max[side] } else { b.min[side] } + hair;
        origin.y = r.range(b.min.y, b.max.y);
        origin[along] = b.min[along] - away;
        let mut dir = Vec3::ZERO;
        dir[along] = 1.0;
        let ray = Ray::new(origin, dir);
        let want = oracle.intersect(&scene, &ray);
        assert_eq!(scene.intersect(&ray), want, "ray {k}: {ray:?}");
        assert_eq!(scene.occluded(&ray), want.is_some(), "ray {k}: {ray:?}");
        hits += usize::from(want.is_some_and(|h| scene.locate(h.prim).0 == target));
    }
    // About a third graze their copy (6,220 when written); the others pass
    // its edge.
    assert!(hits > 4000, "{hits} of 20,000 rays hit their copy");
}

#[test]
fn crowd_keeps_its_counts_is_rigid_and_moves() {
    let model = generate::icosphere(2);
    let crowd = Crowd::new(model.clone(), 30, 15.0, 8).unwrap();
    let mut flat = Mesh::default();
    let (mut prev, mut now) = (Vec::new(), Vec::new());
    crowd.transforms_at(0.0, &mut prev).unwrap();
    for frame in 1..6 {
        let time = 0.25 * frame as f32;
        crowd.flatten_at(time, &mut flat).unwrap();
        assert_eq!(flat.len(), 30 * model.len());
        assert_eq!(flat.positions().len(), 30 * model.positions().len());
        crowd.transforms_at(time, &mut now).unwrap();
        for (i, (a, b)) in prev.iter().zip(&now).enumerate() {
            // Rigid: the linear part is a rotation.
            let l: Mat3A = b.matrix3;
            let err = (l.transpose() * l - Mat3A::IDENTITY).to_cols_array();
            assert!(err.iter().all(|e| e.abs() < 1e-6), "copy {i}: {l:?}");
            assert!((l.determinant() - 1.0).abs() < 1e-6);
            // It moved since the last frame.
            let moved = (b.translation - a.translation).length();
            assert!(moved > 1e-3, "copy {i} moved {moved} in frame {frame}");
        }
        std::mem::swap(&mut prev, &mut now);
    }
}

#[test]
fn bad_frames_are_errors() {
    let crowd = Crowd::new(generate::cube(), 4, 4.0, 0).unwrap();
    let builder = Builder::new(BuildConfig::default().with_threads(1));
    let mut scene = Instances::from_crowd(&crowd, 0.0, builder).unwrap();
    let three = [Affine3A::IDENTITY; 3];
    assert!(matches!(scene.update(&three), Err(Error::Geometry(_))));
    let mut t = vec![Affine3A::IDENTITY; 4];
    t[2] = Affine3A::from_scale(Vec3::ZERO);
    let e = scene.update(&t).unwrap_err();
    assert!(e.to_string().contains("instance 2"), "{e}");
    assert!(matches!(
        Instances::from_crowd(&crowd, f32::NAN, Builder::new(BuildConfig::default())),
        Err(Error::Config { field: "time", .. })
    ));
    // The structure still answers for its last good frame.
    scene.validate().unwrap();
    let ray = Ray::new(Vec3::new(0.0, 10.0, 0.0), -Vec3::Y);
    assert_eq!(scene.intersect(&ray), scene.brute_force_intersect(&ray));
    let _: Aabb = scene.bounds();
}
