//! The `bvh` 0.13 adapter: its triangle shape, the two triangle tests, the
//! scoped-thread build executor, and the nearest-first closest hit.

use kdray::{Mesh, Ray, Vec3};

use crate::accel::{Accel, Library, PrimHit};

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
pub(crate) struct BvhLib<const CRATE_TEST: bool>;

/// A built `bvh` tree and the shapes it indexes.
pub(crate) struct BvhScene<const CRATE_TEST: bool> {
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
