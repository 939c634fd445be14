//! Whether a triangle reaches into a box: the builders' test of a reference
//! whose box straddles a plane, so that a child cell the triangle misses
//! does not reference it (its box alone would say it does).

use glam::{Vec3, Vec3A};

use super::Aabb;

/// False only when the closed triangle `tri` certainly misses the closed
/// box `b`, given that the triangle's box reaches into `b` (the builders
/// ask only then): the separating-axis test on the triangle's plane and the
/// nine cross products of its edges with the box's (Akenine-
/// Möller, "Fast 3D triangle-box overlap testing", 2001), on the box widened
/// by `2^-16` of the largest coordinate magnitude `M`.
///
/// Why that is conservative in `f32`: any axis `n` separates when the
/// projections of the corners, `n . (v - c)` for the box's centre `c`, all
/// lie beyond the box's reach `|n| . h` on one side. The corners less the
/// centre are within `3 u M` (`u = 2^-24`) of the exact differences, and
/// each dot product rounds by a few `u` of `2 M |n|_1`, so every projection
/// is within `2^-20 M |n|_1` of the exact projection on the axis computed;
/// the widening adds `2^-16 M |n|_1` to the reach, far more. An axis that
/// rounding bent is still an axis: only the projections' error counts. A
/// degenerate triangle (a segment, a point) has a zero normal or zero
/// edges, whose axes separate nothing.
pub fn triangle_touches_box(tri: &[Vec3; 3], b: &Aabb) -> bool {
    touches(tri, b, None)
}

/// Which children of `cell` split at `pos` on `axis` the triangle `tri`
/// reaches into (left, right), given that its box straddles the plane:
/// [`triangle_touches_box`] on each, less the three edge axes that do not
/// see `axis` (the edges crossed with `axis` itself project the children
/// as they project the cell, which the triangle reaches).
///
/// A corner of the triangle inside a child answers for it at once (the
/// triangle certainly reaches it, so the test would say so too); the test
/// runs only for a child that holds none of the corners.
///
/// Inlined into the splitting passes: a call would spill their vector
/// registers around every straddler, and the corners answer for most.
#[inline(always)]
pub fn straddler_sides(tri: &[Vec3; 3], cell: &Aabb, axis: usize, pos: f32) -> (bool, bool) {
    let (lo, hi) = (Vec3A::from(cell.min), Vec3A::from(cell.max));
    let plane = Vec3A::splat(pos);
    // The corner's side on `axis` from the compare masks' bit (an index by
    // `axis` is a three-way branch).
    let on_axis = |m: glam::BVec3A| (m.bitmask() >> axis) & 1 != 0;
    let (mut in_left, mut in_right) = (false, false);
    for &p in tri {
        let p = Vec3A::from(p);
        let in_cell = (p.cmpge(lo) & p.cmple(hi)).all();
        in_left |= in_cell && on_axis(p.cmple(plane));
        in_right |= in_cell && on_axis(p.cmpge(plane));
    }
    if in_left && in_right {
        return (true, true);
    }
    let (left, right) = cell.split(axis, pos);
    (
        in_left || touches(tri, &left, Some(axis)),
        in_right || touches(tri, &right, Some(axis)),
    )
}

/// The test of [`triangle_touches_box`], leaving out the edges crossed with
/// box axis `skip`.
#[inline(never)]
fn touches(tri: &[Vec3; 3], b: &Aabb, skip: Option<usize>) -> bool {
    let (lo, hi) = (Vec3A::from(b.min), Vec3A::from(b.max));
    let v = tri.map(Vec3A::from);
    let magnitude = v[0]
        .abs()
        .max(v[1].abs())
        .max(v[2].abs())
        .max(lo.abs())
        .max(hi.abs())
        .max_element();
    let centre = lo * 0.5 + hi * 0.5;
    let half = (hi - lo) * 0.5 + Vec3A::splat(magnitude * (1.0 / 65_536.0));
    let v = v.map(|p| p - centre);
    // The triangle's plane.
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    let normal = e[0].cross(e[2]);
    let p = [normal.dot(v[0]), normal.dot(v[1]), normal.dot(v[2])];
    let r = normal.abs().dot(half);
    if p[0].min(p[1]).min(p[2]) > r || p[0].max(p[1]).max(p[2]) < -r {
        return false;
    }
    // The edges crossed with the box's axes: three edges side by side in
    // the lanes, for each axis. Edge `k` runs from corner `k` to `k + 1`,
    // which project alike on its axes, so corner `k` and the opposite
    // corner `k + 2` bound the projection (the third is within rounding of
    // the first, far inside the widening).
    let (vx, vy, vz) = (
        Vec3A::new(v[0].x, v[1].x, v[2].x),
        Vec3A::new(v[0].y, v[1].y, v[2].y),
        Vec3A::new(v[0].z, v[1].z, v[2].z),
    );
    let (ex, ey, ez) = (
        Vec3A::new(e[0].x, e[1].x, e[2].x),
        Vec3A::new(e[0].y, e[1].y, e[2].y),
        Vec3A::new(e[0].z, e[1].z, e[2].z),
    );
    let opposite = |w: Vec3A| Vec3A::new(w.z, w.x, w.y);
    let (ox, oy, oz) = (opposite(vx), opposite(vy), opposite(vz));
    let separates =
        |pa: Vec3A, po: Vec3A, r: Vec3A| (pa.min(po).cmpgt(r) | pa.max(po).cmplt(-r)).any();
    let (ax, ay, az) = (ex.abs(), ey.abs(), ez.abs());
    // x: the axis (0, e.z, -e.y); y: (-e.z, 0, e.x); z: (e.y, -e.x, 0).
    !((skip != Some(0)
        && separates(
            ez * vy - ey * vz,
            ez * oy - ey * oz,
            half.y * az + half.z * ay,
        ))
        || (skip != Some(1)
            && separates(
                ex * vz - ez * vx,
                ex * oz - ez * ox,
                half.x * az + half.z * ax,
            ))
        || (skip != Some(2)
            && separates(
                ey * vx - ex * vy,
                ey * ox - ex * oy,
                half.x * ay + half.y * ax,
            )))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rng(seed: &mut u64) -> f32 {
        *seed ^= *seed << 13;
        *seed ^= *seed >> 7;
        *seed ^= *seed << 17;
        (*seed >> 40) as f32 / (1u64 << 24) as f32
    }

    /// A point of the triangle at barycentric `(u, v)` (folded inside).
    fn point(tri: &[Vec3; 3], mut u: f32, mut v: f32) -> Vec3 {
        if u + v > 1.0 {
            (u, v) = (1.0 - u, 1.0 - v);
        }
        tri[0] + (tri[1] - tri[0]) * u + (tri[2] - tri[0]) * v
    }

    /// A random triangle in `[-2, 2]^3`, its box, and a random box there.
    fn triangle_and_box(seed: &mut u64) -> ([Vec3; 3], Aabb, Aabb) {
        let mut r = || rng(seed) * 4.0 - 2.0;
        let tri = [
            Vec3::new(r(), r(), r()),
            Vec3::new(r(), r(), r()),
            Vec3::new(r(), r(), r()),
        ];
        let (a, c) = (Vec3::new(r(), r(), r()), Vec3::new(r(), r(), r()));
        let tb = Aabb::new(
            tri[0].min(tri[1]).min(tri[2]),
            tri[0].max(tri[1]).max(tri[2]),
        );
        (tri, tb, Aabb::new(a.min(c), a.max(c)))
    }

    #[test]
    fn never_misses_a_triangle_that_reaches_in() {
        let mut seed = 0x9e37_79b9_7f4a_7c15;
        let mut misses = 0;
        for _ in 0..4000 {
            let (tri, tb, b) = triangle_and_box(&mut seed);
            // The builders ask only about boxes the triangle's box reaches.
            if !(tb.min.cmple(b.max).all() && tb.max.cmpge(b.min).all()) {
                continue;
            }
            if triangle_touches_box(&tri, &b) {
                continue;
            }
            misses += 1;
            for _ in 0..2000 {
                let p = point(&tri, rng(&mut seed), rng(&mut seed));
                assert!(
                    !(p.cmpge(b.min).all() && p.cmple(b.max).all()),
                    "{tri:?} reaches {b:?} at {p:?}"
                );
            }
        }
        // The test must be able to say no at all.
        assert!(misses > 300, "{misses}");
    }

    #[test]
    fn straddler_sides_never_drop_a_side_the_triangle_reaches() {
        let mut seed = 0x2545_f491_4f6c_dd1d;
        let (mut dropped, mut cornered) = (0, 0);
        for trial in 0..4000 {
            let (tri, tb, cell) = triangle_and_box(&mut seed);
            let axis = trial % 3;
            // A plane through the part of the triangle's box in the cell.
            let (lo, hi) = (
                tb.min[axis].max(cell.min[axis]),
                tb.max[axis].min(cell.max[axis]),
            );
            if !(tb.min.cmple(cell.max).all() && tb.max.cmpge(cell.min).all()) || lo >= hi {
                continue;
            }
            let pos = lo + (hi - lo) * rng(&mut seed);
            let (l, rt) = straddler_sides(&tri, &cell, axis, pos);
            let (left, right) = cell.split(axis, pos);
            // No looser than the whole test on each side, and the corner
            // shortcut answers as the test would.
            assert!(l || !triangle_touches_box(&tri, &left));
            assert!(rt || !triangle_touches_box(&tri, &right));
            let tested = (
                touches(&tri, &left, Some(axis)),
                touches(&tri, &right, Some(axis)),
            );
            assert_eq!((l, rt), tested, "{tri:?} {cell:?} {axis} {pos}");
            let inside = |b: &Aabb| {
                tri.iter()
                    .any(|p| p.cmpge(b.min).all() && p.cmple(b.max).all())
            };
            cornered += usize::from(inside(&left)) + usize::from(inside(&right));
            for (reaches, child) in [(l, left), (rt, right)] {
                if reaches {
                    continue;
                }
                dropped += 1;
                for _ in 0..500 {
                    let p = point(&tri, rng(&mut seed), rng(&mut seed));
                    assert!(!(p.cmpge(child.min).all() && p.cmple(child.max).all()));
                }
            }
        }
        assert!(dropped > 100, "{dropped}");
        assert!(cornered > 300, "{cornered}");
    }

    #[test]
    fn touching_counts_and_corners_are_cut() {
        let tri = [Vec3::ZERO, Vec3::X, Vec3::Y];
        // A box touching the hypotenuse at one point.
        let b = Aabb::new(Vec3::new(0.5, 0.5, -1.0), Vec3::new(1.0, 1.0, 1.0));
        assert!(triangle_touches_box(&tri, &b));
        // One just past it: inside the triangle's box, outside the triangle
        // (an edge's axis tells, the plane's cannot).
        let b = Aabb::new(Vec3::new(0.6, 0.6, -1.0), Vec3::new(1.0, 1.0, 1.0));
        assert!(!triangle_touches_box(&tri, &b));
        // A box above the triangle's plane: the plane tells.
        let b = Aabb::new(Vec3::new(0.1, 0.1, 0.1), Vec3::new(0.2, 0.2, 0.2));
        assert!(!triangle_touches_box(&tri, &b));
        // A flat box in the triangle's plane, a segment, a point.
        let flat = Aabb::new(Vec3::new(0.1, 0.1, 0.0), Vec3::new(0.2, 0.2, 0.0));
        assert!(triangle_touches_box(&tri, &flat));
        // A segment along the diagonal, a point: their boxes reach in, and
        // they do too.
        let seg = [Vec3::ZERO, Vec3::ONE, Vec3::ONE];
        let mid = Aabb::new(Vec3::splat(0.4), Vec3::splat(0.6));
        assert!(triangle_touches_box(&seg, &mid));
        // A box beside the diagonal, within the segment's box.
        let beside = Aabb::new(Vec3::new(0.6, 0.1, 0.1), Vec3::new(0.9, 0.2, 0.2));
        assert!(!triangle_touches_box(&seg, &beside));
        let dot = [Vec3::splat(0.5); 3];
        assert!(triangle_touches_box(
            &dot,
            &Aabb::new(Vec3::ZERO, Vec3::splat(0.5))
        ));
    }
}
