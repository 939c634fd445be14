//! Watertight ray-triangle intersection (Woop, Benthin, Wald: "Watertight
//! Ray/Triangle Intersection", JCGT 2013).
//!
//! The ray is sheared so that it runs along +z through the origin; the
//! triangle's 2D edge functions are then evaluated with the same arithmetic
//! for both triangles sharing an edge, so a ray through a shared edge or
//! vertex of a closed mesh hits at least one of them. Edge functions that
//! come out exactly zero are recomputed in `f64`, as the paper advises.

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
}

/// Intersect a sheared ray with the triangle `(p0, p1, p2)`; a hit counts
/// when `t_min < t < t_max`. Both faces are hit; degenerate (zero-area)
/// triangles and rays in the triangle's plane never hit.
#[inline]
pub fn intersect_triangle(
    ray: &RayShear,
    p0: Vec3,
    p1: Vec3,
    p2: Vec3,
    t_min: f32,
    t_max: f32,
) -> Option<TriangleHit> {
    let (kx, ky, kz) = (ray.kx, ray.ky, ray.kz);
    // Vertices relative to the ray origin.
    let a = p0 - ray.origin;
    let b = p1 - ray.origin;
    let c = p2 - ray.origin;
    // Shear and scale the vertices.
    let ax = a[kx] - ray.sx * a[kz];
    let ay = a[ky] - ray.sy * a[kz];
    let bx = b[kx] - ray.sx * b[kz];
    let by = b[ky] - ray.sy * b[kz];
    let cx = c[kx] - ray.sx * c[kz];
    let cy = c[ky] - ray.sy * c[kz];
    // Scaled barycentrics (2D edge functions).
    let mut u = cx * by - cy * bx;
    let mut v = ax * cy - ay * cx;
    let mut w = bx * ay - by * ax;
    // Exactly on an edge in f32: decide it in f64.
    if u == 0.0 || v == 0.0 || w == 0.0 {
        let (ax, ay, bx, by, cx, cy) = (
            ax as f64, ay as f64, bx as f64, by as f64, cx as f64, cy as f64,
        );
        u = narrow_keeping_sign(cx * by - cy * bx);
        v = narrow_keeping_sign(ax * cy - ay * cx);
        w = narrow_keeping_sign(bx * ay - by * ax);
    }
    // Outside when the signs differ.
    if (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0) {
        return None;
    }
    let det = u + v + w;
    if det == 0.0 || det.is_nan() {
        return None;
    }
    // Scaled hit distance.
    let az = ray.sz * a[kz];
    let bz = ray.sz * b[kz];
    let cz = ray.sz * c[kz];
    let t_scaled = u * az + v * bz + w * cz;
    let rcp = 1.0 / det;
    let t = t_scaled * rcp;
    if !(t > t_min && t < t_max) {
        return None;
    }
    Some(TriangleHit {
        t,
        u: v * rcp,
        v: w * rcp,
    })
}

/// An edge function computed in `f64`, as an `f32` with its sign: one too
/// small for an `f32` becomes the smallest denormal of its sign, not zero,
/// which would put the ray on an edge that it misses.
#[inline]
fn narrow_keeping_sign(x: f64) -> f32 {
    let narrow = x as f32;
    if narrow == 0.0 && x != 0.0 {
        f32::from_bits(1).copysign(x.signum() as f32)
    } else {
        narrow
    }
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
