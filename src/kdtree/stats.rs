//! Tree statistics and the SAH cost of a finished tree.

use super::NodeTree;
use crate::geometry::{Aabb, CostModel};

/// Figures of a finished tree. `sah_cost` is the protocol's: `C_trav` times
/// the surface area of every inner node plus `C_isect` times area times
/// primitives of every leaf, areas relative to the root box.
#[derive(Clone, Debug, Default, PartialEq)]
#[non_exhaustive]
pub struct TreeStats {
    /// All nodes, inner and leaves.
    pub nodes: usize,
    /// Leaves.
    pub leaves: usize,
    /// Leaves with no primitive.
    pub empty_leaves: usize,
    /// Depth of the deepest leaf (the root is depth 0).
    pub max_depth: usize,
    /// Primitive references over all leaves.
    pub prim_refs: usize,
    /// Primitives the tree was built over.
    pub prims: usize,
    /// The SAH cost of the tree.
    pub sah_cost: f64,
    /// Mean primitives per non-empty leaf.
    pub avg_leaf_size: f64,
    /// References per primitive (1 = no primitive is split).
    pub refs_per_prim: f64,
    /// Fraction of leaves that are empty.
    pub empty_leaf_fraction: f64,
    /// Leaves at each depth: `depth_histogram[d]` leaves at depth `d`.
    pub depth_histogram: Vec<usize>,
    /// Bytes the finished tree occupies (nodes and index array).
    pub bytes: usize,
}

impl NodeTree {
    /// Statistics with the SAH cost under `cost`.
    pub fn stats(&self, cost: &CostModel) -> TreeStats {
        let mut s = TreeStats {
            nodes: self.nodes.len(),
            prims: self.prim_count,
            bytes: self.nodes.len() * 8 + self.prim_indices.len() * 4,
            ..TreeStats::default()
        };
        let root_area = self.bounds.surface_area_f64();
        let rel = |cell: &Aabb| {
            if root_area > 0.0 {
                cell.surface_area_f64() / root_area
            } else {
                1.0
            }
        };
        let mut stack = vec![(0usize, self.bounds, 0usize)];
        while let Some((index, cell, depth)) = stack.pop() {
            let n = self.nodes[index];
            if n.is_leaf() {
                let count = n.prim_count() as usize;
                s.leaves += 1;
                s.prim_refs += count;
                s.empty_leaves += (count == 0) as usize;
                s.max_depth = s.max_depth.max(depth);
                if s.depth_histogram.len() <= depth {
                    s.depth_histogram.resize(depth + 1, 0);
                }
                s.depth_histogram[depth] += 1;
                s.sah_cost += cost.cost_intersect as f64 * rel(&cell) * count as f64;
            } else {
                s.sah_cost += cost.cost_traversal as f64 * rel(&cell);
                let (lo, hi) = cell.split(n.axis(), n.split_pos());
                stack.push((n.right_child() as usize, hi, depth + 1));
                stack.push((index + 1, lo, depth + 1));
            }
        }
        let full = s.leaves - s.empty_leaves;
        s.avg_leaf_size = if full > 0 {
            s.prim_refs as f64 / full as f64
        } else {
            0.0
        };
        s.refs_per_prim = if s.prims > 0 {
            s.prim_refs as f64 / s.prims as f64
        } else {
            0.0
        };
        s.empty_leaf_fraction = if s.leaves > 0 {
            s.empty_leaves as f64 / s.leaves as f64
        } else {
            0.0
        };
        s
    }
}
