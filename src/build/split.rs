//! The split heuristic's common parts and the splitting pass (paper, 3.5).
//!
//! A heuristic (binned, or the exact sweep) finds a [`Split`]; the recursion decides
//! what to do with it; [`split_prims`] then writes the children's index
//! lists in one pass, computing their tight geometry boxes on the way, and
//! moves the plane into the empty space between them when there is some.
//!
//! Classification against the plane `axis = pos`, on boxes clipped to the
//! cell: left when `lo < pos`, right when `hi > pos`, both when both hold;
//! a box lying in the plane (`lo = hi = pos`) goes left. Every point of a
//! primitive inside the cell therefore lies in a closed child cell that
//! references it, which is what exact traversal needs.

use glam::{BVec3A, BVec4A, Vec3A, Vec4};

use super::config::BuildConfig;
use super::prims::{with_source, BoxSource, Input, PrimBox, PREFETCH_AHEAD};
use crate::geometry::{straddler_sides, Aabb, CostModel};

/// A candidate plane and its SAH cost. An invalid split has infinite cost.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Split {
    /// 0, 1 or 2.
    pub axis: usize,
    /// Plane position.
    pub pos: f32,
    /// SAH cost of splitting there.
    pub cost: f32,
    /// One side is empty: `cost` has the empty-space bonus.
    pub empty: bool,
}

impl Split {
    /// No split at all.
    pub(super) const INVALID: Split = Split {
        axis: 0,
        pos: 0.0,
        cost: f32::INFINITY,
        empty: false,
    };

    /// True when this is a real candidate.
    #[inline]
    pub(super) fn is_valid(&self) -> bool {
        self.cost < f32::INFINITY
    }

    /// Keep `other` when it is cheaper.
    #[inline]
    pub(super) fn keep_better(&mut self, other: Split) {
        if other.cost < self.cost {
            *self = other;
        }
    }
}

/// The best candidates of a node: the cheapest, and the cheapest with
/// primitives on both sides. The empty-space bonus makes the best plane
/// an empty cut in almost every node with empty space around its
/// geometry, however thin; whether to split at all is decided on the
/// costs without the bonus, so that a node whose only gain is a sliver of
/// empty space becomes a leaf (before the depth bound stops it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Best {
    /// The cheapest candidate, bonus included.
    pub any: Split,
    /// The cheapest candidate with no empty side.
    pub full: Split,
}

impl Best {
    /// No candidate yet.
    pub(super) const NONE: Best = Best {
        any: Split::INVALID,
        full: Split::INVALID,
    };

    /// Keep `other` where it is cheaper.
    #[inline]
    pub(super) fn keep_better(&mut self, other: Split) {
        if other.cost < self.any.cost {
            self.any = other;
        }
        if !other.empty && other.cost < self.full.cost {
            self.full = other;
        }
    }

    /// The split to make in a node of `n` primitives, or none for a leaf:
    /// the cheapest candidate if, without its bonus, it costs less than
    /// the leaf; else the cheapest with no empty side if that does.
    #[inline]
    pub(super) fn choose(&self, params: &Params, n: usize) -> Option<Split> {
        Self::pick(&self.any, &self.full, params, n)
            .map(|any| if any { self.any } else { self.full })
    }

    /// [`Best::choose`] between the cheapest candidate `any` and the
    /// cheapest with no empty side `full`: `Some(true)` for `any`,
    /// `Some(false)` for `full`, `None` for a leaf.
    #[inline]
    pub(super) fn pick(any: &Split, full: &Split, params: &Params, n: usize) -> Option<bool> {
        let leaf = params.leaf_cost(n);
        let unbiased = if any.empty {
            let t = params.cost.cost_traversal;
            t + (any.cost - t) / params.empty_factor
        } else {
            any.cost
        };
        if any.is_valid() && unbiased < leaf {
            Some(true)
        } else {
            (full.is_valid() && full.cost < leaf).then_some(false)
        }
    }
}

/// The builder's settings in the form the hot loops read.
#[derive(Clone, Copy, Debug)]
pub(super) struct Params {
    /// The SAH costs.
    pub cost: CostModel,
    /// Multiplier of the intersection term when a side is empty.
    pub empty_factor: f32,
    /// Bins per axis.
    pub bins: usize,
    /// Adaptive skipping on.
    pub skipping: bool,
    /// Exact SAH at or below this many primitives.
    pub sweep_threshold: usize,
    /// In a small subtree (at most `sweep_threshold` primitives), the
    /// nodes of at most this many go to the direct builder (see
    /// `direct.rs`): [`DIRECT_MAX`](super::direct::DIRECT_MAX), or 0 in a
    /// test that builds with events alone.
    pub direct_max: usize,
    /// Leaf at or below this many primitives.
    pub max_leaf_prims: usize,
    /// Deepest leaf.
    pub max_depth: usize,
    /// The most reference growth a root-to-leaf path may have: the product,
    /// over its splits, of the children's references over the parent's
    /// (the references of a node over its primitives' count, so to say). A
    /// split that would take it higher makes a leaf. Since the sum over all
    /// leaves of `references / growth` is the primitive count, the tree holds
    /// at most `max_duplication` references per primitive.
    pub max_duplication: f32,
}

impl Params {
    /// Settings for a build of `n` primitives.
    pub(super) fn new(config: &BuildConfig, n: usize) -> Params {
        Params {
            cost: config.cost,
            empty_factor: 1.0 - config.empty_bonus,
            bins: config.bins,
            skipping: config.skipping,
            sweep_threshold: config.sweep_threshold,
            direct_max: super::direct::DIRECT_MAX,
            max_leaf_prims: config.max_leaf_prims,
            max_depth: config.max_depth_for(n),
            max_duplication: config.max_duplication,
        }
    }

    /// The reference growth below a split of a node of `n` references whose
    /// children hold `children` references together, on a path whose growth
    /// was `dup`.
    #[inline]
    pub(super) fn grown_duplication(&self, dup: f32, n: usize, children: usize) -> f32 {
        dup * (children as f32 / n.max(1) as f32)
    }

    /// Cost of making a leaf of `n` primitives.
    #[inline]
    pub(super) fn leaf_cost(&self, n: usize) -> f32 {
        self.cost.leaf_cost(n)
    }

    /// The split at `pos` on `axis` with `left` and `right` primitives, or
    /// an invalid split when the plane is not strictly inside the cell.
    #[inline]
    pub(super) fn candidate(
        &self,
        cell: &Aabb,
        inv_area: f32,
        axis: usize,
        pos: f32,
        left: f32,
        right: f32,
    ) -> Split {
        if !(pos > cell.min[axis] && pos < cell.max[axis]) {
            return Split::INVALID;
        }
        Split {
            axis,
            pos,
            cost: sah_cost(self, cell, inv_area, axis, pos, left, right),
            empty: left == 0.0 || right == 0.0,
        }
    }

    /// The plane at `pos` on `axis` of `cell`, with `nl` and `nr` primitives
    /// on its sides whose boxes end at `left_top` on the left and start at
    /// `right_bottom` on the right, moved into the empty space between them
    /// when there is some: to the end of the gap, or the plane itself, that
    /// costs least, of equal costs the first of those.
    #[inline]
    pub(super) fn plane_in_gap(
        &self,
        cell: &Aabb,
        inv_area: f32,
        axis: usize,
        pos: f32,
        (nl, nr): (usize, usize),
        (left_top, right_bottom): (f32, f32),
    ) -> f32 {
        let gap_lo = if nl > 0 { left_top } else { cell.min[axis] };
        let gap_hi = if nr > 0 { right_bottom } else { cell.max[axis] };
        if gap_lo >= gap_hi {
            return pos;
        }
        let mut best = Split::INVALID;
        for cand in [gap_lo, gap_hi, pos] {
            best.keep_better(self.candidate(cell, inv_area, axis, cand, nl as f32, nr as f32));
        }
        if best.is_valid() {
            best.pos
        } else {
            pos
        }
    }
}

/// SAH cost of splitting `cell` at `pos` on `axis` into `left` and `right`
/// primitives; `inv_area` is `1 / cell.surface_area()`.
#[inline]
pub(super) fn sah_cost(
    p: &Params,
    cell: &Aabb,
    inv_area: f32,
    axis: usize,
    pos: f32,
    left: f32,
    right: f32,
) -> f32 {
    AxisCost::new(p, cell, inv_area, axis).cost(pos, left, right)
}

/// The SAH cost of planes on one axis of one cell, with the parts that do
/// not depend on the plane computed once.
pub(super) struct AxisCost {
    axis: usize,
    cmin: f32,
    cmax: f32,
    /// Area of a child box with axis extent `w`: `2 (face + ring w)`.
    face: f32,
    ring: f32,
    traversal: f32,
    intersect: f32,
    empty_factor: f32,
    inv_area: f32,
}

impl AxisCost {
    /// The costs on `axis` of `cell`, `inv_area` being `1 / cell.surface_area()`.
    #[inline]
    pub(super) fn new(params: &Params, cell: &Aabb, inv_area: f32, axis: usize) -> AxisCost {
        let e = cell.extent();
        let (u, v) = match axis {
            0 => (e.y, e.z),
            1 => (e.z, e.x),
            _ => (e.x, e.y),
        };
        AxisCost {
            axis,
            cmin: cell.min[axis],
            cmax: cell.max[axis],
            face: u * v,
            ring: u + v,
            traversal: params.cost.cost_traversal,
            intersect: params.cost.cost_intersect,
            empty_factor: params.empty_factor,
            inv_area,
        }
    }

    /// The costs as the runtime's plane kernel takes them
    /// ([`kdray_runtime::cheapest_planes`]): the same values, costed in the
    /// same operations as [`AxisCost::cost`].
    #[inline]
    pub(super) fn plane_cost(&self) -> kdray_runtime::AxisPlaneCost {
        kdray_runtime::AxisPlaneCost {
            cmin: self.cmin,
            cmax: self.cmax,
            face: self.face,
            ring: self.ring,
            traversal: self.traversal,
            intersect: self.intersect,
            empty_factor: self.empty_factor,
            inv_area: self.inv_area,
        }
    }

    /// Whether the plane at `pos` lies strictly inside the cell.
    #[inline]
    pub(super) fn inside(&self, pos: f32) -> bool {
        pos > self.cmin && pos < self.cmax
    }

    /// The cost of the plane at `pos` with `left` and `right` primitives.
    #[inline]
    pub(super) fn cost(&self, pos: f32, left: f32, right: f32) -> f32 {
        // The formula is the runtime's, which its kernels take lane by lane.
        self.plane_cost().cost(pos, left, right)
    }

    /// Keep the plane at `pos` with `left` and `right` primitives in `best`
    /// when it lies strictly inside the cell and costs less.
    #[inline]
    pub(super) fn keep_better(&self, best: &mut Best, pos: f32, left: u32, right: u32) {
        // From `u32`: one conversion, where a `usize` takes a sign test too.
        self.keep(best, pos, left as f32, right as f32);
    }

    /// [`AxisCost::keep_better`] with counts in `f32` (estimates scaled by
    /// adaptive skipping): what [`Params::candidate`] gives, kept.
    #[inline]
    pub(super) fn keep(&self, best: &mut Best, pos: f32, left: f32, right: f32) {
        if self.inside(pos) {
            self.keep_inside(best, pos, left, right);
        }
    }

    /// [`AxisCost::keep`] of a plane known to lie strictly inside the cell.
    #[inline]
    pub(super) fn keep_inside(&self, best: &mut Best, pos: f32, left: f32, right: f32) {
        debug_assert!(self.inside(pos));
        let cost = self.cost(pos, left, right);
        if cost < best.any.cost || cost < best.full.cost {
            best.keep_better(Split {
                axis: self.axis,
                pos,
                cost,
                empty: left == 0.0 || right == 0.0,
            });
        }
    }
}

/// The SAH cost of planes on all three axes of one cell side by side: lane
/// `a` holds what [`AxisCost::new`] holds for axis `a` (the fourth lane is
/// unused), and [`AxesCost::cost4`] does what [`AxisCost::cost`] does, in
/// the same operations in the same order, so each lane gets the same value.
pub(super) struct AxesCost {
    cmin: Vec4,
    cmax: Vec4,
    face: Vec4,
    ring: Vec4,
    traversal: f32,
    intersect: f32,
    empty_factor: f32,
    inv_area: f32,
}

impl AxesCost {
    /// The costs on the axes of `cell`, `inv_area` being `1 / cell.surface_area()`.
    #[inline]
    pub(super) fn new(params: &Params, cell: &Aabb, inv_area: f32) -> AxesCost {
        let e = cell.extent();
        // Axis a's two other extents, as `AxisCost::new` takes them.
        let (u, v) = (Vec4::new(e.y, e.z, e.x, 0.0), Vec4::new(e.z, e.x, e.y, 0.0));
        AxesCost {
            cmin: cell.min.extend(0.0),
            cmax: cell.max.extend(0.0),
            face: u * v,
            ring: u + v,
            traversal: params.cost.cost_traversal,
            intersect: params.cost.cost_intersect,
            empty_factor: params.empty_factor,
            inv_area,
        }
    }

    /// The costs on `axis` of `cell` in every lane: what [`AxisCost::new`]
    /// holds, for four planes on one axis.
    #[inline]
    pub(super) fn on_axis(params: &Params, cell: &Aabb, inv_area: f32, axis: usize) -> AxesCost {
        let one = AxisCost::new(params, cell, inv_area, axis);
        AxesCost {
            cmin: Vec4::splat(one.cmin),
            cmax: Vec4::splat(one.cmax),
            face: Vec4::splat(one.face),
            ring: Vec4::splat(one.ring),
            traversal: one.traversal,
            intersect: one.intersect,
            empty_factor: one.empty_factor,
            inv_area,
        }
    }

    /// The costs as the runtime's bin-plane kernel takes them
    /// ([`kdray_runtime::cheapest_bin_planes`]), with the planes at
    /// `lo_edge + step * at` of the `valid` lanes and the counts scaled by
    /// `weight`: the same values, costed in the same operations as
    /// [`AxesCost::cost4`].
    #[inline]
    pub(super) fn bin_costs(
        &self,
        lo_edge: Vec4,
        step: Vec4,
        weight: f32,
        valid: BVec4A,
    ) -> kdray_runtime::BinPlaneCosts {
        kdray_runtime::BinPlaneCosts {
            cmin: self.cmin.to_array(),
            cmax: self.cmax.to_array(),
            face: self.face.to_array(),
            ring: self.ring.to_array(),
            traversal: self.traversal,
            intersect: self.intersect,
            empty_factor: self.empty_factor,
            inv_area: self.inv_area,
            lo_edge: lo_edge.to_array(),
            step: step.to_array(),
            weight,
            valid: std::array::from_fn(|a| valid.test(a)),
        }
    }

    /// Whether the plane of each lane's axis at that lane of `pos` lies
    /// strictly inside the cell.
    #[inline]
    pub(super) fn inside4(&self, pos: Vec4) -> BVec4A {
        pos.cmpgt(self.cmin) & pos.cmplt(self.cmax)
    }

    /// [`AxisCost::cost`] of a plane on each axis, lane by lane (`empty`
    /// where a side has no primitives).
    #[inline]
    pub(super) fn cost4(&self, pos: Vec4, (left, right): (Vec4, Vec4), empty: BVec4A) -> Vec4 {
        let wl = pos - self.cmin;
        let wr = self.cmax - pos;
        let al = 2.0 * (self.face + self.ring * wl);
        let ar = 2.0 * (self.face + self.ring * wr);
        let factor = Vec4::select(empty, Vec4::splat(self.empty_factor), Vec4::ONE);
        Vec4::splat(self.traversal)
            + Vec4::splat(self.intersect) * factor * (al * left + ar * right) * self.inv_area
    }
}

/// The cheapest of planes costed one axis a lane, as [`Best`] keeps them
/// plane by plane: each lane keeps its cheapest plane and its cheapest with
/// both sides full, the first of equal costs (planes come to a lane in
/// order), by an order key `at` that gives the plane back
/// ([`LaneBest::keep_axis_in`]).
#[derive(Clone, Copy, Debug)]
pub(super) struct LaneBest {
    any_cost: Vec4,
    any_at: Vec4,
    any_empty: BVec4A,
    full_cost: Vec4,
    full_at: Vec4,
}

impl LaneBest {
    /// No plane yet.
    pub(super) const NONE: LaneBest = LaneBest {
        any_cost: Vec4::INFINITY,
        any_at: Vec4::ZERO,
        any_empty: BVec4A::FALSE,
        full_cost: Vec4::INFINITY,
        full_at: Vec4::ZERO,
    };

    /// The lanes the runtime's bin-plane kernel kept
    /// ([`kdray_runtime::cheapest_bin_planes`]).
    #[inline]
    pub(super) fn from_bins(b: &kdray_runtime::BinBests) -> LaneBest {
        let [x, y, z, w] = b.any_empty;
        LaneBest {
            any_cost: Vec4::from_array(b.any_cost),
            any_at: Vec4::from_array(b.any_at),
            any_empty: BVec4A::new(x, y, z, w),
            full_cost: Vec4::from_array(b.full_cost),
            full_at: Vec4::from_array(b.full_at),
        }
    }

    /// Offer four planes of order keys `at` and costs `c` (infinite where
    /// there is no valid plane), `empty` where a side has no primitives.
    #[inline]
    pub(super) fn add(&mut self, c: Vec4, at: Vec4, empty: BVec4A) {
        let cheaper = c.cmplt(self.any_cost);
        self.any_cost = Vec4::select(cheaper, c, self.any_cost);
        self.any_at = Vec4::select(cheaper, at, self.any_at);
        self.any_empty = (cheaper & empty) | (!cheaper & self.any_empty);
        let cheaper = c.cmplt(self.full_cost) & !empty;
        self.full_cost = Vec4::select(cheaper, c, self.full_cost);
        self.full_at = Vec4::select(cheaper, at, self.full_at);
    }

    /// Keep the cheapest planes of lane `axis`, planes on that axis, in
    /// `best`, as if each of the lane's planes had been offered to it in
    /// order; `pos_of` gives a plane's position from its order key (the
    /// lanes keep only the key, one select fewer a plane).
    #[inline]
    pub(super) fn keep_axis_in(&self, axis: usize, best: &mut Best, pos_of: impl Fn(f32) -> f32) {
        let cost = self.any_cost[axis];
        if cost < best.any.cost {
            best.any = Split {
                axis,
                pos: pos_of(self.any_at[axis]),
                cost,
                empty: self.any_empty.test(axis),
            };
        }
        let cost = self.full_cost[axis];
        if cost < best.full.cost {
            best.full = Split {
                axis,
                pos: pos_of(self.full_at[axis]),
                cost,
                empty: false,
            };
        }
    }
}

/// A node's geometry: the tight box of its primitives' boxes clipped to its
/// cell, and the axes on which one of them may lie flat in the box's lower
/// face (a box whose clipped top is the geometry's bottom).
#[derive(Clone, Copy, Debug)]
pub(super) struct Geom {
    /// The tight box.
    pub bounds: Aabb,
    /// False on an axis where no box lies flat in the lower face.
    pub flat_min: BVec3A,
}

/// An empty box, nothing known of flat boxes.
impl Default for Geom {
    fn default() -> Geom {
        Geom::new(Aabb::EMPTY)
    }
}

impl Geom {
    /// A tight box with nothing known of flat boxes.
    pub(super) fn new(bounds: Aabb) -> Geom {
        Geom {
            bounds,
            flat_min: BVec3A::TRUE,
        }
    }

    /// The geometry of the boxes grown into `bounds` whose least top
    /// corner is `min_top`.
    pub(super) fn of(bounds: PrimBox, min_top: Vec3A) -> Geom {
        Geom {
            bounds: bounds.aabb(),
            flat_min: min_top.cmpeq(bounds.lo),
        }
    }
}

/// What the splitting pass found.
#[derive(Clone, Copy, Debug)]
pub(super) struct Partition {
    /// The plane, possibly moved into empty space.
    pub pos: f32,
    /// Primitives written left.
    pub left: usize,
    /// Primitives written right.
    pub right: usize,
    /// Geometry of the left primitives clipped to the left cell.
    pub left_geom: Geom,
    /// Geometry of the right primitives clipped to the right cell.
    pub right_geom: Geom,
}

/// The partition of a node of `n` primitives by `split` when it needs no
/// splitting pass: a cut at the top of the node's geometry sends every
/// primitive left (a box there lies in the plane or below it), one at its
/// bottom every primitive right when no box lies flat there. The pass would
/// find the same lists (the node's own), the same geometry and the same
/// plane (no gap lies between the geometry and the cut); `None` otherwise.
pub(super) fn edge_cut(split: &Split, geom: &Geom, n: usize) -> Option<Partition> {
    let (axis, pos) = (split.axis, split.pos);
    let empty = Geom::default();
    let (left, right, left_geom, right_geom) = if pos == geom.bounds.max[axis] {
        (n, 0, *geom, empty)
    } else if pos == geom.bounds.min[axis] && !geom.flat_min.test(axis) {
        (0, n, empty, *geom)
    } else {
        return None;
    };
    Some(Partition {
        pos,
        left,
        right,
        left_geom,
        right_geom,
    })
}

/// The splitting pass: classify the primitives of `list` against `split`
/// within `cell`, writing the left ones over `list` from its start (in
/// order: an index is read before any write reaches it) and the right ones
/// to `right_out` (at least `list.len()` long), and compute both children's
/// geometry boxes. Then move the plane to the SAH-better end of any empty
/// gap between them. The left child's list is `list[..left]`; the parent's
/// list is gone once some primitive goes right.
pub(super) fn split_prims(
    params: &Params,
    input: Input<'_>,
    list: &mut [u32],
    cell: &Aabb,
    split: Split,
    right_out: &mut [u32],
) -> Partition {
    // One pass for each axis: the box's coordinate on it is then one lane
    // read, where an index by a run-time axis goes through memory. And one
    // for each source of the boxes.
    let tris = input.tris();
    with_source!(input.boxes, |boxes| match split.axis {
        0 => split_on::<0>(params, boxes, tris, list, cell, split, right_out),
        1 => split_on::<1>(params, boxes, tris, list, cell, split, right_out),
        _ => split_on::<2>(params, boxes, tris, list, cell, split, right_out),
    })
}

/// Lane `A` of `v`.
#[inline(always)]
pub(super) fn lane<const A: usize>(v: Vec3A) -> f32 {
    match A {
        0 => v.x,
        1 => v.y,
        _ => v.z,
    }
}

/// The sides of a box (of primitive `id`) against the plane at `pos` on
/// axis `A` of `cell`, as every splitting pass finds them: left when it
/// starts below the plane or lies in it, right when it ends above; a
/// straddler only where its triangle reaches, if `tris` (`culled` set when
/// it reaches one side only).
#[inline(always)]
pub(super) fn box_sides<const A: usize>(
    b: &PrimBox,
    id: u32,
    cell: &Aabb,
    pos: f32,
    tris: Option<&[[glam::Vec3; 3]]>,
    culled: &mut bool,
) -> (bool, bool) {
    let (lo, hi) = (lane::<A>(b.lo), lane::<A>(b.hi));
    let mut left = (lo < pos) | ((lo == pos) & (hi == pos));
    let mut right = hi > pos;
    if left & right {
        // A straddler goes only where its triangle reaches.
        if let Some(tris) = tris {
            (left, right) = straddler_sides(&tris[id as usize], cell, A, pos);
            *culled |= !(left & right);
        }
    }
    (left, right)
}

/// [`split_prims`] for a split on axis `A`, with the boxes from `boxes`
/// and, for a mesh, the triangles `tris` (the same array as `boxes` then).
fn split_on<const A: usize>(
    params: &Params,
    boxes: impl BoxSource,
    tris: Option<&[[glam::Vec3; 3]]>,
    list: &mut [u32],
    cell: &Aabb,
    split: Split,
    right_out: &mut [u32],
) -> Partition {
    let (axis, pos) = (A, split.pos);
    let (left_cell, right_cell) = cell.split(axis, pos);
    let (cell_box, left_box, right_box) = (
        PrimBox::from(*cell),
        PrimBox::from(left_cell),
        PrimBox::from(right_cell),
    );
    let (mut nl, mut nr) = (0usize, 0usize);
    let mut left_geom = PrimBox::default();
    let mut right_geom = PrimBox::default();
    let (mut left_top, mut right_top) = (Vec3A::INFINITY, Vec3A::INFINITY);
    let mut culled = false;
    // Write both lists and grow both geometry boxes in one pass.
    for i in 0..list.len() {
        let p = list[i];
        if let Some(&q) = list.get(i + PREFETCH_AHEAD) {
            // A mesh's box is its triangle, which a straddler's sides read
            // too: asked for with the box, it was a fifth of this pass on
            // bunny-1M when it was loaded unasked.
            boxes.prefetch(q as usize);
        }
        let b = boxes.get(p as usize).clip(&cell_box);
        let (goes_left, goes_right) = box_sides::<A>(&b, p, cell, pos, tris, &mut culled);
        if goes_left {
            // `nl <= i`: over an index already read.
            list[nl] = p;
            nl += 1;
            let c = b.clip(&left_box);
            left_geom = left_geom.union(&c);
            left_top = left_top.min(c.hi);
        }
        if goes_right {
            right_out[nr] = p;
            nr += 1;
            let c = b.clip(&right_box);
            right_geom = right_geom.union(&c);
            right_top = right_top.min(c.hi);
        }
    }
    let (left_geom, right_geom) = (
        Geom::of(left_geom, left_top),
        Geom::of(right_geom, right_top),
    );
    // Move the plane into the empty space between the children (any
    // position between the left geometry's top and the right's bottom keeps
    // both lists valid); take the end with the lower SAH. Not when a
    // straddler went to one side only: its box reaches past the plane, and
    // the children's geometry, clipped at the plane, would no longer bound
    // their boxes in the moved cells.
    let best_pos = if culled {
        pos
    } else {
        let inv_area = 1.0 / cell.surface_area();
        let tops = (left_geom.bounds.max[axis], right_geom.bounds.min[axis]);
        params.plane_in_gap(cell, inv_area, axis, pos, (nl, nr), tops)
    };
    Partition {
        pos: best_pos,
        left: nl,
        right: nr,
        left_geom,
        right_geom,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// Each lane of the three-axis costs is the one-axis cost of its axis,
    /// bit for bit, empty sides included.
    #[test]
    fn axes_cost_lanes_are_axis_costs() {
        let params = Params::new(&BuildConfig::default(), 1000);
        let cell = Aabb::new(Vec3::new(0.0, -1.0, 2.0), Vec3::new(4.0, 3.0, 5.5));
        let inv_area = 1.0 / cell.surface_area();
        let axes = AxesCost::new(&params, &cell, inv_area);
        let mut seed = 0x853c_49e6_748f_ea9bu64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 40) as f32 / (1u64 << 24) as f32
        };
        for _ in 0..1000 {
            let pos = Vec4::from_array(std::array::from_fn(|a| {
                let a = a.min(2);
                cell.min[a] - 0.5 + (cell.max[a] - cell.min[a] + 1.0) * next()
            }));
            let left = Vec4::from_array(std::array::from_fn(|_| (next() * 4.0).floor() * 1.5));
            let right = Vec4::from_array(std::array::from_fn(|_| (next() * 4.0).floor()));
            let empty = left.cmpeq(Vec4::ZERO) | right.cmpeq(Vec4::ZERO);
            let (c, inside) = (axes.cost4(pos, (left, right), empty), axes.inside4(pos));
            for a in 0..3 {
                let one = AxisCost::new(&params, &cell, inv_area, a);
                assert_eq!(
                    c[a].to_bits(),
                    one.cost(pos[a], left[a], right[a]).to_bits()
                );
                assert_eq!(inside.test(a), one.inside(pos[a]));
            }
        }
    }
}
