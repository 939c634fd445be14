//! Split clipping (the "perfect splits" of Wald and Havran 2006): the
//! box of the part of a triangle inside a cell, made conservative.
//!
//! The triangle is clipped to the cell in `f64` (Sutherland-Hodgman, one
//! plane at a time), against the cell grown by a tolerance `eps` far below
//! one `f32` ulp of the triangle's coordinates; the clipped polygon's box is
//! grown by `eps` again, rounded outward to `f32`, and intersected with the
//! cell and the triangle's own box. `f64` rounding is some `2^-48` of the
//! coordinates at most and `eps` is `2^-36` of them, so every point of the
//! triangle inside the cell lies in the box, and a triangle that touches the
//! cell at all is never dropped. Zero-area triangles are clipped as boxes.

use glam::{DVec3, Vec3};

use crate::geometry::Aabb;

/// Relative tolerance of the clipping, as a power of two of the largest
/// coordinate magnitude of the triangle.
const EPS_REL: f64 = 1.0 / (1u64 << 36) as f64;

/// Most vertices a clipped polygon can have: each of the six planes turns a
/// polygon of `k` vertices into at most `1.5 k` (exactly `k + 1` for a
/// convex one), and `3 * 1.5^6 < 32`.
const MAX_VERTS: usize = 32;

/// The box of the part of `tri` inside the closed box `cell`, or
/// [`Aabb::EMPTY`] when they share no point. Conservative: every point of the
/// triangle in the cell lies in the box, and the box lies inside both the cell
/// and the triangle's box. Zero-area triangles get their box clipped to the
/// cell instead.
pub(super) fn clip_triangle(tri: &[Vec3; 3], cell: &Aabb) -> Aabb {
    let tri_box = Aabb::from_points(tri);
    let clipped = tri_box.intersection(*cell);
    if clipped.is_empty() {
        return Aabb::EMPTY;
    }
    if cell.contains_box(&tri_box) {
        return tri_box;
    }
    let [a, b, c] = tri.map(|v| v.as_dvec3());
    if (b - a).cross(c - a) == DVec3::ZERO {
        // No area (a point or a segment): clip the box.
        return clipped;
    }
    let scale = a.abs().max(b.abs()).max(c.abs()).max_element();
    let eps = scale * EPS_REL;
    // Clip the triangle to the cell grown by eps, one plane at a time; only
    // the planes that cut the triangle's box can remove anything.
    let mut poly = Polygon::new([a, b, c]);
    for axis in 0..3 {
        if tri_box.min[axis] < cell.min[axis] {
            poly.clip(axis, cell.min[axis] as f64 - eps, false);
        }
        if tri_box.max[axis] > cell.max[axis] {
            poly.clip(axis, cell.max[axis] as f64 + eps, true);
        }
        if poly.len == 0 {
            return Aabb::EMPTY;
        }
    }
    // Grow the polygon's box by eps, round it outward, and keep it inside
    // the cell and the triangle's box.
    let (lo, hi) = poly.bounds();
    let mut out = Aabb::EMPTY;
    for axis in 0..3 {
        out.min[axis] = round_down(lo[axis] - eps).max(clipped.min[axis]);
        out.max[axis] = round_up(hi[axis] + eps).min(clipped.max[axis]);
    }
    if out.is_empty() {
        Aabb::EMPTY
    } else {
        out
    }
}

/// A convex polygon of up to [`MAX_VERTS`] vertices, on the stack.
struct Polygon {
    verts: [DVec3; MAX_VERTS],
    len: usize,
}

impl Polygon {
    fn new(tri: [DVec3; 3]) -> Polygon {
        let mut verts = [DVec3::ZERO; MAX_VERTS];
        verts[..3].copy_from_slice(&tri);
        Polygon { verts, len: 3 }
    }

    /// Keep the part with `v[axis] >= plane` (`upper == false`) or
    /// `v[axis] <= plane` (`upper == true`). New vertices lie exactly on the
    /// plane.
    fn clip(&mut self, axis: usize, plane: f64, upper: bool) {
        let dist = |v: DVec3| {
            if upper {
                plane - v[axis]
            } else {
                v[axis] - plane
            }
        };
        let mut out = [DVec3::ZERO; MAX_VERTS];
        let mut n = 0;
        for i in 0..self.len {
            let cur = self.verts[i];
            let next = self.verts[(i + 1) % self.len];
            let (dc, dn) = (dist(cur), dist(next));
            if dc >= 0.0 {
                out[n] = cur;
                n += 1;
            }
            if (dc >= 0.0) != (dn >= 0.0) {
                // The edge crosses the plane; t lies in [0, 1] since dc and
                // -dn have the same sign.
                let t = dc / (dc - dn);
                let mut p = cur + (next - cur) * t;
                p[axis] = plane;
                out[n] = p;
                n += 1;
            }
        }
        debug_assert!(n <= MAX_VERTS, "clipped polygon has {n} vertices");
        self.verts = out;
        self.len = n;
    }

    /// Lower and upper corners of the polygon's box.
    fn bounds(&self) -> (DVec3, DVec3) {
        let vs = &self.verts[..self.len];
        let lo = vs.iter().fold(DVec3::INFINITY, |m, &v| m.min(v));
        let hi = vs.iter().fold(DVec3::NEG_INFINITY, |m, &v| m.max(v));
        (lo, hi)
    }
}

/// The largest `f32` at or below `x`.
#[inline]
fn round_down(x: f64) -> f32 {
    let f = x as f32;
    if f as f64 > x {
        f.next_down()
    } else {
        f
    }
}

/// The smallest `f32` at or above `x`.
#[inline]
fn round_up(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x {
        f.next_up()
    } else {
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::Rng;

    #[test]
    fn rounding_is_outward() {
        for x in [0.1f64, -0.1, 1e-30, -1e-30, 3.0, 1e7 + 0.3, -1e7 - 0.3, 0.0] {
            let (d, u) = (round_down(x), round_up(x));
            assert!((d as f64) <= x && x <= (u as f64), "{x}: {d} {u}");
            assert!(u == d || u.next_down() == d, "{x}: {d} {u} not adjacent");
        }
        assert_eq!(round_down(0.5), 0.5);
        assert_eq!(round_up(0.5), 0.5);
    }

    #[test]
    fn cell_holding_the_triangle_gives_its_box() {
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let cell = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
        assert_eq!(clip_triangle(&tri, &cell), Aabb::from_points(&tri));
    }

    #[test]
    fn clipping_cuts_the_corner_away() {
        // The triangle x + y <= 1 in z = 0; the cell x >= 0.5, y >= 0.5
        // touches it only at (0.5, 0.5).
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let touching = Aabb::new(Vec3::new(0.5, 0.5, -1.0), Vec3::new(1.0, 1.0, 1.0));
        let b = clip_triangle(&tri, &touching);
        assert!(!b.is_empty(), "a touching cell must keep the triangle");
        assert!(b.max.x - 0.5 < 1e-6 && b.max.y - 0.5 < 1e-6, "{b:?}");
        let apart = Aabb::new(Vec3::new(0.6, 0.6, -1.0), Vec3::new(1.0, 1.0, 1.0));
        assert!(clip_triangle(&tri, &apart).is_empty());
        // The cell x >= 0.5: the clipped part spans y in [0, 0.5].
        let half = Aabb::new(Vec3::new(0.5, -1.0, -1.0), Vec3::new(2.0, 2.0, 1.0));
        let b = clip_triangle(&tri, &half);
        assert_eq!(
            (b.min.x, b.max.x, b.min.y, b.min.z, b.max.z),
            (0.5, 1.0, 0.0, 0.0, 0.0)
        );
        assert!(b.max.y >= 0.5 && b.max.y - 0.5 < 1e-6, "{b:?}");
    }

    #[test]
    fn flat_triangles_stay_flat() {
        let tri = [
            Vec3::new(0.0, 0.0, 0.5),
            Vec3::new(1.0, 0.0, 0.5),
            Vec3::new(0.0, 1.0, 0.5),
        ];
        let cell = Aabb::new(Vec3::new(0.25, 0.0, 0.0), Vec3::ONE);
        let b = clip_triangle(&tri, &cell);
        assert_eq!((b.min.z, b.max.z), (0.5, 0.5));
    }

    #[test]
    fn zero_area_triangles_clip_as_boxes() {
        let seg = [Vec3::ZERO, Vec3::ONE, Vec3::splat(0.5)];
        let cell = Aabb::new(Vec3::new(0.0, 0.6, 0.0), Vec3::ONE);
        let b = clip_triangle(&seg, &cell);
        assert_eq!(b, Aabb::new(Vec3::new(0.0, 0.6, 0.0), Vec3::ONE));
    }

    /// Sample points of random triangles; every sample inside a random cell
    /// must lie in the clipped box.
    #[test]
    fn clipped_box_holds_every_point_inside_the_cell() {
        let mut r = Rng::new(99);
        for trial in 0..4000 {
            let scale = [1e-6f32, 1.0, 1e7][trial % 3];
            let tri = [r.vec3() * scale, r.vec3() * scale, r.vec3() * scale];
            let (p, q) = (r.vec3() * scale, r.vec3() * scale);
            let cell = Aabb::new(p.min(q), p.max(q));
            let b = clip_triangle(&tri, &cell);
            assert!(
                b.is_empty() || (cell.contains_box(&b) && Aabb::from_points(&tri).contains_box(&b))
            );
            let [a, bb, c] = tri.map(|v| v.as_dvec3());
            for _ in 0..200 {
                let (mut u, mut v) = (r.f32() as f64, r.f32() as f64);
                if u + v > 1.0 {
                    (u, v) = (1.0 - u, 1.0 - v);
                }
                let x = a + (bb - a) * u + (c - a) * v;
                let inside =
                    (0..3).all(|k| x[k] >= cell.min[k] as f64 && x[k] <= cell.max[k] as f64);
                if inside {
                    let held = (0..3).all(|k| x[k] >= b.min[k] as f64 && x[k] <= b.max[k] as f64);
                    assert!(
                        held,
                        "trial {trial}: {x} of {tri:?} in {cell:?} not in {b:?}"
                    );
                }
            }
        }
    }
}
