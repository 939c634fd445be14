//! The compact 8-byte node of a finished tree.
//!
//! Bit layout (two little words):
//! ```text
//! word 0: bits 0..2  kind: 0, 1, 2 = inner node split on x, y, z; 3 = leaf
//!         bits 2..32 inner: index of the right child; leaf: primitive count
//! word 1: inner: the split position as f32 bits; leaf: offset of the leaf's
//!         first entry in the tree's primitive-index array
//! ```
//! The left child of an inner node is the next node in the array; the right
//! child is found by index. Every tree keeps its nodes in depth-first
//! pre-order, so the root is node 0.

/// The largest node index or leaf primitive count a node can hold (30 bits).
pub const MAX_NODE_FIELD: u32 = (1 << 30) - 1;

const LEAF: u32 = 3;

/// One node of a finished tree: an inner node (axis, split, right child) or a
/// leaf (primitive offset and count).
#[derive(Clone, Copy, Default, PartialEq, Eq, Hash)]
#[repr(C)]
pub struct Node {
    word0: u32,
    word1: u32,
}

const _: () = assert!(std::mem::size_of::<Node>() == 8);

impl Node {
    /// An inner node split on `axis` at `pos`, whose right child is node
    /// `right`. `right` must not exceed [`MAX_NODE_FIELD`].
    #[inline]
    pub fn inner(axis: usize, pos: f32, right: u32) -> Node {
        debug_assert!(axis < 3, "axis {axis} out of range");
        debug_assert!(
            right <= MAX_NODE_FIELD,
            "right child index overflows 30 bits"
        );
        Node {
            word0: (right << 2) | axis as u32,
            word1: pos.to_bits(),
        }
    }

    /// A leaf of `count` primitives starting at `offset` in the index array.
    /// `count` must not exceed [`MAX_NODE_FIELD`].
    #[inline]
    pub fn leaf(offset: u32, count: u32) -> Node {
        debug_assert!(count <= MAX_NODE_FIELD, "leaf count overflows 30 bits");
        Node {
            word0: (count << 2) | LEAF,
            word1: offset,
        }
    }

    /// True for a leaf.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.word0 & 3 == LEAF
    }

    /// The split axis of an inner node (0, 1, 2).
    #[inline]
    pub fn axis(&self) -> usize {
        (self.word0 & 3) as usize
    }

    /// The split position of an inner node.
    #[inline]
    pub fn split_pos(&self) -> f32 {
        f32::from_bits(self.word1)
    }

    /// The right child index of an inner node.
    #[inline]
    pub fn right_child(&self) -> u32 {
        self.word0 >> 2
    }

    /// Rewrite the right child index (used when subtrees are merged).
    #[inline]
    pub(crate) fn set_right_child(&mut self, right: u32) {
        debug_assert!(!self.is_leaf());
        debug_assert!(right <= MAX_NODE_FIELD);
        self.word0 = (right << 2) | (self.word0 & 3);
    }

    /// The number of primitives of a leaf.
    #[inline]
    pub fn prim_count(&self) -> u32 {
        self.word0 >> 2
    }

    /// The offset of a leaf's primitives in the index array.
    #[inline]
    pub fn prim_offset(&self) -> u32 {
        self.word1
    }

    /// Rewrite the offset of a leaf (used when subtrees are merged).
    #[inline]
    pub(crate) fn set_prim_offset(&mut self, offset: u32) {
        debug_assert!(self.is_leaf());
        self.word1 = offset;
    }
}

impl std::fmt::Debug for Node {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_leaf() {
            write!(
                f,
                "Leaf(offset {}, count {})",
                self.prim_offset(),
                self.prim_count()
            )
        } else {
            write!(
                f,
                "Inner({} = {}, right {})",
                ["x", "y", "z"][self.axis()],
                self.split_pos(),
                self.right_child()
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_round_trip() {
        let n = Node::inner(2, -1.5, MAX_NODE_FIELD);
        assert!(!n.is_leaf());
        assert_eq!(
            (n.axis(), n.split_pos(), n.right_child()),
            (2, -1.5, MAX_NODE_FIELD)
        );
        let l = Node::leaf(u32::MAX, 7);
        assert!(l.is_leaf());
        assert_eq!((l.prim_offset(), l.prim_count()), (u32::MAX, 7));
    }
}
