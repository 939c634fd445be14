//! The small-node builder: at and below the sweep threshold a subtree is
//! built with the exact SAH sweep on event lists sorted once, at the
//! subtree's root, and split in order at every node below it (Wald and
//! Havran's O(N log N) scheme, on boxes clipped to the cells), so no node
//! below the root sorts again.
//!
//! A node of at most [`DIRECT_MAX`](super::direct::DIRECT_MAX) primitives,
//! a subtree's root or a node below, goes to the direct builder of
//! `direct.rs`, which counts each plane's sides without events and builds
//! the same subtree.
//!
//! It builds exactly the tree that sweeping every node afresh builds
//! ([`find_split_sweep`](super::sweep::find_split_sweep) and the splitting
//! pass of `split.rs`): the same candidates in the same order, the same
//! classification (left when `lo < pos` or lying in the plane, right when
//! `hi > pos`, on boxes clipped to the cell, a straddler only where its
//! triangle reaches), the same move of the plane
//! into the empty space between the children, and leaves listing their
//! primitives in increasing order.
//!
//! Why the children's lists stay sorted: a split clips boxes only on its
//! own axis, so the other two axes keep every event where it was and only
//! drop those of the primitives on the other side. On the split axis, a
//! straddler's end moves to the plane in the left child, after every left
//! event before the plane (left events all lie at or before it), and its
//! start moves to the plane in the right child, before every right event
//! (right events all lie at or after it). A straddler whose triangle
//! misses one child is clipped the same way in the child it goes to.

use super::prims::PrimBox;
use super::split::Best;
use super::subtree::{Spawn, Subtree, Workspace};
use super::sweep::{
    event, event_kind, event_local, event_pos, push_box_events, sweep_axis, END, START,
};
use crate::geometry::{straddler_sides, Aabb};
use crate::kdtree::Node;
use crate::Error;
use kdray_runtime::Span;

/// A primitive goes to the left child.
const GOES_LEFT: u8 = 1;
/// A primitive goes to the right child.
const GOES_RIGHT: u8 = 2;
/// A primitive's box straddles the plane: it is clipped to it in the
/// children it goes to.
const STRADDLES: u8 = 4;

/// The small-node builder's per-primitive scratch, indexed by a primitive's
/// place in the list of the small subtree's root (its *local* index), kept
/// between frames.
#[derive(Debug, Default)]
pub(super) struct SmallScratch {
    /// The primitive of each local index.
    ids: Vec<u32>,
    /// Upper bounds on the split axis of the node being split, clipped to
    /// its cell.
    hi: Vec<f32>,
    /// Which children each primitive of the node being split goes to.
    side: Vec<u8>,
    /// Each primitive's place among the primitives of the node handed to
    /// the direct builder.
    place: Vec<u32>,
    /// The straddlers of the node being split that go left, and those that
    /// go right.
    clip_left: Vec<u32>,
    clip_right: Vec<u32>,
    /// A leaf's primitives, in order.
    leaf: Vec<u32>,
    /// A leaf's local indices as a bit set, one bit a local index (all
    /// zero between leaves).
    leaf_bits: Vec<u64>,
}

impl SmallScratch {
    /// Room for small subtrees of up to `n` primitives without growing.
    pub(super) fn reserve(&mut self, n: usize) {
        for v in [
            &mut self.ids,
            &mut self.clip_left,
            &mut self.clip_right,
            &mut self.leaf,
        ] {
            v.clear();
            v.reserve(n);
        }
        if self.hi.len() < n {
            self.hi.resize(n, 0.0);
        }
        if self.side.len() < n {
            self.side.resize(n, 0);
        }
        if self.place.len() < n {
            self.place.resize(n, 0);
        }
        let words = n.div_ceil(64);
        if self.leaf_bits.len() < words {
            self.leaf_bits.resize(words, 0);
        }
    }

    /// Heap bytes held.
    pub(super) fn capacity_bytes(&self) -> usize {
        (self.ids.capacity()
            + self.hi.capacity()
            + self.clip_left.capacity()
            + self.clip_right.capacity()
            + self.leaf.capacity()
            + self.place.capacity())
            * 4
            + self.leaf_bits.capacity() * 8
            + self.side.capacity()
    }
}

/// A node's event lists: one span of the event stack holding the three
/// axes' sorted lists one after another.
#[derive(Clone, Copy, Debug)]
struct Events {
    span: Span,
    len: [usize; 3],
}

impl Events {
    /// The range of axis `a`'s list in the span.
    fn axis(&self, a: usize) -> std::ops::Range<usize> {
        let start: usize = self.len[..a].iter().sum();
        start..start + self.len[a]
    }
}

impl<S: Spawn> Subtree<'_, S> {
    /// Build the subtree of a node of at most `sweep_threshold` primitives,
    /// its list `span` on index stack `stack`, its cell `cell`: as
    /// [`Subtree::build`] would, with its events sorted once here.
    pub(super) fn build_small(
        &mut self,
        cell: Aabb,
        span: Span,
        depth: usize,
        dup: f32,
    ) -> Result<(), Error> {
        let n = span.len();
        let boxes = self.input.boxes;
        let cell_box = PrimBox::from(cell);
        if n <= self.params.direct_max {
            let Workspace { lists, direct, .. } = &mut *self.ws;
            let mut root = direct.root();
            for &p in lists.get(span) {
                root.push(p, boxes.get(p as usize).clip(&cell_box));
            }
            return self.direct_root(cell, n, depth, dup);
        }
        let Workspace {
            lists,
            events,
            small,
            ..
        } = &mut *self.ws;
        small.ids.clear();
        small.ids.extend_from_slice(lists.get(span));
        // The events of every axis, clipped to the cell, each list sorted.
        let mut ev_span = events.alloc(6 * n);
        let buf = events.get_mut(ev_span);
        let mut len = [0; 3];
        let mut at = 0;
        for (a, len) in len.iter_mut().enumerate() {
            let start = at;
            let mut out = Writer { buf, at };
            for (local, &p) in small.ids.iter().enumerate() {
                let b = boxes.get(p as usize).clip(&cell_box);
                push_box_events(&mut out, b.lo[a], b.hi[a], local as u32);
            }
            at = out.at;
            buf[start..at].sort_unstable();
            *len = at - start;
        }
        events.shrink(&mut ev_span, at);
        let ev = Events { span: ev_span, len };
        // A failed build leaves its lists behind, as `Subtree::build` does:
        // the next build starts from a reset workspace.
        self.small_node(cell, ev, n, depth, dup)?;
        self.ws.events.release(ev_span);
        Ok(())
    }

    /// One node of a small subtree, and the subtree below it.
    fn small_node(
        &mut self,
        cell: Aabb,
        ev: Events,
        n: usize,
        depth: usize,
        dup: f32,
    ) -> Result<(), Error> {
        let params = self.params;
        if n <= params.max_leaf_prims || depth >= params.max_depth {
            return self.small_leaf(&ev);
        }
        if n <= params.direct_max {
            self.direct_from_events(&ev);
            return self.direct_root(cell, n, depth, dup);
        }
        // The sweep, over the lists as they are.
        let inv_area = 1.0 / cell.surface_area();
        let mut split = Best::NONE;
        {
            let lists = self.ws.events.get(ev.span);
            for a in 0..3 {
                sweep_axis(
                    params,
                    &cell,
                    inv_area,
                    a,
                    n,
                    &lists[ev.axis(a)],
                    &mut split,
                );
            }
        }
        let Some(split) = split.choose(params, n) else {
            return self.small_leaf(&ev);
        };
        let (axis, mut pos) = (split.axis, split.pos);
        // Classify: each primitive's bounds on the split axis, then its
        // sides, the children's counts and the gap between them.
        let Workspace { events, small, .. } = &mut *self.ws;
        let lists = events.get(ev.span);
        let axis_events = &lists[ev.axis(axis)];
        // Each primitive's upper bound: its last event (an end after its
        // start, or its one planar event); its side cleared.
        for &e in axis_events {
            let l = event_local(e) as usize;
            small.hi[l] = event_pos(e);
            small.side[l] = 0;
        }
        // Its lower bound is its first event's position. No branch on the
        // data but for the straddlers.
        let (mut nl, mut nr) = (0usize, 0usize);
        let (mut left_top, mut right_bottom) = (f32::NEG_INFINITY, f32::INFINITY);
        small.clip_left.clear();
        small.clip_right.clear();
        let mut culled = false;
        for &e in axis_events {
            let l = event_local(e);
            let first = event_kind(e) != END;
            let (lo, hi) = (event_pos(e), small.hi[l as usize]);
            let mut left = first & ((lo < pos) | ((lo == pos) & (hi == pos)));
            let mut right = first & (hi > pos);
            let straddles = left & right;
            if straddles {
                // A straddler goes only where its triangle reaches.
                if let Some(tris) = self.input.tris() {
                    let tri = &tris[small.ids[l as usize] as usize];
                    (left, right) = straddler_sides(tri, &cell, axis, split.pos);
                    culled |= !(left & right);
                }
                if left {
                    small.clip_left.push(l);
                }
                if right {
                    small.clip_right.push(l);
                }
            }
            small.side[l as usize] |= (u8::from(left) * GOES_LEFT)
                | (u8::from(right) * GOES_RIGHT)
                | (u8::from(straddles) * STRADDLES);
            nl += usize::from(left);
            nr += usize::from(right);
            left_top = if left {
                left_top.max(hi.min(pos))
            } else {
                left_top
            };
            right_bottom = if right {
                right_bottom.min(lo.max(pos))
            } else {
                right_bottom
            };
        }
        // A split that takes the path's reference growth past the bound
        // makes a leaf instead.
        let child_dup = params.grown_duplication(dup, n, nl + nr);
        if child_dup > params.max_duplication {
            return self.small_leaf(&ev);
        }
        // Move the plane into the empty space between the children, to the
        // end with the lower SAH (as the splitting pass does, and as it does
        // not when a straddler went to one side only).
        if !culled {
            pos = params.plane_in_gap(
                &cell,
                inv_area,
                axis,
                pos,
                (nl, nr),
                (left_top, right_bottom),
            );
        }
        // The children's lists: a child that gets every primitive, none of
        // them clipped, gets the node's lists as they are, the other none.
        // Else both in one span, left half then right half.
        let none = Events {
            span: Span::default(),
            len: [0; 3],
        };
        let whole = (nl == 0 || nr == 0)
            && nl + nr == n
            && small.clip_left.is_empty()
            && small.clip_right.is_empty();
        let children = (!whole).then(|| events.alloc(2 * ev.span.len()));
        let (left_ev, right_ev) = match children {
            None if nl == 0 => (none, ev),
            None => (ev, none),
            Some(span) => {
                let (parent, out) = events.read_write(ev.span, span);
                let (left, right) = out.split_at_mut(ev.span.len());
                let (l_len, r_len) = split_events(parent, small, &ev, axis, pos, left, right);
                let half = ev.span.len() as u32;
                (
                    Events {
                        span: span.sub(0, half),
                        len: l_len,
                    },
                    Events {
                        span: span.sub(half, half),
                        len: r_len,
                    },
                )
            }
        };
        let me = self.push_node(Node::leaf(0, 0))?;
        let (left_cell, right_cell) = cell.split(axis, pos);
        self.small_node(left_cell, left_ev, nl, depth + 1, child_dup)?;
        let right_index = self.local_node_count();
        // A child of no primitive is an empty leaf.
        *self.ws.nodes.get_mut(self.node_base + me) =
            Node::inner(axis, pos, right_index as u32).with_empty_children([nl == 0, nr == 0]);
        self.small_node(right_cell, right_ev, nr, depth + 1, child_dup)?;
        if let Some(span) = children {
            self.ws.events.release(span);
        }
        Ok(())
    }

    /// Put the node of `ev` in the direct builder's first slab: its
    /// primitives in increasing order, each box's bounds from its events.
    fn direct_from_events(&mut self, ev: &Events) {
        let Workspace {
            events,
            small,
            direct,
            ..
        } = &mut *self.ws;
        let lists = events.get(ev.span);
        let mut root = direct.root();
        let SmallScratch {
            ids,
            place,
            leaf_bits,
            ..
        } = small;
        in_order(&lists[ev.axis(0)], ids.len(), leaf_bits, |l| {
            place[l] = root.len() as u32;
            root.push(ids[l], PrimBox::default());
        });
        for a in 0..3 {
            for &e in &lists[ev.axis(a)] {
                let at = small.place[event_local(e) as usize] as usize;
                let pos = event_pos(e);
                match event_kind(e) {
                    START => root.set(at, a, Some(pos), None),
                    END => root.set(at, a, None, Some(pos)),
                    _ => root.set(at, a, Some(pos), Some(pos)),
                }
            }
        }
    }

    /// A leaf of the node's primitives (of `ev`, in increasing order).
    fn small_leaf(&mut self, ev: &Events) -> Result<(), Error> {
        let offset = self.ws.leaf_prims.len() - self.prim_base;
        let Workspace {
            events,
            small,
            leaf_prims,
            ..
        } = &mut *self.ws;
        small.leaf.clear();
        if ev.len[0] > 0 {
            // The leaf's local indices as bits, read back in increasing
            // order: the order of its primitives, since the subtree root's
            // list (`ids`) is in increasing order, as every index list is
            // (a subsequence of the primitives). No comparison sort.
            let lists = events.get(ev.span);
            let SmallScratch {
                ids,
                leaf,
                leaf_bits,
                ..
            } = small;
            in_order(&lists[ev.axis(0)], ids.len(), leaf_bits, |l| {
                leaf.push(ids[l])
            });
            debug_assert!(small.leaf.is_sorted());
        }
        let count = small.leaf.len();
        leaf_prims.extend_from_slice(&small.leaf);
        self.push_leaf(offset, count)
    }
}

/// Call `f` with the local index of every primitive of the event list
/// `list` (one axis's), in increasing order, through the bit set `bits`
/// of `locals` bits (left all zero), one bit a local index.
fn in_order(list: &[u64], locals: usize, bits: &mut [u64], mut f: impl FnMut(usize)) {
    for &e in list {
        let l = event_local(e) as usize;
        bits[l / 64] |= u64::from(event_kind(e) != END) << (l % 64);
    }
    for (w, word) in bits[..locals.div_ceil(64)].iter_mut().enumerate() {
        while *word != 0 {
            f(w * 64 + word.trailing_zeros() as usize);
            *word &= *word - 1;
        }
    }
}

/// Write the children's lists of a node split at `pos` on `axis` (every
/// primitive's side in `small.side`, the straddlers going each way in
/// `small.clip_left` and `small.clip_right`)
/// from the node's lists `parent` (laid out as `ev` says) into `left` and
/// `right`; returns the lengths of the children's three lists.
fn split_events(
    parent: &[u64],
    small: &SmallScratch,
    ev: &Events,
    axis: usize,
    pos: f32,
    left: &mut [u64],
    right: &mut [u64],
) -> ([usize; 3], [usize; 3]) {
    let (mut l_len, mut r_len) = ([0; 3], [0; 3]);
    let (mut l_at, mut r_at) = (0usize, 0usize);
    for a in 0..3 {
        let list = &parent[ev.axis(a)];
        let (l_start, r_start) = (l_at, r_at);
        if a == axis {
            // Right: the straddlers start at the plane, before the rest.
            for &l in &small.clip_right {
                right[r_at] = event(pos, START, l);
                r_at += 1;
            }
            // Left: the straddlers end at the plane, after every left event
            // before it.
            let mut ends_due = !small.clip_left.is_empty();
            for &e in list {
                let side = small.side[event_local(e) as usize];
                let straddles = side & STRADDLES != 0;
                let kind = event_kind(e);
                if side & GOES_LEFT != 0 && !(straddles && kind == END) {
                    if ends_due && event_pos(e) >= pos {
                        for &s in &small.clip_left {
                            left[l_at] = event(pos, END, s);
                            l_at += 1;
                        }
                        ends_due = false;
                    }
                    left[l_at] = e;
                    l_at += 1;
                }
                if side & GOES_RIGHT != 0 && !(straddles && kind == START) {
                    right[r_at] = e;
                    r_at += 1;
                }
            }
            if ends_due {
                for &s in &small.clip_left {
                    left[l_at] = event(pos, END, s);
                    l_at += 1;
                }
            }
        } else {
            // Every event written to both lists, kept where it belongs (no
            // branch on the side). In bounds: each child has at most the
            // node's events, and one this event is not kept in at most all
            // but one of them before it.
            for &e in list {
                let side = small.side[event_local(e) as usize];
                left[l_at] = e;
                right[r_at] = e;
                l_at += usize::from(side & GOES_LEFT != 0);
                r_at += usize::from(side & GOES_RIGHT != 0);
            }
        }
        l_len[a] = l_at - l_start;
        r_len[a] = r_at - r_start;
    }
    (l_len, r_len)
}

/// Events written into a slice, as `push_box_events` writes them.
struct Writer<'a> {
    buf: &'a mut [u64],
    at: usize,
}

impl Extend<u64> for Writer<'_> {
    #[inline]
    fn extend<I: IntoIterator<Item = u64>>(&mut self, iter: I) {
        for e in iter {
            self.buf[self.at] = e;
            self.at += 1;
        }
    }
}
