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

/// An [`AxisPlaneCost`] (or the three axes' of a [`BinPlaneCosts`]) in
/// AVX registers, for eight planes at a time.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Costs8 {
    cmin: std::arch::x86_64::__m256,
    cmax: std::arch::x86_64::__m256,
    face: std::arch::x86_64::__m256,
    ring: std::arch::x86_64::__m256,
    traversal: std::arch::x86_64::__m256,
    intersect: std::arch::x86_64::__m256,
    empty_factor: std::arch::x86_64::__m256,
    inv_area: std::arch::x86_64::__m256,
}

#[cfg(target_arch = "x86_64")]
impl Costs8 {
    /// The costs of the planes at `pos` with `left` and `right` primitives:
    /// [`AxisPlaneCost::cost`] lane by lane, operation for operation, and
    /// infinity where a plane is not strictly inside the cell or not `ok`;
    /// with the lanes where a side is empty.
    #[target_feature(enable = "avx2")]
    #[inline]
    fn cost(
        &self,
        pos: std::arch::x86_64::__m256,
        left: std::arch::x86_64::__m256,
        right: std::arch::x86_64::__m256,
        ok: std::arch::x86_64::__m256,
    ) -> (std::arch::x86_64::__m256, std::arch::x86_64::__m256) {
        use std::arch::x86_64::{
            _mm256_add_ps, _mm256_and_ps, _mm256_blendv_ps, _mm256_cmp_ps, _mm256_mul_ps,
            _mm256_or_ps, _mm256_set1_ps, _mm256_setzero_ps, _mm256_sub_ps, _CMP_EQ_OQ, _CMP_GT_OQ,
            _CMP_LT_OQ,
        };
        let zero = _mm256_setzero_ps();
        let empty = _mm256_or_ps(
            _mm256_cmp_ps::<_CMP_EQ_OQ>(left, zero),
            _mm256_cmp_ps::<_CMP_EQ_OQ>(right, zero),
        );
        let inside = _mm256_and_ps(
            _mm256_cmp_ps::<_CMP_GT_OQ>(pos, self.cmin),
            _mm256_cmp_ps::<_CMP_LT_OQ>(pos, self.cmax),
        );
        let two = _mm256_set1_ps(2.0);
        let wl = _mm256_sub_ps(pos, self.cmin);
        let wr = _mm256_sub_ps(self.cmax, pos);
        let al = _mm256_mul_ps(two, _mm256_add_ps(self.face, _mm256_mul_ps(self.ring, wl)));
        let ar = _mm256_mul_ps(two, _mm256_add_ps(self.face, _mm256_mul_ps(self.ring, wr)));
        let factor = _mm256_blendv_ps(_mm256_set1_ps(1.0), self.empty_factor, empty);
        let areas = _mm256_add_ps(_mm256_mul_ps(al, left), _mm256_mul_ps(ar, right));
        let c = _mm256_add_ps(
            self.traversal,
            _mm256_mul_ps(
                _mm256_mul_ps(_mm256_mul_ps(self.intersect, factor), areas),
                self.inv_area,
            ),
        );
        let ok = _mm256_and_ps(ok, inside);
        (
            _mm256_blendv_ps(_mm256_set1_ps(f32::INFINITY), c, ok),
            empty,
        )
    }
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
        __m256, __m256i, _mm256_and_ps, _mm256_andnot_ps, _mm256_blendv_ps, _mm256_castps_si256,
        _mm256_cmp_ps, _mm256_cvtepi32_ps, _mm256_min_ps, _mm256_movemask_ps, _mm256_or_ps,
        _mm256_permute2f128_ps, _mm256_set1_ps, _mm256_setzero_ps, _mm256_setzero_si256,
        _mm256_shuffle_ps, _mm256_sub_epi32, _CMP_EQ_OQ, _CMP_GE_OQ, _CMP_LT_OQ,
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
    let costs = Costs8 {
        cmin: one(cost.cmin),
        cmax: one(cost.cmax),
        face: one(cost.face),
        ring: one(cost.ring),
        traversal: one(cost.traversal),
        intersect: one(cost.intersect),
        empty_factor: one(cost.empty_factor),
        inv_area: one(cost.inv_area),
    };
    let (inf, all) = (one(f32::INFINITY), one(f32::from_bits(u32::MAX)));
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
        let (c, empty) = costs.cost(p, left, right, all);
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

/// The surface-area costs of the planes between bins on the three axes of
/// a cell, one axis a lane (the fourth unused): each lane's
/// [`AxisPlaneCost`] constants, and where the planes lie (plane `at` of a
/// lane at `lo_edge + step * at`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BinPlaneCosts {
    /// Each axis's cell lower bound.
    pub cmin: [f32; 4],
    /// Each axis's cell upper bound.
    pub cmax: [f32; 4],
    /// Each axis's product of the cell's two other extents.
    pub face: [f32; 4],
    /// Each axis's sum of the cell's two other extents.
    pub ring: [f32; 4],
    /// The cost of a traversal step.
    pub traversal: f32,
    /// The cost of a primitive test.
    pub intersect: f32,
    /// The factor of a split with an empty side.
    pub empty_factor: f32,
    /// One over the cell's surface area.
    pub inv_area: f32,
    /// Each axis's position of plane 0.
    pub lo_edge: [f32; 4],
    /// Each axis's distance between planes.
    pub step: [f32; 4],
    /// The factor the counts are scaled by (of a node binned in part).
    pub weight: f32,
    /// The axes whose planes count (the others cost infinity).
    pub valid: [bool; 4],
}

/// The cheapest bin plane of each axis (a lane each), and the cheapest with
/// primitives on both sides, as [`cheapest_bin_planes`] finds them: costs
/// (infinite where there is none), order keys `at`, and whether a side of
/// the cheapest is empty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BinBests {
    /// The cheapest plane's cost, each axis.
    pub any_cost: [f32; 4],
    /// Its order key.
    pub any_at: [f32; 4],
    /// Whether a side of it is empty.
    pub any_empty: [bool; 4],
    /// The cheapest plane's cost with both sides full, each axis.
    pub full_cost: [f32; 4],
    /// Its order key.
    pub full_at: [f32; 4],
}

/// Over min-max bin counters `counts` (eight a bin: its min-bins on x, y,
/// z, an unused one that is zero, its max-bins on x, y, z, an unused one;
/// every count below `2^31`), the planes `at = 1..bins` between bins
/// `at - 1` and `at`, with the min-bins before a plane on its left and the
/// max-bins from it on its right, the counts scaled by `weight`: on each
/// axis the plane costed by `cost` that a loop over the planes in order
/// keeps when it takes a plane only if it costs less (so of equal costs
/// the first), and the cheapest such with both sides full; the planes of
/// an axis not `valid`, or not strictly inside the cell, cost infinity.
/// Planes two at a time with AVX2; `None` when the CPU has none, and the
/// caller costs them its own way. Of a lane with no plane costing less
/// than infinity, the key is 0.
///
/// # Panics
///
/// If `counts` holds fewer than 2 bins or is not a whole number of bins.
#[inline]
pub fn cheapest_bin_planes(counts: &[u32], cost: &BinPlaneCosts) -> Option<BinBests> {
    assert!(counts.len() >= 16 && counts.len().is_multiple_of(8));
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (just detected), the one feature
            // `cheapest_bin_planes_avx2` is compiled for.
            return Some(unsafe { cheapest_bin_planes_avx2(counts, cost) });
        }
    }
    let _ = (counts, cost);
    None
}

/// [`cheapest_bin_planes`] with AVX2: the low half of each register holds
/// the three axes' plane after bin `2k`, the high half the plane after bin
/// `2k + 1`; each half keeps its cheapest, and the halves are merged at
/// the end, of equal costs the lower key.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn cheapest_bin_planes_avx2(counts: &[u32], cost: &BinPlaneCosts) -> BinBests {
    use std::arch::x86_64::{
        __m256, __m256i, _mm256_add_epi32, _mm256_add_ps, _mm256_andnot_ps, _mm256_blendv_ps,
        _mm256_cmp_ps, _mm256_cvtepi32_ps, _mm256_loadu_si256, _mm256_mul_ps,
        _mm256_permute2f128_ps, _mm256_permute2x128_si256, _mm256_set1_ps, _mm256_setzero_ps,
        _mm256_setzero_si256, _mm256_sub_epi32, _CMP_LT_OQ,
    };
    let pair = |v: [f32; 4]| {
        // SAFETY: a transmute between types of 32 bytes whose every bit
        // pattern is valid (eight `f32` lanes, an AVX register).
        unsafe {
            std::mem::transmute::<[f32; 8], __m256>([
                v[0], v[1], v[2], v[3], v[0], v[1], v[2], v[3],
            ])
        }
    };
    // SAFETY: as above.
    let floats = |v: __m256| unsafe { std::mem::transmute::<__m256, [f32; 8]>(v) };
    let row = |bin: usize| {
        let r = &counts[8 * bin..8 * bin + 8];
        // SAFETY: `r` holds eight `u32`, 32 bytes, read unaligned.
        unsafe { _mm256_loadu_si256(r.as_ptr().cast::<__m256i>()) }
    };
    let one = _mm256_set1_ps;
    let costs = Costs8 {
        cmin: pair(cost.cmin),
        cmax: pair(cost.cmax),
        face: pair(cost.face),
        ring: pair(cost.ring),
        traversal: one(cost.traversal),
        intersect: one(cost.intersect),
        empty_factor: one(cost.empty_factor),
        inv_area: one(cost.inv_area),
    };
    let two = one(2.0);
    let (lo_edge, step, weight) = (pair(cost.lo_edge), pair(cost.step), one(cost.weight));
    let valid = pair(
        cost.valid
            .map(|v| if v { f32::from_bits(u32::MAX) } else { 0.0 }),
    );
    let (inf, unit, zero) = (one(f32::INFINITY), one(1.0), _mm256_setzero_ps());
    let bins = counts.len() / 8;
    // Every max-bin, then less those before each plane: the right counts;
    // the min-bins before it: the left counts (the halves of a bin's row).
    let mut right = _mm256_setzero_si256();
    for bin in 0..bins {
        right = _mm256_add_epi32(right, row(bin));
    }
    // [max-bins of all | max-bins of all], and the left counts start at 0.
    let mut right = _mm256_permute2x128_si256::<0x11>(right, right);
    let mut left = _mm256_setzero_si256();
    let (mut any_cost, mut any_at, mut any_empty) = (inf, zero, zero);
    let (mut full_cost, mut full_at) = (inf, zero);
    let planes = bins - 1;
    let mut at = pair([1.0; 4]);
    // The keys of the high half are one more than the low half's.
    at = _mm256_add_ps(at, _mm256_permute2f128_ps::<0x08>(unit, unit));
    let mut k = 0;
    while k < planes {
        // Bins k and k + 1 (or k alone, the last plane being k's).
        let a = row(k);
        let b = if k + 1 < planes {
            row(k + 1)
        } else {
            _mm256_setzero_si256()
        };
        let mins = _mm256_permute2x128_si256::<0x20>(a, b);
        let maxs = _mm256_permute2x128_si256::<0x31>(a, b);
        // [min_k | min_k + min_k+1] and [max_k | max_k + max_k+1].
        let mins = _mm256_add_epi32(mins, _mm256_permute2x128_si256::<0x08>(mins, mins));
        let maxs = _mm256_add_epi32(maxs, _mm256_permute2x128_si256::<0x08>(maxs, maxs));
        let l = _mm256_add_epi32(left, mins);
        let r = _mm256_sub_epi32(right, maxs);
        // The counts after the pair: the high half, in both halves.
        left = _mm256_permute2x128_si256::<0x11>(l, l);
        right = _mm256_permute2x128_si256::<0x11>(r, r);
        let pos = _mm256_add_ps(lo_edge, _mm256_mul_ps(step, at));
        let lf = _mm256_mul_ps(_mm256_cvtepi32_ps(l), weight);
        let rf = _mm256_mul_ps(_mm256_cvtepi32_ps(r), weight);
        let ok = if k + 1 < planes {
            valid
        } else {
            // No plane in the high half: [valid's low half | nothing].
            _mm256_permute2f128_ps::<0x80>(valid, valid)
        };
        let (c, empty) = costs.cost(pos, lf, rf, ok);
        let cheaper = _mm256_cmp_ps::<_CMP_LT_OQ>(c, any_cost);
        any_cost = _mm256_blendv_ps(any_cost, c, cheaper);
        any_at = _mm256_blendv_ps(any_at, at, cheaper);
        any_empty = _mm256_blendv_ps(any_empty, empty, cheaper);
        let cheaper = _mm256_andnot_ps(empty, _mm256_cmp_ps::<_CMP_LT_OQ>(c, full_cost));
        full_cost = _mm256_blendv_ps(full_cost, c, cheaper);
        full_at = _mm256_blendv_ps(full_at, at, cheaper);
        at = _mm256_add_ps(at, two);
        k += 2;
    }
    // The halves merged: the cheaper, of equal costs the lower key (the
    // plane a loop in order meets first).
    let merge = |cost: __m256, key: __m256, empty: __m256| {
        let (c, a, e) = (floats(cost), floats(key), floats(empty));
        let mut out = ([0.0f32; 4], [0.0f32; 4], [false; 4]);
        for lane in 0..4 {
            let high = c[lane + 4] < c[lane]
                || (c[lane + 4] == c[lane] && a[lane + 4] < a[lane] && c[lane].is_finite());
            let k = if high { lane + 4 } else { lane };
            out.0[lane] = c[k];
            out.1[lane] = a[k];
            out.2[lane] = e[k].to_bits() != 0;
        }
        out
    };
    let (any_cost, any_at, any_empty) = merge(any_cost, any_at, any_empty);
    let (full_cost, full_at, _) = merge(full_cost, full_at, zero);
    BinBests {
        any_cost,
        any_at,
        any_empty,
        full_cost,
        full_at,
    }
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

    /// A xorshift generator of numbers below its argument.
    fn below(mut seed: u64) -> impl FnMut(u64) -> u64 {
        move |k| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % k
        }
    }

    /// The bin planes' cheapest, each axis by a loop over its planes in
    /// order that takes a plane only if it costs less.
    fn bins_by_loop(counts: &[u32], c: &BinPlaneCosts) -> BinBests {
        let bins = counts.len() / 8;
        let mut out = BinBests {
            any_cost: [f32::INFINITY; 4],
            any_at: [0.0; 4],
            any_empty: [false; 4],
            full_cost: [f32::INFINITY; 4],
            full_at: [0.0; 4],
        };
        for a in 0..4 {
            let axis = AxisPlaneCost {
                cmin: c.cmin[a],
                cmax: c.cmax[a],
                face: c.face[a],
                ring: c.ring[a],
                traversal: c.traversal,
                intersect: c.intersect,
                empty_factor: c.empty_factor,
                inv_area: c.inv_area,
            };
            let mut right: i32 = (0..bins).map(|b| counts[8 * b + 4 + a] as i32).sum();
            let mut left = 0i32;
            for b in 0..bins - 1 {
                left += counts[8 * b + a] as i32;
                right -= counts[8 * b + 4 + a] as i32;
                let at = (b + 1) as f32;
                let pos = c.lo_edge[a] + c.step[a] * at;
                let (l, r) = (left as f32 * c.weight, right as f32 * c.weight);
                let inside = pos > axis.cmin && pos < axis.cmax;
                let cost = if c.valid[a] && inside {
                    axis.cost(pos, l, r)
                } else {
                    f32::INFINITY
                };
                let empty = l == 0.0 || r == 0.0;
                if cost < out.any_cost[a] {
                    (out.any_cost[a], out.any_at[a], out.any_empty[a]) = (cost, at, empty);
                }
                if !empty && cost < out.full_cost[a] {
                    (out.full_cost[a], out.full_at[a]) = (cost, at);
                }
            }
        }
        out
    }

    #[test]
    fn cheapest_bin_planes_are_the_loops() {
        let mut next = below(0x2545_f491_4f6c_dd1du64);
        let mut checked = 0;
        for trial in 0..3000 {
            let bins = 2 + next(40) as usize;
            // Sparse counts on few bins, so that costs tie and sides empty.
            let mut counts = vec![0u32; 8 * bins];
            for b in 0..bins {
                for a in 0..3 {
                    if next(3) == 0 {
                        counts[8 * b + a] = next(5) as u32;
                        counts[8 * b + 4 + a] = next(5) as u32;
                    }
                }
            }
            let grid = |v: u64| v as f32 * 0.25;
            let cost = BinPlaneCosts {
                cmin: [grid(next(4)), grid(next(4)), grid(next(4)), 0.0],
                cmax: [
                    grid(8 + next(40)),
                    grid(8 + next(40)),
                    grid(8 + next(40)),
                    0.0,
                ],
                face: [
                    grid(1 + next(20)),
                    grid(1 + next(20)),
                    if trial % 40 == 3 {
                        f32::MAX
                    } else {
                        grid(next(20))
                    },
                    0.0,
                ],
                ring: [
                    grid(1 + next(12)),
                    grid(1 + next(12)),
                    grid(1 + next(12)),
                    0.0,
                ],
                traversal: 1.0,
                intersect: 1.5,
                empty_factor: [0.5, 1.0, 0.8][trial % 3],
                inv_area: 1.0 / grid(40 + next(40)),
                lo_edge: [grid(next(8)), grid(next(8)), grid(next(8)), 0.0],
                step: [grid(1 + next(4)), grid(next(4)), grid(1 + next(4)), 0.0],
                weight: [1.0, 1.0, 2.0, 1.5][trial % 4],
                valid: [next(8) != 0, next(8) != 0, next(8) != 0, false],
            };
            if let Some(got) = cheapest_bin_planes(&counts, &cost) {
                let want = bins_by_loop(&counts, &cost);
                // Of a lane with no plane below infinity nothing is chosen.
                let seen = |b: BinBests| {
                    let mut b = b;
                    for a in 0..4 {
                        if !b.any_cost[a].is_finite() {
                            (b.any_at[a], b.any_empty[a]) = (0.0, false);
                        }
                        if !b.full_cost[a].is_finite() {
                            b.full_at[a] = 0.0;
                        }
                    }
                    b
                };
                assert_eq!(seen(got), seen(want), "trial {trial}, {bins} bins");
                checked += 1;
            }
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            assert_eq!(checked, 3000);
        }
        let _ = checked;
    }

    #[test]
    fn cheapest_planes_are_the_loops() {
        let mut next = below(0x9e37_79b9_7f4a_7c15u64);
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
