//! Walking the tree with a packet: the shared stack, each inner node's
//! step for all lanes, and the hand-off of a lone lane to the single-ray
//! traversal.

use std::ops::ControlFlow;

use super::lanes::mask_le;
use super::setup::Packet;
use super::{for_each_lane, Lanes, DIVERGED_LANES, N};
use crate::geometry::{Hit, TriangleHit};
use crate::kdtree::traverse::{narrow_t0, narrow_t1};
use crate::kdtree::{original_hit, KdTree, Node, MAX_DEPTH};

/// A postponed subtree: its lanes' intervals, its node and its lanes.
#[derive(Clone, Copy)]
#[repr(C, align(32))]
pub(super) struct Entry {
    pub(super) t0: Lanes,
    pub(super) t1: Lanes,
    pub(super) node: u32,
    pub(super) mask: u32,
}

/// The packet's one stack of postponed subtrees (its slots stay
/// uninitialised until pushed: zeroing 9 KiB per packet was a measurable
/// share of a frame; it panics past `MAX_DEPTH + 1` entries, as the
/// single-ray stack does, and the validator bounds tree depth).
pub(super) type Stack = kdray_runtime::FixedStack<Entry, { MAX_DEPTH + 1 }>;

/// The best hit of every lane so far (`prim == u32::MAX`: none yet), `t`
/// in the original ray's units, and the canonical parameter beyond which
/// nothing beats it (`CanonicalRay::last_at_most`), which culls lanes.
#[repr(C, align(32))]
pub(super) struct Best {
    pub(super) t: Lanes,
    pub(super) cull: Lanes,
    pub(super) prim: [u32; N],
    pub(super) u: Lanes,
    pub(super) v: Lanes,
}

impl Best {
    /// Keeps triangle `prim`'s hit `h` of lane `i` (canonical units) when it
    /// comes before the lane's best, as `Hit::is_before` orders them.
    #[inline(always)]
    pub(super) fn keep_closer(&mut self, p: &Packet, i: usize, prim: u32, h: TriangleHit) {
        let ray = p.canonical(i);
        let h = original_hit(&ray, prim, h);
        let current = Hit {
            t: self.t[i],
            prim: self.prim[i],
            u: self.u[i],
            v: self.v[i],
        };
        if self.prim[i] == u32::MAX || h.is_before(&current) {
            (self.t[i], self.prim[i], self.u[i], self.v[i]) = (h.t, prim, h.u, h.v);
            self.cull[i] = ray.last_at_most(h.t);
        }
    }
}

impl KdTree {
    /// Closest-hit traversal of a packet, writing the hits of its lanes.
    #[inline(always)]
    pub(super) fn intersect_lanes(&self, p: &Packet, hits: &mut [Option<Hit>; N]) {
        let mut best = Best {
            t: [f32::INFINITY; N],
            cull: [f32::INFINITY; N],
            prim: [u32::MAX; N],
            u: [0.0; N],
            v: [0.0; N],
        };
        let nodes = &self.topo.nodes;
        let mut stack = Stack::new();
        let mut cur = Entry {
            node: 0,
            mask: p.mask,
            t0: p.t0,
            t1: p.t1,
        };
        loop {
            // Cull the lanes whose interval starts beyond their best hit.
            let m = cur.mask & mask_le(&cur.t0, &best.cull);
            if m != 0 && m.count_ones() <= DIVERGED_LANES {
                // Too few lanes left for the packet to pay: each goes on alone.
                for_each_lane(m, |i| self.lane_closest(p, i, &cur, &mut best));
            } else if m != 0 {
                let Some(n) = p.descend(nodes, &mut cur, m, &mut stack) else {
                    continue;
                };
                let prims = self.topo.leaf_prims(&n);
                self.prefetch_triangles(prims);
                for &prim in prims {
                    self.closest_in_triangle(p, prim, m, &mut best);
                }
            }
            match stack.pop() {
                Some(next) => cur = next,
                None => break,
            }
        }
        for_each_lane(p.mask, |i| {
            if best.prim[i] != u32::MAX {
                hits[i] = Some(Hit {
                    t: best.t[i],
                    prim: best.prim[i],
                    u: best.u[i],
                    v: best.v[i],
                });
            }
        });
    }

    /// Any-hit traversal of a packet: the mask of its occluded lanes.
    #[inline(always)]
    pub(super) fn occluded_lanes(&self, p: &Packet) -> u32 {
        let nodes = &self.topo.nodes;
        let mut stack = Stack::new();
        let mut occluded = 0u32;
        let mut cur = Entry {
            node: 0,
            mask: p.mask,
            t0: p.t0,
            t1: p.t1,
        };
        loop {
            // A lane that has hit something is done.
            let m = cur.mask & !occluded;
            if m != 0 && m.count_ones() <= DIVERGED_LANES {
                // Too few lanes left for the packet to pay: each goes on alone.
                for_each_lane(m, |i| {
                    occluded |= (self.lane_occluded(p, i, &cur) as u32) << i
                });
                if occluded == p.mask {
                    break;
                }
            } else if m != 0 {
                let Some(n) = p.descend(nodes, &mut cur, m, &mut stack) else {
                    continue;
                };
                let prims = self.topo.leaf_prims(&n);
                self.prefetch_triangles(prims);
                for &prim in prims {
                    occluded |= self.any_in_triangle(p, prim, m & !occluded);
                    if m & !occluded == 0 {
                        break;
                    }
                }
                if occluded == p.mask {
                    break;
                }
            }
            match stack.pop() {
                Some(next) => cur = next,
                None => break,
            }
        }
        occluded
    }

    /// Asks for a leaf's triangles to be loaded before they are tested:
    /// they lie where their indices say, scattered over the array, and the
    /// tests of the first ones hide the loads of the rest. A triangle's 36
    /// bytes span at most two cache lines, its first and last vertex's.
    #[inline(always)]
    pub(crate) fn prefetch_triangles(&self, prims: &[u32]) {
        for &prim in prims {
            kdray_runtime::prefetch(&self.triangles[prim as usize]);
        }
    }

    /// Closest-hit traversal of the subtree of `from` by lane `i` alone:
    /// the single-ray traversal itself (`NodeTree::closest_from`) from
    /// that node and the lane's interval there, keeping the lane's best
    /// hit. So the lane visits the subtree's cells in the order and with
    /// the intervals the single ray would, and the answer stays its own.
    #[inline(always)]
    pub(super) fn lane_closest(&self, p: &Packet, i: usize, from: &Entry, best: &mut Best) {
        let (t_min, t_max) = (p.t_min[i], p.t_max[i]);
        let shear = p.shear(i);
        let (prepared, from) = p.lane(i, from, &self.topo.bounds);
        let mut cull = best.cull[i];
        self.topo
            .closest_from(&prepared, from, &mut cull, |prims, cull| {
                self.leaf_hits(&shear, t_min, t_max, prims, |prim, h| {
                    best.keep_closer(p, i, prim, h);
                    *cull = best.cull[i];
                    ControlFlow::Continue(())
                });
            });
    }

    /// Any-hit traversal of the subtree of `from` by lane `i` alone: the
    /// single-ray `NodeTree::occluded_from` from that node.
    #[inline(always)]
    pub(super) fn lane_occluded(&self, p: &Packet, i: usize, from: &Entry) -> bool {
        let (t_min, t_max) = (p.t_min[i], p.t_max[i]);
        let shear = p.shear(i);
        let (prepared, from) = p.lane(i, from, &self.topo.bounds);
        self.topo.occluded_from(&prepared, from, |prims| {
            self.leaf_hits(&shear, t_min, t_max, prims, |_, _| ControlFlow::Break(()))
        })
    }
}

impl Packet {
    /// At a leaf, the leaf; at an inner node, one step down (see
    /// [`Packet::step`]) with the far child postponed on `stack`.
    #[inline(always)]
    fn descend(&self, nodes: &[Node], cur: &mut Entry, m: u32, stack: &mut Stack) -> Option<Node> {
        let n = nodes[cur.node as usize];
        if n.is_leaf() {
            return Some(n);
        }
        if let Some(far) = self.step(cur, m, &n) {
            stack.push(far);
        }
        None
    }

    /// One inner node: narrows `cur` to the near child's lanes and
    /// intervals (or to the far child's when no lane enters the near one),
    /// and returns the far child to postpone, if any lane enters both.
    /// `m` is the lanes of `cur` still active.
    #[inline(always)]
    fn step(&self, cur: &mut Entry, m: u32, n: &Node) -> Option<Entry> {
        let (axis, split) = (n.axis(), n.split_pos());
        let (left, right) = (cur.node + 1, n.right_child());
        let [left_empty, right_empty] = n.empty_children();
        let ((near, near_empty), (far, far_empty)) = if self.positive[axis] {
            ((left, left_empty), (right, right_empty))
        } else {
            ((right, right_empty), (left, left_empty))
        };
        let (org, inv, tol) = (&self.org[axis], &self.inv[axis], &self.tol[axis]);
        // The crossing of each lane, widened by its tolerance; the same
        // operations as the single-ray `Prepared::step`.
        let mut hi = [0.0f32; N];
        let mut lo = [0.0f32; N];
        for i in 0..N {
            let tp = (split - org[i]) * inv[i];
            hi[i] = tp + tol[i];
            lo[i] = tp - tol[i];
        }
        let enter_near = mask_le(&cur.t0, &hi);
        let enter_far = mask_le(&lo, &cur.t1);
        // Neither holds only through NaN, and then both children are
        // visited over the whole interval: the narrowing below keeps the
        // interval when the bound is NaN.
        let neither = !(enter_near | enter_far);
        // A child that is an empty leaf is entered by no lane (as in the
        // single-ray step: it holds nothing to test).
        let lanes = |enter: u32, empty: bool| if empty { 0 } else { m & (enter | neither) };
        let near_mask = lanes(enter_near, near_empty);
        let far_mask = lanes(enter_far, far_empty);
        match (near_mask != 0, far_mask != 0) {
            (true, true) => {
                let mut far_entry = Entry {
                    node: far,
                    mask: far_mask,
                    t0: cur.t0,
                    t1: cur.t1,
                };
                for i in 0..N {
                    far_entry.t0[i] = narrow_t0(cur.t0[i], lo[i]);
                    cur.t1[i] = narrow_t1(cur.t1[i], hi[i]);
                }
                cur.node = near;
                cur.mask = near_mask;
                Some(far_entry)
            }
            (true, false) => {
                for i in 0..N {
                    cur.t1[i] = narrow_t1(cur.t1[i], hi[i]);
                }
                cur.node = near;
                cur.mask = near_mask;
                None
            }
            (false, true) => {
                for i in 0..N {
                    cur.t0[i] = narrow_t0(cur.t0[i], lo[i]);
                }
                cur.node = far;
                cur.mask = far_mask;
                None
            }
            (false, false) => {
                cur.mask = 0;
                None
            }
        }
    }
}
