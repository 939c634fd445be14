//! A build made as subtree tasks, the core the fast and the exact builder
//! share: the task runner, each task's output as a *block* and the layout
//! of the blocks into one tree.
//!
//! A task builds its subtree left-first into its worker's output, appending
//! its nodes and leaf references in pre-order, indices local to the block,
//! with a *link* wherever it handed a child subtree to another task. The
//! layout puts every node and reference where a sequential pre-order build
//! puts it (a linked subtree goes where its parent's left subtree ends), so
//! the tree is byte for byte the same whatever the thread count, the
//! task pool's capacity and the scheduling.
//!
//! A task's id is larger than the id of the task that offered it (ids are
//! handed out as children are offered, while the offering task runs), so
//! the subtree sizes are found children first in one pass down the ids.

use kdray_runtime::{TaskContext, TaskPool, WorkerPool};
use parking_lot::Mutex;

use crate::kdtree::{Node, NodeTree, MAX_NODE_INDEX};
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
pub(crate) fn lone_root() -> BlockView<'static, impl NodeSource, impl PrimSource> {
    const ROOT: [Link; 1] = [Link {
        at: LinkPoint {
            parent: 0,
            node_at: 0,
            prim_at: 0,
        },
        right: false,
        rootless: true,
        child: 0,
    }];
    BlockView {
        nodes: |_, _: &mut [Node]| {},
        prims: |_, _: &mut [u32]| {},
        node_count: 0,
        prim_count: 0,
        links: &ROOT,
    }
}

/// Copies a block's nodes `start..start + out.len()` into `out`.
pub(crate) trait NodeSource: Fn(usize, &mut [Node]) {}
impl<F: Fn(usize, &mut [Node])> NodeSource for F {}

/// Copies a block's leaf references `start..start + out.len()` into `out`.
pub(crate) trait PrimSource: Fn(usize, &mut [u32]) {}
impl<F: Fn(usize, &mut [u32])> PrimSource for F {}

/// One block as the layout reads it: its nodes and leaf references (by
/// position in the block: `nodes(start, out)` copies nodes `start..` into
/// `out`, `prims` references alike) and its links, in pre-order.
pub(crate) struct BlockView<'a, N, P> {
    pub(crate) nodes: N,
    pub(crate) prims: P,
    pub(crate) node_count: usize,
    pub(crate) prim_count: usize,
    pub(crate) links: &'a [Link],
}

/// One task's block in its worker's output.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Block {
    pub(crate) id: u32,
    pub(crate) node_start: usize,
    pub(crate) node_count: usize,
    pub(crate) prim_start: usize,
    pub(crate) prim_count: usize,
    pub(crate) link_start: usize,
    pub(crate) link_count: usize,
}

/// Where a worker's output is when a task starts: its block begins there.
#[derive(Clone, Copy, Debug)]
pub(crate) struct BlockStart {
    /// The block's first node in the output.
    pub(crate) nodes: usize,
    /// Its first leaf reference.
    pub(crate) prims: usize,
    links: usize,
}

/// A worker's output: the nodes, leaf references and links of the blocks
/// of the tasks it ran, one block after another, and the blocks.
pub(crate) trait Output {
    /// Nodes written so far.
    fn node_count(&self) -> usize;
    /// Leaf references written so far.
    fn prim_count(&self) -> usize;
    /// Copies the output's nodes `start..start + out.len()` into `out`.
    fn copy_nodes(&self, start: usize, out: &mut [Node]);
    /// Copies the output's leaf references `start..start + out.len()`.
    fn copy_prims(&self, start: usize, out: &mut [u32]);
    /// The links of every block.
    fn links(&self) -> &[Link];
    /// The blocks, in the order their tasks ran.
    fn blocks(&self) -> &[Block];
    /// Record a finished block.
    fn push_block(&mut self, block: Block);

    /// Where the next block starts.
    fn block_start(&self) -> BlockStart {
        BlockStart {
            nodes: self.node_count(),
            prims: self.prim_count(),
            links: self.links().len(),
        }
    }

    /// Record task `id`'s block: what was written since `start`.
    fn finish_block(&mut self, id: u32, start: BlockStart) -> Block {
        let block = Block {
            id,
            node_start: start.nodes,
            node_count: self.node_count() - start.nodes,
            prim_start: start.prims,
            prim_count: self.prim_count() - start.prims,
            link_start: start.links,
            link_count: self.links().len() - start.links,
        };
        self.push_block(block);
        block
    }
}

/// Run the tasks of `queue` on `pool`, each with its worker's state
/// (locked for the task); once a task fails, the tasks after it do
/// nothing, and the first error is the answer.
pub(crate) fn run_tasks<T: Send, W: Send>(
    pool: &WorkerPool,
    queue: &TaskPool<T>,
    workers: &[Mutex<W>],
    run: impl Fn(&TaskContext<'_, T>, &mut W, T) -> Result<(), Error> + Sync,
) -> Result<(), Error> {
    let error = Mutex::new(None::<Error>);
    pool.run_tasks(queue, |ctx, task| {
        if error.lock().is_some() {
            return;
        }
        let mut worker = workers[ctx.worker()].lock();
        if let Err(e) = run(ctx, &mut worker, task) {
            error.lock().get_or_insert(e);
        }
    });
    error.into_inner().map_or(Ok(()), Err)
}

/// Where each task's block is: its worker and its index among the worker's
/// blocks (`u32::MAX` for an id burnt by a refused offer).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Placed {
    worker: u32,
    block: u32,
}

/// The blocks of a build, by task id: in the workers' outputs.
struct WorkerBlocks<'a, O> {
    workers: &'a mut [Mutex<O>],
    placed: &'a [Placed],
}

impl<O: Output> WorkerBlocks<'_, O> {
    /// Task `id`'s block, or `None` for an id no task has (an offer that
    /// the full task pool refused burns its id).
    fn block(
        &mut self,
        id: u32,
    ) -> Option<BlockView<'_, impl NodeSource + '_, impl PrimSource + '_>> {
        let p = self.placed[id as usize];
        if p.block == u32::MAX {
            return None;
        }
        let w = &*self.workers[p.worker as usize].get_mut();
        let block = w.blocks()[p.block as usize];
        Some(BlockView {
            nodes: move |i, out: &mut [Node]| w.copy_nodes(block.node_start + i, out),
            prims: move |i, out: &mut [u32]| w.copy_prims(block.prim_start + i, out),
            node_count: block.node_count,
            prim_count: block.prim_count,
            links: &w.links()[block.link_start..block.link_start + block.link_count],
        })
    }
}

/// Lay the blocks of `task_count` tasks, in the outputs of `workers`, under
/// the block `top`, out into `out` in sequential pre-order (see
/// [`lay_out`]); `placed` is scratch.
///
/// # Errors
///
/// As [`lay_out`].
pub(crate) fn merge_blocks<O: Output>(
    top: BlockView<'_, impl NodeSource, impl PrimSource>,
    task_count: usize,
    workers: &mut [Mutex<O>],
    scratch: &mut LayoutScratch,
    out: &mut NodeTree,
    size: impl FnOnce(&mut NodeTree, usize, usize) -> Result<(), Error>,
) -> Result<(), Error> {
    // Find each task's block.
    let mut placed = std::mem::take(&mut scratch.placed);
    placed.clear();
    placed.resize(
        task_count,
        Placed {
            worker: 0,
            block: u32::MAX,
        },
    );
    for (w, output) in workers.iter_mut().enumerate() {
        for (b, block) in output.get_mut().blocks().iter().enumerate() {
            placed[block.id as usize] = Placed {
                worker: w as u32,
                block: b as u32,
            };
        }
    }
    let mut blocks = WorkerBlocks {
        workers,
        placed: &placed,
    };
    let laid = lay_out(top, task_count, &mut blocks, scratch, out, size);
    scratch.placed = placed;
    laid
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
    /// Where each task's block is.
    placed: Vec<Placed>,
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
        self.placed.clear();
        self.placed.reserve(tasks);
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
fn lay_out<O: Output>(
    top: BlockView<'_, impl NodeSource, impl PrimSource>,
    task_count: usize,
    blocks: &mut WorkerBlocks<'_, O>,
    scratch: &mut LayoutScratch,
    out: &mut NodeTree,
    size: impl FnOnce(&mut NodeTree, usize, usize) -> Result<(), Error>,
) -> Result<(), Error> {
    let LayoutScratch {
        sizes,
        shifts,
        pending,
        ..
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
    if total_nodes > MAX_NODE_INDEX as usize || total_prims > u32::MAX as usize {
        return Err(Error::ResourceLimit {
            what: "tree nodes",
            limit: MAX_NODE_INDEX as u64,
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
    block: BlockView<'_, impl NodeSource, impl PrimSource>,
    base: (usize, usize),
    layout: &mut Layout<'_>,
) {
    let BlockView {
        nodes,
        prims,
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
    // Own nodes, in runs between the links (run k lies after the subtrees
    // of links 0..k), copied, then their references rewritten in place.
    let mut from = 0;
    for (k, &(shift, prim_shift)) in shifts.iter().enumerate() {
        let to = links.get(k).map_or(node_count, |l| l.at.node_at as usize);
        let at = node_base + from + shift;
        let run = &mut out.nodes[at..at + (to - from)];
        nodes(from, run);
        for n in run {
            if n.is_leaf() {
                // Shifted by the links before this leaf in pre-order (by
                // node position, so an empty leaf lands where a sequential
                // build puts it).
                let off = n.prim_offset() as usize;
                n.set_prim_offset((prim_base + off + prim_shift) as u32);
            } else {
                let r = n.right_child() as usize;
                n.set_right_child((node_base + r + node_shift(r)) as u32);
            }
        }
        from = to;
    }
    // Own references, in runs between the links alike.
    let mut from = 0;
    for (k, &(_, shift)) in shifts.iter().enumerate() {
        let to = links.get(k).map_or(prim_count, |l| l.at.prim_at as usize);
        let at = prim_base + from + shift;
        prims(from, &mut out.prim_indices[at..at + (to - from)]);
        from = to;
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
