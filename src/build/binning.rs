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

use super::prims::PrimBoxes;
use super::split::{Params, Split};
use crate::geometry::Aabb;

/// The stride of adaptive skipping for a node of `n` primitives.
#[inline]
pub fn skip_stride(n: usize) -> usize {
    if n < 100 {
        1
    } else {
        (n as f64).log10().floor() as usize
    }
}

/// Find the best split of a node by min-max binning on all three axes.
/// `counts` is scratch of at least `6 * bins` entries. Returns an invalid
/// split when no plane lies strictly inside the cell.
pub fn find_split_binned(
    params: &Params,
    boxes: &PrimBoxes,
    prims: &[u32],
    cell: &Aabb,
    geom: &Aabb,
    counts: &mut [u32],
) -> Split {
    let bins = params.bins;
    let counts = &mut counts[..6 * bins];
    counts.fill(0);
    let n = prims.len();
    let stride = if params.skipping { skip_stride(n) } else { 1 };
    // Scale from geometry coordinates to bin indices, per axis.
    let mut scale = [0.0f32; 3];
    for (a, s) in scale.iter_mut().enumerate() {
        let e = geom.max[a] - geom.min[a];
        *s = if e > 0.0 { bins as f32 / e } else { 0.0 };
    }
    let top = (bins - 1) as f32;
    // Bin the primitives of this node on all three axes.
    let mut binned = 0usize;
    for &p in prims.iter().step_by(stride) {
        let p = p as usize;
        binned += 1;
        for a in 0..3 {
            let lo = boxes.min[a][p].max(cell.min[a]);
            let hi = boxes.max[a][p].min(cell.max[a]);
            let bl = ((lo - geom.min[a]) * scale[a]).clamp(0.0, top) as usize;
            let bh = ((hi - geom.min[a]) * scale[a]).clamp(0.0, top) as usize;
            counts[a * 2 * bins + bl] += 1;
            counts[a * 2 * bins + bins + bh] += 1;
        }
    }
    let weight = n as f32 / binned.max(1) as f32;
    let inv_area = 1.0 / cell.surface_area();
    let mut best = Split::INVALID;
    for a in 0..3 {
        let lo_edge = geom.min[a];
        let hi_edge = geom.max[a];
        // Cut off the empty space on either side of the geometry.
        let flat = hi_edge == lo_edge;
        let left_at_min = if flat { n as f32 } else { 0.0 };
        let right_at_min = if flat { 0.0 } else { n as f32 };
        best.keep_better(params.candidate(cell, inv_area, a, lo_edge, left_at_min, right_at_min));
        best.keep_better(params.candidate(cell, inv_area, a, hi_edge, n as f32, 0.0));
        if flat {
            continue;
        }
        // SAH at the inner bin boundaries: prefix of min-bins, suffix of max-bins.
        let min_bins = &counts[a * 2 * bins..a * 2 * bins + bins];
        let max_bins = &counts[a * 2 * bins + bins..a * 2 * bins + 2 * bins];
        let mut right: u32 = max_bins.iter().sum();
        let mut left: u32 = 0;
        let step = (hi_edge - lo_edge) / bins as f32;
        for i in 1..bins {
            left += min_bins[i - 1];
            right -= max_bins[i - 1];
            let pos = lo_edge + step * i as f32;
            best.keep_better(params.candidate(
                cell,
                inv_area,
                a,
                pos,
                left as f32 * weight,
                right as f32 * weight,
            ));
        }
    }
    best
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
