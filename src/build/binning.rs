//! Min-max binning and the SAH over bins (paper, sections 3.3 and 3.4).
//!
//! Each axis of the node's geometry box gets two arrays of `bins` counters:
//! a primitive adds one to the min-bin holding its (clipped) lower bound and
//! one to the max-bin holding its upper bound. The number of primitives left
//! of the boundary between bins `i - 1` and `i` is then the prefix sum of
//! the min-bins below `i`, and the number right of it the suffix sum of the
//! max-bins from `i` on, so the SAH at every inner boundary costs one sweep.
//! Adaptive skipping bins only every `l`-th primitive, `l = max(1,
//! floor(log10 N))`, and scales the counts back.

use glam::{Vec3A, Vec4};
use kdray_runtime::{prefetch, truncate4};

use super::prims::{PrimBox, PrimBoxes, PREFETCH_AHEAD};
use super::split::{AxisCost, Best, LaneBest, Params};
use crate::geometry::Aabb;

/// The stride of adaptive skipping for a node of `n` primitives.
#[inline]
pub(super) fn skip_stride(n: usize) -> usize {
    if n < 100 {
        1
    } else {
        (n as f64).log10().floor() as usize
    }
}

/// How many boxes of a node reach one face of its cell on one axis, and
/// how many lie in it: the counts of the plane one ulp inside the face.
struct FaceCounts {
    /// Boxes that reach the face (or pass it): on the face's side of the plane.
    reaching: usize,
    /// Boxes that lie in the face: only on its side.
    lying: usize,
}

impl FaceCounts {
    /// The counts for the face at `face` on axis `a`, the upper one when
    /// `upper`.
    fn of(boxes: &[PrimBox], prims: &[u32], a: usize, face: f32, upper: bool) -> FaceCounts {
        let (mut reaching, mut lying) = (0, 0);
        for &p in prims {
            let b = &boxes[p as usize];
            let (l, h) = (b.lo[a], b.hi[a]);
            let (reach, lie) = if upper {
                (h >= face, l >= face)
            } else {
                (l <= face, h <= face)
            };
            reaching += usize::from(reach);
            lying += usize::from(lie);
        }
        FaceCounts { reaching, lying }
    }
}

/// What binning a node found besides its counts: how many primitives it
/// binned (every `stride`-th), and the least top and greatest bottom corner
/// of their boxes (whether any lies in a face of a cell).
#[derive(Clone, Copy, Debug)]
pub(super) struct Binned {
    binned: usize,
    min_top: Vec3A,
    max_bottom: Vec3A,
}

/// Bin the boxes of `prims` (geometry box `geom`) by min-max binning on all
/// three axes into `counts` (at least `6 * bins` entries), for
/// [`best_of_bins`]. The counts depend on the list and its
/// geometry only, not on the cell, so a cut at an edge of the geometry,
/// whose child has both, can cost the child's planes from them again.
pub(super) fn bin_prims(
    params: &Params,
    boxes: &PrimBoxes,
    prims: &[u32],
    geom: &Aabb,
    counts: &mut [u32],
) -> Binned {
    // The paper's 32 bins with the count known to the compiler: the
    // counters' indices need no bounds checks.
    if params.bins == 32 {
        bin_with::<32>(params, boxes, prims, geom, counts)
    } else {
        bin_with::<0>(params, boxes, prims, geom, counts)
    }
}

/// [`bin_prims`] with `B` bins, or `params.bins` when `B` is 0.
#[inline(always)]
fn bin_with<const B: usize>(
    params: &Params,
    boxes: &PrimBoxes,
    prims: &[u32],
    geom: &Aabb,
    counts: &mut [u32],
) -> Binned {
    let boxes = boxes.as_slice();
    let bins = if B > 0 { B } else { params.bins };
    let counts = &mut counts[..6 * bins];
    counts.fill(0);
    let n = prims.len();
    let stride = if params.skipping { skip_stride(n) } else { 1 };
    // Bin index of a coordinate x on axis a: (x - geom.min) * scale, clamped.
    // Clamping does the clipping to the cell: a box reaching past the
    // geometry box (and so past the cell) lands in the first or last bin.
    let extent = Vec3A::from(geom.max) - Vec3A::from(geom.min);
    let scale = Vec3A::select(
        extent.cmpgt(Vec3A::ZERO),
        Vec3A::splat(bins as f32) / extent,
        Vec3A::ZERO,
    );
    let origin = Vec3A::from(geom.min);
    let top = Vec3A::splat((bins - 1) as f32);
    // In range, so the cast truncates: one conversion of the three lanes.
    let bin = |x: Vec3A| {
        truncate4(
            ((x - origin) * scale)
                .clamp(Vec3A::ZERO, top)
                .extend(0.0)
                .into(),
        )
    };
    // A bin index as the counters take it: in range already (clamped), so
    // with `B` known the `min` only tells the compiler so.
    let at = |i: u32| {
        if B > 0 {
            (i as usize).min(B - 1)
        } else {
            i as usize
        }
    };
    let mut binned = 0usize;
    let (mut min_top, mut max_bottom) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
    let ahead = PREFETCH_AHEAD * stride;
    for (i, &p) in prims.iter().enumerate().step_by(stride) {
        if let Some(&q) = prims.get(i + ahead) {
            prefetch(&boxes[q as usize]);
        }
        let b = &boxes[p as usize];
        binned += 1;
        let (lo, hi) = (bin(b.lo), bin(b.hi));
        // One array, six runs of `bins` counters: minima on x, y, z, then
        // maxima on x, y, z (one base address for the six increments).
        counts[at(lo[0])] += 1;
        counts[bins + at(lo[1])] += 1;
        counts[2 * bins + at(lo[2])] += 1;
        counts[3 * bins + at(hi[0])] += 1;
        counts[4 * bins + at(hi[1])] += 1;
        counts[5 * bins + at(hi[2])] += 1;
        min_top = min_top.min(b.hi);
        max_bottom = max_bottom.max(b.lo);
    }
    Binned {
        binned,
        min_top,
        max_bottom,
    }
}

/// The best split of a node over the counts `counts` and `binned` that
/// [`bin_prims`] found for its list `prims` and geometry `geom`, in `cell`.
/// Returns no valid split when no plane lies strictly inside the cell.
pub(super) fn best_of_bins(
    params: &Params,
    boxes: &PrimBoxes,
    prims: &[u32],
    cell: &Aabb,
    geom: &Aabb,
    counts: &[u32],
    binned: &Binned,
) -> Best {
    let boxes = boxes.as_slice();
    let bins = params.bins;
    let n = prims.len();
    // Whether any binned box lies in a face of the cell (for the planes
    // just inside them).
    let (cmin, cmax) = (Vec3A::from(cell.min), Vec3A::from(cell.max));
    let in_min_face = binned.min_top.cmple(cmin);
    let in_max_face = binned.max_bottom.cmpge(cmax);
    let binned = binned.binned;
    let weight = n as f32 / binned.max(1) as f32;
    let inv_area = 1.0 / cell.surface_area();
    let mut best = Best::NONE;
    for a in 0..3 {
        let cost = AxisCost::new(params, cell, inv_area, a);
        let lo_edge = geom.min[a];
        let hi_edge = geom.max[a];
        // Cut off the empty space on either side of the geometry.
        let flat = hi_edge == lo_edge;
        let left_at_min = if flat { n as f32 } else { 0.0 };
        let right_at_min = if flat { 0.0 } else { n as f32 };
        cost.keep(&mut best, lo_edge, left_at_min, right_at_min);
        cost.keep(&mut best, hi_edge, n as f32, 0.0);
        // Boxes lying in a face of the cell (a floor under objects, say):
        // the plane one ulp inside the face cuts them off, which no bin
        // boundary can (the exact builder has the same candidates). Their
        // counts are exact, from a pass over every primitive: an estimate
        // that missed the few boxes reaching the face would see an empty
        // side and peel the cell one ulp at a time.
        if in_min_face.test(a) {
            let f = FaceCounts::of(boxes, prims, a, cell.min[a], false);
            cost.keep(
                &mut best,
                cell.min[a].next_up(),
                f.reaching as f32,
                (n - f.lying) as f32,
            );
        }
        if in_max_face.test(a) {
            let f = FaceCounts::of(boxes, prims, a, cell.max[a], true);
            cost.keep(
                &mut best,
                cell.max[a].next_down(),
                (n - f.lying) as f32,
                f.reaching as f32,
            );
        }
        if flat {
            continue;
        }
        // SAH at the inner bin boundaries: prefix of min-bins, suffix of max-bins.
        let min_bins = &counts[a * bins..(a + 1) * bins];
        let max_bins = &counts[(3 + a) * bins..(4 + a) * bins];
        let step = (hi_edge - lo_edge) / bins as f32;
        bin_boundaries(&cost, &mut best, min_bins, max_bins, lo_edge, step, weight);
    }
    best
}

/// Keep the best of the planes between bins `i - 1` and `i` (at `lo_edge +
/// step * i`, `i` in `1..bins`) in `best`, with the primitives the min-bins
/// before them and the max-bins after them count, scaled by `weight`: as
/// [`AxisCost::keep`] on each plane in order would, four planes costed side
/// by side ([`LaneBest`]).
fn bin_boundaries(
    cost: &AxisCost,
    best: &mut Best,
    min_bins: &[u32],
    max_bins: &[u32],
    lo_edge: f32,
    step: f32,
    weight: f32,
) {
    let bins = min_bins.len();
    let mut right: u32 = max_bins.iter().sum();
    let mut left: u32 = 0;
    let mut lanes = LaneBest::NONE;
    let (lo4, step4) = (Vec4::splat(lo_edge), Vec4::splat(step));
    // The planes `i..i + 4`: the counts up to them, then the four costed.
    let mut group = |i: usize, m: usize, left: &mut u32, right: &mut u32| {
        let (mut lc, mut rc) = ([0f32; 4], [0f32; 4]);
        for j in 0..m {
            *left += min_bins[i + j - 1];
            *right -= max_bins[i + j - 1];
            (lc[j], rc[j]) = (*left as f32, *right as f32);
        }
        // Exact: plane numbers are below 2^24.
        let at = Vec4::splat(i as f32) + Vec4::new(0.0, 1.0, 2.0, 3.0);
        let pos = lo4 + step4 * at;
        let counts = (Vec4::from(lc) * weight, Vec4::from(rc) * weight);
        let valid = Vec4::splat(m as f32).cmpgt(Vec4::new(0.0, 1.0, 2.0, 3.0));
        lanes.add(cost, at, pos, counts, valid);
    };
    let mut i = 1;
    while i + 4 <= bins {
        group(i, 4, &mut left, &mut right);
        i += 4;
    }
    if i < bins {
        group(i, bins - i, &mut left, &mut right);
    }
    // A plane's position from its number, as the lanes computed it.
    lanes.keep_in(cost, best, |at| lo_edge + step * at);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stride_follows_log10() {
        assert_eq!(skip_stride(1), 1);
        assert_eq!(skip_stride(99), 1);
        assert_eq!(skip_stride(100), 2);
        assert_eq!(skip_stride(999_999), 5);
        assert_eq!(skip_stride(1_000_000), 6);
    }
}
