//! The fast builder's top levels over the regions, a block of their own,
//! and the merge, which lays them out with every task's block by the layout
//! both builders share (`build::blocks`).

use super::state::ParallelState;
use crate::build::blocks::{merge_blocks, BlockView, Link, LinkPoint};
use crate::build::cluster::Clusters;
use crate::build::memory::{reserve_in_tree, MemoryMeter};
use crate::geometry::Aabb;
use crate::kdtree::{Node, NodeTree};
use crate::Error;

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
        top_nodes,
        top_links,
        layout,
        ..
    } = state;
    let top = BlockView {
        nodes: |i, out: &mut [Node]| out.copy_from_slice(&top_nodes[i..i + out.len()]),
        prims: |_, _: &mut [u32]| {},
        node_count: top_nodes.len(),
        prim_count: 0,
        links: top_links,
    };
    let [node_room, prim_room] = chunks.room();
    merge_blocks(
        top,
        task_count,
        workers,
        layout,
        out,
        |out, nodes, prims| {
            meter.charge(nodes * 8 + prims * 4)?;
            // Every element is written by the layout (the blocks partition the
            // tree): the last frame's are overwritten, not cleared first.
            out.nodes.truncate(nodes);
            reserve_in_tree(&mut out.nodes, nodes, node_room);
            out.nodes.resize(nodes, Node::default());
            out.prim_indices.truncate(prims);
            reserve_in_tree(&mut out.prim_indices, prims, prim_room);
            out.prim_indices.resize(prims, 0);
            out.bounds = scene;
            out.prim_count = n;
            Ok(())
        },
    )
}
