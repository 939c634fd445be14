//! The layout of a tree built as tasks, shared by the fast and the exact
//! builder. Each task writes a *block*: its nodes and leaf references in
//! pre-order, indices local to it, with a *link* wherever a child subtree
//! went to another task. Laying the blocks out puts every node and
//! reference where a sequential pre-order build puts it, so the tree is
//! the same whatever the thread count and the scheduling.
//!
//! A task's id is larger than the id of the task that offered it (ids are
//! handed out as children are offered, while the offering task runs), so
//! the subtree sizes are found children first in one pass down the ids.

use crate::kdtree::{Node, NodeTree, MAX_NODE_FIELD};
use crate::Error;

/// Where a child taken by another task hangs in its parent's block.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(crate) struct LinkPoint {
    /// Local index of the parent node.
    pub parent: u32,
    /// Local node position where the child subtree belongs in pre-order.
    pub node_at: u32,
    /// Local leaf-reference position where its references belong.
    pub prim_at: u32,
}

/// A child block hanging in a parent block.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Link {
    pub(crate) at: LinkPoint,
    /// The parent's right child is the linked block (false: the linked block
    /// is the parent's left child, used by the fast builder's top levels).
    pub(crate) right: bool,
    /// No parent node in this block (a top block over one subtree).
    pub(crate) rootless: bool,
    /// The linked block's task.
    pub(crate) child: u32,
}

/// The top block over a single task, `0`: no nodes of its own, the task's
/// subtree is the whole tree.
pub(crate) const LONE_ROOT: [Link; 1] = [Link {
    at: LinkPoint {
        parent: 0,
        node_at: 0,
        prim_at: 0,
    },
    right: false,
    rootless: true,
    child: 0,
}];

/// One block as the layout reads it: its nodes and leaf references (by
/// position in the block) and its links, in pre-order.
pub(crate) struct BlockView<'a, N, P> {
    pub(crate) node: N,
    pub(crate) prim: P,
    pub(crate) node_count: usize,
    pub(crate) prim_count: usize,
    pub(crate) links: &'a [Link],
}

/// The blocks of a build, by task id.
pub(crate) trait Blocks {
    /// Task `id`'s block, or `None` for an id no task has (an offer that
    /// the full task pool refused burns its id).
    fn block(
        &mut self,
        id: u32,
    ) -> Option<BlockView<'_, impl Fn(usize) -> Node + '_, impl Fn(usize) -> u32 + '_>>;
}

/// Nodes and leaf references of a task's whole subtree.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Size {
    pub(crate) nodes: usize,
    pub(crate) prims: usize,
}

/// The layout's scratch, kept by a builder that rebuilds every frame so
/// that a frame allocates nothing.
#[derive(Debug, Default)]
pub(crate) struct LayoutScratch {
    /// Each task's subtree size.
    sizes: Vec<Size>,
    /// The shifts of one block's links.
    shifts: Vec<(usize, usize)>,
    /// Blocks left to place: task, first node, first reference.
    pending: Vec<(u32, usize, usize)>,
}

impl LayoutScratch {
    /// Room for a build of up to `tasks` tasks.
    pub(crate) fn reserve(&mut self, tasks: usize) {
        self.sizes.clear();
        self.sizes.reserve(tasks);
        self.pending.reserve(tasks);
        self.shifts.reserve(tasks + 1);
    }
}

/// Lay the blocks of `task_count` tasks, under the block `top`, out into
/// `out` in sequential pre-order. `size(out, nodes, references)` makes room
/// for the whole tree in `out`'s arrays (every element is then written).
///
/// # Errors
///
/// [`Error::ResourceLimit`] when the tree overflows the node or reference
/// fields; `size`'s errors.
pub(crate) fn lay_out(
    top: BlockView<'_, impl Fn(usize) -> Node, impl Fn(usize) -> u32>,
    task_count: usize,
    blocks: &mut impl Blocks,
    scratch: &mut LayoutScratch,
    out: &mut NodeTree,
    size: impl FnOnce(&mut NodeTree, usize, usize) -> Result<(), Error>,
) -> Result<(), Error> {
    let LayoutScratch {
        sizes,
        shifts,
        pending,
    } = scratch;
    // Subtree sizes, children before parents.
    const UNSIZED: Size = Size {
        nodes: usize::MAX,
        prims: 0,
    };
    sizes.clear();
    sizes.resize(task_count, UNSIZED);
    for id in (0..task_count).rev() {
        let Some(b) = blocks.block(id as u32) else {
            continue;
        };
        let (mut nodes, mut prims) = (b.node_count, b.prim_count);
        for l in b.links {
            let c = sizes[l.child as usize];
            debug_assert!(c.nodes != usize::MAX, "child block sized before its parent");
            nodes += c.nodes;
            prims += c.prims;
        }
        sizes[id] = Size { nodes, prims };
    }
    let total = |own: usize, of: fn(&Size) -> usize| {
        own + top
            .links
            .iter()
            .map(|l| of(&sizes[l.child as usize]))
            .sum::<usize>()
    };
    let (total_nodes, total_prims) = (
        total(top.node_count, |s| s.nodes),
        total(top.prim_count, |s| s.prims),
    );
    if total_nodes > MAX_NODE_FIELD as usize || total_prims > u32::MAX as usize {
        return Err(Error::ResourceLimit {
            what: "tree nodes",
            limit: MAX_NODE_FIELD as u64,
            requested: total_nodes as u64,
        });
    }
    size(out, total_nodes, total_prims)?;
    // The top block, then every block waiting to be placed.
    pending.clear();
    let mut layout = Layout {
        sizes: sizes.as_slice(),
        shifts,
        pending,
        out,
    };
    place_block(top, (0, 0), &mut layout);
    while let Some((id, node_base, prim_base)) = layout.pending.pop() {
        let block = blocks.block(id).expect("every linked task ran");
        place_block(block, (node_base, prim_base), &mut layout);
    }
    Ok(())
}

/// Where the layout writes: the tree, with every task's subtree size known,
/// its scratch (the shifts of one block's links, the blocks left to place).
struct Layout<'a> {
    sizes: &'a [Size],
    shifts: &'a mut Vec<(usize, usize)>,
    pending: &'a mut Vec<(u32, usize, usize)>,
    out: &'a mut NodeTree,
}

/// Write one block's nodes and leaf references at `base` (first node, first
/// reference), each shifted past the linked subtrees inserted before it, and
/// queue its linked blocks at their own bases.
fn place_block(
    block: BlockView<'_, impl Fn(usize) -> Node, impl Fn(usize) -> u32>,
    base: (usize, usize),
    layout: &mut Layout<'_>,
) {
    let BlockView {
        node,
        prim,
        node_count,
        prim_count,
        links,
    } = block;
    let Layout {
        sizes,
        shifts,
        pending,
        out,
    } = layout;
    let (node_base, prim_base) = base;
    // shifts[k]: nodes and references of links 0..k (inserted before link k).
    shifts.clear();
    let (mut sn, mut sp) = (0usize, 0usize);
    for l in links {
        shifts.push((sn, sp));
        let c = sizes[l.child as usize];
        sn += c.nodes;
        sp += c.prims;
    }
    shifts.push((sn, sp));
    let node_shift = |i: usize| shifts[links.partition_point(|l| l.at.node_at as usize <= i)].0;
    // Own nodes, in order, with their references rewritten.
    let (mut k, mut shift) = (0usize, 0usize);
    for i in 0..node_count {
        while k < links.len() && links[k].at.node_at as usize <= i {
            k += 1;
            shift = shifts[k].0;
        }
        let mut n = node(i);
        if n.is_leaf() {
            // Shifted by the links before this leaf in pre-order (by node
            // position, so an empty leaf lands where a sequential build puts it).
            let off = n.prim_offset() as usize;
            n.set_prim_offset((prim_base + off + shifts[k].1) as u32);
        } else {
            let r = n.right_child() as usize;
            n.set_right_child((node_base + r + node_shift(r)) as u32);
        }
        out.nodes[node_base + i + shift] = n;
    }
    let (mut k, mut shift) = (0usize, 0usize);
    for i in 0..prim_count {
        while k < links.len() && links[k].at.prim_at as usize <= i {
            k += 1;
            shift = shifts[k].1;
        }
        out.prim_indices[prim_base + i + shift] = prim(i);
    }
    // Linked blocks: each right where its subtree belongs in pre-order.
    for (k, l) in links.iter().enumerate() {
        let child_nodes = node_base + l.at.node_at as usize + shifts[k].0;
        let child_prims = prim_base + l.at.prim_at as usize + shifts[k].1;
        if l.right && !l.rootless {
            let parent = l.at.parent as usize;
            let parent = node_base + parent + node_shift(parent);
            out.nodes[parent].set_right_child(child_nodes as u32);
        }
        pending.push((l.child, child_nodes, child_prims));
    }
}
