//! The fast builder's blocks: each task's output in its worker's pools, the
//! top levels over the regions as a block of their own, and the merge, which
//! lays them out with the layout both builders share (`build::layout`).

use super::state::{ParallelState, WorkerState};
use crate::build::cluster::Clusters;
use crate::build::layout::{lay_out, BlockView, Blocks, Link, LinkPoint};
use crate::build::memory::{reserve_in_tree, MemoryMeter};
use crate::geometry::Aabb;
use crate::kdtree::{Node, NodeTree};
use crate::Error;
use parking_lot::Mutex;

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

/// Where each task's block is: its worker and its index among the worker's
/// blocks (`u32::MAX` for an id burnt by a refused offer).
#[derive(Clone, Copy, Debug)]
pub(super) struct Placed {
    pub(super) worker: u32,
    pub(super) block: u32,
}

/// The blocks of a frame, in the workers' pools.
struct WorkerBlocks<'a> {
    workers: &'a mut [Mutex<WorkerState>],
    placed: &'a [Placed],
}

impl Blocks for WorkerBlocks<'_> {
    fn block(
        &mut self,
        id: u32,
    ) -> Option<BlockView<'_, impl Fn(usize) -> Node + '_, impl Fn(usize) -> u32 + '_>> {
        let p = self.placed[id as usize];
        if p.block == u32::MAX {
            return None;
        }
        let w = &*self.workers[p.worker as usize].get_mut();
        let block = w.blocks[p.block as usize];
        let ws = &w.ws;
        Some(BlockView {
            node: move |i| *ws.nodes.get(block.node_start + i),
            prim: move |i| *ws.leaf_prims.get(block.prim_start + i),
            node_count: block.node_count,
            prim_count: block.prim_count,
            links: &w.links[block.link_start..block.link_start + block.link_count],
        })
    }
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
        layout,
        ..
    } = state;
    // Find each task's block.
    placed.clear();
    placed.resize(
        task_count,
        Placed {
            worker: 0,
            block: u32::MAX,
        },
    );
    for (w, ws) in workers.iter_mut().enumerate() {
        for (b, block) in ws.get_mut().blocks.iter().enumerate() {
            placed[block.id as usize] = Placed {
                worker: w as u32,
                block: b as u32,
            };
        }
    }
    let top = BlockView {
        node: |i| top_nodes[i],
        prim: |_| 0,
        node_count: top_nodes.len(),
        prim_count: 0,
        links: top_links,
    };
    let mut blocks = WorkerBlocks { workers, placed };
    let [node_room, prim_room] = chunks.room();
    lay_out(
        top,
        task_count,
        &mut blocks,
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
