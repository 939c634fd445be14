//! The sequential left-first builder of one subtree (paper, 3.5 and 4.2).
//!
//! Nodes go to a grow-only chunk pool in depth-first pre-order, so a left
//! child always follows its parent; a parent's right-child index is written
//! once its left subtree is done. Index lists live in one LIFO chunk stack:
//! the splitting pass writes a node's left list over its own (the parent's
//! list is not read again) and its right list on top of the stack; the
//! left subtree is built, then the right one, and the right list is
//! released, so every release is the most recent allocation and a path
//! down the tree holds its root's list and the right lists of its nodes,
//! not every list on it. A child that gets its parent's whole list (an
//! empty-space cut-off) is built on the parent's list itself.
//!
//! The memory is kept from frame to frame and sized between frames (see
//! [`Workspace::reset`] and [`SharedChunks`]), so a rebuild of a moving
//! input allocates nothing once it has grown to the scene's larger frames.

use std::sync::Arc;

use kdray_runtime::{ChunkPool, ChunkReserve, ChunkStack, Span};

use super::binning::{best_of_bins, bin_prims, Binned, BIN_COUNTERS};
use super::blocks::LinkPoint;
use super::direct::DirectScratch;
use super::memory::{grow_to, Charged};
use super::prims::Input;
use super::small::SmallScratch;
use super::split::{edge_cut, split_prims, Best, Geom, Params};
use super::sweep::{find_split_sweep, SweepScratch};
use crate::geometry::Aabb;
use crate::kdtree::{Node, MAX_NODE_FIELD, MAX_NODE_INDEX};
use crate::Error;

/// Elements per chunk of the index-list stack (a larger list gets a chunk
/// of its own size).
const STACK_CHUNK: usize = 1 << 16;

/// Events per chunk of the small-node builder's event stack.
const EVENT_CHUNK: usize = 1 << 14;

/// log2 of the elements per chunk of the node and leaf-reference pools:
/// small, so that the partly empty last chunk of each worker costs little
/// (32 KiB of nodes), and large enough that taking one is rare (a lock
/// every 4,096 nodes).
const POOL_CHUNK_LOG2: u32 = 12;

/// One worker's memory for subtree builds, kept from frame to frame.
#[derive(Debug)]
pub(super) struct Workspace {
    /// The index lists.
    pub lists: ChunkStack<u32>,
    /// Finished nodes, in pre-order per subtree.
    pub nodes: ChunkPool<Node>,
    /// Leaf primitive references, in the order of their leaves.
    pub leaf_prims: ChunkPool<u32>,
    /// Bin counters.
    pub counts: Vec<u32>,
    /// Exact-SAH sweep scratch.
    pub sweep: SweepScratch,
    /// The sorted event lists of the small-node builder (see `small.rs`).
    pub events: ChunkStack<u64>,
    /// The small-node builder's per-primitive scratch.
    pub small: SmallScratch,
    /// The direct builder's slabs (see `direct.rs`).
    pub direct: DirectScratch,
    /// The live elements the index-list stack, and the event stack, is kept
    /// room for (in its first chunk).
    stack_room: [usize; 2],
}

/// A workspace with chunks of its own.
impl Default for Workspace {
    fn default() -> Self {
        SharedChunks::default().workspace()
    }
}

impl Workspace {
    /// Nodes and leaf references made since the last reset.
    pub(super) fn made(&self) -> [usize; 2] {
        [self.nodes.len(), self.leaf_prims.len()]
    }

    /// The most elements the index-list stack, and the event stack, has
    /// held at once, over every frame so far.
    pub(super) fn stack_peak(&self) -> [usize; 2] {
        [self.lists.peak_used(), self.events.peak_used()]
    }

    /// Forget the last frame's contents, keeping the memory, and make room
    /// for `bins` bins, exact sweeps over `sweep_threshold` primitives, and
    /// index lists and events of `stack_peak` elements live at once in one
    /// chunk of each stack, with headroom when that passes the room (see
    /// [`grow_to`]). `stack_peak` is the high-water mark of every stack of
    /// every workspace of a build: any worker may get the largest task (and
    /// which path of lists is longest changes as the input moves). Nodes
    /// and leaf references go back to the workspace's [`SharedChunks`].
    pub(super) fn reset(
        &mut self,
        bins: usize,
        sweep_threshold: usize,
        stack_peak: [usize; 2],
    ) -> Result<(), Error> {
        let room = grow_to(self.stack_room[0], stack_peak[0]);
        self.lists.reset();
        if let Some(room) = room {
            // The old chunks go first: none is kept if the new one fails.
            self.stack_room[0] = 0;
            self.lists.try_reserve(room)?;
            self.stack_room[0] = room;
        }
        let room = grow_to(self.stack_room[1], stack_peak[1]);
        self.events.reset();
        if let Some(room) = room {
            self.events.try_reserve(room)?;
            self.stack_room[1] = room;
        }
        self.small.reserve(sweep_threshold);
        self.direct.reserve();
        self.nodes.reset();
        self.leaf_prims.reset();
        if self.counts.len() < BIN_COUNTERS * bins {
            self.counts.resize(BIN_COUNTERS * bins, 0);
        }
        self.sweep.reserve(sweep_threshold);
        Ok(())
    }

    /// Heap bytes held (the pools: the chunks they hold now).
    pub(super) fn capacity_bytes(&self) -> usize {
        self.lists.capacity_bytes()
            + self.nodes.capacity_bytes()
            + self.leaf_prims.capacity_bytes()
            + self.counts.capacity() * 4
            + self.sweep.capacity_bytes()
            + self.events.capacity_bytes()
            + self.small.capacity_bytes()
            + self.direct.capacity_bytes()
    }
}

/// The node and leaf-reference chunks of a set of workspaces (one a
/// worker), shared: a worker that builds more of a frame's tree takes more
/// of them, so what is kept depends on the size of the tree, not on how the
/// work fell to the workers.
///
/// The chunks are charged to a build's memory budget as workspaces take
/// them; the spare ones between frames are at most what an earlier frame
/// took, plus the headroom of [`SharedChunks::prepare`].
#[derive(Debug)]
pub(super) struct SharedChunks {
    nodes: Arc<ChunkReserve<Node>>,
    leaf_prims: Arc<ChunkReserve<u32>>,
    /// The nodes and leaf references, all workspaces together, the chunks
    /// are kept for.
    room: [usize; 2],
}

impl Default for SharedChunks {
    fn default() -> Self {
        SharedChunks {
            nodes: Arc::new(ChunkReserve::new(POOL_CHUNK_LOG2)),
            leaf_prims: Arc::new(ChunkReserve::new(POOL_CHUNK_LOG2)),
            room: [0; 2],
        }
    }
}

impl SharedChunks {
    /// A workspace whose pools take their chunks from this set.
    pub(super) fn workspace(&self) -> Workspace {
        Workspace {
            lists: ChunkStack::new(STACK_CHUNK),
            nodes: ChunkPool::with_reserve(self.nodes.clone()),
            leaf_prims: ChunkPool::with_reserve(self.leaf_prims.clone()),
            counts: Vec::new(),
            sweep: SweepScratch::default(),
            events: ChunkStack::new(EVENT_CHUNK),
            small: SmallScratch::default(),
            direct: DirectScratch::default(),
            stack_room: [0; 2],
        }
    }

    /// Before a frame on `workspaces` workspaces of this set, which made
    /// `made` nodes and leaf references together in the last frame (see
    /// [`Workspace::made`]; call this before they are reset): when that
    /// passed the room kept, keep chunks for half again as much (see
    /// [`grow_to`]), however the next frame's work falls to the workspaces.
    pub(super) fn prepare(&mut self, made: [usize; 2], workspaces: usize) -> Result<(), Error> {
        if let Some(room) = grow_to(self.room[0], made[0]) {
            self.nodes.try_reserve(room, workspaces)?;
            self.room[0] = room;
        }
        if let Some(room) = grow_to(self.room[1], made[1]) {
            self.leaf_prims.try_reserve(room, workspaces)?;
            self.room[1] = room;
        }
        Ok(())
    }

    /// The nodes and leaf references the chunks are kept for, all
    /// workspaces together.
    pub(super) fn room(&self) -> [usize; 2] {
        self.room
    }
}

/// Where a subtree may hand its right children to other workers.
pub(super) trait Spawn {
    /// Offer a right child (cell, geometry box, primitive list) at `depth` in
    /// the tree, `heap` its position in the subtree (root 1, children of `h`
    /// at `2h` and `2h + 1`, but a child beside an empty one at `h`), to
    /// another worker; `at` says where it hangs.
    /// Returns true when the child was taken; the subtree then leaves it out.
    fn try_spawn(&mut self, child: &Child<'_>, at: LinkPoint) -> bool;

    /// Whether some node below the node at heap position `heap` may be
    /// offered.
    fn may_spawn(&self, heap: u32) -> bool;
}

/// A right child offered to [`Spawn::try_spawn`].
#[derive(Clone, Copy, Debug)]
pub(super) struct Child<'a> {
    /// Its cell.
    pub cell: Aabb,
    /// The tight box of its primitives in the cell.
    pub geom: Geom,
    /// Its primitives.
    pub prims: &'a [u32],
    /// Its depth in the whole tree.
    pub depth: usize,
    /// Its heap position in the subtree being built.
    pub heap: u32,
    /// The reference growth of its path (see [`Params::max_duplication`]).
    pub dup: f32,
}

/// A subtree that never spawns.
pub(super) struct NoSpawn;

impl Spawn for NoSpawn {
    fn try_spawn(&mut self, _: &Child<'_>, _: LinkPoint) -> bool {
        false
    }

    fn may_spawn(&self, _: u32) -> bool {
        false
    }
}

/// A subtree build in progress on one worker.
pub(super) struct Subtree<'a, S: Spawn> {
    /// Build settings.
    pub params: &'a Params,
    /// The primitives' boxes (and triangles).
    pub input: Input<'a>,
    /// The worker's memory.
    pub ws: &'a mut Workspace,
    /// Where right children may go.
    pub spawn: S,
    /// First node of this subtree in `ws.nodes`.
    pub node_base: usize,
    /// First leaf reference of this subtree in `ws.leaf_prims`.
    pub prim_base: usize,
    /// The memory budget, charged as the workspace grows.
    pub memory: Charged<'a>,
    /// References visited: the list lengths of the nodes built so far (see
    /// [`TaskTime::visits`](super::report::TaskTime::visits)).
    pub visits: u64,
    /// The part of `visits` in nodes of at least
    /// [`BIG_NODE`](super::report::BIG_NODE) references.
    pub big_visits: u64,
    /// The bins of the node just cut at an edge of its geometry, for its
    /// child (taken by the next node built, whichever it is).
    pub kept_bins: Option<Binned>,
}

/// How many nodes between two checks of the memory budget.
const MEMORY_CHECK_NODES: usize = 4096;

impl<S: Spawn> Subtree<'_, S> {
    /// Build the subtree of `cell` over the list `span` of the index-list
    /// stack, which the build may overwrite; `geom` is the tight box of the
    /// list's boxes clipped to the cell; `depth` counts from the root of the
    /// whole tree, `heap` is the node's heap position in this subtree (1 at
    /// its root, see [`Spawn`]), `dup` the reference growth of the path down
    /// to it (see [`Params::max_duplication`]).
    pub(super) fn build(
        &mut self,
        cell: Aabb,
        geom: Geom,
        span: Span,
        depth: usize,
        heap: u32,
        dup: f32,
    ) -> Result<(), Error> {
        let n = span.len();
        // The parent's bins, when this is the child of a cut at an edge of
        // its geometry: the same list and geometry, so the same counts.
        let kept = self.kept_bins.take();
        self.visits += n as u64;
        if n >= super::report::BIG_NODE {
            self.big_visits += n as u64;
        }
        // A small node whose subtree stays on this worker: its events are
        // sorted once, for the whole subtree.
        if n <= self.params.sweep_threshold
            && n > self.params.max_leaf_prims
            && depth < self.params.max_depth
            && !self.spawn.may_spawn(heap)
        {
            return self.build_small(cell, span, depth, dup);
        }
        // Find the best split, or decide on a leaf.
        let mut binned = None;
        let split = if n <= self.params.max_leaf_prims || depth >= self.params.max_depth {
            Best::NONE
        } else {
            let Workspace {
                lists,
                counts,
                sweep,
                ..
            } = &mut *self.ws;
            let prims = lists.get(span);
            if n <= self.params.sweep_threshold {
                find_split_sweep(self.params, self.input.boxes, prims, &cell, sweep)
            } else {
                let boxes = self.input.boxes;
                let bins = kept
                    .unwrap_or_else(|| bin_prims(self.params, boxes, prims, &geom.bounds, counts));
                binned = Some(bins);
                best_of_bins(
                    self.params,
                    boxes,
                    prims,
                    &cell,
                    &geom.bounds,
                    counts,
                    &bins,
                )
            }
        };
        let Some(split) = split.choose(self.params, n) else {
            return self.leaf(span);
        };
        // The splitting pass: the left list over this one, the right list on
        // top of the stack; none for a cut at an edge of the geometry, whose
        // child gets this list.
        let edge = edge_cut(&split, &geom, n);
        // The child of a cut at an edge is binned already.
        let keep = if edge.is_some() { binned } else { None };
        // Where the left list is written: over this list, unless the split
        // might take the path's reference growth past its bound (children
        // of at most twice the references cannot when `2 dup` is within it),
        // which makes a leaf of this list: then over a copy of it.
        let copied = edge.is_none() && dup * 2.0 > self.params.max_duplication;
        let list = if copied {
            let copy = self.ws.lists.alloc(n);
            let (from, to) = self.ws.lists.read_write(span, copy);
            to.copy_from_slice(from);
            copy
        } else {
            span
        };
        let (part, rspan) = match edge {
            Some(part) => (part, None),
            None => {
                let mut rspan = self.ws.lists.alloc(n);
                let (prims, right_out) = self.ws.lists.two_mut(list, rspan);
                let part = split_prims(self.params, self.input, prims, &cell, split, right_out);
                self.ws.lists.shrink(&mut rspan, part.right);
                (part, Some(rspan))
            }
        };
        let child_dup = self
            .params
            .grown_duplication(dup, n, part.left + part.right);
        if child_dup > self.params.max_duplication {
            debug_assert!(
                copied || edge.is_some(),
                "a split over its own list passed the growth bound"
            );
            if let Some(r) = rspan {
                self.ws.lists.release(r);
            }
            if copied {
                self.ws.lists.release(list);
            }
            return self.leaf(span);
        }
        let me = self.push_node(Node::leaf(0, 0))?;
        // An empty-space cut-off that keeps every primitive hands this
        // node's whole list, in order, to its other child: that child is
        // built on this list and its copy freed at once, so a chain of
        // cut-offs keeps one list on the stack, not a copy for each. (A
        // left child with every primitive is this list already.)
        let all_right = part.left == 0 && part.right == n;
        let all_left = part.right == 0 && part.left == n && !all_right;
        let rspan = match rspan {
            Some(r) if all_right => {
                self.ws.lists.release(r);
                None
            }
            r => r,
        };
        let left_span = list.sub(0, part.left as u32);
        let right_span = if all_right {
            list
        } else {
            rspan.unwrap_or_default()
        };
        let (left_cell, right_cell) = cell.split(split.axis, part.pos);
        // Left child first, right child after it (or on another worker).
        // A child beside an empty one takes its parent's heap position: a
        // cut-off of empty space, on either side, spends no level of the
        // offers, which go down by splits of the primitives (a few cut-offs
        // in a row otherwise leave a large subtree that can offer nothing).
        // Left children are never offered, and neither is a child beside an
        // empty one: an empty child is a leaf at once, and a right child
        // with the whole list is built here, on its parent's list, where an
        // offer would copy the whole list and end this task. So no two
        // offered children share a position.
        let (left_heap, right_heap) = (
            if part.right == 0 {
                heap
            } else {
                heap.saturating_mul(2)
            },
            if part.left == 0 {
                heap
            } else {
                heap.saturating_mul(2).saturating_add(1)
            },
        );
        if all_left {
            self.kept_bins = keep;
        }
        self.build(
            left_cell,
            part.left_geom,
            left_span,
            depth + 1,
            left_heap,
            child_dup,
        )?;
        let right = self.local_node_count();
        *self.ws.nodes.get_mut(self.node_base + me) =
            Node::inner(split.axis, part.pos, right as u32)
                .with_empty_children([part.left == 0, part.right == 0]);
        let beside_empty = part.left == 0 || part.right == 0;
        let offered = !beside_empty && {
            let at = LinkPoint {
                parent: me as u32,
                node_at: right as u32,
                prim_at: (self.ws.leaf_prims.len() - self.prim_base) as u32,
            };
            let child = Child {
                cell: right_cell,
                geom: part.right_geom,
                prims: self.ws.lists.get(right_span),
                depth: depth + 1,
                heap: right_heap,
                dup: child_dup,
            };
            self.spawn.try_spawn(&child, at)
        };
        if !offered {
            if all_right {
                self.kept_bins = keep;
            }
            self.build(
                right_cell,
                part.right_geom,
                right_span,
                depth + 1,
                right_heap,
                child_dup,
            )?;
        }
        if let Some(r) = rspan {
            self.ws.lists.release(r);
        }
        if copied {
            self.ws.lists.release(list);
        }
        Ok(())
    }

    pub(super) fn local_node_count(&self) -> usize {
        self.ws.nodes.len() - self.node_base
    }

    pub(super) fn push_node(&mut self, node: Node) -> Result<usize, Error> {
        let local = self.local_node_count();
        if local >= MAX_NODE_INDEX as usize {
            return Err(Error::ResourceLimit {
                what: "tree nodes",
                limit: MAX_NODE_INDEX as u64,
                requested: local as u64 + 1,
            });
        }
        if local.is_multiple_of(MEMORY_CHECK_NODES) {
            self.memory.update(self.ws.capacity_bytes())?;
        }
        self.ws.nodes.push(node);
        Ok(local)
    }

    fn leaf(&mut self, span: Span) -> Result<(), Error> {
        let offset = self.ws.leaf_prims.len() - self.prim_base;
        let Workspace {
            lists, leaf_prims, ..
        } = &mut *self.ws;
        leaf_prims.extend_from_slice(lists.get(span));
        self.push_leaf(offset, span.len())
    }

    /// The leaf node of the `count` references just added to the leaf
    /// references at local `offset`.
    pub(super) fn push_leaf(&mut self, offset: usize, count: usize) -> Result<(), Error> {
        if offset + count > u32::MAX as usize || count > MAX_NODE_FIELD as usize {
            return Err(Error::ResourceLimit {
                what: "primitive references",
                limit: u32::MAX as u64,
                requested: (offset + count) as u64,
            });
        }
        self.push_node(Node::leaf(offset as u32, count as u32))?;
        Ok(())
    }
}
