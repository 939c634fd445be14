//! Initial clustering (paper, section 4.1): cut the scene box into `T * k`
//! slabs of about equal primitive counts along its longest axis, from one
//! set of min-max bins filled in parallel.
//!
//! Each worker bins its slice of primitives into `512 * T` min-bins and
//! max-bins over the scene box's longest axis; the per-worker counters are
//! summed; region boundaries are then put at the quantiles of the summed
//! min-bins (repeated median splits over the same bins give the same planes),
//! each at a bin boundary strictly inside the box. The slabs' splits become
//! the top levels of the final tree.

use super::prims::PrimBoxes;
use crate::geometry::Aabb;

/// The clustering of one frame: the axis, and the plane positions between
/// consecutive regions (strictly increasing, strictly inside the scene box).
#[derive(Clone, Debug, Default)]
pub(super) struct Clusters {
    /// The axis every clustering plane is on.
    pub axis: usize,
    /// `planes[j]` separates region `j` from region `j + 1`.
    pub planes: Vec<f32>,
}

impl Clusters {
    /// How many regions there are.
    pub(super) fn regions(&self) -> usize {
        self.planes.len() + 1
    }

    /// The cell of region `j` within the scene box.
    pub(super) fn cell(&self, scene: &Aabb, j: usize) -> Aabb {
        let mut c = *scene;
        if j > 0 {
            c.min[self.axis] = self.planes[j - 1];
        }
        if j < self.planes.len() {
            c.max[self.axis] = self.planes[j];
        }
        c
    }

    /// True when a primitive with `lo..=hi` on the clustering axis belongs to
    /// region `j`: exactly the primitives the top splits send there (left of
    /// a plane when `lo < p` or it lies in the plane, right when `hi > p`).
    #[inline]
    pub(super) fn contains(&self, j: usize, lo: f32, hi: f32) -> bool {
        let right_of_lower = j == 0 || hi > self.planes[j - 1];
        let left_of_upper = j == self.planes.len() || {
            let p = self.planes[j];
            lo < p || (lo == p && hi == p)
        };
        right_of_lower && left_of_upper
    }
}

/// Add the min-bins and max-bins of primitives `range` along `axis` of
/// `scene` to `counts` (`2 * bins` entries: min-bins then max-bins).
pub(super) fn bin_slice(
    boxes: &PrimBoxes,
    range: std::ops::Range<usize>,
    scene: &Aabb,
    axis: usize,
    counts: &mut [u32],
) {
    let bins = counts.len() / 2;
    let lo_edge = scene.min[axis];
    let extent = scene.max[axis] - lo_edge;
    let scale = if extent > 0.0 {
        bins as f32 / extent
    } else {
        0.0
    };
    let top = (bins - 1) as f32;
    let (min_bins, max_bins) = counts.split_at_mut(bins);
    for b in &boxes.as_slice()[range] {
        let (lo, hi) = (b.lo[axis], b.hi[axis]);
        min_bins[((lo - lo_edge) * scale).clamp(0.0, top) as usize] += 1;
        max_bins[((hi - lo_edge) * scale).clamp(0.0, top) as usize] += 1;
    }
}

/// Choose up to `regions - 1` planes from summed bins over `axis` of
/// `scene`: region boundaries at the quantiles of the min-bin counts, each a
/// bin boundary strictly inside the box; a boundary that would not advance
/// is dropped, so a degenerate scene gets fewer regions.
pub(super) fn choose_planes(
    counts: &[u32],
    scene: &Aabb,
    axis: usize,
    regions: usize,
    out: &mut Clusters,
) {
    out.axis = axis;
    out.planes.clear();
    let bins = counts.len() / 2;
    let extent = scene.max[axis] - scene.min[axis];
    if regions < 2 || extent.is_nan() || extent <= 0.0 || bins < 2 {
        return;
    }
    let total: u64 = counts[..bins].iter().map(|&c| c as u64).sum();
    let step = extent / bins as f32;
    let mut cumulative = 0u64;
    let mut next = 1usize;
    let mut last_boundary = 0usize;
    for (b, &c) in counts[..bins - 1].iter().enumerate() {
        cumulative += c as u64;
        let boundary = b + 1;
        // Place every quantile this bin boundary reaches (once).
        while next < regions && cumulative * regions as u64 >= total * next as u64 {
            if boundary > last_boundary {
                let pos = scene.min[axis] + step * boundary as f32;
                if pos > scene.min[axis]
                    && pos < scene.max[axis]
                    && out.planes.last().is_none_or(|&p| pos > p)
                {
                    out.planes.push(pos);
                    last_boundary = boundary;
                }
            }
            next += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn quantile_planes_balance_counts() {
        let n = 10_000;
        let mut boxes = PrimBoxes::default();
        let scene = boxes.fill(n, |i| {
            let x = (i as f32 / n as f32).powi(2) * 10.0;
            Aabb::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x + 0.001, 1.0, 1.0))
        });
        let mut counts = vec![0u32; 2 * 2048];
        bin_slice(&boxes, 0..n, &scene, 0, &mut counts);
        let mut c = Clusters::default();
        choose_planes(&counts, &scene, 0, 4, &mut c);
        assert_eq!(c.regions(), 4);
        for j in 0..4 {
            let inside = (0..n)
                .filter(|&i| c.contains(j, boxes.get(i).lo.x, boxes.get(i).hi.x))
                .count();
            assert!((2300..2800).contains(&inside), "region {j} has {inside}");
        }
    }

    #[test]
    fn flat_scene_gets_one_region() {
        let mut boxes = PrimBoxes::default();
        let scene = boxes.fill(100, |_| Aabb::new(Vec3::ZERO, Vec3::ZERO));
        let mut counts = vec![0u32; 64];
        bin_slice(&boxes, 0..100, &scene, 0, &mut counts);
        let mut c = Clusters::default();
        choose_planes(&counts, &scene, 0, 4, &mut c);
        assert_eq!(c.regions(), 1);
    }
}
