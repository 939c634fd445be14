//! Single-ray traversal: front-to-back closest hit and early-exit any hit.
//!
//! Robustness (see the design's "known kd-tree failure modes"):
//! - the ray's parametric interval in each cell is widened by a tolerance
//!   `tol`, a small fraction of the ray's extent through the scene box (and
//!   at least `2^-80`), so a float rounding in a plane crossing never drops
//!   the cell that holds the nearest hit; and every plane is taken to be a
//!   little thick (`TOL_POS`, relative to the coordinates' size), for the
//!   triangle test's own rounding off its triangle, which in `t` grows as
//!   the ray turns parallel to the plane;
//! - a ray whose direction component on the split axis is 0 or -0 visits
//!   only the side of its origin, and both sides when the origin lies on the
//!   plane (no `0 * inf = NaN` interval is ever used);
//! - a leaf's candidates are tested over the whole ray interval and the
//!   nearest is kept with ties broken by the smaller primitive index, and a
//!   postponed subtree is skipped only when its interval starts beyond the
//!   best hit; so the answer is the one a brute-force loop gives;
//! - NaN or infinite rays miss at once;
//! - the ray traversed is the ray's canonical form (`Ray::canonical`): its
//!   direction's largest component is in `[1, 2)` and none is below `2^-60`
//!   but zero, so every reciprocal is finite and crossings stay in range;
//!   hits compare in the original ray's `t`, and a subtree is skipped when
//!   its canonical interval starts beyond the last canonical parameter that
//!   converts to at most the best `t` (`CanonicalRay::last_at_most`).

use glam::Vec3;

use super::node::Node;
use super::NodeTree;
use crate::geometry::{axes4, Aabb, CanonicalRay, Hit, Ray};

/// The deepest tree that traversal supports (the fixed stack size).
pub const MAX_DEPTH: usize = 64;

/// Relative widening of plane crossings (see the module docs).
const TOL_REL: f32 = 1e-5;

/// The least widening, `2^-80`: near the ray's origin the triangle test's
/// sheared coordinates are rounded to the denormal spacing `2^-149`, and a
/// canonical direction component that is not zero is at least `2^-61`, so
/// that rounding moves a plane crossing by at most `2^-87` in `t`.
const TOL_ABS: f32 = 1.0 / (1u128 << 80) as f32;

/// How far plane crossings are widened for a ray whose root interval is
/// `[t0, t1]` (shared with the packet kernel, which must widen alike).
#[inline(always)]
pub(super) fn crossing_tolerance(t0: f32, t1: f32) -> f32 {
    (TOL_REL * t0.abs().max(t1.abs())).max(TOL_ABS)
}

/// Position slack of cells, relative to the size of the coordinates
/// (`2^-16`, 256 units in the last place of `f32`).
///
/// The triangle test works on the triangle's corners less the ray's origin,
/// sheared: coordinates rounded at the scale `M` of the larger of the two,
/// so a hit it reports may lie a few `u M` (`u = 2^-24`) off the triangle
/// and so off every cell that holds it. Along the ray that is `u M / |d|`
/// in `t` on an axis whose direction component is `d`: unbounded as the ray
/// turns parallel to the plane, whatever the ray's extent through the box.
/// So every plane (the root box's faces and the splits) is taken to be
/// `slack = 2^-16 M` thick, `M` the largest coordinate magnitude of the
/// ray's origin and the tree's box. Found by the `prims` fuzzer: a ray
/// starting in the plane of a flat box at `x = -5.45e23`, almost parallel
/// to it, hit a triangle there at `t = 1e-16` (4 units off the plane in
/// `x`, where the spacing of floats is `7e16`), and the tree missed it.
const TOL_POS: f32 = 1.0 / 65_536.0;

/// The position slack of planes for a ray from `origin` through a tree of
/// box `bounds` (see [`TOL_POS`]; shared with the packet kernel).
#[inline(always)]
pub(super) fn position_slack(bounds: &Aabb, origin: Vec3) -> f32 {
    TOL_POS
        * bounds
            .min
            .abs()
            .max(bounds.max.abs())
            .max(origin.abs())
            .max_element()
}

/// The tolerance of a plane crossing on an axis whose inverse direction
/// component is `inv`: the crossing tolerance, or the slack in `t` if more
/// (kept finite, so that `tp - tol` is never `inf - inf`).
#[inline(always)]
pub(super) fn axis_tolerance(tol: f32, slack: f32, inv: f32) -> f32 {
    (slack * inv.abs()).max(tol).min(f32::MAX)
}

/// The single-ray stack of postponed subtrees, one per tree level (its
/// slots stay uninitialised until pushed; zeroing them was 3% of a ray's
/// instructions).
type Stack = kdray_runtime::FixedStack<Entry, { MAX_DEPTH + 1 }>;

/// A subtree to visit: its node and the ray's interval in its cell.
#[derive(Clone, Copy)]
pub(super) struct Entry {
    pub node: u32,
    pub t0: f32,
    pub t1: f32,
}

/// A ray prepared for traversal: origin, direction, inverse direction, the
/// crossing tolerance of each axis and the planes' position slack. The
/// per-axis values are arrays of four (`axes4`), indexed by a node's two
/// axis bits. A packet lane that goes on alone builds one from its lanes
/// (`Packet::lane`, packet/setup.rs), so that it traverses as the single
/// ray does.
pub(super) struct Prepared {
    pub origin: [f32; 4],
    pub dir: [f32; 4],
    pub inv: [f32; 4],
    pub tol: [f32; 4],
    pub slack: f32,
}

impl NodeTree {
    /// Prepare a canonical ray (`CanonicalRay::ray`) for traversal, with
    /// the root and the ray's interval in it to start from.
    #[inline(always)]
    fn prepare(&self, ray: &Ray) -> Option<(Prepared, Entry)> {
        if self.prim_count == 0 || !ray.is_traceable() {
            return None;
        }
        if self.bounds.is_empty() {
            return None;
        }
        let inv = ray.dir.recip();
        let slack = position_slack(&self.bounds, ray.origin);
        let padded = Aabb::new(
            self.bounds.min - Vec3::splat(slack),
            self.bounds.max + Vec3::splat(slack),
        );
        let (t0, t1) = padded.ray_slabs(ray.origin, inv)?;
        let tol = crossing_tolerance(t0, t1);
        let (t0, t1) = ((t0 - tol).max(ray.t_min), (t1 + tol).min(ray.t_max));
        let axis = |a: usize| axis_tolerance(tol, slack, inv[a]);
        // (NaN in either fails both comparisons and misses too.)
        if t0 > t1 || t0.is_nan() || t1.is_nan() {
            return None;
        }
        let prepared = Prepared {
            origin: axes4(ray.origin),
            dir: axes4(ray.dir),
            inv: axes4(inv),
            tol: [axis(0), axis(1), axis(2), 0.0],
            slack,
        };
        Some((prepared, Entry { node: 0, t0, t1 }))
    }

    /// Closest hit of `ray`, with `test(prim)` intersecting one primitive
    /// with `ray` over its own interval (in `ray`'s units of `t`). The hit
    /// kept is the nearest, ties going to the smaller primitive index.
    /// Traversal follows the ray's canonical form ([`Ray::canonical`]).
    #[inline]
    pub fn intersect_with<F>(&self, ray: &Ray, mut test: F) -> Option<Hit>
    where
        F: FnMut(u32) -> Option<Hit>,
    {
        self.intersect_canonical(&ray.canonical()?, |prims, nearest, cull| {
            for &prim in prims {
                if let Some(h) = test(prim) {
                    nearest.offer(h, cull);
                }
            }
        })
    }

    /// [`NodeTree::intersect_with`] for a ray already in canonical form,
    /// by leaves: `leaf(prims, nearest, cull)` tests a leaf's primitives
    /// and offers each hit, in the original ray's units, to `nearest`
    /// ([`Nearest::offer`], which lowers `cull`).
    #[inline(always)]
    pub(crate) fn intersect_canonical<F>(&self, ray: &CanonicalRay, mut leaf: F) -> Option<Hit>
    where
        F: FnMut(&[u32], &mut Nearest, &mut f32),
    {
        let (p, root) = self.prepare(&ray.ray)?;
        let mut nearest = Nearest { ray, best: None };
        // The canonical parameter beyond which no hit can beat the best.
        let mut cull = f32::INFINITY;
        self.closest_from(&p, root, &mut cull, |prims, cull| {
            leaf(prims, &mut nearest, cull)
        });
        nearest.best
    }

    /// The closest-hit traversal of the subtree of `from`: visits its cells
    /// front to back, skipping those whose interval starts beyond `cull`,
    /// and calls `visit(prims, cull)` with the primitives of each leaf,
    /// which lowers `cull` as it finds hits. Single rays start at the root; a
    /// packet lane left alone starts where it left the packet.
    #[inline(always)]
    pub(super) fn closest_from<F>(&self, p: &Prepared, from: Entry, cull: &mut f32, mut visit: F)
    where
        F: FnMut(&[u32], &mut f32),
    {
        let mut stack = Stack::new();
        let mut cur = from;
        loop {
            if cur.t0 <= *cull {
                let n = self.nodes[cur.node as usize];
                if n.is_leaf() {
                    visit(self.leaf_prims(&n), cull);
                } else if p.step(&n, &mut cur, &mut stack) {
                    continue;
                }
            }
            let Some(next) = stack.pop() else {
                return;
            };
            cur = next;
        }
    }

    /// True when `test(prim)` holds for some primitive in a cell the ray
    /// passes through: any-hit traversal that stops at the first hit.
    /// Traversal follows the ray's canonical form ([`Ray::canonical`]).
    #[inline]
    pub fn occluded_with<F>(&self, ray: &Ray, mut test: F) -> bool
    where
        F: FnMut(u32) -> bool,
    {
        ray.canonical().is_some_and(|c| {
            self.occluded_canonical(&c, |prims| prims.iter().any(|&prim| test(prim)))
        })
    }

    /// [`NodeTree::occluded_with`] for a ray already in canonical form, by
    /// leaves: true as soon as `leaf(prims)` holds for a leaf's primitives.
    #[inline(always)]
    pub(crate) fn occluded_canonical<F>(&self, ray: &CanonicalRay, leaf: F) -> bool
    where
        F: FnMut(&[u32]) -> bool,
    {
        let Some((p, root)) = self.prepare(&ray.ray) else {
            return false;
        };
        self.occluded_from(&p, root, leaf)
    }

    /// The any-hit traversal of the subtree of `from`: true as soon as
    /// `test(prims)` holds for the primitives of a leaf the ray passes
    /// through.
    #[inline(always)]
    pub(super) fn occluded_from<F>(&self, p: &Prepared, from: Entry, mut test: F) -> bool
    where
        F: FnMut(&[u32]) -> bool,
    {
        let mut stack = Stack::new();
        let mut cur = from;
        loop {
            let n = self.nodes[cur.node as usize];
            if n.is_leaf() {
                if test(self.leaf_prims(&n)) {
                    return true;
                }
            } else if p.step(&n, &mut cur, &mut stack) {
                continue;
            }
            let Some(next) = stack.pop() else {
                return false;
            };
            cur = next;
        }
    }
}

/// The nearest hit of a canonical ray so far, in the original ray's units.
pub(crate) struct Nearest<'a> {
    ray: &'a CanonicalRay,
    best: Option<Hit>,
}

impl Nearest<'_> {
    /// Keeps `h` when it comes before the best so far (nearer, or as near
    /// with a smaller primitive index), and then lowers `cull` to the last
    /// canonical parameter that converts to at most its `t`.
    #[inline(always)]
    pub(crate) fn offer(&mut self, h: Hit, cull: &mut f32) {
        if self.best.is_none_or(|b| h.is_before(&b)) {
            *cull = self.ray.last_at_most(h.t);
            self.best = Some(h);
        }
    }
}

/// `t0.max(lo)` for a `t0` that is never NaN: `lo` when it is larger, else
/// `t0` (NaN `lo` included), the narrowing of an interval at a plane. It
/// can differ from `f32::max` only in the sign of a zero, and interval
/// bounds are only ever compared, never multiplied, so no path changes;
/// the select compiles to one `maxss` (`maxps` in packets, which narrow
/// with it too), where `f32::max` needs a NaN fix-up.
#[inline(always)]
pub(super) fn narrow_t0(t0: f32, lo: f32) -> f32 {
    if lo > t0 {
        lo
    } else {
        t0
    }
}

/// `t1.min(hi)` for a `t1` that is never NaN; see [`narrow_t0`].
#[inline(always)]
pub(super) fn narrow_t1(t1: f32, hi: f32) -> f32 {
    if hi < t1 {
        hi
    } else {
        t1
    }
}

impl Prepared {
    /// One step down from inner node `n`, the node of `cur`, whose interval
    /// in its cell `cur` holds: `cur` becomes the child to enter, its
    /// interval narrowed at the plane, with the other child postponed on
    /// `stack` when the ray visits both; false when it enters neither. A
    /// child that is an empty leaf by the node's bits
    /// (`Node::empty_children`) is never entered: it holds nothing to test,
    /// so passing over it changes no answer.
    #[inline(always)]
    fn step(&self, n: &Node, cur: &mut Entry, stack: &mut Stack) -> bool {
        let axis = n.axis();
        let split = n.split_pos();
        let (left, right) = (cur.node + 1, n.right_child());
        let [left_empty, right_empty] = n.empty_children();
        let (o, d) = (self.origin[axis], self.dir[axis]);
        let Entry { t0, t1, .. } = *cur;
        if d == 0.0 {
            // Parallel to the plane: the origin's side, or both when within
            // the plane's slack of it, over the whole interval.
            let (to_left, to_right) = if o < split - self.slack {
                (!left_empty, false)
            } else if o > split + self.slack {
                (false, !right_empty)
            } else {
                (!left_empty, !right_empty)
            };
            if to_left & to_right {
                stack.push(Entry {
                    node: right,
                    t0,
                    t1,
                });
            }
            cur.node = if to_left { left } else { right };
            return to_left | to_right;
        }
        // The line crosses the plane at tp: before it on the near side.
        let tp = (split - o) * self.inv[axis];
        let ((near, near_empty), (far, far_empty)) = if d > 0.0 {
            ((left, left_empty), (right, right_empty))
        } else {
            ((right, right_empty), (left, left_empty))
        };
        let tol = self.tol[axis];
        let visit_near = t0 <= tp + tol;
        let visit_far = tp - tol <= t1;
        // Neither holds only through a NaN crossing: then both, over the
        // whole interval (a NaN bound narrows nothing, see `narrow_t0`).
        let nan = !(visit_near | visit_far);
        let go_near = (visit_near | nan) & !near_empty;
        let go_far = (visit_far | nan) & !far_empty;
        if go_near {
            if go_far {
                stack.push(Entry {
                    node: far,
                    t0: narrow_t0(t0, tp - tol),
                    t1,
                });
            }
            cur.node = near;
            cur.t1 = narrow_t1(t1, tp + tol);
            true
        } else if go_far {
            cur.node = far;
            cur.t0 = narrow_t0(t0, tp - tol);
            true
        } else {
            false
        }
    }
}
