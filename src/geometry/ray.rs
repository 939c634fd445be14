//! Rays and hits.

use glam::Vec3;

/// A ray `origin + t * dir` for `t` in the open interval `(t_min, t_max)`.
/// `dir` need not be normalised; `t` is measured in units of `dir`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Where the ray starts.
    pub origin: Vec3,
    /// Its direction (any length but zero; a zero or NaN direction hits nothing).
    pub dir: Vec3,
    /// Hits at `t <= t_min` are ignored (default 0).
    pub t_min: f32,
    /// Hits at `t >= t_max` are ignored (default infinity).
    pub t_max: f32,
}

impl Ray {
    /// A ray over `(0, inf)`.
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3) -> Ray {
        Ray {
            origin,
            dir,
            t_min: 0.0,
            t_max: f32::INFINITY,
        }
    }

    /// A ray over `(t_min, t_max)`.
    #[inline]
    pub fn with_interval(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Ray {
        Ray {
            origin,
            dir,
            t_min,
            t_max,
        }
    }

    /// The point at parameter `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }

    /// True when the ray can hit anything at all: finite origin, finite
    /// non-zero direction and a non-empty interval. Others miss cleanly.
    #[inline]
    pub fn is_traceable(&self) -> bool {
        self.origin.is_finite()
            && self.dir.is_finite()
            && self.dir != Vec3::ZERO
            && !self.t_min.is_nan()
            && !self.t_max.is_nan()
            && self.t_min < self.t_max
    }
}

/// The closest hit of a ray: parameter `t`, triangle index `prim` in the
/// mesh, and barycentrics, so that the point is
/// `(1 - u - v) * v0 + u * v1 + v * v2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit.
    pub t: f32,
    /// Index of the triangle in the mesh (or the primitive in a generic tree).
    pub prim: u32,
    /// Barycentric weight of the triangle's second vertex.
    pub u: f32,
    /// Barycentric weight of the triangle's third vertex.
    pub v: f32,
}

impl Hit {
    /// True when `self` should be preferred to `other`: nearer, or as near
    /// with a smaller primitive index (the order every query in kdray uses,
    /// so that a tree and a brute-force loop agree even on ties).
    #[inline]
    pub fn is_before(&self, other: &Hit) -> bool {
        self.t < other.t || (self.t == other.t && self.prim < other.prim)
    }
}
