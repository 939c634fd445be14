//! The direct builder of the smallest nodes: in a node of at most
//! [`DIRECT_MAX`] primitives every candidate plane's sides are counted
//! directly, eight (or four) planes a compare against each box in turn
//! ([`count_sides`]), with no sort, no event list and no branch on the
//! data; the children's boxes are the node's clipped to the child cells.
//!
//! It builds exactly the tree of the event builder of `small.rs` (and so of
//! sweeping every node afresh): the same candidates (every clipped box
//! boundary strictly inside the cell, and a plane one ulp inside a face
//! where boxes lie flat in it), the same counts (left when `lo < pos` or
//! the box lies in the plane, right when `hi > pos`), the same cost in the
//! same operations, and of equal costs the one the sweep meets first: the
//! lower axis, then the face plane at the cell's low end, then the lower
//! position, then the face plane at the high end. Leaves list their
//! primitives in increasing order, as the node's boxes are kept in the
//! order of the list the small subtree started from.

use std::hint::select_unpredictable;

use glam::{BVec4A, Vec3A, Vec4};
use kdray_runtime::{cheapest_planes, count_sides, CheapestPlane, Splat8};

use super::prims::PrimBox;
use super::split::{box_sides, lane, AxesCost, AxisCost, Best, Params, Split};
use super::subtree::{Spawn, Subtree};
use crate::geometry::Aabb;
use crate::kdtree::{Node, MAX_DEPTH};
use crate::Error;

/// The most primitives a node the direct builder splits may hold: the
/// planes of a node are counted against every box, `O(n^2)` a node, which
/// at this size costs less than sorting and sweeping events.
pub(super) const DIRECT_MAX: usize = 32;

/// Room for the candidate planes of one axis: two a box, in whole eights,
/// rounded up to a power of two (indices masked with [`PLANE_MASK`]).
const CANDIDATES: usize = (2 * DIRECT_MAX + 8).next_power_of_two();

/// Masks an index below [`CANDIDATES`] into range.
const PLANE_MASK: usize = CANDIDATES - 1;

/// The boxes of one node with their primitives, in the order of the list
/// the small subtree started from. The boxes are clipped to the cell of
/// the small subtree's root, not to the node's own: for a plane strictly
/// inside the node's cell a box is on the same sides, its bounds inside the
/// cell are the same candidates, and it lies in a face of the cell when
/// its bound reaches the face, clipped or not (every box of a node reaches
/// its cell: a child gets the boxes on its side of the plane). So a child
/// is its parent's boxes copied, with nothing to clip.
#[derive(Clone, Copy, Debug)]
struct Slab {
    boxes: [PrimBox; DIRECT_MAX],
    /// Each box's lowest position a plane must reach to have it on its
    /// left, on each axis: its lower bound when it is flat on the axis,
    /// else the next float above (`pos >= from` is `lo < pos`, or for a
    /// flat box `lo <= pos`).
    from: [Vec3A; DIRECT_MAX],
    ids: [u32; DIRECT_MAX],
}

impl Default for Slab {
    fn default() -> Self {
        Slab {
            boxes: [PrimBox::default(); DIRECT_MAX],
            from: [Vec3A::ZERO; DIRECT_MAX],
            ids: [0; DIRECT_MAX],
        }
    }
}

/// The direct builder's memory, kept between frames: one slab a level of a
/// path down a small subtree (a left child gets the slab above its
/// parent's, a right child its parent's own), and one axis's planes and
/// boxes laid out for the count.
#[derive(Debug)]
pub(super) struct DirectScratch {
    slabs: Vec<Slab>,
    /// Candidate positions; unused lanes at infinity, outside every cell.
    planes: [f32; CANDIDATES],
    /// Each box's `from` on the axis (see [`Slab::from`]), broadcast.
    left_from: [Splat8; DIRECT_MAX],
    /// Each box's upper bound, broadcast (`pos < hi`: it is on the right).
    right_below: [Splat8; DIRECT_MAX],
    /// Each plane's boxes on the left and on the right.
    left: [f32; CANDIDATES],
    right: [f32; CANDIDATES],
}

impl Default for DirectScratch {
    fn default() -> Self {
        DirectScratch {
            slabs: Vec::new(),
            planes: [f32::INFINITY; CANDIDATES],
            left_from: [Splat8::default(); DIRECT_MAX],
            right_below: [Splat8::default(); DIRECT_MAX],
            left: [0.0; CANDIDATES],
            right: [0.0; CANDIDATES],
        }
    }
}

impl DirectScratch {
    /// Room for every level of the deepest small subtree.
    pub(super) fn reserve(&mut self) {
        if self.slabs.len() < MAX_DEPTH + 2 {
            self.slabs.resize(MAX_DEPTH + 2, Slab::default());
        }
    }

    /// Heap bytes held.
    pub(super) fn capacity_bytes(&self) -> usize {
        self.slabs.capacity() * std::mem::size_of::<Slab>()
    }

    /// Start a node in slab 0: no boxes yet.
    pub(super) fn root(&mut self) -> RootWriter<'_> {
        RootWriter {
            slab: &mut self.slabs[0],
            len: 0,
        }
    }

    /// The best split of the node in slab `slot`, of `n` boxes in `cell`.
    fn find_split(&mut self, params: &Params, cell: &Aabb, slot: usize, n: usize) -> Best {
        let inv_area = 1.0 / cell.surface_area();
        let mut best = Best::NONE;
        self.axis_best::<0>(params, cell, inv_area, slot, n, &mut best);
        self.axis_best::<1>(params, cell, inv_area, slot, n, &mut best);
        self.axis_best::<2>(params, cell, inv_area, slot, n, &mut best);
        best
    }

    /// The planes of axis `A`, kept in `best` as the sweep would keep them.
    fn axis_best<const A: usize>(
        &mut self,
        params: &Params,
        cell: &Aabb,
        inv_area: f32,
        slot: usize,
        n: usize,
        best: &mut Best,
    ) {
        let (cmin, cmax) = (cell.min[A], cell.max[A]);
        let slab = &self.slabs[slot];
        let boxes = &slab.boxes[..n];
        // The lowest top and the highest bottom: whether a box lies flat
        // in a face of the cell.
        let (mut low_top, mut high_bottom) = (f32::INFINITY, f32::NEG_INFINITY);
        // The candidates: every bound above the cell's bottom, each box's
        // top only where it is not its bottom and is below the cell's top
        // (the cost drops those outside the cell), written in turn, kept
        // by moving on. At most `2 * DIRECT_MAX` of them: the index mask
        // only tells the compiler so.
        let mut planes = 0;
        for ((i, b), from) in boxes.iter().enumerate().zip(&slab.from) {
            let (lo, hi) = (lane::<A>(b.lo), lane::<A>(b.hi));
            self.planes[planes & PLANE_MASK] = lo;
            planes += usize::from(lo > cmin);
            self.planes[planes & PLANE_MASK] = hi;
            planes += usize::from((hi > lo) & (hi < cmax));
            self.left_from[i] = Splat8::new(lane::<A>(*from));
            self.right_below[i] = Splat8::new(hi);
            low_top = if hi < low_top { hi } else { low_top };
            high_bottom = if lo > high_bottom { lo } else { high_bottom };
        }
        // Whole eights to count, whole fours to cost.
        let (eights, fours) = (planes.div_ceil(8) * 8, planes.div_ceil(4) * 4);
        self.planes[planes..eights].fill(f32::INFINITY);
        let n32 = n as u32;
        let axis_cost = AxisCost::new(params, cell, inv_area, A);
        // The boxes whose bounds, clipped to the cell, are at its lower
        // (upper) face: at or below (above) it, unclipped.
        let at_face = |reaches: fn(f32, f32) -> bool, face: f32| {
            boxes.iter().fold((0u32, 0u32), |(l, h), b| {
                (
                    l + u32::from(reaches(lane::<A>(b.lo), face)),
                    h + u32::from(reaches(lane::<A>(b.hi), face)),
                )
            })
        };
        // Boxes flat in the lower face (a box whose top is there lies in
        // it): the plane one ulp inside cuts them off. The sweep meets it
        // first on the axis.
        if low_top <= cmin {
            let (lo_at_min, hi_at_min) = at_face(|x, face| x <= face, cmin);
            axis_cost.keep_better(best, cmin.next_up(), lo_at_min, n32 - hi_at_min);
        }
        // Whole fours of boxes, the rest reached by no plane and under
        // none: the count's loop then has no remainder.
        let boxes4 = n.div_ceil(4) * 4;
        self.left_from[n..boxes4].fill(Splat8::new(f32::INFINITY));
        self.right_below[n..boxes4].fill(Splat8::new(f32::NEG_INFINITY));
        // Counted and costed eight planes at a time where the CPU can
        // (the same costs: see `AxisCost::plane_cost`), the counts kept in
        // registers; else counted, then costed four at a time.
        let cheapest = cheapest_planes(
            &self.planes[..eights],
            &self.left_from[..boxes4],
            &self.right_below[..boxes4],
            &axis_cost.plane_cost(),
        );
        if let Some(kept) = cheapest {
            keep_cheapest(A, kept, best);
        } else {
            let cost = AxesCost::on_axis(params, cell, inv_area, A);
            count_sides(
                &self.planes[..eights],
                &self.left_from[..boxes4],
                &self.right_below[..boxes4],
                &mut self.left,
                &mut self.right,
            );
            cost_fours::<A>(&cost, &self.planes[..fours], &self.left, &self.right, best);
        }
        // Boxes flat in the upper face, met last.
        if high_bottom >= cmax {
            let (lo_at_max, hi_at_max) = at_face(|x, face| x >= face, cmax);
            axis_cost.keep_better(best, cmax.next_down(), n32 - lo_at_max, hi_at_max);
        }
    }
}

/// Keep the cheapest planes on `axis` the kernel found (the cheapest, and
/// the cheapest with both sides full) in `best` where they cost less.
fn keep_cheapest(axis: usize, (any, full): (CheapestPlane, CheapestPlane), best: &mut Best) {
    if any.cost < best.any.cost {
        best.any = Split {
            axis,
            pos: any.pos,
            cost: any.cost,
            empty: any.empty,
        };
    }
    if full.cost < best.full.cost {
        best.full = Split {
            axis,
            pos: full.pos,
            cost: full.cost,
            empty: false,
        };
    }
}

/// The planes of axis `A` of `planes` (whole fours), with the counts
/// `left` and `right` of [`count_sides`], costed four at a time and kept
/// in `best` as the sweep would keep them: where the CPU has no AVX2 for
/// [`cheapest_planes`].
fn cost_fours<const A: usize>(
    cost: &AxesCost,
    planes: &[f32],
    left: &[f32],
    right: &[f32],
    best: &mut Best,
) {
    let mut lanes = TieBest::NONE;
    let counts = left.chunks_exact(4).zip(right.chunks_exact(4));
    for (four, (left, right)) in planes.chunks_exact(4).zip(counts) {
        let pos = Vec4::from_slice(four);
        let (left, right) = (Vec4::from_slice(left), Vec4::from_slice(right));
        let empty = left.cmpeq(Vec4::ZERO) | right.cmpeq(Vec4::ZERO);
        let c = Vec4::select(
            cost.inside4(pos),
            cost.cost4(pos, (left, right), empty),
            Vec4::INFINITY,
        );
        lanes.add(c, pos, empty);
    }
    lanes.keep_in(A, best);
}

/// Fills slab 0 with a small subtree's root.
pub(super) struct RootWriter<'a> {
    slab: &'a mut Slab,
    len: usize,
}

impl RootWriter<'_> {
    /// Add primitive `id`'s box, clipped to the cell already; boxes come in
    /// increasing order of `id`, at most [`DIRECT_MAX`] of them.
    #[inline]
    pub(super) fn push(&mut self, id: u32, b: PrimBox) {
        // Positions as the sweep's events give them back: -0 as +0.
        self.slab.boxes[self.len] = PrimBox {
            lo: b.lo + Vec3A::ZERO,
            hi: b.hi + Vec3A::ZERO,
        };
        self.slab.ids[self.len] = id;
        self.len += 1;
    }

    /// Set one bound on `axis` of the box at `i` (a box's bounds may come
    /// one by one, after every box was pushed).
    #[inline]
    pub(super) fn set(&mut self, i: usize, axis: usize, lo: Option<f32>, hi: Option<f32>) {
        let b = &mut self.slab.boxes[i];
        if let Some(lo) = lo {
            b.lo[axis] = lo + 0.0;
        }
        if let Some(hi) = hi {
            b.hi[axis] = hi + 0.0;
        }
    }

    /// The boxes pushed.
    pub(super) fn len(&self) -> usize {
        self.len
    }
}

/// The next float above `x`, for finite `x` (the bit pattern one step
/// away from zero above zero, towards it below; `f32::next_up` without
/// its branches for infinities and NaN).
#[inline(always)]
fn above(x: f32) -> f32 {
    let bits = (x + 0.0).to_bits();
    f32::from_bits(bits.wrapping_add(((bits as i32 >> 31) as u32) | 1))
}

/// The cheapest planes of one axis, four lanes of planes met in no
/// particular order: each lane keeps its cheapest plane and its cheapest
/// with both sides full, of equal costs the lowest position (the one a
/// sweep in increasing order meets first).
#[derive(Clone, Copy, Debug)]
struct TieBest {
    any_cost: Vec4,
    any_pos: Vec4,
    any_empty: BVec4A,
    full_cost: Vec4,
    full_pos: Vec4,
}

impl TieBest {
    const NONE: TieBest = TieBest {
        any_cost: Vec4::INFINITY,
        any_pos: Vec4::INFINITY,
        any_empty: BVec4A::FALSE,
        full_cost: Vec4::INFINITY,
        full_pos: Vec4::INFINITY,
    };

    /// Offer four planes at `pos` of costs `c` (infinite where there is no
    /// valid plane), `empty` where a side has no primitives.
    #[inline]
    fn add(&mut self, c: Vec4, pos: Vec4, empty: BVec4A) {
        // Where the plane is cheaper, or as cheap and lower, than `cost`
        // at `at`.
        let before = |cost: Vec4, at: Vec4| c.cmplt(cost) | (c.cmpeq(cost) & pos.cmplt(at));
        let better = before(self.any_cost, self.any_pos);
        self.any_cost = Vec4::select(better, c, self.any_cost);
        self.any_pos = Vec4::select(better, pos, self.any_pos);
        self.any_empty = (better & empty) | (!better & self.any_empty);
        let better = before(self.full_cost, self.full_pos) & !empty;
        self.full_cost = Vec4::select(better, c, self.full_cost);
        self.full_pos = Vec4::select(better, pos, self.full_pos);
    }

    /// Keep the lanes' cheapest planes, planes on `axis`, in `best`, as if
    /// they had been offered to it in increasing order of position.
    #[inline]
    fn keep_in(&self, axis: usize, best: &mut Best) {
        // The cheapest of the lanes and, of equal costs, the lowest: found
        // by horizontal minimums, with no branch. Lanes of one cost and one
        // position hold the same plane (the counts are the position's).
        let first = |cost: Vec4, pos: Vec4| {
            let cheapest = cost.min_element();
            let lowest =
                Vec4::select(cost.cmpeq(Vec4::splat(cheapest)), pos, Vec4::INFINITY).min_element();
            (cheapest, lowest)
        };
        let (cost, pos) = first(self.any_cost, self.any_pos);
        if cost < best.any.cost {
            let lane =
                self.any_cost.cmpeq(Vec4::splat(cost)) & self.any_pos.cmpeq(Vec4::splat(pos));
            best.any = Split {
                axis,
                pos,
                cost,
                empty: (lane & self.any_empty).any(),
            };
        }
        let (cost, pos) = first(self.full_cost, self.full_pos);
        if cost < best.full.cost {
            best.full = Split {
                axis,
                pos,
                cost,
                empty: false,
            };
        }
    }
}

/// The children's counts of a split, the left boxes' highest top and the
/// right boxes' lowest bottom on its axis (clipped at the plane), and
/// whether a straddler went to one side only.
#[derive(Clone, Copy, Debug)]
struct Tally {
    left: usize,
    right: usize,
    left_top: f32,
    right_bottom: f32,
    culled: bool,
}

impl Tally {
    const NONE: Tally = Tally {
        left: 0,
        right: 0,
        left_top: f32::NEG_INFINITY,
        right_bottom: f32::INFINITY,
        culled: false,
    };

    /// Count a box of bounds `lo..hi` on the axis going to the sides given.
    #[inline(always)]
    fn add(&mut self, lo: f32, hi: f32, pos: f32, (left, right): (bool, bool)) {
        self.left += usize::from(left);
        self.right += usize::from(right);
        // Selects, not branches: the sides follow no pattern.
        let top = select_unpredictable(left, hi.min(pos), f32::NEG_INFINITY);
        let bottom = select_unpredictable(right, lo.max(pos), f32::INFINITY);
        self.left_top = if top > self.left_top {
            top
        } else {
            self.left_top
        };
        self.right_bottom = if bottom < self.right_bottom {
            bottom
        } else {
            self.right_bottom
        };
    }
}

/// The [`Tally`] of the `n` boxes of `slab` against the plane at `pos` on
/// axis `A` of `cell` (see [`box_sides`]), the slab left as it is.
#[inline(always)]
fn tally<const A: usize>(
    slab: &Slab,
    n: usize,
    cell: &Aabb,
    pos: f32,
    tris: Option<&[[glam::Vec3; 3]]>,
) -> Tally {
    let mut tally = Tally::NONE;
    for (b, &id) in slab.boxes[..n].iter().zip(&slab.ids) {
        let goes = box_sides::<A>(b, id, cell, pos, tris, &mut tally.culled);
        tally.add(lane::<A>(b.lo), lane::<A>(b.hi), pos, goes);
    }
    tally
}

/// [`tally`], writing the children as it goes: the boxes going left to
/// `left` from its start, those going right over `slab` from its start (a
/// box is read before any write reaches it), each box as it is (see
/// [`Slab`]).
#[inline(always)]
fn classify_into<const A: usize>(
    slab: &mut Slab,
    left: &mut Slab,
    n: usize,
    cell: &Aabb,
    pos: f32,
    tris: Option<&[[glam::Vec3; 3]]>,
) -> Tally {
    let mut tally = Tally::NONE;
    for i in 0..n {
        let (b, from, id) = (slab.boxes[i], slab.from[i], slab.ids[i]);
        let goes = box_sides::<A>(&b, id, cell, pos, tris, &mut tally.culled);
        // Written on both sides always, kept where the box goes: no
        // branch on the side.
        let (l, r) = (tally.left, tally.right);
        (left.boxes[l], left.from[l], left.ids[l]) = (b, from, id);
        (slab.boxes[r], slab.from[r], slab.ids[r]) = (b, from, id);
        tally.add(lane::<A>(b.lo), lane::<A>(b.hi), pos, goes);
    }
    tally
}

impl<S: Spawn> Subtree<'_, S> {
    /// Build the subtree of the `n` boxes written to slab 0 (see
    /// [`DirectScratch::root`]), clipped to `cell`, at `depth` with
    /// reference growth `dup`.
    pub(super) fn direct_root(
        &mut self,
        cell: Aabb,
        n: usize,
        depth: usize,
        dup: f32,
    ) -> Result<(), Error> {
        let slab = &mut self.ws.direct.slabs[0];
        // Every box reaches the cell (see `Slab`): clipped to it, none is
        // empty.
        debug_assert!(slab.boxes[..n].iter().all(|b| !b.is_empty()));
        for (b, from) in slab.boxes[..n].iter().zip(&mut slab.from) {
            let lane = |a: usize| {
                let (lo, hi) = (b.lo[a], b.hi[a]);
                if lo == hi {
                    lo
                } else {
                    above(lo)
                }
            };
            *from = Vec3A::new(lane(0), lane(1), lane(2));
        }
        self.direct_node(0, cell, n, depth, dup)
    }

    /// Build the subtree of the node whose boxes are in slab `slot`: `n`
    /// of them, reaching `cell`, at `depth` with reference growth `dup`.
    fn direct_node(
        &mut self,
        slot: usize,
        cell: Aabb,
        n: usize,
        depth: usize,
        dup: f32,
    ) -> Result<(), Error> {
        let params = self.params;
        if n <= params.max_leaf_prims || depth >= params.max_depth {
            return self.direct_leaf(slot, n);
        }
        let direct = &mut self.ws.direct;
        let Some(split) = direct.find_split(params, &cell, slot, n).choose(params, n) else {
            return self.direct_leaf(slot, n);
        };
        let (axis, mut pos) = (split.axis, split.pos);
        // Classify, as the splitting pass does, and write the children: the
        // left one in the next slab, the right one over this one. Where the
        // split might take the path's reference growth past its bound (`2
        // dup` above it), which makes a leaf of this slab, the sides are
        // counted first, the slab left as it is.
        let tris = self.input.tris();
        let (below, above) = direct.slabs.split_at_mut(slot + 1);
        let (slab, left_slab) = (&mut below[slot], &mut above[0]);
        if dup * 2.0 > params.max_duplication {
            let counted = match axis {
                0 => tally::<0>(slab, n, &cell, pos, tris),
                1 => tally::<1>(slab, n, &cell, pos, tris),
                _ => tally::<2>(slab, n, &cell, pos, tris),
            };
            if params.grown_duplication(dup, n, counted.left + counted.right)
                > params.max_duplication
            {
                return self.direct_leaf(slot, n);
            }
        }
        let tally = match axis {
            0 => classify_into::<0>(slab, left_slab, n, &cell, pos, tris),
            1 => classify_into::<1>(slab, left_slab, n, &cell, pos, tris),
            _ => classify_into::<2>(slab, left_slab, n, &cell, pos, tris),
        };
        let (nl, nr) = (tally.left, tally.right);
        // Within the bound: checked above, or children of at most twice the
        // references cannot pass it when `2 dup` is within it.
        let child_dup = params.grown_duplication(dup, n, nl + nr);
        debug_assert!(child_dup <= params.max_duplication);
        // Move the plane into the empty space between the children, to the
        // end with the lower SAH (not when a straddler went to one side
        // only).
        if !tally.culled {
            let inv_area = 1.0 / cell.surface_area();
            pos = params.plane_in_gap(
                &cell,
                inv_area,
                axis,
                pos,
                (nl, nr),
                (tally.left_top, tally.right_bottom),
            );
        }
        let me = self.push_node(Node::leaf(0, 0))?;
        let (left_cell, right_cell) = cell.split(axis, pos);
        self.direct_node(slot + 1, left_cell, nl, depth + 1, child_dup)?;
        let right_index = self.local_node_count();
        // A child of no primitive is an empty leaf.
        *self.ws.nodes.get_mut(self.node_base + me) =
            Node::inner(axis, pos, right_index as u32).with_empty_children([nl == 0, nr == 0]);
        self.direct_node(slot, right_cell, nr, depth + 1, child_dup)
    }

    /// A leaf of the `n` primitives of slab `slot`.
    fn direct_leaf(&mut self, slot: usize, n: usize) -> Result<(), Error> {
        let offset = self.ws.leaf_prims.len() - self.prim_base;
        let ids = &self.ws.direct.slabs[slot].ids[..n];
        debug_assert!(ids.is_sorted());
        self.ws.leaf_prims.extend_from_slice(ids);
        self.push_leaf(offset, n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::memory::MemoryMeter;
    use crate::build::prims::Input;
    use crate::build::subtree::{NoSpawn, Workspace};
    use crate::build::BuildConfig;
    use glam::Vec3;

    /// The nodes and leaf references of the small subtree over every
    /// triangle of `tris` in `cell`, built with the direct builder for
    /// nodes of at most `direct_max` primitives and the event builder above.
    fn small_tree(
        tris: &[[Vec3; 3]],
        cell: Aabb,
        sweep_threshold: usize,
        direct_max: usize,
    ) -> (Vec<Node>, Vec<u32>) {
        let config = BuildConfig {
            sweep_threshold,
            ..BuildConfig::default()
        };
        let mut params = Params::new(&config, tris.len());
        params.direct_max = direct_max;
        let mut ws = Workspace::default();
        ws.reset(config.bins, sweep_threshold, [tris.len(), 6 * tris.len()])
            .unwrap();
        let span = ws.lists.alloc(tris.len());
        for (i, p) in ws.lists.get_mut(span).iter_mut().enumerate() {
            *p = i as u32;
        }
        let meter = MemoryMeter::new(None);
        let mut sub = Subtree {
            params: &params,
            input: Input::triangles(tris),
            ws: &mut ws,
            spawn: NoSpawn,
            node_base: 0,
            prim_base: 0,
            memory: crate::build::memory::Charged::new(&meter, 0).unwrap(),
            visits: 0,
            big_visits: 0,
            kept_bins: None,
        };
        sub.build_small(cell, span, 0, 1.0).unwrap();
        (
            ws.nodes.iter().copied().collect(),
            ws.leaf_prims.iter().copied().collect(),
        )
    }

    /// Triangles with their corners on a coarse grid, so that boxes share
    /// bounds, lie flat, lie in the cell's faces and stick out of it.
    fn grid_triangles(seed: &mut u64, n: usize) -> Vec<[Vec3; 3]> {
        let mut next = || {
            *seed ^= *seed << 13;
            *seed ^= *seed >> 7;
            *seed ^= *seed << 17;
            *seed
        };
        (0..n)
            .map(|_| {
                let corner = |r: u64| {
                    Vec3::new(
                        (r % 9) as f32 * 0.25 - 0.25,
                        ((r >> 8) % 9) as f32 * 0.25 - 0.25,
                        ((r >> 16) % 9) as f32 * 0.25 - 0.25,
                    )
                };
                let a = corner(next());
                let r = next();
                // Some flat on an axis, some degenerate to a segment.
                let b = match r % 5 {
                    0 => Vec3::new(a.x, corner(r).y, corner(r).z),
                    1 => a,
                    _ => corner(r),
                };
                [a, b, corner(next())]
            })
            .collect()
    }

    /// The plane kernel (AVX2, where the CPU has it) keeps the planes the
    /// count and the costs four at a time keep, the machine's other path:
    /// on planes and boxes of a coarse grid, ties and empty sides included.
    #[test]
    fn the_plane_kernel_keeps_the_fours_planes() {
        let mut seed = 0x6c8e_9cf5_7093_2b31u64;
        let mut next = move |k: u64| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed % k
        };
        let params = Params::new(&BuildConfig::default(), 1000);
        let mut kernel_ran = 0;
        for trial in 0..2000 {
            let grid = |v: u64| v as f32 * 0.25;
            let lo = Vec3::new(grid(next(4)), grid(next(4)), grid(next(4)));
            let cell = Aabb::new(
                lo,
                lo + Vec3::new(grid(1 + next(16)), grid(1 + next(16)), grid(1 + next(16))),
            );
            let inv_area = 1.0 / cell.surface_area();
            let n = 1 + next(DIRECT_MAX as u64) as usize;
            let boxes: Vec<(f32, f32)> = (0..n)
                .map(|_| {
                    let b = grid(next(24));
                    (b, b + grid(next(6)))
                })
                .collect();
            let mut planes = [f32::INFINITY; CANDIDATES];
            for (k, &(b, t)) in boxes.iter().enumerate() {
                (planes[2 * k], planes[2 * k + 1]) = (b, t);
            }
            let eights = (2 * n).div_ceil(8) * 8;
            let boxes4 = n.div_ceil(4) * 4;
            let mut from = vec![Splat8::new(f32::INFINITY); boxes4];
            let mut below = vec![Splat8::new(f32::NEG_INFINITY); boxes4];
            for (k, &(b, t)) in boxes.iter().enumerate() {
                from[k] = Splat8::new(if b == t { b } else { above(b) });
                below[k] = Splat8::new(t);
            }
            let axis = trial % 3;
            let mut one = |a: usize| -> Best {
                let mut best = Best::NONE;
                let cost = AxisCost::new(&params, &cell, inv_area, a).plane_cost();
                if let Some(kept) = cheapest_planes(&planes[..eights], &from, &below, &cost) {
                    kernel_ran += 1;
                    keep_cheapest(a, kept, &mut best);
                }
                best
            };
            let fours = |a: usize| -> Best {
                let mut best = Best::NONE;
                let (mut left, mut right) = ([0.0; CANDIDATES], [0.0; CANDIDATES]);
                count_sides(&planes[..eights], &from, &below, &mut left, &mut right);
                let cost = AxesCost::on_axis(&params, &cell, inv_area, a);
                let fours = (2 * n).div_ceil(4) * 4;
                match a {
                    0 => cost_fours::<0>(&cost, &planes[..fours], &left, &right, &mut best),
                    1 => cost_fours::<1>(&cost, &planes[..fours], &left, &right, &mut best),
                    _ => cost_fours::<2>(&cost, &planes[..fours], &left, &right, &mut best),
                }
                best
            };
            let got = one(axis);
            if kernel_ran > 0 {
                assert_eq!(got, fours(axis), "trial {trial}");
            }
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            assert_eq!(kernel_ran, 2000, "the kernel ran for every trial");
        }
    }

    /// The direct builder builds the event builder's subtree node for node
    /// and reference for reference: on subtrees it starts at the root of,
    /// and below event nodes (a sweep threshold above its size).
    #[test]
    fn direct_builds_the_event_builders_tree() {
        let mut seed = 0x2545_f491_4f6c_dd1d;
        let cell = Aabb::new(Vec3::ZERO, Vec3::splat(1.5));
        let mut inner = 0;
        for trial in 0..600 {
            // The triangles whose boxes reach the cell: a builder's lists
            // hold no others (its children get the boxes on their sides).
            let tris: Vec<_> = grid_triangles(&mut seed, 2 + trial % 63)
                .into_iter()
                .filter(|t| !Aabb::of_triangle(t).intersection(cell).is_empty())
                .collect();
            let n = tris.len();
            let threshold = if n <= DIRECT_MAX { DIRECT_MAX } else { 64 };
            let events = small_tree(&tris, cell, threshold, 0);
            let direct = small_tree(&tris, cell, threshold, DIRECT_MAX);
            assert_eq!(direct, events, "trial {trial}, {n} triangles");
            inner += events.0.iter().filter(|node| !node.is_leaf()).count();
        }
        // The trees split: the comparison is of real subtrees.
        assert!(inner > 1000, "{inner} inner nodes");
    }
}
