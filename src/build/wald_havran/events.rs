//! The events of the O(N log N) sweep of Wald and Havran (2006): each primitive
//! of a node has, per axis, a start and an end event at the bounds of its
//! box clipped to the cell, or one planar event when the box is flat on that
//! axis. Sorted by position and then kind (end, planar, start), one linear
//! sweep per axis counts the primitives on each side of every candidate
//! plane.

use crate::build::split::{Best, Params, Split};
use crate::geometry::Aabb;

/// Kind of an event that closes a box.
pub(super) const END: u32 = 0;
/// Kind of the event of a box flat on the axis.
pub(super) const PLANAR: u32 = 1;
/// Kind of an event that opens a box.
pub(super) const START: u32 = 2;

/// Bits of the primitive index in an event.
pub(super) const PRIM_BITS: u32 = 30;
/// The most primitives an exact build may have.
pub(super) const MAX_PRIMS: usize = 1 << PRIM_BITS;

/// One event, packed in 64 bits so that integer order is the sweep's order:
/// ```text
/// bits 32..64  the position, as order-preserving f32 bits (-0 made +0)
/// bits 30..32  kind: END < PLANAR < START
/// bits  0..30  primitive index
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub(super) struct Event(u64);

impl Event {
    /// An event of `prim` (below [`MAX_PRIMS`]) at `pos` (not NaN).
    #[inline]
    pub(super) fn new(pos: f32, kind: u32, prim: u32) -> Event {
        debug_assert!((prim as usize) < MAX_PRIMS && kind <= START && !pos.is_nan());
        Event(((order_key(pos) as u64) << 32) | ((kind as u64) << PRIM_BITS) | prim as u64)
    }

    /// The position as an order-preserving key.
    #[inline]
    pub(super) fn key(self) -> u32 {
        (self.0 >> 32) as u32
    }

    /// The position.
    #[cfg(test)]
    fn pos(self) -> f32 {
        from_order_key(self.key())
    }

    /// END, PLANAR or START.
    #[inline]
    pub(super) fn kind(self) -> u32 {
        ((self.0 >> PRIM_BITS) & 3) as u32
    }

    /// The primitive.
    #[inline]
    pub(super) fn prim(self) -> u32 {
        (self.0 as u32) & (MAX_PRIMS as u32 - 1)
    }
}

/// The bits of `f` mapped so that unsigned order is float order; `-0` maps
/// as `+0`, so equal positions have equal keys.
#[inline]
pub(super) fn order_key(f: f32) -> u32 {
    let bits = (f + 0.0).to_bits();
    if bits >> 31 == 1 {
        !bits
    } else {
        bits | 0x8000_0000
    }
}

/// The inverse of [`order_key`].
#[inline]
pub(super) fn from_order_key(k: u32) -> f32 {
    f32::from_bits(if k >> 31 == 1 { k & 0x7fff_ffff } else { !k })
}

/// Append the events of `prim` with box `b` on `axis` to `out`.
#[inline]
pub(super) fn push_events(out: &mut Vec<Event>, b: &Aabb, axis: usize, prim: u32) {
    let (lo, hi) = (b.min[axis], b.max[axis]);
    if lo == hi {
        out.push(Event::new(lo, PLANAR, prim));
    } else {
        out.push(Event::new(lo, START, prim));
        out.push(Event::new(hi, END, prim));
    }
}

/// A split plane of the sweep and the side its planar primitives go to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct PlaneSplit {
    /// Axis, position and cost.
    pub split: Split,
    /// Primitives lying in the plane go left (else right).
    pub planar_left: bool,
}

impl PlaneSplit {
    /// No split.
    pub(super) const INVALID: PlaneSplit = PlaneSplit {
        split: Split::INVALID,
        planar_left: true,
    };
}

/// The best planes of a node: the cheapest, and the cheapest with
/// primitives on both sides (see [`Best`](crate::build::split::Best)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct BestPlanes {
    /// The cheapest, empty-space bonus included.
    pub any: PlaneSplit,
    /// The cheapest with no empty side.
    pub full: PlaneSplit,
}

impl BestPlanes {
    /// The plane to split a node of `n` primitives at, or none for a leaf
    /// (the fast builder's rule, [`Best::choose`](crate::build::split::Best::choose)).
    pub(super) fn choose(&self, params: &Params, n: usize) -> Option<PlaneSplit> {
        Best::pick(&self.any.split, &self.full.split, params, n).map(|any| {
            if any {
                self.any
            } else {
                self.full
            }
        })
    }
}

/// The best plane over every position strictly inside `cell`, for a node of
/// `n` primitives: one sweep per axis over its sorted events. At each
/// position `p` the left count is the primitives whose box starts below `p`
/// and the right count those whose box ends above it; boxes lying in the
/// plane are tried on either side, left first.
///
/// Between two events the counts are fixed and the SAH is linear in the
/// position, so Wald and Havran test only events: each end of such an
/// interval is matched or beaten (to within an ulp) by the event there. Not so where that event
/// lies on a face of the cell, since planes on the faces are not allowed;
/// the best plane of that interval is then the one next to the face (one
/// ulp inside), and the sweep tests those two planes per axis as well. So a
/// cell whose geometry lies flat on one of its faces (a CAD part's cut face
/// on the scene box) can still shave its empty space off.
///
/// Ties keep the first found (axis x, y, z; lower positions first), so the
/// result is what a brute-force search in the same order finds.
pub(super) fn find_best_plane(
    params: &Params,
    cell: &Aabb,
    n: usize,
    events: &[Vec<Event>; 3],
) -> BestPlanes {
    let inv_area = 1.0 / cell.surface_area();
    let mut best = BestPlanes {
        any: PlaneSplit::INVALID,
        full: PlaneSplit::INVALID,
    };
    let mut consider = |axis: usize, pos: f32, left: usize, right: usize, planar_left: bool| {
        let s = params.candidate(cell, inv_area, axis, pos, left as f32, right as f32);
        let plane = PlaneSplit {
            split: s,
            planar_left,
        };
        if s.cost < best.any.split.cost {
            best.any = plane;
        }
        if !s.empty && s.cost < best.full.split.cost {
            best.full = plane;
        }
    };
    for (axis, ev) in events.iter().enumerate() {
        // The planes next to the cell's two faces on this axis, in order.
        let inner = [cell.min[axis].next_up(), cell.max[axis].next_down()];
        let inner_keys = [order_key(inner[0]), order_key(inner[1])];
        let mut next_inner = 0;
        let (mut left, mut right) = (0usize, n);
        let mut i = 0;
        while i < ev.len() {
            let key = ev[i].key();
            // A plane next to a face that no event lies on: the current counts.
            while next_inner < 2 && inner_keys[next_inner] <= key {
                if inner_keys[next_inner] < key
                    && (next_inner == 0 || inner_keys[1] > inner_keys[0])
                {
                    consider(axis, inner[next_inner], left, right, true);
                }
                next_inner += 1;
            }
            // Count the ends, planars and starts at this position.
            let mut count = [0usize; 3];
            while i < ev.len() && ev[i].key() == key {
                count[ev[i].kind() as usize] += 1;
                i += 1;
            }
            let [ends, planars, starts] = count;
            right -= ends + planars;
            let pos = from_order_key(key);
            consider(axis, pos, left + planars, right, true);
            if planars > 0 {
                consider(axis, pos, left, right + planars, false);
            }
            left += starts + planars;
        }
        while next_inner < 2 {
            if next_inner == 0 || inner_keys[1] > inner_keys[0] {
                consider(axis, inner[next_inner], left, right, true);
            }
            next_inner += 1;
        }
        debug_assert_eq!(
            (left, right),
            (n, 0),
            "events of axis {axis} do not match {n} primitives"
        );
    }
    best
}

/// Side of a primitive against the split plane.
pub(super) const BOTH: u8 = 0;
/// Only in the left child.
pub(super) const LEFT_ONLY: u8 = 1;
/// Only in the right child.
pub(super) const RIGHT_ONLY: u8 = 2;

/// Classify the primitives of a node against `plane` from the events of its
/// axis: `side[prim]` becomes LEFT_ONLY, RIGHT_ONLY or BOTH, and the
/// primitives that straddle the plane (BOTH) are appended to `straddlers` in
/// event order. The rule is the sweep's: left when the box starts below the
/// plane, right when it ends above it, a box in the plane on the side the
/// split chose. Returns how many are left only and right only.
pub(super) fn classify(
    axis_events: &[Event],
    plane: &PlaneSplit,
    side: &mut [u8],
    straddlers: &mut Vec<u32>,
) -> (usize, usize) {
    let key = order_key(plane.split.pos);
    let (mut left, mut right) = (0usize, 0usize);
    for &e in axis_events {
        let p = e.prim() as usize;
        let k = e.key();
        match e.kind() {
            // A start comes before its end in the list.
            START => {
                if k >= key {
                    side[p] = RIGHT_ONLY;
                    right += 1;
                } else {
                    side[p] = BOTH;
                }
            }
            END => {
                if k <= key {
                    side[p] = LEFT_ONLY;
                    left += 1;
                } else if side[p] == BOTH {
                    straddlers.push(p as u32);
                }
            }
            _ => {
                let goes_left = k < key || (k == key && plane.planar_left);
                side[p] = if goes_left { LEFT_ONLY } else { RIGHT_ONLY };
                if goes_left {
                    left += 1;
                } else {
                    right += 1;
                }
            }
        }
    }
    (left, right)
}

/// Split one axis's sorted events into the children's: events of LEFT_ONLY
/// primitives go to `left` and of RIGHT_ONLY ones to `right`, in order,
/// merged with the sorted new events of the straddlers (`new_left`,
/// `new_right`); events of straddlers themselves are dropped.
pub(super) fn split_axis_events(
    events: &[Event],
    side: &[u8],
    new_left: &[Event],
    new_right: &[Event],
    left: &mut Vec<Event>,
    right: &mut Vec<Event>,
) {
    let (mut il, mut ir) = (0usize, 0usize);
    for &e in events {
        match side[e.prim() as usize] {
            LEFT_ONLY => {
                while il < new_left.len() && new_left[il] < e {
                    left.push(new_left[il]);
                    il += 1;
                }
                left.push(e);
            }
            RIGHT_ONLY => {
                while ir < new_right.len() && new_right[ir] < e {
                    right.push(new_right[ir]);
                    ir += 1;
                }
                right.push(e);
            }
            _ => {}
        }
    }
    left.extend_from_slice(&new_left[il..]);
    right.extend_from_slice(&new_right[ir..]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn keys_keep_float_order() {
        let values = [
            f32::NEG_INFINITY,
            -1e30,
            -1.0,
            -1e-40,
            0.0,
            1e-40,
            1.0,
            1e30,
            f32::INFINITY,
        ];
        for w in values.windows(2) {
            assert!(order_key(w[0]) < order_key(w[1]), "{} {}", w[0], w[1]);
        }
        for v in values {
            assert_eq!(from_order_key(order_key(v)), v);
        }
        assert_eq!(order_key(-0.0), order_key(0.0));
        for v in [-1.0f32, -1e-40, 0.0, -0.0, 1e-40, 1.0, 1e30] {
            assert!(v.next_down() < v && v.next_up() > v, "{v}");
            if v != 0.0 {
                assert_eq!(order_key(v.next_up()), order_key(v) + 1, "{v}");
                assert_eq!(order_key(v.next_down()), order_key(v) - 1, "{v}");
            }
        }
    }

    fn events_of(boxes: &[Aabb]) -> [Vec<Event>; 3] {
        let mut ev: [Vec<Event>; 3] = Default::default();
        for (i, b) in boxes.iter().enumerate() {
            for (a, list) in ev.iter_mut().enumerate() {
                push_events(list, b, a, i as u32);
            }
        }
        for list in &mut ev {
            list.sort_unstable();
        }
        ev
    }

    #[test]
    fn sweep_splits_between_two_clusters() {
        let params = Params::new(&crate::build::BuildConfig::default(), 4);
        let cell = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let unit = |x: f32| Aabb::new(Vec3::new(x, 0.0, 0.0), Vec3::new(x + 0.1, 1.0, 1.0));
        let boxes = [unit(0.0), unit(0.05), unit(0.85), unit(0.9)];
        let best = find_best_plane(&params, &cell, 4, &events_of(&boxes)).any;
        assert_eq!(best.split.axis, 0);
        assert!(best.split.pos >= 0.15 && best.split.pos <= 0.85, "{best:?}");
        // The classification agrees with the sweep's counts.
        let (mut side, mut straddlers) = (vec![9u8; 4], vec![]);
        let (l, r) = classify(&events_of(&boxes)[0], &best, &mut side, &mut straddlers);
        assert_eq!((l, r, straddlers.len()), (2, 2, 0));
        assert_eq!(side, [LEFT_ONLY, LEFT_ONLY, RIGHT_ONLY, RIGHT_ONLY]);
    }

    #[test]
    fn geometry_flat_on_a_face_is_shaved_off() {
        // Two boxes flat in the top face z = 1 of the cell: the only event
        // on z lies on the face, and the best plane is one ulp below it.
        let params = Params::new(&crate::build::BuildConfig::default(), 2);
        let cell = Aabb::new(Vec3::ZERO, Vec3::ONE);
        let flat = Aabb::new(Vec3::new(0.0, 0.0, 1.0), Vec3::ONE);
        let best = find_best_plane(&params, &cell, 2, &events_of(&[flat, flat])).any;
        assert_eq!(
            (best.split.axis, best.split.pos),
            (2, 1.0f32.next_down()),
            "{best:?}"
        );
        assert!(best.split.cost < params.leaf_cost(2));
    }

    #[test]
    fn events_sort_by_position_then_kind() {
        let mut ev = [
            Event::new(1.0, START, 3),
            Event::new(1.0, END, 7),
            Event::new(-0.0, START, 1),
            Event::new(1.0, PLANAR, 2),
            Event::new(0.5, END, 1),
        ];
        ev.sort_unstable();
        let got: Vec<(f32, u32, u32)> = ev.iter().map(|e| (e.pos(), e.kind(), e.prim())).collect();
        assert_eq!(
            got,
            [
                (0.0, START, 1),
                (0.5, END, 1),
                (1.0, END, 7),
                (1.0, PLANAR, 2),
                (1.0, START, 3)
            ]
        );
    }
}
