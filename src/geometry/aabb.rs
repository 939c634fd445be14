//! Axis-aligned bounding boxes.

use glam::Vec3;

/// An axis-aligned box, closed on both ends. The empty box has `min = +inf`
/// and `max = -inf`, so that growing it by any point gives that point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    /// The lower corner.
    pub min: Vec3,
    /// The upper corner.
    pub max: Vec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The empty box: contains nothing, the identity of `union`.
    pub const EMPTY: Aabb = Aabb {
        min: Vec3::splat(f32::INFINITY),
        max: Vec3::splat(f32::NEG_INFINITY),
    };

    /// A box from its two corners.
    pub const fn new(min: Vec3, max: Vec3) -> Aabb {
        Aabb { min, max }
    }

    /// The box of a triangle's corners.
    #[inline]
    pub fn of_triangle([a, b, c]: &[Vec3; 3]) -> Aabb {
        Aabb::new(a.min(*b).min(*c), a.max(*b).max(*c))
    }

    /// The smallest box holding every point.
    pub fn from_points(points: &[Vec3]) -> Aabb {
        points.iter().fold(Aabb::EMPTY, |b, &p| b.grow(p))
    }

    /// The box grown to hold `p`.
    #[inline]
    pub fn grow(self, p: Vec3) -> Aabb {
        Aabb {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    /// The smallest box holding both.
    #[inline]
    pub fn union(self, other: Aabb) -> Aabb {
        Aabb {
            min: self.min.min(other.min),
            max: self.max.max(other.max),
        }
    }

    /// The common part of both (possibly empty).
    #[inline]
    pub fn intersection(self, other: Aabb) -> Aabb {
        Aabb {
            min: self.min.max(other.min),
            max: self.max.min(other.max),
        }
    }

    /// True when the box holds no point (some `min > max`).
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x || self.min.y > self.max.y || self.min.z > self.max.z
    }

    /// True when every coordinate is finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.min.is_finite() && self.max.is_finite()
    }

    /// The edge lengths (negative components for the empty box).
    #[inline]
    pub fn extent(&self) -> Vec3 {
        self.max - self.min
    }

    /// The centre point.
    #[inline]
    pub fn center(&self) -> Vec3 {
        (self.min + self.max) * 0.5
    }

    /// Surface area; 0 for an empty box.
    #[inline]
    pub fn surface_area(&self) -> f32 {
        if self.is_empty() {
            return 0.0;
        }
        let e = self.extent();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// Surface area in `f64`, for cost sums over big trees.
    #[inline]
    pub fn surface_area_f64(&self) -> f64 {
        if self.is_empty() {
            return 0.0;
        }
        let e = self.extent().as_dvec3();
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    /// The axis (0 = x, 1 = y, 2 = z) along which the box is longest.
    #[inline]
    pub fn longest_axis(&self) -> usize {
        let e = self.extent();
        if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        }
    }

    /// True when the closed boxes share at least one point.
    #[inline]
    pub fn overlaps(&self, other: &Aabb) -> bool {
        self.min.x <= other.max.x
            && self.max.x >= other.min.x
            && self.min.y <= other.max.y
            && self.max.y >= other.min.y
            && self.min.z <= other.max.z
            && self.max.z >= other.min.z
    }

    /// True when `p` lies in the closed box.
    #[inline]
    pub fn contains(&self, p: Vec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// True when `other` lies inside this closed box.
    #[inline]
    pub fn contains_box(&self, other: &Aabb) -> bool {
        other.min.cmpge(self.min).all() && other.max.cmple(self.max).all()
    }

    /// The box cut by the plane `axis = pos` into its lower and upper halves.
    #[inline]
    pub fn split(&self, axis: usize, pos: f32) -> (Aabb, Aabb) {
        let mut lo = *self;
        let mut hi = *self;
        lo.max[axis] = pos;
        hi.min[axis] = pos;
        (lo, hi)
    }

    /// The parametric interval `[t0, t1]` over which the line
    /// `origin + t * dir` lies in the box, given `inv_dir = 1 / dir`
    /// (infinities included), or `None` when it misses. Components of
    /// `dir` that are zero are handled: the slab then holds every `t` or none.
    #[inline]
    pub fn ray_interval(&self, origin: Vec3, inv_dir: Vec3) -> Option<(f32, f32)> {
        // NaN (from a NaN ray) fails this comparison and misses.
        self.ray_slabs(origin, inv_dir).filter(|&(t0, t1)| t0 <= t1)
    }

    /// Like [`Aabb::ray_interval`] but without the final `t0 <= t1` check:
    /// the slab bounds as computed, for callers that widen them by a
    /// tolerance first (a ray through an edge of a flat box can get
    /// `t0 > t1` by one rounding). `None` only when a zero direction
    /// component leaves the line outside a slab, or for NaN input.
    #[inline]
    pub fn ray_slabs(&self, origin: Vec3, inv_dir: Vec3) -> Option<(f32, f32)> {
        let mut t0 = f32::NEG_INFINITY;
        let mut t1 = f32::INFINITY;
        // Arrays, not `Vec3`s: `Vec3`'s index is a branch on the axis.
        let (lo, hi) = (self.min.to_array(), self.max.to_array());
        let (origin, inv_dir) = (origin.to_array(), inv_dir.to_array());
        for a in 0..3 {
            let (o, inv) = (origin[a], inv_dir[a]);
            if inv.is_infinite() {
                if !(o >= lo[a] && o <= hi[a]) {
                    return None;
                }
                continue;
            }
            let ta = (lo[a] - o) * inv;
            let tb = (hi[a] - o) * inv;
            if ta.is_nan() || tb.is_nan() {
                return None;
            }
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
        Some((t0, t1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_box_is_identity_of_union() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        assert_eq!(Aabb::EMPTY.union(b), b);
        assert!(Aabb::EMPTY.is_empty());
        assert_eq!(Aabb::EMPTY.surface_area(), 0.0);
        assert_eq!(b.surface_area(), 6.0);
    }

    #[test]
    fn ray_interval_handles_zero_components() {
        let b = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let dir = Vec3::new(1.0, 0.0, -0.0);
        let inv = dir.recip();
        let (t0, t1) = b.ray_interval(Vec3::new(-1.0, 0.5, 0.5), inv).unwrap();
        assert_eq!((t0, t1), (1.0, 2.0));
        // On the face, direction along it: still inside the closed slab.
        assert!(b.ray_interval(Vec3::new(-1.0, 0.0, 1.0), inv).is_some());
        assert!(b.ray_interval(Vec3::new(-1.0, 1.5, 0.5), inv).is_none());
        let nan = Vec3::new(f32::NAN, 0.5, 0.5);
        assert!(b.ray_interval(nan, inv).is_none());
    }
}
