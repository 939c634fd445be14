//! The cheapest candidate plane of one axis of a node: each plane's sides
//! counted and its surface-area cost taken eight planes at a time with
//! AVX2, the counts kept in registers from the count to the cost.

use crate::lanes::Splat8;

/// The surface-area cost of planes on one axis of a cell: for a plane at
/// `pos` with `left` and `right` primitives, `traversal + intersect *
/// factor * (area_left * left + area_right * right) * inv_area`, the areas
/// `2 (face + ring w)` of the children of widths `w = pos - cmin` and
/// `cmax - pos`, `factor` the `empty_factor` when a side is empty and 1
/// otherwise: in these operations in this order, so that a plane costs the
/// same whether one plane or eight are costed at once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisPlaneCost {
    /// The cell's lower bound on the axis.
    pub cmin: f32,
    /// The cell's upper bound on the axis.
    pub cmax: f32,
    /// The product of the cell's two other extents.
    pub face: f32,
    /// The sum of the cell's two other extents.
    pub ring: f32,
    /// The cost of a traversal step.
    pub traversal: f32,
    /// The cost of a primitive test.
    pub intersect: f32,
    /// The factor of a split with an empty side.
    pub empty_factor: f32,
    /// One over the cell's surface area.
    pub inv_area: f32,
}

impl AxisPlaneCost {
    /// The cost of the plane at `pos` with `left` and `right` primitives.
    #[inline]
    pub fn cost(&self, pos: f32, left: f32, right: f32) -> f32 {
        let wl = pos - self.cmin;
        let wr = self.cmax - pos;
        let al = 2.0 * (self.face + self.ring * wl);
        let ar = 2.0 * (self.face + self.ring * wr);
        let factor = if left == 0.0 || right == 0.0 {
            self.empty_factor
        } else {
            1.0
        };
        self.traversal + self.intersect * factor * (al * left + ar * right) * self.inv_area
    }
}

/// A plane [`cheapest_planes`] chose: its cost, its position, and whether a
/// side of it is empty. No plane at all is an infinite cost, and so is a
/// choice among planes that all cost infinity; its position and side then
/// mean nothing (a caller keeps a plane only when it costs less than the
/// one it has).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CheapestPlane {
    /// The plane's cost.
    pub cost: f32,
    /// The plane's position.
    pub pos: f32,
    /// Whether one of its sides holds no primitive.
    pub empty: bool,
}

/// Of the planes `planes` (a whole number of eights) of one axis, with
/// `left = #{from: p >= from}` and `right = #{below: p < below}` primitives
/// on their sides (the pairs of `from` and `below`, as far as the shorter
/// goes, as [`count_sides`](crate::count_sides) counts them), costed by
/// `cost`: the cheapest plane strictly inside `(cmin, cmax)`, and the
/// cheapest with primitives on both sides; of equal costs, the lower
/// position (a plane whose cost is NaN is never chosen). `None` when the
/// CPU has no AVX2: the caller then counts and costs them its own way.
///
/// So the cheapest plane is the one a loop over the planes in increasing
/// order of position keeps when it takes a plane only if it costs less.
///
/// ```
/// use kdray_runtime::{cheapest_planes, AxisPlaneCost, Splat8};
/// let cost = AxisPlaneCost {
///     cmin: 0.0, cmax: 4.0, face: 1.0, ring: 2.0,
///     traversal: 1.0, intersect: 1.5, empty_factor: 0.5, inv_area: 1.0 / 18.0,
/// };
/// // Two unit boxes, at [0, 1] and [3, 4]; the planes are their bounds.
/// let planes = [1.0, 3.0, 4.0, f32::INFINITY, f32::INFINITY, f32::INFINITY, f32::INFINITY, f32::INFINITY];
/// let from = [Splat8::new(0.0f32.next_up()), Splat8::new(3.0f32.next_up())];
/// let below = [Splat8::new(1.0), Splat8::new(4.0)];
/// if let Some((any, full)) = cheapest_planes(&planes, &from, &below, &cost) {
///     assert_eq!((any.pos, full.pos), (1.0, 1.0));
///     assert_eq!(any.cost, cost.cost(1.0, 1.0, 1.0));
/// }
/// ```
///
/// # Panics
///
/// If `planes.len()` is not a multiple of 8.
#[inline]
pub fn cheapest_planes(
    planes: &[f32],
    from: &[Splat8],
    below: &[Splat8],
    cost: &AxisPlaneCost,
) -> Option<(CheapestPlane, CheapestPlane)> {
    assert!(planes.len().is_multiple_of(8));
    let pairs = from.len().min(below.len());
    let (from, below) = (&from[..pairs], &below[..pairs]);
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (just detected), the one feature
            // `cheapest_planes_avx2` is compiled for.
            return Some(unsafe { cheapest_planes_avx2(planes, from, below, cost) });
        }
    }
    let _ = (planes, from, below, cost);
    None
}

/// [`cheapest_planes`] with AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn cheapest_planes_avx2(
    planes: &[f32],
    from: &[Splat8],
    below: &[Splat8],
    cost: &AxisPlaneCost,
) -> (CheapestPlane, CheapestPlane) {
    use std::arch::x86_64::{
        __m256, __m256i, _mm256_add_ps, _mm256_and_ps, _mm256_andnot_ps, _mm256_blendv_ps,
        _mm256_castps_si256, _mm256_cmp_ps, _mm256_cvtepi32_ps, _mm256_min_ps, _mm256_movemask_ps,
        _mm256_mul_ps, _mm256_or_ps, _mm256_permute2f128_ps, _mm256_set1_ps, _mm256_setzero_ps,
        _mm256_setzero_si256, _mm256_shuffle_ps, _mm256_sub_epi32, _mm256_sub_ps, _CMP_EQ_OQ,
        _CMP_GE_OQ, _CMP_GT_OQ, _CMP_LT_OQ,
    };
    let lanes = |v: &[f32]| {
        let v: [f32; 8] = v.try_into().expect("eight lanes");
        // SAFETY: a transmute between types of 32 bytes whose every bit
        // pattern is valid (eight `f32` lanes, an AVX register).
        unsafe { std::mem::transmute::<[f32; 8], __m256>(v) }
    };
    // SAFETY: as above; `Splat8` is `repr(C)` over `[f32; 8]`.
    let splat = |s: &Splat8| unsafe { std::mem::transmute::<Splat8, __m256>(*s) };
    // SAFETY: as above.
    let floats = |v: __m256| unsafe { std::mem::transmute::<__m256, [f32; 8]>(v) };
    let one = |x: f32| _mm256_set1_ps(x);
    let (cmin, cmax, face, ring) = (
        one(cost.cmin),
        one(cost.cmax),
        one(cost.face),
        one(cost.ring),
    );
    let (traversal, intersect) = (one(cost.traversal), one(cost.intersect));
    let (empty_factor, inv_area, two) = (one(cost.empty_factor), one(cost.inv_area), one(2.0));
    let (inf, unit) = (one(f32::INFINITY), one(1.0));
    let (mut any_cost, mut any_pos, mut any_empty) = (inf, inf, _mm256_setzero_ps());
    let (mut full_cost, mut full_pos) = (inf, inf);
    for p in planes.chunks_exact(8) {
        let p = lanes(p);
        let (mut left, mut right): (__m256i, __m256i) =
            (_mm256_setzero_si256(), _mm256_setzero_si256());
        crate::lanes::for_pairs(from, below, |f, b| {
            // A true lane is all ones, -1: subtracting it counts it.
            let reaches = _mm256_cmp_ps::<_CMP_GE_OQ>(p, splat(f));
            let under = _mm256_cmp_ps::<_CMP_LT_OQ>(p, splat(b));
            left = _mm256_sub_epi32(left, _mm256_castps_si256(reaches));
            right = _mm256_sub_epi32(right, _mm256_castps_si256(under));
        });
        let (left, right) = (_mm256_cvtepi32_ps(left), _mm256_cvtepi32_ps(right));
        let zero = _mm256_setzero_ps();
        let empty = _mm256_or_ps(
            _mm256_cmp_ps::<_CMP_EQ_OQ>(left, zero),
            _mm256_cmp_ps::<_CMP_EQ_OQ>(right, zero),
        );
        let inside = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(p, cmin),
            _mm256_cmp_ps::<_CMP_LT_OQ>(p, cmax),
        );
        // `AxisPlaneCost::cost`, operation for operation.
        let wl = _mm256_sub_ps(p, cmin);
        let wr = _mm256_sub_ps(cmax, p);
        let al = _mm256_mul_ps(two, _mm256_add_ps(face, _mm256_mul_ps(ring, wl)));
        let ar = _mm256_mul_ps(two, _mm256_add_ps(face, _mm256_mul_ps(ring, wr)));
        let factor = _mm256_blendv_ps(unit, empty_factor, empty);
        let areas = _mm256_add_ps(_mm256_mul_ps(al, left), _mm256_mul_ps(ar, right));
        let c = _mm256_add_ps(
            traversal,
            _mm256_mul_ps(
                _mm256_mul_ps(_mm256_mul_ps(intersect, factor), areas),
                inv_area,
            ),
        );
        let c = _mm256_blendv_ps(inf, c, inside);
        // Where the plane is cheaper than the lane's, or as cheap and lower.
        let before = |kept: __m256, at: __m256| {
            _mm256_or_ps(
                _mm256_cmp_ps::<_CMP_LT_OQ>(c, kept),
                _mm256_and_ps(
                    _mm256_cmp_ps::<_CMP_EQ_OQ>(c, kept),
                    _mm256_cmp_ps::<_CMP_LT_OQ>(p, at),
                ),
            )
        };
        let better = before(any_cost, any_pos);
        any_cost = _mm256_blendv_ps(any_cost, c, better);
        any_pos = _mm256_blendv_ps(any_pos, p, better);
        any_empty = _mm256_blendv_ps(any_empty, empty, better);
        let better = _mm256_andnot_ps(empty, before(full_cost, full_pos));
        full_cost = _mm256_blendv_ps(full_cost, c, better);
        full_pos = _mm256_blendv_ps(full_pos, p, better);
    }
    // The least of eight lanes (none is NaN: a NaN cost is never kept, and
    // positions are kept with costs).
    let least = |v: __m256| {
        let v = _mm256_min_ps(v, _mm256_permute2f128_ps::<1>(v, v));
        let v = _mm256_min_ps(v, _mm256_shuffle_ps::<0b01_00_11_10>(v, v));
        let v = _mm256_min_ps(v, _mm256_shuffle_ps::<0b10_11_00_01>(v, v));
        floats(v)[0]
    };
    // The cheapest lane and, of equal costs, the lowest; lanes of one cost
    // and one position hold one plane, so any of them says if a side is
    // empty.
    let cheapest = |cost: __m256, pos: __m256, empty: __m256| {
        let c = least(cost);
        let at_c = _mm256_cmp_ps::<_CMP_EQ_OQ>(cost, one(c));
        let p = least(_mm256_blendv_ps(inf, pos, at_c));
        let at = _mm256_and_ps(at_c, _mm256_cmp_ps::<_CMP_EQ_OQ>(pos, one(p)));
        CheapestPlane {
            cost: c,
            pos: p,
            empty: _mm256_movemask_ps(_mm256_and_ps(at, empty)) != 0,
        }
    };
    (
        cheapest(any_cost, any_pos, any_empty),
        cheapest(full_cost, full_pos, _mm256_setzero_ps()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The planes' cheapest, kept as a loop over them in increasing order
    /// of position keeps it (a plane only if it costs less), with the
    /// counts taken plane by plane.
    fn by_loop(
        planes: &[f32],
        from: &[f32],
        below: &[f32],
        cost: &AxisPlaneCost,
    ) -> (CheapestPlane, CheapestPlane) {
        let mut order: Vec<f32> = planes.to_vec();
        order.sort_by(f32::total_cmp);
        let none = CheapestPlane {
            cost: f32::INFINITY,
            pos: f32::INFINITY,
            empty: false,
        };
        let (mut any, mut full) = (none, none);
        for p in order {
            if !(p > cost.cmin && p < cost.cmax) {
                continue;
            }
            let left = from.iter().filter(|&&f| p >= f).count() as f32;
            let right = below.iter().filter(|&&b| p < b).count() as f32;
            let c = cost.cost(p, left, right);
            let empty = left == 0.0 || right == 0.0;
            if c < any.cost {
                any = CheapestPlane {
                    cost: c,
                    pos: p,
                    empty,
                };
            }
            if !empty && c < full.cost {
                full = CheapestPlane {
                    cost: c,
                    pos: p,
                    empty: false,
                };
            }
        }
        (any, full)
    }

    #[test]
    fn cheapest_planes_are_the_loops() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |k: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % k
        };
        let mut checked = 0;
        for trial in 0..3000 {
            let n = 1 + next(32) as usize;
            // Coordinates on a coarse grid, so that planes and costs tie.
            let grid = |v: u64| v as f32 * 0.25;
            let boxes: Vec<(f32, f32)> = (0..n)
                .map(|_| {
                    let lo = grid(next(17));
                    (lo, lo + grid(next(6)))
                })
                .collect();
            let mut planes: Vec<f32> = boxes.iter().flat_map(|&(lo, hi)| [lo, hi]).collect();
            planes.resize(planes.len().div_ceil(8) * 8, f32::INFINITY);
            let from: Vec<f32> = boxes
                .iter()
                .map(|&(lo, hi)| if lo == hi { lo } else { lo.next_up() })
                .collect();
            let below: Vec<f32> = boxes.iter().map(|&(_, hi)| hi).collect();
            let huge = trial % 50 == 7;
            let cost = AxisPlaneCost {
                cmin: grid(next(4)),
                cmax: grid(12 + next(8)),
                // A face that overflows makes costs infinite or NaN.
                face: if huge { f32::MAX } else { grid(1 + next(20)) },
                ring: grid(1 + next(12)),
                traversal: 1.0,
                intersect: 1.5,
                empty_factor: [0.5, 1.0, 0.8][trial % 3],
                inv_area: 1.0 / grid(40 + next(40)),
            };
            let want = by_loop(&planes, &from, &below, &cost);
            let splats = |v: &[f32]| v.iter().map(|&x| Splat8::new(x)).collect::<Vec<_>>();
            if let Some(got) = cheapest_planes(&planes, &splats(&from), &splats(&below), &cost) {
                // Of infinite costs no position is chosen.
                let seen = |c: CheapestPlane| {
                    if c.cost.is_finite() {
                        c
                    } else {
                        CheapestPlane {
                            pos: 0.0,
                            empty: false,
                            ..c
                        }
                    }
                };
                assert_eq!(
                    (seen(got.0), seen(got.1)),
                    (seen(want.0), seen(want.1)),
                    "trial {trial}"
                );
                checked += 1;
            }
        }
        // Where the CPU has no AVX2 there is nothing to check.
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            assert_eq!(checked, 3000);
        }
        let _ = checked;
    }
}
