//! Initial clustering (paper, section 4.1): cut the scene box into `T * k`
//! slabs along one axis, from one set of min-max bins filled in parallel.
//!
//! Each worker bins its slice of primitives into `512 * T` min-bins and
//! max-bins on each axis of the scene box; the per-worker counters are
//! summed. The paper puts the region boundaries at the quantiles of the
//! min-bins along the longest axis (slabs of equal counts). Here they are
//! the planes the SAH picks over the same bins: the cheapest bin boundary
//! of the three axes first, then, on that axis, the cheapest of each side,
//! and so on until there are `T * k` regions. A median plane cuts through
//! the middle of the geometry wherever the SAH would not, and the subtrees
//! below it then make a bigger tree for the same depth budget (on bunny-1M
//! at 2 threads, 890k nodes against 702k at one thread, 1.17x the work);
//! the SAH planes give the tree about the one-thread tree's top, and the
//! task pool evens out regions of unequal size. The slabs' splits become
//! the top levels of the final tree.

use super::prims::{with_source, BoxSource, Boxes};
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

/// Counters a clustering of `bins` bins an axis takes: a min-bin and a
/// max-bin row for each axis.
pub(super) const fn counters(bins: usize) -> usize {
    6 * bins
}

/// Add the min-bins and max-bins of primitives `range` on every axis of
/// `scene` to `counts` ([`counters`]`(bins)` entries: for axis `a`, its
/// min-bins at `2 a * bins`, its max-bins right after). Empty boxes are
/// left out; every other box's min-bin is at most its max-bin.
pub(super) fn bin_slice(
    boxes: Boxes<'_>,
    range: std::ops::Range<usize>,
    scene: &Aabb,
    counts: &mut [u32],
) {
    with_source!(boxes, |b| bin_slice_of(b, range, scene, counts))
}

/// [`bin_slice`] over one source of boxes.
#[inline(always)]
fn bin_slice_of(
    boxes: impl BoxSource,
    range: std::ops::Range<usize>,
    scene: &Aabb,
    counts: &mut [u32],
) {
    let bins = counts.len() / 6;
    let lo_edge = glam::Vec3A::from(scene.min);
    let extent = glam::Vec3A::from(scene.max) - lo_edge;
    // A flat axis (or a NaN extent) bins everything into its first bin.
    let scale = glam::Vec3A::select(
        extent.cmpgt(glam::Vec3A::ZERO),
        bins as f32 / extent,
        glam::Vec3A::ZERO,
    );
    let top = glam::Vec3A::splat((bins - 1) as f32);
    // Clamped into `0..=bins - 1` first, so the one-instruction truncation
    // is the cast's.
    let bin = |x: glam::Vec3A| {
        let b = ((x - lo_edge) * scale).clamp(glam::Vec3A::ZERO, top);
        kdray_runtime::truncate4(b.extend(0.0).to_array()).map(|i| i as usize)
    };
    let rows: &mut [u32] = &mut counts[..6 * bins];
    for i in range {
        let b = &boxes.get(i);
        // An empty box is in no region (its bins would be upside down).
        if b.is_empty() {
            continue;
        }
        let (lo, hi) = (bin(b.lo), bin(b.hi));
        for a in 0..3 {
            rows[2 * a * bins + lo[a]] += 1;
            rows[(2 * a + 1) * bins + hi[a]] += 1;
        }
    }
}

/// One axis's summed bins, with running sums: how many primitives start
/// below (`min < `) and end below (`max < `) each bin boundary.
struct AxisBins<'a> {
    /// `starts[b]`: primitives whose min-bin is below `b` (`b` in
    /// `0..=bins`).
    starts: &'a [u64],
    /// `ends[b]`: primitives whose max-bin is below `b`.
    ends: &'a [u64],
    /// The scene box's lower face on the axis and one bin's width.
    lo_edge: f32,
    step: f32,
    /// The scene box's two other extents' product and sum (for areas).
    face: f64,
    ring: f64,
}

impl AxisBins<'_> {
    /// How many primitives overlap the bins `a..b`: those that start below
    /// `b` less those that end below `a` (which start below `b` too).
    fn count(&self, a: usize, b: usize) -> u64 {
        self.starts[b] - self.ends[a]
    }

    /// The bin boundary strictly inside `a..b` that the SAH likes best for
    /// the slab of bins `a..b`, with primitives on both sides; of equal
    /// costs the lowest. `None` when no boundary has primitives on both
    /// sides.
    fn best(&self, a: usize, b: usize) -> Option<(f64, usize)> {
        let mut best: Option<(f64, usize)> = None;
        for m in a + 1..b {
            let (left, right) = (self.count(a, m), self.count(m, b));
            if left == 0 || right == 0 {
                continue;
            }
            let (wl, wr) = ((m - a) as f64, (b - m) as f64);
            let w = self.step as f64;
            let cost = (self.face + self.ring * wl * w) * left as f64
                + (self.face + self.ring * wr * w) * right as f64;
            if best.is_none_or(|(c, _)| cost < c) {
                best = Some((cost, m));
            }
        }
        best
    }

    /// The planes that cut bins `a..b` into `regions` slabs, lowest first,
    /// into `out`: the cheapest boundary, then the cheapest of each side,
    /// the left side taking half the regions rounded up (as the top levels
    /// over the regions split them, `merge::top_tree`). A side with no
    /// boundary that has primitives on both of its sides stays one region.
    fn planes(&self, a: usize, b: usize, regions: usize, out: &mut Vec<f32>) {
        if regions < 2 {
            return;
        }
        let Some((_, m)) = self.best(a, b) else {
            return;
        };
        let left = regions.div_ceil(2);
        self.planes(a, m, left, out);
        out.push(self.lo_edge + self.step * m as f32);
        self.planes(m, b, regions - left, out);
    }
}

/// Choose up to `regions - 1` planes from summed bins ([`bin_slice`]) over
/// `scene`: on the axis whose best bin boundary has the least SAH cost, the
/// planes of [`AxisBins::planes`], each a bin boundary strictly inside the
/// box with primitives on both of its sides. `sums` is room for the running
/// sums. A degenerate scene gets fewer regions (one when every primitive
/// lies in one bin on every axis).
pub(super) fn choose_planes(
    counts: &[u32],
    scene: &Aabb,
    regions: usize,
    sums: &mut Vec<u64>,
    out: &mut Clusters,
) {
    out.axis = scene.longest_axis();
    out.planes.clear();
    let bins = counts.len() / 6;
    if regions < 2 || bins < 2 {
        return;
    }
    // Running sums: for each axis, starts then ends, `bins + 1` each.
    sums.clear();
    for row in counts.chunks_exact(bins).take(6) {
        let mut total = 0u64;
        sums.push(0);
        for &c in row {
            total += c as u64;
            sums.push(total);
        }
    }
    let e = scene.extent();
    let axis_bins = |a: usize| {
        let (u, v) = match a {
            0 => (e.y, e.z),
            1 => (e.z, e.x),
            _ => (e.x, e.y),
        };
        let row = |r: usize| &sums[r * (bins + 1)..(r + 1) * (bins + 1)];
        AxisBins {
            starts: row(2 * a),
            ends: row(2 * a + 1),
            lo_edge: scene.min[a],
            step: e[a] / bins as f32,
            face: u as f64 * v as f64,
            ring: u as f64 + v as f64,
        }
    };
    let mut best: Option<(f64, usize)> = None;
    for a in 0..3 {
        // A flat axis (or a NaN extent) has no plane to offer.
        if e[a].is_nan() || e[a] <= 0.0 {
            continue;
        }
        if let Some((cost, _)) = axis_bins(a).best(0, bins) {
            if best.is_none_or(|(c, _)| cost < c) {
                best = Some((cost, a));
            }
        }
    }
    let Some((_, axis)) = best else {
        return;
    };
    out.axis = axis;
    axis_bins(axis).planes(0, bins, regions, &mut out.planes);
    // A boundary's position must be strictly inside the box and above the
    // one before (rounding of `lo_edge + step * m` could break either on
    // a tiny box).
    let (lo, hi) = (scene.min[axis], scene.max[axis]);
    let mut last = f32::NEG_INFINITY;
    out.planes.retain(|&p| {
        let keep = p > lo && p < hi && p > last;
        if keep {
            last = p;
        }
        keep
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::prims::PrimBoxes;
    use glam::Vec3;

    /// Boxes from corners, binned into `bins` bins an axis.
    fn binned(boxes: &mut PrimBoxes, corners: &[(Vec3, Vec3)], bins: usize) -> (Aabb, Vec<u32>) {
        let scene = boxes.fill(corners.len(), |i| Aabb::new(corners[i].0, corners[i].1));
        let mut counts = vec![0u32; counters(bins)];
        bin_slice(
            Boxes::Stored(boxes.as_slice()),
            0..corners.len(),
            &scene,
            &mut counts,
        );
        (scene, counts)
    }

    #[test]
    fn bins_count_every_box_once_a_row() {
        let corners: Vec<_> = (0..100)
            .map(|i| {
                let x = i as f32;
                (Vec3::new(x, 0.5 * x, 0.0), Vec3::new(x + 2.0, 0.5 * x, 1.0))
            })
            .collect();
        let mut boxes = PrimBoxes::default();
        let (_, counts) = binned(&mut boxes, &corners, 16);
        for row in counts.chunks_exact(16) {
            assert_eq!(row.iter().sum::<u32>(), 100);
        }
    }

    #[test]
    fn two_regions_split_where_the_sah_is_least() {
        // 900 thin boxes packed in x in [0, 1], 100 spread over [1, 10]: the
        // median plane lies inside the packed part, the SAH's just past it.
        let mut corners = Vec::new();
        for i in 0..900 {
            let x = i as f32 / 900.0;
            corners.push((Vec3::new(x, 0.0, 0.0), Vec3::new(x + 0.001, 1.0, 1.0)));
        }
        for i in 0..100 {
            let x = 1.0 + 9.0 * i as f32 / 100.0;
            corners.push((Vec3::new(x, 0.0, 0.0), Vec3::new(x + 0.001, 1.0, 1.0)));
        }
        let mut boxes = PrimBoxes::default();
        let (scene, counts) = binned(&mut boxes, &corners, 1024);
        let mut c = Clusters::default();
        choose_planes(&counts, &scene, 2, &mut Vec::new(), &mut c);
        assert_eq!((c.axis, c.regions()), (0, 2));
        // The cost of every bin boundary, counted from the boxes directly.
        let step = (scene.max.x - scene.min.x) / 1024.0;
        let cost = |p: f32| {
            let left = corners.iter().filter(|b| b.0.x < p).count() as f64;
            let right = corners.iter().filter(|b| b.1.x > p).count() as f64;
            let (wl, wr) = ((p - scene.min.x) as f64, (scene.max.x - p) as f64);
            (1.0 + 2.0 * wl) * left + (1.0 + 2.0 * wr) * right
        };
        let chosen = cost(c.planes[0]);
        let least = (1..1024)
            .map(|m| cost(scene.min.x + step * m as f32))
            .fold(f64::INFINITY, f64::min);
        // Bin edges and box bounds may differ by a rounding.
        assert!(chosen <= least * 1.001, "{chosen} against {least}");
        assert!(c.planes[0] > 0.9 && c.planes[0] < 1.5, "{:?}", c.planes);
    }

    #[test]
    fn planes_come_on_the_cheapest_axis_in_order() {
        // Boxes spread along z, thin: the planes go on z, increasing.
        let corners: Vec<_> = (0..1000)
            .map(|i| {
                let z = (i as f32 / 1000.0).powi(2) * 10.0;
                (Vec3::new(0.0, 0.0, z), Vec3::new(1.0, 1.0, z + 0.001))
            })
            .collect();
        let mut boxes = PrimBoxes::default();
        let (scene, counts) = binned(&mut boxes, &corners, 2048);
        let mut c = Clusters::default();
        choose_planes(&counts, &scene, 4, &mut Vec::new(), &mut c);
        assert_eq!((c.axis, c.regions()), (2, 4));
        assert!(c.planes.windows(2).all(|w| w[0] < w[1]));
        // Every box is in a region, and every region holds some.
        for j in 0..4 {
            let inside = corners
                .iter()
                .filter(|b| c.contains(j, b.0.z, b.1.z))
                .count();
            assert!(inside > 0, "region {j} is empty");
        }
        assert!(corners
            .iter()
            .all(|b| (0..4).any(|j| c.contains(j, b.0.z, b.1.z))));
    }

    #[test]
    fn empty_boxes_are_not_binned() {
        let mut boxes = PrimBoxes::default();
        let scene = boxes.fill(10, |i| {
            if i % 2 == 0 {
                Aabb::EMPTY
            } else {
                Aabb::new(Vec3::splat(i as f32), Vec3::splat(i as f32 + 0.5))
            }
        });
        let mut counts = vec![0u32; counters(8)];
        bin_slice(Boxes::Stored(boxes.as_slice()), 0..10, &scene, &mut counts);
        for row in counts.chunks_exact(8) {
            assert_eq!(row.iter().sum::<u32>(), 5);
        }
        let mut c = Clusters::default();
        choose_planes(&counts, &scene, 2, &mut Vec::new(), &mut c);
        assert_eq!(c.regions(), 2);
    }

    #[test]
    fn flat_scene_gets_one_region() {
        let mut boxes = PrimBoxes::default();
        let corners = vec![(Vec3::ZERO, Vec3::ZERO); 100];
        let (scene, counts) = binned(&mut boxes, &corners, 32);
        let mut c = Clusters::default();
        choose_planes(&counts, &scene, 4, &mut Vec::new(), &mut c);
        assert_eq!(c.regions(), 1);
    }
}
