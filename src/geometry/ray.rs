//! Rays and hits.

use glam::Vec3;

/// A ray `origin + t * dir` for `t` in the open interval `(t_min, t_max)`.
/// `dir` need not be normalised; `t` is measured in units of `dir`.
///
/// # The ray traced
///
/// Every query (trees, packets, brute force, and so the renderer) traces
/// the ray's [canonical form](Ray::canonical), not the ray itself: the
/// direction scaled by a power of two so that its largest component is in
/// `[1, 2)`, with components then below `2^-60` (below `2^-60` to `2^-59`
/// of the largest) set to zero.
/// Scaling by a power of two is exact, so this is the same line; the zeroed
/// components move the point at `t` by less than `2^-60` of the distance
/// travelled, far below the rounding of an `f32` point. It keeps the
/// arithmetic in range whatever the direction's size: no reciprocal of a
/// component is infinite, no shear ratio underflows, and hit distances are
/// computed near 1 instead of among denormals or near `f32::MAX`.
///
/// A hit's `t` is the canonical parameter converted back (times the power
/// of two, rounded once: exact unless the result is below `f32`'s normal
/// range), and a hit counts when that converted `t` lies strictly inside
/// `(t_min, t_max)`. The closest hit is the one with the smallest converted
/// `t`, ties going to the smaller primitive index ([`Hit::is_before`]).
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
    /// A ray over `(0, inf)`. The origin and direction may be any type
    /// that converts to [`Vec3`]: `[f32; 3]`, and with the `mint` feature
    /// any mint point or vector (nalgebra's, cgmath's, ...).
    #[inline]
    pub fn new(origin: impl Into<Vec3>, dir: impl Into<Vec3>) -> Ray {
        Ray {
            origin: origin.into(),
            dir: dir.into(),
            t_min: 0.0,
            t_max: f32::INFINITY,
        }
    }

    /// A ray over `(t_min, t_max)`.
    #[inline]
    pub fn with_interval(
        origin: impl Into<Vec3>,
        dir: impl Into<Vec3>,
        t_min: f32,
        t_max: f32,
    ) -> Ray {
        Ray {
            origin: origin.into(),
            dir: dir.into(),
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
        // `&`, not `&&`: every ray is checked, and one branch is cheaper
        // than six. (`t_min < t_max` also fails when either is NaN.)
        let finite = |v: Vec3| v.x.is_finite() & v.y.is_finite() & v.z.is_finite();
        finite(self.origin)
            & finite(self.dir)
            & (self.dir != Vec3::ZERO)
            & (self.t_min < self.t_max)
    }

    /// The ray that every query traces for this one (see [the ray
    /// traced](Ray#the-ray-traced)), or `None` when it is not traceable.
    ///
    /// ```
    /// use kdray::{Ray, Vec3};
    /// let ray = Ray::new(Vec3::ZERO, Vec3::new(1e-39, 3e30, -8.0));
    /// let c = ray.canonical().unwrap();
    /// // 3e30 scaled into [1, 2); the other components are below 2^-60 of it.
    /// assert_eq!(c.ray.dir, Vec3::new(0.0, 3e30 / 2f32.powi(101), -0.0));
    /// assert_eq!(c.original_t(1.0), 2f32.powi(-101));
    /// ```
    #[inline(always)]
    pub fn canonical(&self) -> Option<CanonicalRay> {
        CanonicalRay::new(self)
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

/// A ray in the form every query traces it (see [the ray
/// traced](Ray#the-ray-traced)), with the conversion of its parameter back
/// to the original ray's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CanonicalRay {
    /// The ray traced: the original origin; the direction times `2^-e`,
    /// `2^e` the power of two at or below its largest component, so that
    /// component is in `[1, 2)`, with components below `2^-60` then set to
    /// zero (keeping their sign); and as interval the canonical parameters
    /// `t'` whose original value is inside the original interval
    /// (`t_min < t' < t_max` exactly when the original
    /// `t_min < original_t(t') < t_max`).
    pub ray: Ray,
    /// `2^-e`, exact in `f64`: the point at canonical parameter `t'` is the
    /// original ray's point at `t' * 2^-e`.
    to_original: f64,
}

/// Direction components below this, after scaling the largest into
/// `[1, 2)`, are set to zero: `2^-60`.
const FLUSH_BELOW: f64 = 1.0 / (1u64 << 60) as f64;

/// `2^128`, the first power of two past `f32::MAX`.
const TWO_128: f64 = (1u128 << 127) as f64 * 2.0;

/// `2^-125`: a finite `f32` at least this large in size has normal
/// neighbours (`CanonicalRay::last_at_most`).
const MIN_EXACT: f32 = f32::from_bits(2 << 23);

impl CanonicalRay {
    /// A canonical ray for slots that hold no ray (the lanes of a packet
    /// that are not traced).
    pub(crate) const PLACEHOLDER: CanonicalRay = CanonicalRay {
        ray: Ray {
            origin: Vec3::ZERO,
            dir: Vec3::X,
            t_min: 0.0,
            t_max: f32::INFINITY,
        },
        to_original: 1.0,
    };

    /// The canonical form of `ray`, or `None` when it is not traceable.
    #[inline(always)]
    pub fn new(ray: &Ray) -> Option<CanonicalRay> {
        if !ray.is_traceable() {
            return None;
        }
        let d = ray.dir.abs();
        let largest = f64::from(d.x.max(d.y).max(d.z));
        // The exponent of the largest component (a normal f64, even when
        // the f32 is denormal): 2^e <= largest < 2^(e + 1).
        let e = ((largest.to_bits() >> 52) & 0x7ff) as i32 - 1023;
        let to_original = pow2(-e);
        // Exact for the components kept: their bits times a power of two,
        // in the normal range.
        let scale = |x: f32| {
            let y = f64::from(x) * to_original;
            if y.abs() < FLUSH_BELOW {
                0.0f32.copysign(x)
            } else {
                y as f32
            }
        };
        // Rounding to nearest (ties to even) is symmetric, so the smallest
        // canonical parameter whose original value is at least `t_max` is
        // `-last_at_most(-t_max)`. (Both found before the ray is made, from
        // the factor alone: built in place, not patched through memory.)
        let f = Factor(to_original);
        Some(CanonicalRay {
            ray: Ray {
                origin: ray.origin,
                dir: Vec3::new(scale(ray.dir.x), scale(ray.dir.y), scale(ray.dir.z)),
                t_min: f.last_at_most(ray.t_min),
                t_max: -f.last_at_most(-ray.t_max),
            },
            to_original,
        })
    }

    /// The canonical form of a ray in its common case, with no branch, for
    /// packets to form many at once (a loop over lanes of calls to it
    /// vectorises): the ray's direction scaled, its interval and the
    /// factor `2^-e` to the original's parameters (`to_original`), where
    /// `fast` says they are exactly what [`CanonicalRay::new`] gives. That
    /// holds for a traceable ray whose largest direction component is
    /// within `2^±99` in size and whose interval bounds are each `0`,
    /// infinite, or a normal number whose canonical parameter is normal
    /// too; for any other ray `fast` is false and the values are
    /// meaningless. [`CanonicalRay::from_parts`] makes the canonical ray of
    /// them. (The tests below check it against `CanonicalRay::new` bit for
    /// bit, over every exponent.)
    #[inline(always)]
    pub(crate) fn fast(ray: &Ray) -> ([f32; 3], f32, f32, f64, bool) {
        let [x, y, z] = ray.dir.to_array();
        let (t_min, t_max) = (ray.t_min, ray.t_max);
        let traceable = ray.is_traceable();
        // The largest component's exponent: 2^e <= largest < 2^(e + 1).
        let largest = x.abs().max(y.abs()).max(z.abs());
        let field = (largest.to_bits() >> 23) as i32;
        let e = field - 127;
        let in_range = (127 - 99..=127 + 99).contains(&field);
        let e_safe = if in_range { e } else { 0 };
        // 2^-e and 2^e, exact in f32 for |e| <= 99.
        let down = f32::from_bits(((127 - e_safe) as u32) << 23);
        let up = f32::from_bits(((127 + e_safe) as u32) << 23);
        // The kept components are exact products (normal, as they are at
        // least 2^-60); below 2^-60 they are zeroed, as in `new`.
        let flush_below = FLUSH_BELOW as f32;
        let scale = |c: f32| {
            let v = c * down;
            if v.abs() < flush_below {
                0.0f32.copysign(c)
            } else {
                v
            }
        };
        let scaled = [scale(x), scale(y), scale(z)];
        let (lo, lo_ok) = fast_last_at_most(t_min, e_safe, up);
        let (hi, hi_ok) = fast_last_at_most(-t_max, e_safe, up);
        let to_original = f64::from_bits(((1023 - e_safe) as u64) << 52);
        let fast = traceable & in_range & lo_ok & hi_ok;
        (scaled, lo, -hi, to_original, fast)
    }

    /// The canonical ray `ray` of factor `to_original`: what
    /// [`CanonicalRay::fast`] gave when it applied, or the parts of a
    /// canonical ray taken apart.
    #[inline(always)]
    pub(crate) fn from_parts(ray: Ray, to_original: f64) -> Self {
        CanonicalRay { ray, to_original }
    }

    /// The factor `2^-e` from canonical parameters to the original's.
    #[inline(always)]
    pub(crate) fn original_factor(&self) -> f64 {
        self.to_original
    }

    /// A canonical parameter as the original ray's: times `2^-e`, rounded
    /// once (exact unless the result is below the normal range).
    #[inline]
    pub fn original_t(&self, t: f32) -> f32 {
        Factor(self.to_original).original_t(t)
    }

    /// The largest canonical parameter whose original value is at most `t`
    /// (`t` not NaN). A subtree whose canonical interval starts beyond it
    /// holds no hit at or before `t`, so traversal may skip it; wherever the
    /// conversion is exact it is the canonical parameter of `t` itself.
    #[inline]
    pub fn last_at_most(&self, t: f32) -> f32 {
        Factor(self.to_original).last_at_most(t)
    }
}

/// A canonical ray's factor `2^-e` (`to_original`), by value: what the
/// conversions of parameters need, kept in registers.
#[derive(Clone, Copy)]
struct Factor(f64);

impl Factor {
    /// See [`CanonicalRay::original_t`].
    #[inline(always)]
    fn original_t(self, t: f32) -> f32 {
        (f64::from(t) * self.0) as f32
    }

    /// `2^e`, the inverse of `2^-e`, exactly: a power of two's exponent
    /// field negated. Multiplying by it is dividing by `2^-e`, exactly (the
    /// products of `f32` values and `2^e` stay in `f64`'s normal range),
    /// without a division's latency.
    #[inline(always)]
    fn to_canonical(self) -> f64 {
        f64::from_bits(((2 * 1023) << 52) - self.0.to_bits())
    }

    /// See [`CanonicalRay::last_at_most`].
    #[inline(always)]
    fn last_at_most(self, t: f32) -> f32 {
        let to_original = self.0;
        // With a factor above 1 the least denormal converts to more than
        // 0, so +0 is the answer for +0: the common `t_min` of unit-length
        // rays needs no `f64` round trip.
        let zero_up = t.to_bits() == 0 && to_original > 1.0;
        if to_original == 1.0 || t == f32::INFINITY || zero_up {
            return t;
        }
        if t == f32::NEG_INFINITY {
            // What `last_at_most_by_midpoint` finds for -inf (the canonical
            // `t_max` of every ray without an end is `-last_at_most(-inf)`):
            // original values at or below `-(2^128 - 2^103)`, the midpoint
            // of `-f32::MAX` and `-2^128`, round to -inf, and the largest
            // `f32` whose product with `2^-e` is at most that is
            // `-2^128 * 2^e` (the midpoint's canonical parameter lies halfway
            // between it and the next `f32` up, and ties go to it, the even
            // one), or -inf where that is not finite.
            return (-TWO_128 * self.to_canonical()) as f32;
        }
        // Where `t` and its canonical parameter `x` (`t` times a power of
        // two) are both finite and at least `2^-125` in size, `x` converts
        // back to `t` exactly, and its neighbours to `t`'s (the same
        // significands, and normal): `x` is the answer.
        let to_canonical = self.to_canonical();
        let x = (f64::from(t) * to_canonical) as f32;
        let normal = |v: f32| v.abs() >= MIN_EXACT && v.abs() < f32::INFINITY;
        if normal(t) && normal(x) && f64::from(x) * to_original == f64::from(t) {
            return x;
        }
        self.last_at_most_by_midpoint(t)
    }

    /// [`Factor::last_at_most`] where `t` or its canonical parameter
    /// is not normal or not finite, for any `t` but NaN and +inf (whose
    /// answer is +inf): out of the line of the hits' common case.
    #[inline(never)]
    fn last_at_most_by_midpoint(self, t: f32) -> f32 {
        let to_original = self.0;
        let to_canonical = self.to_canonical();
        // Original values below the midpoint of `t` and the next value up
        // round to at most `t`; with -inf and +inf counted as -2^128 and
        // 2^128 (the midpoint of f32::MAX and 2^128 rounds to infinity).
        let wide = |x: f32| {
            if x.is_infinite() {
                TWO_128.copysign(f64::from(x))
            } else {
                f64::from(x)
            }
        };
        let mid = (wide(t) + wide(t.next_up())) * 0.5;
        // The largest f32 at or below the midpoint's canonical parameter
        // (exact in f64); one step down more when the midpoint itself rounds
        // up (ties to even).
        let y = mid * to_canonical;
        let mut x = y as f32;
        if f64::from(x) > y {
            x = x.next_down();
        }
        if self.original_t(x) > t {
            x = x.next_down();
        }
        debug_assert!(
            self.original_t(x) <= t && self.original_t(x.next_up()) > t,
            "last_at_most({t}) = {x} for the factor {}",
            to_original
        );
        x
    }
}

/// [`Factor::last_at_most`] of `t` for the factor `2^-e`, `|e| <= 99`
/// (`up` is `2^e`), where it needs no `f64`, with no branch; the flag says
/// the value is that (else the value is meaningless).
#[inline(always)]
fn fast_last_at_most(t: f32, e: i32, up: f32) -> (f32, bool) {
    let bits = t.to_bits();
    // +0 with a factor below 1 (e > 0): the largest canonical x whose
    // original value rounds to 0 is 2^(e - 150) (2^-150 in the original's
    // units, the tie that rounds to even, 0).
    let zero_down = if e >= 24 {
        f32::from_bits(((e - 23) as u32) << 23)
    } else {
        f32::from_bits(1u32 << (e - 1).clamp(0, 22))
    };
    // -inf: -(2^128 * 2^e), -inf from e = 0 on.
    let minus_inf = if e >= 0 {
        f32::NEG_INFINITY
    } else {
        f32::from_bits((1 << 31) | (((255 + e).max(1) as u32) << 23))
    };
    // A normal t whose canonical parameter t * 2^e is normal too: exact.
    let x = t * up;
    let normal = |v: f32| (v.abs() >= MIN_EXACT) & (v.abs() < f32::INFINITY);
    let exact = normal(t) & normal(x);
    if (e == 0) | (t == f32::INFINITY) | ((bits == 0) & (e < 0)) {
        (t, true)
    } else if (bits == 0) & (e > 0) {
        (zero_down, true)
    } else if t == f32::NEG_INFINITY {
        (minus_inf, true)
    } else {
        (x, exact)
    }
}

/// `2^e`, exactly, for `e` in the normal range of `f64`.
#[inline]
fn pow2(e: i32) -> f64 {
    f64::from_bits(((1023 + e) as u64) << 52)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Directions from denormal to `f32::MAX`, and parameters of every kind
    /// around them: zero, denormals, normals, the largest, infinities.
    fn directions() -> Vec<Vec3> {
        let sizes = [
            1e-45,
            3e-42,
            1.0738807e-38,
            1e-30,
            0.7,
            1.0,
            3.0,
            1e30,
            1e38,
            f32::MAX,
        ];
        let mut dirs: Vec<Vec3> = sizes.iter().map(|&s| Vec3::new(s, -s * 0.3, 0.0)).collect();
        dirs.push(Vec3::new(-2.938736e-39, 9.999845e37, -1.1865999e-30));
        dirs.push(Vec3::new(0.0, 6.71176e-40, 1.0738807e-38));
        dirs
    }

    fn parameters() -> Vec<f32> {
        let mut ts = vec![
            0.0,
            -0.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::MAX,
            -f32::MAX,
        ];
        for bits in [
            1u32,
            2,
            3,
            0x7f_ffff,
            0x80_0000,
            0x80_0001,
            // Around 2^-125 and 2^-124, the edge of `last_at_most`'s
            // shortcut for a factor of 1/2 or 2.
            0xff_ffff,
            0x100_0000,
            0x100_0001,
            0x17f_ffff,
            0x180_0000,
            0x3f80_0000,
            0x7f7f_fffe,
        ] {
            let t = f32::from_bits(bits);
            ts.extend([t, -t]);
        }
        let mut x = 0x2545_f491u32;
        for _ in 0..200 {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            let t = f32::from_bits(x);
            if !t.is_nan() {
                ts.push(t);
            }
        }
        ts
    }

    #[test]
    fn direction_is_scaled_exactly_and_small_components_flushed() {
        for d in directions() {
            let c = Ray::new(Vec3::ZERO, d).canonical().unwrap();
            let (cd, largest) = (c.ray.dir, c.ray.dir.abs().max_element());
            assert!((1.0..2.0).contains(&largest), "{d} -> {cd}");
            for k in 0..3 {
                // The direction and the parameter scale inversely.
                let back = f64::from(cd[k]) / c.to_original;
                let flushed =
                    cd[k] == 0.0 && f64::from(d[k].abs()) * c.to_original < 2f64.powi(-60);
                assert!(back == f64::from(d[k]) || flushed, "{d} -> {cd}");
                assert!(cd[k] == 0.0 || cd[k].abs() >= 2f32.powi(-60), "{d} -> {cd}");
                assert_eq!(cd[k].is_sign_negative(), d[k].is_sign_negative());
            }
        }
    }

    #[test]
    fn last_at_most_is_the_last_parameter_converting_to_at_most_t() {
        for d in directions() {
            let c = Ray::new(Vec3::ZERO, d).canonical().unwrap();
            for t in parameters() {
                let x = c.last_at_most(t);
                assert!(c.original_t(x) <= t, "{d}: last_at_most({t}) = {x}");
                if x < f32::INFINITY {
                    assert!(
                        c.original_t(x.next_up()) > t,
                        "{d}: last_at_most({t}) = {x}"
                    );
                }
            }
        }
    }

    #[test]
    fn last_at_most_shortcuts_agree_with_the_midpoint_rule() {
        for d in directions()
            .into_iter()
            .chain([Vec3::X, Vec3::new(0.6, -0.8, 0.0)])
        {
            let c = Ray::new(Vec3::ZERO, d).canonical().unwrap();
            let f = Factor(c.to_original);
            // (+inf is every ray's own answer, outside the midpoint rule;
            // of the zeros, the answers may differ in sign only.)
            for t in parameters().into_iter().filter(|&t| t < f32::INFINITY) {
                let (short, mid) = (c.last_at_most(t), f.last_at_most_by_midpoint(t));
                assert!(short == mid, "{d}: {t} gives {short}, not {mid}");
            }
        }
    }

    #[test]
    fn to_canonical_divides_by_to_original_exactly() {
        // Every factor a direction can give: its largest component's
        // exponent runs from the least denormal's to f32::MAX's.
        for e in -149..=127 {
            let f = Factor(pow2(-e));
            assert_eq!(f.to_canonical(), pow2(e));
            for t in parameters().into_iter().filter(|t| t.is_finite()) {
                let mid = (f64::from(t) + f64::from(t.next_up())) * 0.5;
                for v in [f64::from(t), mid, 2f64.powi(128)] {
                    assert_eq!(v * f.to_canonical(), v / f.0, "{v} at 2^{e}");
                }
            }
        }
    }

    #[test]
    fn canonical_interval_holds_what_converts_into_the_interval() {
        let ts = parameters();
        for d in directions() {
            for (&t_min, &t_max) in ts.iter().zip(ts.iter().rev()) {
                let ray = Ray::with_interval(Vec3::ZERO, d, t_min, t_max);
                let Some(c) = ray.canonical() else {
                    assert!(!ray.is_traceable());
                    continue;
                };
                let (lo, hi) = (c.ray.t_min, c.ray.t_max);
                let mut probes = vec![lo, lo.next_up(), hi, hi.next_down()];
                probes.extend(ts.iter().copied());
                for t in probes.into_iter().filter(|t| !t.is_nan()) {
                    let inside = t > lo && t < hi;
                    let original = c.original_t(t);
                    assert_eq!(
                        inside,
                        original > t_min && original < t_max,
                        "{d}, ({t_min}, {t_max}) -> ({lo}, {hi}): {t} converts to {original}"
                    );
                }
            }
        }
    }

    /// The branch-free form packets use gives `new`'s bits wherever it says
    /// it applies, and it applies to the rays a renderer traces: every
    /// exponent of the largest component within 2^±99, with components
    /// kept, flushed and zero, and every kind of interval bound.
    #[test]
    fn fast_form_is_new_bit_for_bit() {
        let bits = |c: &CanonicalRay| {
            let r = &c.ray;
            (
                [r.origin, r.dir].map(|v| v.to_array().map(f32::to_bits)),
                [r.t_min, r.t_max].map(f32::to_bits),
                c.to_original.to_bits(),
            )
        };
        let mut ts = parameters();
        ts.extend([1.0, 0.5, 1e-3, 7.25e5]);
        let (mut checked, mut common) = (0, 0);
        for e in -110..=110 {
            let big = 2f32.powi(e) * 1.37;
            for small in [0.0, -0.0, big * 0.3, -big * 1e-17, big * 1e-19, 1e-45] {
                for dir in [
                    Vec3::new(big, small, -0.5 * big),
                    Vec3::new(small, -big, small),
                    Vec3::new(-0.25 * big, small, big),
                ] {
                    for &t_min in &ts {
                        for &t_max in &ts {
                            let ray =
                                Ray::with_interval(Vec3::new(1.0, -2.0, 3.0), dir, t_min, t_max);
                            let (d, lo, hi, f, fast) = CanonicalRay::fast(&ray);
                            if !fast {
                                continue;
                            }
                            let c = CanonicalRay::new(&ray).expect("a fast ray is traceable");
                            let f = CanonicalRay::from_parts(
                                Ray::with_interval(ray.origin, Vec3::from_array(d), lo, hi),
                                f,
                            );
                            assert_eq!(bits(&f), bits(&c), "{ray:?}");
                            checked += 1;
                        }
                    }
                }
            }
            // The renderer's rays: camera rays (0, inf) and shadow rays
            // (0, 1), at every exponent in range.
            if (-99..=99).contains(&e) {
                for t_max in [f32::INFINITY, 1.0] {
                    let ray =
                        Ray::with_interval(Vec3::ZERO, Vec3::new(big, 0.1 * big, -big), 0.0, t_max);
                    let (.., fast) = CanonicalRay::fast(&ray);
                    assert!(fast, "{ray:?}");
                    common += 1;
                }
            }
        }
        assert!(checked > 500_000 && common == 398, "{checked} {common}");
        // Untraceable rays are never fast.
        for ray in [
            Ray::new(Vec3::ZERO, Vec3::ZERO),
            Ray::new(Vec3::new(f32::NAN, 0.0, 0.0), Vec3::X),
            Ray::new(Vec3::ZERO, Vec3::new(f32::INFINITY, 0.0, 0.0)),
            Ray::with_interval(Vec3::ZERO, Vec3::X, 1.0, 1.0),
            Ray::with_interval(Vec3::ZERO, Vec3::X, f32::NAN, 1.0),
        ] {
            let (.., fast) = CanonicalRay::fast(&ray);
            assert!(!fast, "{ray:?}");
        }
    }
}
