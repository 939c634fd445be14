//! The validator: the invariants every kd-tree of kdray keeps. Public, so
//! tests and users can check trees over their own primitives.

use super::{NodeTree, MAX_DEPTH};
use crate::geometry::Aabb;
use crate::Error;

impl NodeTree {
    /// Check the tree over `prim_count` primitives whose boxes `bounds(i)`
    /// gives:
    /// - the nodes form one tree in pre-order: every node is reached exactly
    ///   once from the root, left children follow their parent, right
    ///   children lie beyond it, no deeper than [`MAX_DEPTH`];
    /// - a child an inner node marks empty ([`Node::empty_children`](super::Node::empty_children))
    ///   is an empty leaf;
    /// - every split lies inside its parent's cell;
    /// - every leaf's range lies in the index array, its indices are in range
    ///   and each of its primitives' boxes overlaps the leaf's cell;
    /// - the root box holds every primitive's box, and every primitive with a
    ///   non-empty box is referenced by some leaf.
    pub fn validate_with(
        &self,
        prim_count: usize,
        bounds: impl Fn(usize) -> Aabb,
    ) -> Result<(), Error> {
        let bad = |node: usize, message: String| Err(Error::InvalidTree { node, message });
        if self.prim_count != prim_count {
            return bad(
                0,
                format!(
                    "built over {} primitives, checked against {prim_count}",
                    self.prim_count
                ),
            );
        }
        if self.nodes.is_empty() {
            return bad(0, "no root node".into());
        }
        let mut referenced = vec![false; prim_count];
        let mut visited = vec![false; self.nodes.len()];
        let mut stack = vec![(0usize, self.bounds, 0usize)];
        while let Some((index, cell, depth)) = stack.pop() {
            if index >= self.nodes.len() {
                return bad(
                    index,
                    format!("index beyond the {} nodes", self.nodes.len()),
                );
            }
            if std::mem::replace(&mut visited[index], true) {
                return bad(index, "reached twice".into());
            }
            if depth > MAX_DEPTH {
                return bad(index, format!("depth {depth} exceeds {MAX_DEPTH}"));
            }
            let n = self.nodes[index];
            if n.is_leaf() {
                let (start, count) = (n.prim_offset() as usize, n.prim_count() as usize);
                if start + count > self.prim_indices.len() {
                    return bad(
                        index,
                        format!(
                            "leaf range {start}+{count} beyond the {} indices",
                            self.prim_indices.len()
                        ),
                    );
                }
                for &p in &self.prim_indices[start..start + count] {
                    let p = p as usize;
                    if p >= prim_count {
                        return bad(index, format!("primitive {p} out of range"));
                    }
                    if !bounds(p).overlaps(&cell) {
                        return bad(
                            index,
                            format!("primitive {p} does not overlap the leaf's cell {cell:?}"),
                        );
                    }
                    referenced[p] = true;
                }
            } else {
                let (axis, pos) = (n.axis(), n.split_pos());
                if !(cell.min[axis] <= pos && pos <= cell.max[axis]) {
                    return bad(
                        index,
                        format!("split {pos} on axis {axis} outside the cell {cell:?}"),
                    );
                }
                let right = n.right_child() as usize;
                if right <= index + 1 {
                    return bad(
                        index,
                        format!("right child {right} does not lie beyond the left child"),
                    );
                }
                // A child marked empty must be an empty leaf: traversal never
                // enters it.
                for (child, marked) in [index + 1, right].into_iter().zip(n.empty_children()) {
                    let empty = self.nodes.get(child).is_some_and(|c| c.is_empty_leaf());
                    if marked && !empty {
                        return bad(
                            index,
                            format!("child {child} is marked empty but is not an empty leaf"),
                        );
                    }
                }
                let (lo, hi) = cell.split(axis, pos);
                stack.push((right, hi, depth + 1));
                stack.push((index + 1, lo, depth + 1));
            }
        }
        if let Some(i) = visited.iter().position(|v| !v) {
            return bad(i, "not reachable from the root".into());
        }
        for (p, &seen) in referenced.iter().enumerate() {
            let b = bounds(p);
            if b.is_empty() {
                continue;
            }
            if !self.bounds.contains_box(&b) {
                return bad(0, format!("primitive {p} lies outside the root box"));
            }
            if !seen {
                return bad(0, format!("primitive {p} is referenced by no leaf"));
            }
        }
        Ok(())
    }
}
