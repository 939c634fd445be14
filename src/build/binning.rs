//! Min-max binning and the SAH over bins (paper, sections 3.3 and 3.4).
//!
//! Each axis of the node's geometry box gets two sets of `bins` counters
//! (laid out a bin's six in one row, [`BIN_COUNTERS`]): a primitive adds
//! one to the min-bin holding its (clipped) lower bound and
//! one to the max-bin holding its upper bound. The number of primitives left
//! of the boundary between bins `i - 1` and `i` is then the prefix sum of
//! the min-bins below `i`, and the number right of it the suffix sum of the
//! max-bins from `i` on, so the SAH at every inner boundary costs one sweep.
//! Adaptive skipping bins only every `l`-th primitive, `l = max(1,
//! floor(log10 N))`, and scales the counts back.

use glam::{BVec4A, Vec3A, Vec4};
use kdray_runtime::{cheapest_bin_planes, truncate4_shl};

use super::prims::{with_source, BoxSource, Boxes, PREFETCH_AHEAD};
use super::split::{AxesCost, AxisCost, Best, LaneBest, Params};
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
    fn of(boxes: Boxes<'_>, prims: &[u32], a: usize, face: f32, upper: bool) -> FaceCounts {
        let (mut reaching, mut lying) = (0, 0);
        for &p in prims {
            let b = &boxes.get(p as usize);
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

/// Counters a bin has in [`bin_prims`]'s `counts`: its min-bins on x, y and z,
/// one unused, its max-bins on x, y and z, one unused; so a bin's three
/// min-bins (and its three max-bins) load as one vector.
pub(super) const BIN_COUNTERS: usize = 8;
const _: () = assert!(BIN_COUNTERS.is_power_of_two());

/// Bin the boxes of `prims` (geometry box `geom`) by min-max binning on all
/// three axes into `counts` (at least `BIN_COUNTERS * bins` entries), for
/// [`best_of_bins`]. The counts depend on the list and its
/// geometry only, not on the cell, so a cut at an edge of the geometry,
/// whose child has both, can cost the child's planes from them again.
pub(super) fn bin_prims(
    params: &Params,
    boxes: Boxes<'_>,
    prims: &[u32],
    geom: &Aabb,
    counts: &mut [u32],
) -> Binned {
    // The paper's 32 bins with the count known to the compiler: the
    // counters' indices need no bounds checks.
    with_source!(boxes, |b| if params.bins == 32 {
        bin_with::<32>(params, b, prims, geom, counts)
    } else {
        bin_with::<0>(params, b, prims, geom, counts)
    })
}

/// [`bin_prims`] with `B` bins, or `params.bins` when `B` is 0.
#[inline(always)]
fn bin_with<const B: usize>(
    params: &Params,
    boxes: impl BoxSource,
    prims: &[u32],
    geom: &Aabb,
    counts: &mut [u32],
) -> Binned {
    let bins = if B > 0 { B } else { params.bins };
    let counts = &mut counts[..BIN_COUNTERS * bins];
    counts.fill(0);
    let n = prims.len();
    // At most `i32::MAX` binned, so `best_of_bins` may convert the counts
    // as `i32` (a node of fewer primitives is binned as always).
    let stride =
        if params.skipping { skip_stride(n) } else { 1 }.max(n.div_ceil(i32::MAX as usize));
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
    // In range, so the cast truncates: one conversion of the three lanes,
    // then each bin's first counter (times `BIN_COUNTERS`, in the lanes).
    let first_counter = |x: Vec3A| {
        truncate4_shl::<{ BIN_COUNTERS.trailing_zeros() as i32 }>(
            ((x - origin) * scale)
                .clamp(Vec3A::ZERO, top)
                .extend(0.0)
                .into(),
        )
    };
    // A bin's first counter as the counters take it: in range already
    // (clamped), so with `B` known (a power of two) the mask only tells the
    // compiler so.
    const { assert!(B == 0 || B.is_power_of_two()) };
    let at = |i: u32| {
        if B > 0 {
            i as usize & (BIN_COUNTERS * (B - 1))
        } else {
            i as usize
        }
    };
    let mut binned = 0usize;
    let (mut min_top, mut max_bottom) = (Vec3A::INFINITY, Vec3A::NEG_INFINITY);
    let ahead = PREFETCH_AHEAD * stride;
    for (i, &p) in prims.iter().enumerate().step_by(stride) {
        if let Some(&q) = prims.get(i + ahead) {
            boxes.prefetch(q as usize);
        }
        let b = &boxes.get(p as usize);
        binned += 1;
        let (lo, hi) = (first_counter(b.lo), first_counter(b.hi));
        // A bin's row: min-bins on x, y, z at 0..3, max-bins at 4..7.
        counts[at(lo[0])] += 1;
        counts[at(lo[1]) + 1] += 1;
        counts[at(lo[2]) + 2] += 1;
        counts[at(hi[0]) + 4] += 1;
        counts[at(hi[1]) + 5] += 1;
        counts[at(hi[2]) + 6] += 1;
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
///
/// The candidates are offered axis by axis, on each the planes at the
/// geometry's edges and inside the cell's faces, then the inner bin
/// boundaries in order; the bin boundaries of the three axes are costed
/// side by side, one axis a lane ([`AxesCost`], [`LaneBest`]), which keeps
/// on each axis what offering its planes one by one keeps.
pub(super) fn best_of_bins(
    params: &Params,
    boxes: Boxes<'_>,
    prims: &[u32],
    cell: &Aabb,
    geom: &Aabb,
    counts: &[u32],
    binned: &Binned,
) -> Best {
    best_of_bins_by(params, boxes, prims, cell, geom, counts, binned, true)
}

/// [`best_of_bins`], with the bin boundaries costed by the runtime's kernel
/// where the CPU can when `kernel`, else four lanes a plane.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn best_of_bins_by(
    params: &Params,
    boxes: Boxes<'_>,
    prims: &[u32],
    cell: &Aabb,
    geom: &Aabb,
    counts: &[u32],
    binned: &Binned,
    kernel: bool,
) -> Best {
    let bins = params.bins;
    let n = prims.len();
    // Whether any binned box lies in a face of the cell (for the planes
    // just inside them).
    let (cmin, cmax) = (Vec3A::from(cell.min), Vec3A::from(cell.max));
    let in_min_face = binned.min_top.cmple(cmin);
    let in_max_face = binned.max_bottom.cmpge(cmax);
    let weight = n as f32 / binned.binned.max(1) as f32;
    let inv_area = 1.0 / cell.surface_area();
    let (lo_edge, hi_edge) = (geom.min.extend(0.0), geom.max.extend(0.0));
    // An axis on which the geometry is flat has no inner boundaries.
    let flat = lo_edge.cmpeq(hi_edge);
    let step = (hi_edge - lo_edge) / bins as f32;
    let costs = AxesCost::new(params, cell, inv_area);
    let counts = &counts[..BIN_COUNTERS * bins];
    let valid = !flat & BVec4A::new(true, true, true, false);
    // Two planes at a time where the CPU can (the same costs and choices:
    // see `AxesCost::bin_costs`), else one.
    let kept = kernel
        .then(|| cheapest_bin_planes(counts, &costs.bin_costs(lo_edge, step, weight, valid)))
        .flatten();
    let lanes = match kept {
        Some(kept) => LaneBest::from_bins(&kept),
        None => bin_boundaries(&costs, counts, lo_edge, step, weight, valid),
    };
    let mut best = Best::NONE;
    for a in 0..3 {
        let cost = AxisCost::new(params, cell, inv_area, a);
        let (lo_edge, hi_edge) = (geom.min[a], geom.max[a]);
        // Cut off the empty space on either side of the geometry.
        let flat = flat.test(a);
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
        // The inner bin boundaries, after the planes above.
        let step = step[a];
        lanes.keep_axis_in(a, &mut best, |at| lo_edge + step * at);
    }
    best
}

/// The cheapest planes between bins `i - 1` and `i` (at `lo_edge + step *
/// i`, `i` in `1..bins`) of each axis in its lane (of the `valid` ones),
/// with the primitives the min-bins before them and the max-bins after
/// them count, scaled by `weight`; `counts` as [`bin_prims`] lays them out.
#[inline]
fn bin_boundaries(
    cost: &AxesCost,
    counts: &[u32],
    lo_edge: Vec4,
    step: Vec4,
    weight: f32,
    valid: BVec4A,
) -> LaneBest {
    // A bin's three min-bins (`at` 0) or max-bins (`at` 4) and the unused
    // counter after them (zero), as a vector; below `i32::MAX` (see
    // `bin_prims`), so converted as `i32` in one instruction, to the value
    // the `u32` has.
    let row = |bin: &[u32], at: usize| -> [i32; 4] { std::array::from_fn(|k| bin[at + k] as i32) };
    let add = |a: [i32; 4], b: [i32; 4]| -> [i32; 4] { std::array::from_fn(|k| a[k] + b[k]) };
    let sub = |a: [i32; 4], b: [i32; 4]| -> [i32; 4] { std::array::from_fn(|k| a[k] - b[k]) };
    let float = |c: [i32; 4]| Vec4::from_array(c.map(|x| x as f32));
    let mut right = [0i32; 4];
    for bin in counts.chunks_exact(BIN_COUNTERS) {
        right = add(right, row(bin, 4));
    }
    let mut left = [0i32; 4];
    let mut lanes = LaneBest::NONE;
    let mut at = Vec4::ZERO;
    // Plane `i` follows bin `i - 1`; the last bin has no plane after it.
    let planes = counts.len() / BIN_COUNTERS - 1;
    for bin in counts.chunks_exact(BIN_COUNTERS).take(planes) {
        left = add(left, row(bin, 0));
        right = sub(right, row(bin, 4));
        // Exact: plane numbers are below 2^24.
        at += Vec4::ONE;
        let pos = lo_edge + step * at;
        let counts = (float(left) * weight, float(right) * weight);
        let valid = valid & cost.inside4(pos);
        let empty = counts.0.cmpeq(Vec4::ZERO) | counts.1.cmpeq(Vec4::ZERO);
        let c = Vec4::select(valid, cost.cost4(pos, counts, empty), Vec4::INFINITY);
        lanes.add(c, at, empty);
    }
    lanes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::prims::PrimBoxes;
    use crate::build::BuildConfig;
    use glam::Vec3;

    #[test]
    fn stride_follows_log10() {
        assert_eq!(skip_stride(1), 1);
        assert_eq!(skip_stride(99), 1);
        assert_eq!(skip_stride(100), 2);
        assert_eq!(skip_stride(999_999), 5);
        assert_eq!(skip_stride(1_000_000), 6);
    }

    /// [`best_of_bins`] with every candidate offered one by one, in its
    /// order: the reference the lanes are checked against.
    fn best_plane_by_plane(
        params: &Params,
        boxes: Boxes<'_>,
        prims: &[u32],
        cell: &Aabb,
        geom: &Aabb,
        counts: &[u32],
        binned: &Binned,
    ) -> Best {
        let (bins, n) = (params.bins, prims.len());
        let weight = n as f32 / binned.binned.max(1) as f32;
        let inv_area = 1.0 / cell.surface_area();
        let mut best = Best::NONE;
        for a in 0..3 {
            let cost = AxisCost::new(params, cell, inv_area, a);
            let (lo_edge, hi_edge) = (geom.min[a], geom.max[a]);
            let flat = hi_edge == lo_edge;
            let (left_at_min, right_at_min) = if flat { (n, 0) } else { (0, n) };
            cost.keep(&mut best, lo_edge, left_at_min as f32, right_at_min as f32);
            cost.keep(&mut best, hi_edge, n as f32, 0.0);
            if binned.min_top[a] <= cell.min[a] {
                let f = FaceCounts::of(boxes, prims, a, cell.min[a], false);
                let (l, r) = (f.reaching as f32, (n - f.lying) as f32);
                cost.keep(&mut best, cell.min[a].next_up(), l, r);
            }
            if binned.max_bottom[a] >= cell.max[a] {
                let f = FaceCounts::of(boxes, prims, a, cell.max[a], true);
                let (l, r) = ((n - f.lying) as f32, f.reaching as f32);
                cost.keep(&mut best, cell.max[a].next_down(), l, r);
            }
            if flat {
                continue;
            }
            let count = |k: usize, bin: usize| counts[BIN_COUNTERS * bin + k];
            let step = (hi_edge - lo_edge) / bins as f32;
            for i in 1..bins {
                let left: u32 = (0..i).map(|b| count(a, b)).sum();
                let right: u32 = (i..bins).map(|b| count(4 + a, b)).sum();
                let pos = lo_edge + step * i as f32;
                cost.keep(&mut best, pos, left as f32 * weight, right as f32 * weight);
            }
        }
        best
    }

    /// The three axes costed side by side keep what offering every plane
    /// one by one keeps: on coarse boxes (equal costs and empty sides
    /// common), flat geometry, boxes in the cell's faces, skipping, and
    /// bin counts other than the paper's 32.
    #[test]
    fn lanes_keep_what_a_plane_by_plane_pass_keeps() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |m: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % m
        };
        let mut splits = 0;
        for trial in 0..600 {
            let config = BuildConfig {
                bins: [32, 32, 7, 64, 2][trial % 5],
                ..BuildConfig::default()
            };
            let n = [1, 3, 40, 150, 1200][(trial / 5) % 5];
            let params = Params::new(&config, n);
            let flat_axis = (trial % 7 < 3).then_some(trial % 3);
            let coarse = |v: u64| v as f32 / 4.0;
            let mut boxes = PrimBoxes::default();
            boxes.fill(n, |_| {
                let a = Vec3::new(coarse(next(17)), coarse(next(17)), coarse(next(17)));
                let mut b = a + Vec3::new(coarse(next(6)), coarse(next(6)), coarse(next(6)));
                let mut a = a;
                if let Some(f) = flat_axis {
                    a[f] = 1.0;
                    b[f] = 1.0;
                }
                Aabb::new(a, b)
            });
            let prims: Vec<u32> = (0..n as u32).collect();
            let cell = Aabb::new(Vec3::splat(0.5), Vec3::splat(3.5));
            // The geometry: the boxes clipped to the cell, as the splitting
            // pass would find it.
            let geom = prims.iter().fold(Aabb::EMPTY, |g, &p| {
                let b = boxes.get(p as usize).aabb();
                g.union(Aabb::new(b.min.max(cell.min), b.max.min(cell.max)))
            });
            let mut counts = vec![0u32; BIN_COUNTERS * params.bins];
            let boxes = Boxes::Stored(boxes.as_slice());
            let binned = bin_prims(&params, boxes, &prims, &geom, &mut counts);
            let lanes = best_of_bins(&params, boxes, &prims, &cell, &geom, &counts, &binned);
            let one_by_one =
                best_plane_by_plane(&params, boxes, &prims, &cell, &geom, &counts, &binned);
            assert_eq!(lanes, one_by_one, "trial {trial}");
            // The four-lane path, which runs where the CPU has no AVX2.
            let fours = best_of_bins_by(
                &params, boxes, &prims, &cell, &geom, &counts, &binned, false,
            );
            assert_eq!(fours, one_by_one, "trial {trial}, four lanes");
            splits += usize::from(lanes.full.is_valid());
        }
        assert!(splits > 300, "{splits}");
    }
}
