//! The compact 8-byte node of a finished tree.
//!
//! Bit layout (two little words):
//! ```text
//! word 0: bits 0..2  kind: 0, 1, 2 = inner node split on x, y, z; 3 = leaf
//!         inner: bit 2 set when the left child is an empty leaf, bit 3
//!                when the right child is; bits 4..32 index of the right
//!                child
//!         leaf:  bits 2..32 primitive count
//! word 1: inner: the split position as f32 bits; leaf: offset of the leaf's
//!         first entry in the tree's primitive-index array
//! ```
//! The left child of an inner node is the next node in the array; the right
//! child is found by index. Every tree keeps its nodes in depth-first
//! pre-order, so the root is node 0.
//!
//! The empty-child bits let traversal pass over a child that holds nothing
//! without loading it: most leaves a ray reaches are cut-offs of empty space
//! (on the bunny's standard view, 4.2 of the 5.0 leaves a primary ray
//! visits). A bit is only ever set for a child that is an empty leaf; a
//! clear bit says nothing, so a tree without them (`Node::inner`) traces the
//! same, only slower. [`NodeTree::validate_with`](super::NodeTree::validate_with)
//! checks them.

/// The largest leaf primitive count a node can hold (30 bits).
pub const MAX_NODE_FIELD: u32 = (1 << 30) - 1;

/// The largest node index an inner node can point to (28 bits): a tree
/// holds at most `MAX_NODE_INDEX + 1` nodes.
pub const MAX_NODE_INDEX: u32 = (1 << 28) - 1;

const LEAF: u32 = 3;

/// The empty-child bits of an inner node.
const LEFT_EMPTY: u32 = 1 << 2;
const RIGHT_EMPTY: u32 = 1 << 3;
const RIGHT_SHIFT: u32 = 4;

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
    /// `right`, with neither empty-child bit set. `right` must not exceed
    /// [`MAX_NODE_INDEX`].
    #[inline]
    pub fn inner(axis: usize, pos: f32, right: u32) -> Node {
        debug_assert!(axis < 3, "axis {axis} out of range");
        debug_assert!(
            right <= MAX_NODE_INDEX,
            "right child index overflows 28 bits"
        );
        Node {
            word0: (right << RIGHT_SHIFT) | axis as u32,
            word1: pos.to_bits(),
        }
    }

    /// This inner node with its empty-child bits set to `[left, right]`:
    /// set a bit only for a child that is an empty leaf.
    #[inline]
    pub fn with_empty_children(self, [left, right]: [bool; 2]) -> Node {
        debug_assert!(!self.is_leaf());
        let bits = (left as u32 * LEFT_EMPTY) | (right as u32 * RIGHT_EMPTY);
        Node {
            word0: (self.word0 & !(LEFT_EMPTY | RIGHT_EMPTY)) | bits,
            ..self
        }
    }

    /// The empty-child bits of an inner node, `[left, right]`: true for a
    /// child that is an empty leaf (false says nothing).
    #[inline(always)]
    pub fn empty_children(&self) -> [bool; 2] {
        [self.word0 & LEFT_EMPTY != 0, self.word0 & RIGHT_EMPTY != 0]
    }

    /// True for a leaf with no primitive.
    #[inline]
    pub fn is_empty_leaf(&self) -> bool {
        self.is_leaf() && self.prim_count() == 0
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
        self.word0 >> RIGHT_SHIFT
    }

    /// Rewrite the right child index (used when subtrees are merged),
    /// keeping the axis and the empty-child bits.
    #[inline]
    pub(crate) fn set_right_child(&mut self, right: u32) {
        debug_assert!(!self.is_leaf());
        debug_assert!(right <= MAX_NODE_INDEX);
        self.word0 = (right << RIGHT_SHIFT) | (self.word0 & ((1 << RIGHT_SHIFT) - 1));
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
            let empty = match self.empty_children() {
                [false, false] => "",
                [true, false] => ", left empty",
                [false, true] => ", right empty",
                [true, true] => ", both empty",
            };
            write!(
                f,
                "Inner({} = {}, right {}{empty})",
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
        let n = Node::inner(2, -1.5, MAX_NODE_INDEX);
        assert!(!n.is_leaf());
        assert_eq!(
            (n.axis(), n.split_pos(), n.right_child(), n.empty_children()),
            (2, -1.5, MAX_NODE_INDEX, [false, false])
        );
        for bits in [[true, false], [false, true], [true, true], [false, false]] {
            let mut m = n.with_empty_children(bits);
            assert_eq!(
                (m.axis(), m.split_pos(), m.right_child(), m.empty_children()),
                (2, -1.5, MAX_NODE_INDEX, bits)
            );
            m.set_right_child(7);
            assert_eq!(
                (m.axis(), m.right_child(), m.empty_children()),
                (2, 7, bits)
            );
        }
        let l = Node::leaf(u32::MAX, 7);
        assert!(l.is_leaf());
        assert_eq!((l.prim_offset(), l.prim_count()), (u32::MAX, 7));
    }
}
