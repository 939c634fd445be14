//! The layout of the tree: tasks' outputs are blocks of nodes with links
//! where a child was taken by another task; the top levels over the
//! regions are a block of their own; the merge lays every block out where
//! a sequential pre-order build puts its nodes.

use super::state::ParallelState;
use crate::build::cluster::Clusters;
use crate::build::memory::{reserve_in_tree, MemoryMeter};
use crate::build::subtree::LinkPoint;
use crate::geometry::Aabb;
use crate::kdtree::{Node, NodeTree, MAX_NODE_FIELD};
use crate::Error;

/// One task's output in its worker's pools.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Block {
    pub(super) id: u32,
    pub(super) node_start: usize,
    pub(super) node_count: usize,
    pub(super) prim_start: usize,
    pub(super) prim_count: usize,
    pub(super) link_start: usize,
    pub(super) link_count: usize,
}

/// A child block hanging in a parent block.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Link {
    pub(super) at: LinkPoint,
    /// The parent's right child is the linked block (false: the linked block
    /// is the parent's left child, used by the top levels).
    pub(super) right: bool,
    /// No parent node in this block (the top block's only region).
    pub(super) rootless: bool,
    pub(super) child: u32,
}

/// Where each task's block ended up, and the merge's bookkeeping.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Placed {
    pub(super) worker: u32,
    pub(super) block: u32,
    pub(super) total_nodes: usize,
    pub(super) total_prims: usize,
}

/// Pre-order top levels over regions `a..b`: inner nodes at the clustering
/// planes, each region linked in as a block.
pub(super) fn top_tree(
    c: &Clusters,
    a: usize,
    b: usize,
    depth: usize,
    nodes: &mut Vec<Node>,
    links: &mut Vec<Link>,
    region_depth: &mut [usize],
) {
    if b - a == 1 {
        // A lone region with no top node above it (one region in all).
        links.push(Link {
            at: LinkPoint {
                parent: 0,
                node_at: nodes.len() as u32,
                prim_at: 0,
            },
            right: false,
            rootless: true,
            child: a as u32,
        });
        region_depth[a] = depth;
        return;
    }
    let m = (a + b).div_ceil(2);
    let me = nodes.len();
    nodes.push(Node::inner(c.axis, c.planes[m - 1], 0));
    // Left side: a region block right after this node, or more top nodes.
    if m - a == 1 {
        links.push(Link {
            at: LinkPoint {
                parent: me as u32,
                node_at: nodes.len() as u32,
                prim_at: 0,
            },
            right: false,
            rootless: false,
            child: a as u32,
        });
        region_depth[a] = depth + 1;
    } else {
        top_tree(c, a, m, depth + 1, nodes, links, region_depth);
    }
    let right_at = nodes.len() as u32;
    nodes[me] = Node::inner(c.axis, c.planes[m - 1], right_at);
    if b - m == 1 {
        links.push(Link {
            at: LinkPoint {
                parent: me as u32,
                node_at: right_at,
                prim_at: 0,
            },
            right: true,
            rootless: false,
            child: m as u32,
        });
        region_depth[m] = depth + 1;
    } else {
        // The right top node is the next local node: an ordinary right child.
        top_tree(c, m, b, depth + 1, nodes, links, region_depth);
    }
}

/// Lay every block out in sequential pre-order into `out`.
pub(super) fn merge(
    state: &mut ParallelState,
    task_count: usize,
    scene: Aabb,
    meter: &MemoryMeter,
    n: usize,
    out: &mut NodeTree,
) -> Result<(), Error> {
    let ParallelState {
        workers,
        chunks,
        placed,
        top_nodes,
        top_links,
        pending,
        shifts,
        ..
    } = state;
    // Find each task's block.
    placed.clear();
    placed.resize(
        task_count,
        Placed {
            block: u32::MAX,
            ..Placed::default()
        },
    );
    for (w, ws) in workers.iter_mut().enumerate() {
        for (b, block) in ws.get_mut().blocks.iter().enumerate() {
            placed[block.id as usize] = Placed {
                worker: w as u32,
                block: b as u32,
                total_nodes: usize::MAX,
                total_prims: 0,
            };
        }
    }
    // Subtree sizes, children before parents: a spawned task's id is larger
    // than its parent's.
    for id in (0..task_count).rev() {
        let p = placed[id];
        if p.block == u32::MAX {
            // An id burnt by an offer the full task pool refused.
            continue;
        }
        let w = workers[p.worker as usize].get_mut();
        let block = w.blocks[p.block as usize];
        let (mut nodes, mut prims) = (block.node_count, block.prim_count);
        for l in &w.links[block.link_start..block.link_start + block.link_count] {
            let c = placed[l.child as usize];
            debug_assert!(
                c.total_nodes != usize::MAX,
                "child block sized before its parent"
            );
            nodes += c.total_nodes;
            prims += c.total_prims;
        }
        placed[id].total_nodes = nodes;
        placed[id].total_prims = prims;
    }
    let total_nodes = top_nodes.len()
        + top_links
            .iter()
            .map(|l| placed[l.child as usize].total_nodes)
            .sum::<usize>();
    let total_prims: usize = top_links
        .iter()
        .map(|l| placed[l.child as usize].total_prims)
        .sum();
    if total_nodes > MAX_NODE_FIELD as usize || total_prims > u32::MAX as usize {
        return Err(Error::ResourceLimit {
            what: "tree nodes",
            limit: MAX_NODE_FIELD as u64,
            requested: total_nodes as u64,
        });
    }
    meter.charge(total_nodes * 8 + total_prims * 4)?;
    let [node_room, prim_room] = chunks.room();
    // Every element is written below (the blocks partition the tree): the
    // last frame's are overwritten, not cleared first.
    out.nodes.truncate(total_nodes);
    reserve_in_tree(&mut out.nodes, total_nodes, node_room);
    out.nodes.resize(total_nodes, Node::default());
    out.prim_indices.truncate(total_prims);
    reserve_in_tree(&mut out.prim_indices, total_prims, prim_room);
    out.prim_indices.resize(total_prims, 0);
    out.bounds = scene;
    out.prim_count = n;
    // The top block, then every block waiting to be placed.
    pending.clear();
    let mut layout = Layout {
        placed: placed.as_slice(),
        shifts,
        pending,
        out,
    };
    place_block(
        BlockView {
            node: |i| top_nodes[i],
            prim: |_| 0,
            node_count: top_nodes.len(),
            prim_count: 0,
            links: top_links,
        },
        (0, 0),
        &mut layout,
    );
    while let Some((id, node_base, prim_base)) = layout.pending.pop() {
        let p = layout.placed[id as usize];
        let w = workers[p.worker as usize].get_mut();
        let block = w.blocks[p.block as usize];
        let links = &w.links[block.link_start..block.link_start + block.link_count];
        let ws = &w.ws;
        place_block(
            BlockView {
                node: |i| *ws.nodes.get(block.node_start + i),
                prim: |i| *ws.leaf_prims.get(block.prim_start + i),
                node_count: block.node_count,
                prim_count: block.prim_count,
                links,
            },
            (node_base, prim_base),
            &mut layout,
        );
    }
    Ok(())
}

/// One block as the merge reads it: its nodes and leaf references (by
/// position in the block) and its links, in pre-order.
pub(super) struct BlockView<'a, N, P> {
    pub(super) node: N,
    pub(super) prim: P,
    pub(super) node_count: usize,
    pub(super) prim_count: usize,
    pub(super) links: &'a [Link],
}

/// Where the merge writes: the tree, with every task's subtree size known,
/// its scratch (the shifts of one block's links, the blocks left to place).
pub(super) struct Layout<'a> {
    pub(super) placed: &'a [Placed],
    pub(super) shifts: &'a mut Vec<(usize, usize)>,
    pub(super) pending: &'a mut Vec<(u32, usize, usize)>,
    pub(super) out: &'a mut NodeTree,
}

/// Write one block's nodes and leaf references at `base` (first node, first
/// reference), each shifted past the linked subtrees inserted before it, and
/// queue its linked blocks at their own bases.
pub(super) fn place_block(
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
        placed,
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
        let c = placed[l.child as usize];
        sn += c.total_nodes;
        sp += c.total_prims;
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
