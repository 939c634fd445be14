//! Watertight ray-triangle intersection (Woop, Benthin, Wald: "Watertight
//! Ray/Triangle Intersection", JCGT 2013), with exact decisions.
//!
//! The ray is sheared so that it runs along +z through the origin; the
//! triangle's 2D edge functions are then evaluated with the same arithmetic
//! for both triangles sharing an edge, so a ray through a shared edge or
//! vertex of a closed mesh hits at least one of them.
//!
//! # Exact decisions, accurate distances
//!
//! Call the vertices after the shear, as computed in `f32` (`ax`, `ay`,
//! `az = sz * a[kz]`, ...), the *sheared triangle*. Each coordinate is a
//! function of one mesh vertex and the ray alone, so triangles that share a
//! vertex share its sheared coordinates. The test answers for the sheared
//! triangle, exactly where it decides and accurately where it measures:
//!
//! - **Hit or miss.** The ray (the z axis) meets the sheared triangle iff
//!   the exact edge functions `E = cx * by - cy * bx` (and the other two) do
//!   not have opposite signs. The `f32` value `e = fl(fl(p) - fl(q))` of
//!   `p - q` has the sign of `E` whenever `|e| > 2^-22 |fl(p)|` and
//!   `|e| > 2^-120` (see `Edges::certain`); when any of the three is not
//!   certain this way, all three are recomputed in `f64`, where the products
//!   of two `f32` are exact and the difference is rounded once, so its sign
//!   is exact. Either way the sign used is the exact sign of `E`, so the
//!   decision is exact; and since the triangle on the other side of an edge
//!   computes the same edge function negated, a ray through a shared edge
//!   or vertex hits one of them (both when an edge function is zero).
//! - **Distance.** When the signs agree, `t = (E_u az + E_v bz + E_w cz) /
//!   (E_u + E_v + E_w)` is a convex combination of the depths: the hit point
//!   `(0, 0, t)` lies in the sheared triangle. The `f32` evaluation's error
//!   in the edge functions moves `t` by at most `dz * sum |e_i - E_i| / |det|`
//!   (`dz` the spread of the depths; from `t(e) - t(E) = sum (e_i - E_i)
//!   (z_i - t(E)) / sum e_i`). That is small unless `det` is small against
//!   the products it cancels: a ray (nearly) in the triangle's plane, whose
//!   `f32` distance is noise over noise and may put the hit anywhere on the
//!   line, far from the triangle (a kd-tree then finds it only where the ray
//!   happens to pass the triangle's cells, brute force always). Such hits
//!   (`Edges::is_conditioned`) are measured in `f64` as well, where `t`
//!   is the depth of a point of the sheared triangle to about `2^-50` of the
//!   depths. The rest keep the `f32` value (the same bits as without this
//!   check), whose edge functions move it by at most `3e-6 dz`: below
//!   traversal's widening of plane crossings, `1e-5` of the ray's extent in
//!   the scene box, unless the triangle's depths spread over more than
//!   three times that extent.
//!
//! So a reported hit is a point of the sheared triangle, which lies within
//! a rounding of the vertices (relative to their distance from the ray's
//! origin) of the mesh's triangle: inside the cells that hold the triangle,
//! up to traversal's widening, which is what makes a kd-tree and a loop over
//! all triangles give the same answer.

use std::sync::atomic::{AtomicU64, Ordering};

use glam::Vec3;

use super::Ray;

/// The per-ray part of the watertight test, computed once per ray.
#[derive(Clone, Copy, Debug)]
pub struct RayShear {
    pub(crate) origin: Vec3,
    pub(crate) kx: usize,
    pub(crate) ky: usize,
    pub(crate) kz: usize,
    pub(crate) sx: f32,
    pub(crate) sy: f32,
    pub(crate) sz: f32,
}

/// A hit of one triangle: the ray parameter and barycentrics of the second
/// and third vertex.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TriangleHit {
    /// Ray parameter.
    pub t: f32,
    /// Weight of the second vertex.
    pub u: f32,
    /// Weight of the third vertex.
    pub v: f32,
}

impl RayShear {
    /// Precompute the shear of a ray. The ray must be traceable
    /// (`Ray::is_traceable`); other rays should not be intersected at all.
    /// Every query passes the ray's canonical form ([`Ray::canonical`]),
    /// whose shear ratios are zero or at least `2^-61` and whose `sz` is in
    /// `(1/2, 1]`, so they never underflow; its `t` is in that ray's units.
    #[inline]
    pub fn new(ray: &Ray) -> RayShear {
        let d = ray.dir;
        let a = d.abs();
        // The dimension where the direction is largest becomes z.
        let kz = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut kx = (kz + 1) % 3;
        let mut ky = (kx + 1) % 3;
        let d = d.to_array();
        // Keep the winding: swap x and y when z points backwards.
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        RayShear {
            origin: ray.origin,
            kx,
            ky,
            kz,
            sx: d[kx] / d[kz],
            sy: d[ky] / d[kz],
            sz: 1.0 / d[kz],
        }
    }

    /// A vertex relative to the ray's origin, in the shear's axis order
    /// (`kx`, `ky`, `kz`).
    #[inline(always)]
    pub(crate) fn relative(&self, p: Vec3) -> [f32; 3] {
        let r = p - self.origin;
        // `& 3` is a no-op (the axes are below 3) that drops the bounds
        // check (see `axes4`).
        let r = super::axes4(r);
        [r[self.kx & 3], r[self.ky & 3], r[self.kz & 3]]
    }
}

/// Intersect a sheared ray with the triangle `(p0, p1, p2)`; a hit counts
/// when `t_min < t < t_max`. Both faces are hit; degenerate (zero-area)
/// triangles and rays in the triangle's plane never hit. The decision is
/// exact for the sheared triangle and a hit's point lies in it (see the
/// module docs).
#[inline(always)]
pub fn intersect_triangle(
    ray: &RayShear,
    p0: Vec3,
    p1: Vec3,
    p2: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<TriangleHit> {
    let abc = [ray.relative(p0), ray.relative(p1), ray.relative(p2)];
    let e = Edges::new(ray.sx, ray.sy, &abc);
    if !e.certain() {
        return intersect_exact(ray.sx, ray.sy, ray.sz, &abc, t_min, t_max);
    }
    if e.opposite_signs() {
        return None;
    }
    let (hit, det) = e.hit(ray.sz, &abc);
    if !e.is_conditioned(det, hit.t) {
        return intersect_exact(ray.sx, ray.sy, ray.sz, &abc, t_min, t_max);
    }
    (hit.t > t_min && hit.t < t_max).then_some(hit)
}

/// [`intersect_triangle`] without branches, for loops over many rays or
/// triangles that the compiler vectorises: `abc` are the vertices relative
/// to the ray's origin in the shear's axis order. `hit` is an `f32` hit in
/// `(t_min, t_max)` with `t`, `u`, `v` as `intersect_triangle` gives them;
/// `exact` asks for [`intersect_triangle`] itself, which then decides in
/// `f64` (and `hit` is false).
#[inline(always)]
pub(crate) fn intersect_lane(
    sx: f32,
    sy: f32,
    sz: f32,
    abc: &[[f32; 3]; 3],
    t_min: f32,
    t_max: f32,
) -> LaneHit {
    lane_edges(sx, sy, abc).finish(sz, abc, t_min, t_max)
}

/// The first half of [`intersect_lane`]: the edge functions, so that a
/// loop over lanes can see whether any lane may hit before it measures
/// distances (a division) for all of them.
#[inline(always)]
pub(crate) fn lane_edges(sx: f32, sy: f32, abc: &[[f32; 3]; 3]) -> LaneEdges {
    LaneEdges(Edges::new(sx, sy, abc))
}

/// The edge functions of a lane (see [`lane_edges`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneEdges(Edges);

impl LaneEdges {
    /// Edge functions of no triangle: a lane that can hit nothing.
    pub(crate) const NONE: LaneEdges = LaneEdges(Edges {
        u: 1.0,
        v: 1.0,
        w: -1.0,
        big: 0.0,
    });

    /// False when the lane certainly misses: its edge functions are
    /// certain and of opposite signs, so [`LaneEdges::finish`] finds
    /// neither a hit nor a lane to decide in `f64`.
    #[inline(always)]
    pub(crate) fn may_hit(&self) -> bool {
        !self.0.certain() | !self.0.opposite_signs()
    }

    /// The second half of [`intersect_lane`], from the same vertices.
    #[inline(always)]
    pub(crate) fn finish(&self, sz: f32, abc: &[[f32; 3]; 3], t_min: f32, t_max: f32) -> LaneHit {
        let e = self.0;
        let (h, det) = e.hit(sz, abc);
        // Bitwise `&` and `|` of the conditions, not `&&` and `||`: no branch.
        let (certain, inside) = (e.certain(), !e.opposite_signs());
        let conditioned = e.is_conditioned(det, h.t);
        LaneHit {
            t: h.t,
            u: h.u,
            v: h.v,
            hit: certain & inside & conditioned & (h.t > t_min) & (h.t < t_max),
            exact: !certain | (inside & !conditioned),
        }
    }
}

/// The answer of [`intersect_lane`].
#[derive(Clone, Copy, Debug)]
pub(crate) struct LaneHit {
    pub t: f32,
    pub u: f32,
    pub v: f32,
    pub hit: bool,
    pub exact: bool,
}

/// `2^22`: an `f32` edge function this many times smaller than its first
/// product may have the wrong sign (`Edges::certain`).
const CERTAIN_RATIO: f32 = 4_194_304.0;

/// `2^-120`: below this an edge function's products may have lost bits to
/// underflow (`Edges::certain`).
const CERTAIN_MIN: f32 = f32::from_bits(7 << 23);

/// `2^-3`: a hit whose determinant is smaller than this times the largest
/// product has its distance measured in `f64` (`Edges::is_conditioned`).
const CONDITIONED_RATIO: f32 = 0.125;

/// The 2D edge functions of the sheared triangle in `f32`.
#[derive(Clone, Copy, Debug)]
struct Edges {
    u: f32,
    v: f32,
    w: f32,
    /// The largest of the first products (`cx * by`, `ax * cy`, `bx * ay`)
    /// in size: what the edge functions cancel.
    big: f32,
}

impl Edges {
    /// Shear the vertices (relative to the origin, in the shear's axis
    /// order) and evaluate the edge functions.
    #[inline(always)]
    fn new(sx: f32, sy: f32, [a, b, c]: &[[f32; 3]; 3]) -> Edges {
        let ax = a[0] - sx * a[2];
        let ay = a[1] - sy * a[2];
        let bx = b[0] - sx * b[2];
        let by = b[1] - sy * b[2];
        let cx = c[0] - sx * c[2];
        let cy = c[1] - sy * c[2];
        let (pu, pv, pw) = (cx * by, ax * cy, bx * ay);
        Edges {
            u: pu - cy * bx,
            v: pv - ay * cx,
            w: pw - by * ax,
            big: max(max(pu.abs(), pv.abs()), pw.abs()),
        }
    }

    /// True when every edge function has the sign of its exact value.
    ///
    /// For one of them, `e = fl(p - q)` with `p = fl(x1 y1)`, `q = fl(x2 y2)`
    /// and `E = x1 y1 - x2 y2`, unit roundoff `u = 2^-24`: each product is
    /// off by at most `u |p|` (or `u |q|`) plus `2^-150` below the normal
    /// range, and the subtraction by `u |p - q|`, so with `|q| <= |p| + |p -
    /// q|` and `|p - q| <= |e| / (1 - u)`,
    /// `|e - E| <= 2u |p| + 2u |e| / (1 - u) + 2^-149`.
    /// If `|e| > 2^-22 |p|` and `|e| > 2^-120` that is below
    /// `|e| (1/2 + 2^-22 + 2^-29) < |e|`, so `E` has the sign of `e` (and is
    /// not zero). Checked here for the smallest `|e|` against the largest
    /// `|p|`, which implies it for each edge.
    #[inline(always)]
    fn certain(&self) -> bool {
        let smallest = min(min(self.u.abs(), self.v.abs()), self.w.abs());
        (smallest * CERTAIN_RATIO > self.big) & (smallest > CERTAIN_MIN)
    }

    /// True when the edge functions, known to be certain and so not zero,
    /// do not all have one sign (their sign bits differ).
    #[inline(always)]
    fn opposite_signs(&self) -> bool {
        let u = self.u.to_bits();
        ((u ^ self.v.to_bits()) | (u ^ self.w.to_bits())) >> 31 != 0
    }

    /// The hit's distance and barycentrics in `f32`, and the determinant.
    #[inline(always)]
    fn hit(&self, sz: f32, [a, b, c]: &[[f32; 3]; 3]) -> (TriangleHit, f32) {
        let (u, v, w) = (self.u, self.v, self.w);
        let det = u + v + w;
        // Scaled hit distance.
        let t_scaled = u * (sz * a[2]) + v * (sz * b[2]) + w * (sz * c[2]);
        let rcp = 1.0 / det;
        let hit = TriangleHit {
            t: t_scaled * rcp,
            u: v * rcp,
            v: w * rcp,
        };
        (hit, det)
    }

    /// True when the `f32` distance of a hit (certain edge functions of one
    /// sign) is accurate: `|det| >= 2^-3` of the largest product, and `det`
    /// and `t` finite.
    ///
    /// From the bound in [`Edges::certain`], the three edge functions are
    /// off by at most `6u big + 2.0001u |det| + 3 * 2^-149` together, so
    /// with `|det| >= big / 8` they move `t` by at most `50u dz < 3e-6 dz`
    /// (module docs): below half of traversal's `1e-5`. `2^-3` is the
    /// largest power of two for which that holds.
    #[inline(always)]
    fn is_conditioned(&self, det: f32, t: f32) -> bool {
        let det = det.abs();
        (det >= self.big * CONDITIONED_RATIO) & (det < f32::INFINITY) & (t.abs() < f32::INFINITY)
    }
}

/// `a.min(b)` as a select, which vectorises to one instruction; `NaN`s
/// make [`Edges::certain`] or [`Edges::is_conditioned`] fail either way.
#[inline(always)]
fn min(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// `a.max(b)` as a select; see [`min`].
#[inline(always)]
fn max(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// The test of the sheared triangle in `f64`: exact signs (products of two
/// `f32` are exact in `f64`, and the difference is rounded once) and the
/// distance to about `2^-50` of the depths (see the module docs).
/// Triangle tests decided in `f64` so far (see [`exact_redos`]).
static EXACT_REDOS: AtomicU64 = AtomicU64::new(0);

/// How many triangle tests, over every thread since the program started,
/// the `f32` test could not decide and redid in `f64` (edge functions too
/// close to zero for their sign to be certain, or a hit too ill-conditioned
/// for its `f32` distance): the price of exact answers, counted where it is
/// paid (a relaxed increment on a path that runs about once in ten
/// thousand tests on the shared meshes). Differences of two readings count
/// the redos between them.
pub fn exact_redos() -> u64 {
    EXACT_REDOS.load(Ordering::Relaxed)
}

#[cold]
#[inline(never)]
fn intersect_exact(
    sx: f32,
    sy: f32,
    sz: f32,
    [a, b, c]: &[[f32; 3]; 3],
    t_min: f32,
    t_max: f32,
) -> Option<TriangleHit> {
    EXACT_REDOS.fetch_add(1, Ordering::Relaxed);
    // The sheared vertices, rounded in f32 exactly as `Edges::new` does.
    let wide = |p: &[f32; 3]| {
        (
            f64::from(p[0] - sx * p[2]),
            f64::from(p[1] - sy * p[2]),
            f64::from(sz * p[2]),
        )
    };
    let ((ax, ay, az), (bx, by, bz), (cx, cy, cz)) = (wide(a), wide(b), wide(c));
    let u = cx * by - cy * bx;
    let v = ax * cy - ay * cx;
    let w = bx * ay - by * ax;
    // Outside when the signs differ (a NaN from an infinite coordinate makes
    // the determinant NaN below).
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 || det.is_nan() {
        return None;
    }
    let t = ((u * az + v * bz + w * cz) / det) as f32;
    if !(t > t_min && t < t_max) {
        return None;
    }
    Some(TriangleHit {
        t,
        u: (v / det) as f32,
        v: (w / det) as f32,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hit(o: Vec3, d: Vec3, tri: [Vec3; 3]) -> Option<TriangleHit> {
        let r = Ray::new(o, d);
        intersect_triangle(
            &RayShear::new(&r),
            tri[0],
            tri[1],
            tri[2],
            0.0,
            f32::INFINITY,
        )
    }

    const TRI: [Vec3; 3] = [
        Vec3::new(0.0, 0.0, 0.0),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(0.0, 1.0, 0.0),
    ];

    #[test]
    fn hits_front_and_back_with_barycentrics() {
        let h = hit(Vec3::new(0.25, 0.5, 1.0), Vec3::NEG_Z, TRI).unwrap();
        assert_eq!(h.t, 1.0);
        assert!((h.u - 0.25).abs() < 1e-6 && (h.v - 0.5).abs() < 1e-6);
        let h = hit(Vec3::new(0.25, 0.5, -2.0), Vec3::Z * 2.0, TRI).unwrap();
        assert_eq!(h.t, 1.0);
    }

    #[test]
    fn a_ray_through_an_edge_is_decided_in_f64_and_counted() {
        // On the edge y = 0 one edge function is exactly zero: no sign in
        // `f32` is certain, so the test redoes it in `f64` (and hits, as
        // the edge belongs to both triangles sharing it).
        let before = exact_redos();
        assert!(hit(Vec3::new(0.5, 0.0, 1.0), Vec3::NEG_Z, TRI).is_some());
        // Other tests may count theirs meanwhile; this one counted at least
        // its own.
        assert!(exact_redos() > before);
    }

    #[test]
    fn misses_outside_behind_and_degenerate() {
        assert!(hit(Vec3::new(0.8, 0.8, 1.0), Vec3::NEG_Z, TRI).is_none());
        assert!(hit(Vec3::new(0.2, 0.2, 1.0), Vec3::Z, TRI).is_none());
        let flat = [Vec3::ZERO, Vec3::X, Vec3::X * 2.0];
        assert!(hit(Vec3::new(0.5, 0.0, 1.0), Vec3::NEG_Z, flat).is_none());
        // In the triangle's plane: no hit.
        assert!(hit(Vec3::new(-1.0, 0.2, 0.0), Vec3::X, TRI).is_none());
    }

    #[test]
    // The fuzzer's coordinates, denormals included, exactly as it found them.
    #[allow(clippy::excessive_precision)]
    fn edge_functions_below_f32_range_keep_their_sign() {
        // The ray passes 6e-45 beside the vertex (6e-45, 0, 0): the f64 edge
        // functions are about -4e-59 and 1.5e-84, both zero as f32 (found by
        // the `build_tree` fuzz target).
        let tri = [
            Vec3::new(3.852331e-34, 2.8038525e-39, 2.755065e-40),
            Vec3::new(1.1529215e18, 0.0, 7.105427e-15),
            Vec3::new(f32::from_bits(4), 0.0, 0.0),
        ];
        assert!(hit(Vec3::new(0.0, -1.1529215e18, 0.0), Vec3::Y, tri).is_none());
    }

    /// True when `p` lies in the box of `tri`, grown by `1e-5` of the
    /// coordinates' size.
    fn near_box(p: Vec3, tri: [Vec3; 3]) -> bool {
        let (lo, hi) = (
            tri[0].min(tri[1]).min(tri[2]),
            tri[0].max(tri[1]).max(tri[2]),
        );
        let margin = 1e-5 * (lo.abs().max(hi.abs()).max_element() + p.abs().max_element());
        (lo - p).max_element() <= margin && (p - hi).max_element() <= margin
    }

    #[test]
    fn every_hit_lies_on_its_triangle_for_rays_in_its_plane() {
        // Rays from points of each triangle's plane towards others, their
        // directions nudged by a few ulps: (nearly) coplanar, where an f32
        // distance is noise over noise (found by the `build_tree` fuzz
        // target; its case is in tests/stress.rs).
        let mut rng = crate::generate::Rng::new(11);
        let mut hits = 0;
        for _ in 0..1000 {
            let tri = [rng.vec3() * 8.0, rng.vec3() * 8.0, rng.vec3() * 8.0];
            let (e1, e2) = (tri[1] - tri[0], tri[2] - tri[0]);
            let in_plane = |s: f32, t: f32| tri[0] + e1 * s + e2 * t;
            for _ in 0..40 {
                let o = in_plane(rng.range(-2.0, 3.0), rng.range(-2.0, 3.0));
                let target = in_plane(rng.range(-1.0, 2.0), rng.range(-1.0, 2.0));
                // By 0 to 2^12 ulps: from exactly coplanar (as far as f32
                // goes) to clearly off the plane but still grazing.
                let ulps: i32 = [0, 1, 2, 1 << 4, 1 << 8, 1 << 12][rng.below(6)];
                let mut nudge = |x: f32| {
                    let step = ulps * (rng.below(3) as i32 - 1);
                    f32::from_bits((x.to_bits() as i32).wrapping_add(step) as u32)
                };
                let d = target - o;
                let d = Vec3::new(nudge(d.x), nudge(d.y), nudge(d.z));
                let shear = RayShear::new(&Ray::new(o, d));
                let [a, b, c] = tri;
                let lane = [a, b, c].map(|p| shear.relative(p));
                if let Some(h) = intersect_triangle(&shear, a, b, c, f32::MIN, f32::MAX) {
                    hits += 1;
                    let p = o + d * h.t;
                    assert!(near_box(p, tri), "{o} + t {d}: t = {} at {p}, {tri:?}", h.t);
                }
                // The lane form agrees where it decides itself.
                let l = intersect_lane(shear.sx, shear.sy, shear.sz, &lane, f32::MIN, f32::MAX);
                // A lane the edge functions rule out has nothing to finish.
                if !lane_edges(shear.sx, shear.sy, &lane).may_hit() {
                    assert!(!l.hit && !l.exact, "{o} + t {d}: ruled out, then {l:?}");
                }
                assert!(!LaneEdges::NONE.may_hit());
                if !l.exact {
                    let want = intersect_triangle(&shear, a, b, c, f32::MIN, f32::MAX);
                    assert_eq!(
                        l.hit.then_some((l.t, l.u, l.v)),
                        want.map(|h| (h.t, h.u, h.v))
                    );
                }
            }
        }
        assert!(hits > 100, "only {hits} hits: the test lost its point");
    }

    #[test]
    fn shared_edge_is_watertight() {
        // Two triangles sharing the diagonal of the unit square.
        let t1 = [Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)];
        let t2 = [Vec3::ZERO, Vec3::new(1.0, 1.0, 0.0), Vec3::Y];
        for i in 1..100 {
            // Interior points of the diagonal (its ends are the square's corners).
            let s = i as f32 / 100.0;
            let o = Vec3::new(s, s, 3.0) + Vec3::new(0.1, -0.2, 0.0);
            let d = Vec3::new(s, s, 0.0) - o;
            assert!(
                hit(o, d, t1).is_some() || hit(o, d, t2).is_some(),
                "slipped at {s}"
            );
        }
    }
}
