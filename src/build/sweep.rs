//! Exact SAH for small nodes (paper, 3.2): every clipped box boundary inside
//! the cell is a candidate, evaluated by a sweep over sorted bounds, so a
//! node of `n` primitives costs `O(n log n)` per axis.

use super::prims::Boxes;
use super::split::{AxisCost, Best, Params};
use crate::geometry::Aabb;

/// Scratch arrays of the sweep, kept between nodes.
#[derive(Debug, Default, Clone)]
pub(super) struct SweepScratch {
    events: Vec<u64>,
}

/// Event kinds, in the order they sort at one position: a box's high end,
/// a box lying in the plane, a box's low end.
pub(super) const END: u64 = 0;
pub(super) const PLANAR: u64 = 1;
pub(super) const START: u64 = 2;

/// Bits of a per-kind count in [`sweep_axis`].
const KIND_BITS: u64 = 21;

/// One in the count field of each event kind (a load, where the shift by a
/// computed amount takes four instructions).
const KIND_ONE: [u64; 4] = [1, 1 << KIND_BITS, 1 << (2 * KIND_BITS), 0];

/// A `u32` whose order is the order of the float (for non-NaN values, with
/// -0 taken as +0), so the sweep sorts integers.
#[inline]
fn order_key(f: f32) -> u32 {
    let b = (f + 0.0).to_bits();
    if b >> 31 == 1 {
        !b
    } else {
        b | 1 << 31
    }
}

/// The float of an [`order_key`].
#[inline]
fn from_order_key(k: u32) -> f32 {
    if k >> 31 == 1 {
        f32::from_bits(k & !(1 << 31))
    } else {
        f32::from_bits(!k)
    }
}

/// Bits of an event below its kind: the primitive's place in the list the
/// events were made from.
const LOCAL_BITS: u32 = 30;

/// An event: the position's order key, then its kind, then `local`, the
/// primitive's place in the node's list (below `2^30`), so events sort by
/// position and, at one position, by kind.
#[inline]
pub(super) fn event(pos: f32, kind: u64, local: u32) -> u64 {
    u64::from(order_key(pos)) << 32 | kind << LOCAL_BITS | u64::from(local)
}

/// The position of an event.
#[inline]
pub(super) fn event_pos(e: u64) -> f32 {
    from_order_key((e >> 32) as u32)
}

/// The kind of an event.
#[inline]
pub(super) fn event_kind(e: u64) -> u64 {
    (e >> LOCAL_BITS) & 3
}

/// The primitive of an event: its place in the list the events were made
/// from.
#[inline]
pub(super) fn event_local(e: u64) -> u32 {
    (e & ((1 << LOCAL_BITS) - 1)) as u32
}

/// Push the events of the box `lo..=hi` on one axis (clipped to the cell)
/// of the primitive at place `local`: one planar event when it is flat
/// there, else a start and an end.
#[inline]
pub(super) fn push_box_events(out: &mut impl Extend<u64>, lo: f32, hi: f32, local: u32) {
    if lo == hi {
        out.extend([event(lo, PLANAR, local)]);
    } else {
        out.extend([event(lo, START, local), event(hi, END, local)]);
    }
}

impl SweepScratch {
    /// Room for a sweep over `n` primitives without growing (two events
    /// each at most).
    pub(super) fn reserve(&mut self, n: usize) {
        self.events.clear();
        self.events.reserve(2 * n);
    }

    /// Heap bytes held.
    pub(super) fn capacity_bytes(&self) -> usize {
        self.events.capacity() * 8
    }
}

/// The best split over every box boundary of `prims` within `cell`, with
/// the counts the splitting pass will find: left = `lo < pos` or lying in
/// the plane, right = `hi > pos`.
///
/// One sorted event list per axis (Wald and Havran's sweep): at each
/// position, `left` counts the boxes starting before it and those lying in
/// it, `right` those ending after it.
pub(super) fn find_split_sweep(
    params: &Params,
    boxes: Boxes<'_>,
    prims: &[u32],
    cell: &Aabb,
    scratch: &mut SweepScratch,
) -> Best {
    let n = prims.len();
    let inv_area = 1.0 / cell.surface_area();
    let mut best = Best::NONE;
    let events = &mut scratch.events;
    for a in 0..3 {
        let (cmin, cmax) = (cell.min[a], cell.max[a]);
        // The clipped boxes' events on this axis.
        events.clear();
        for (local, &p) in prims.iter().enumerate() {
            let b = boxes.get(p as usize);
            push_box_events(events, b.lo[a].max(cmin), b.hi[a].min(cmax), local as u32);
        }
        events.sort_unstable();
        sweep_axis(params, cell, inv_area, a, n, events, &mut best);
    }
    best
}

/// The best split of the axis `a` of `cell` over one sorted event list of
/// `n` primitives' boxes clipped to the cell, kept in `best` when cheaper.
#[inline]
pub(super) fn sweep_axis(
    params: &Params,
    cell: &Aabb,
    inv_area: f32,
    a: usize,
    n: usize,
    events: &[u64],
    best: &mut Best,
) {
    let (cmin, cmax) = (cell.min[a], cell.max[a]);
    let cost = AxisCost::new(params, cell, inv_area, a);
    // Sweep the positions in increasing order.
    // The events at one position are counted by kind in one word, a
    // field of `KIND_BITS` for each kind: a node of the sweep has at most
    // `MAX_BINS` primitives, two events each, far fewer than a field holds.
    debug_assert!(events.len() < 1 << KIND_BITS);
    let field = |c: u64, kind: u64| ((c >> (kind * KIND_BITS)) & ((1 << KIND_BITS) - 1)) as u32;
    // Counts below 2^21, as the fields.
    let n = n as u32;
    let (mut started, mut ended) = (0u32, 0u32);
    let mut i = 0;
    while i < events.len() {
        let key = events[i] >> 32;
        let mut c = 0u64;
        while i < events.len() && events[i] >> 32 == key {
            c += KIND_ONE[event_kind(events[i]) as usize];
            i += 1;
        }
        let (ends, planar, starts) = (field(c, END), field(c, PLANAR), field(c, START));
        let pos = from_order_key(key as u32);
        if cost.inside(pos) {
            let (left, right) = (started + planar, n - ended - ends - planar);
            cost.keep_inside(best, pos, left as f32, right as f32);
        } else if planar > 0 {
            // Boxes lying in a face of the cell: the plane one ulp inside
            // the face cuts them off (a position on the face cannot).
            if pos <= cmin {
                cost.keep_better(best, cmin.next_up(), starts + planar, n - planar);
            } else if pos >= cmax {
                cost.keep_better(best, cmax.next_down(), n - planar, ends + planar);
            }
        }
        started += starts + planar;
        ended += ends + planar;
    }
}

/// The exact best split by brute force, `O(n^2)` per axis: the reference
/// the sweep is tested against.
#[cfg(test)]
fn find_split_sweep_brute(params: &Params, boxes: Boxes<'_>, prims: &[u32], cell: &Aabb) -> Best {
    let inv_area = 1.0 / cell.surface_area();
    let mut best = Best::NONE;
    for a in 0..3 {
        let clip = |p: u32| {
            let b = boxes.get(p as usize);
            (b.lo[a].max(cell.min[a]), b.hi[a].min(cell.max[a]))
        };
        // The planes one ulp inside the faces, when boxes lie in them.
        let n = prims.len();
        let count = |f: &dyn Fn((f32, f32)) -> bool| prims.iter().filter(|&&p| f(clip(p))).count();
        let (cmin, cmax) = (cell.min[a], cell.max[a]);
        let lying_min = count(&|(_, hi)| hi <= cmin);
        if lying_min > 0 {
            let left = count(&|(lo, _)| lo <= cmin);
            let pos = cmin.next_up();
            let (l, r) = (left as f32, (n - lying_min) as f32);
            best.keep_better(params.candidate(cell, inv_area, a, pos, l, r));
        }
        let lying_max = count(&|(lo, _)| lo >= cmax);
        if lying_max > 0 {
            let right = count(&|(_, hi)| hi >= cmax);
            let pos = cmax.next_down();
            let (l, r) = ((n - lying_max) as f32, right as f32);
            best.keep_better(params.candidate(cell, inv_area, a, pos, l, r));
        }
        for &q in prims {
            let (qlo, qhi) = clip(q);
            for pos in [qlo, qhi] {
                let left = prims
                    .iter()
                    .filter(|&&p| {
                        let (lo, hi) = clip(p);
                        lo < pos || (lo == pos && hi == pos)
                    })
                    .count();
                let right = prims.iter().filter(|&&p| clip(p).1 > pos).count();
                best.keep_better(params.candidate(
                    cell,
                    inv_area,
                    a,
                    pos,
                    left as f32,
                    right as f32,
                ));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::prims::PrimBoxes;
    use crate::build::BuildConfig;
    use glam::Vec3;

    /// Keys order as their floats do, and give them back (-0 as +0).
    #[test]
    fn order_keys_sort_as_floats_and_round_trip() {
        let mut values = vec![
            f32::NEG_INFINITY,
            f32::MIN,
            -1.5,
            -f32::MIN_POSITIVE,
            -f32::from_bits(1),
            -0.0,
            0.0,
            f32::from_bits(1),
            f32::MIN_POSITIVE,
            1.0,
            1.0f32.next_up(),
            f32::MAX,
            f32::INFINITY,
        ];
        values.extend((0..200).map(|i| f32::from_bits(0x9e37_79b9u32.wrapping_mul(i))));
        values.retain(|v| !v.is_nan());
        for &a in &values {
            let back = from_order_key(order_key(a));
            assert_eq!(back.to_bits(), (a + 0.0).to_bits(), "{a:e}");
            for &b in &values {
                assert_eq!(
                    order_key(a).cmp(&order_key(b)),
                    a.partial_cmp(&b).unwrap(),
                    "{a:e} {b:e}"
                );
            }
        }
    }

    #[test]
    fn sweep_matches_brute_force() {
        let mut seed = 12345u64;
        let mut rnd = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            // Coarse values so boundaries coincide often.
            ((seed >> 40) % 16) as f32 / 4.0
        };
        let params = Params::new(&BuildConfig::default(), 100);
        for trial in 0..200 {
            let n = 1 + trial % 32;
            let mut boxes = PrimBoxes::default();
            let cell = Aabb::new(Vec3::splat(0.5), Vec3::splat(3.5));
            boxes.fill(n, |_| {
                let a = Vec3::new(rnd(), rnd(), rnd());
                let b = if trial % 3 == 0 {
                    a
                } else {
                    Vec3::new(rnd(), rnd(), rnd())
                };
                Aabb::new(a.min(b), a.max(b))
            });
            // A node's boxes overlap its cell (the splitting pass sees to it).
            let prims: Vec<u32> = (0..n as u32)
                .filter(|&p| {
                    let b = boxes.get(p as usize).aabb();
                    b.min.cmple(cell.max).all() && b.max.cmpge(cell.min).all()
                })
                .collect();
            if prims.is_empty() {
                continue;
            }
            let mut s = SweepScratch::default();
            let boxes = Boxes::Stored(boxes.as_slice());
            let fast = find_split_sweep(&params, boxes, &prims, &cell, &mut s);
            let slow = find_split_sweep_brute(&params, boxes, &prims, &cell);
            assert_eq!(
                fast.any.cost, slow.any.cost,
                "trial {trial}: {fast:?} vs {slow:?}"
            );
            assert_eq!(
                fast.full.cost, slow.full.cost,
                "trial {trial}: {fast:?} vs {slow:?}"
            );
        }
    }
}
