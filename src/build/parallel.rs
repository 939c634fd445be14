//! The parallel build (paper, section 4): bounds, clustering, subtree tasks
//! on the runtime's task pool, and the merge into one flat tree.
//!
//! Every region of the initial clustering is a task. A worker builds its
//! task's subtree left-first into its own chunk pools; while the subtree is
//! shallow (`spawn_depth` splits of its primitives: cut-offs of empty space
//! do not count) it offers each right child that holds primitives, and not
//! its parent's whole list, to the task pool, building the child itself
//! when the pool is full.
//! Each task's nodes form one contiguous *block* in its worker's node pool,
//! pre-ordered, with *links* where an offered child was taken.
//!
//! The merge lays every block out exactly where a sequential pre-order build
//! would have put its nodes (a linked subtree is inserted at the point where
//! its parent's left subtree ends), so the tree is byte for byte the same
//! whichever worker built what and whether an offer was taken.

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Instant;

use kdray_runtime::{TaskContext, TaskPool, WorkerPool};
use parking_lot::Mutex;

use super::cluster::{bin_slice, choose_planes, Clusters};
use super::memory::{grow_to, reserve_in_tree, Charged, MemoryMeter};
use super::prims::{Input, PrimBox, PrimBoxes};
use super::report::{self, lap, Clock, PhaseKind, TaskTime};
use super::split::{Geom, Params};
use super::subtree::{Child, LinkPoint, SharedChunks, Spawn, Subtree, Workspace, LEFT};
use super::BuildConfig;
use crate::geometry::{Aabb, Mesh};
use crate::kdtree::{Node, NodeTree, MAX_NODE_FIELD};
use crate::Error;

/// What a task builds.
#[derive(Clone, Copy, Debug)]
enum TaskKind {
    /// Claim regions of the clustering one after another until none is left
    /// (as many of these are seeded as the pool holds, at most one per region).
    Regions,
    /// Region `j` of the clustering.
    Region(u32),
    /// An offered right child, its data in spawn slot `s`.
    Spawned(u32),
}

/// A unit of work in the task pool.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Task {
    id: u32,
    kind: TaskKind,
}

/// An offered child waiting for a worker; its index list is
/// `Offers::prims[start..start + len]`.
#[derive(Clone, Copy, Debug, Default)]
struct Offer {
    cell: Aabb,
    geom: Geom,
    depth: usize,
    heap: u32,
    dup: f32,
    start: usize,
    len: usize,
    /// The offering task's id.
    parent: u32,
}

/// The children offered in one frame. Their index lists are copies (the
/// offering worker releases its own at once), one after another in one
/// buffer: it needs room for what a frame offers in all, which changes
/// little from frame to frame, where a list per slot would need room for
/// the largest child ever offered at that slot.
#[derive(Debug, Default)]
struct Offers {
    /// Every offered list of the frame, in the order offered.
    prims: Vec<u32>,
    /// The offered child of each spawn slot (region, heap position).
    slots: Vec<Offer>,
    /// References of the children offered this frame that a full pool
    /// refused: with `prims`, what every offer of the frame holds, which
    /// the tree alone decides (the same nodes are offered whoever builds
    /// them), so the room kept for `prims` does not depend on how many
    /// offers the schedule let through.
    refused: usize,
}

/// One task's output in its worker's pools.
#[derive(Clone, Copy, Debug, Default)]
struct Block {
    id: u32,
    node_start: usize,
    node_count: usize,
    prim_start: usize,
    prim_count: usize,
    link_start: usize,
    link_count: usize,
}

/// A child block hanging in a parent block.
#[derive(Clone, Copy, Debug, Default)]
struct Link {
    at: LinkPoint,
    /// The parent's right child is the linked block (false: the linked block
    /// is the parent's left child, used by the top levels).
    right: bool,
    /// No parent node in this block (the top block's only region).
    rootless: bool,
    child: u32,
}

/// One worker's state, kept between frames.
#[derive(Debug)]
struct WorkerState {
    ws: Workspace,
    blocks: Vec<Block>,
    links: Vec<Link>,
    bins: Vec<u32>,
    /// The tasks it ran, when the build is recorded.
    records: Vec<TaskTime>,
}

impl WorkerState {
    fn new(ws: Workspace) -> WorkerState {
        WorkerState {
            ws,
            blocks: Vec::new(),
            links: Vec::new(),
            bins: Vec::new(),
            records: Vec::new(),
        }
    }
}

/// Where each task's block ended up, and the merge's bookkeeping.
#[derive(Clone, Copy, Debug, Default)]
struct Placed {
    worker: u32,
    block: u32,
    total_nodes: usize,
    total_prims: usize,
}

/// Memory of the parallel builder, kept from frame to frame.
#[derive(Debug, Default)]
pub(crate) struct ParallelState {
    workers: Vec<Mutex<WorkerState>>,
    /// The workers' node and leaf-reference chunks.
    chunks: SharedChunks,
    /// The children offered to other workers this frame.
    offers: Mutex<Offers>,
    /// The offered references a frame has room for.
    offer_room: usize,
    tasks: Option<TaskPool<Task>>,
    clusters: Clusters,
    bins: Vec<u32>,
    top_nodes: Vec<Node>,
    top_links: Vec<Link>,
    placed: Vec<Placed>,
    region_depth: Vec<usize>,
    pending: Vec<(u32, usize, usize)>,
    shifts: Vec<(usize, usize)>,
}

/// Hands right children to the task pool (or refuses, and the subtree
/// builds them itself).
struct TaskSpawner<'a> {
    ctx: &'a TaskContext<'a, Task>,
    offers: &'a Mutex<Offers>,
    links: &'a mut Vec<Link>,
    next_id: &'a AtomicU32,
    /// First slot of this region's subtree.
    slot_base: usize,
    /// Offers stop below this heap position (the subtree's top levels).
    heap_limit: u32,
    /// The id of the task this subtree is.
    task_id: u32,
    /// When the build is recorded: the task's offers and its start.
    log: Option<(&'a mut Vec<report::Offer>, Instant)>,
}

impl Spawn for TaskSpawner<'_> {
    fn may_spawn(&self, heap: u32) -> bool {
        // The right child of the node at `heap`, the first below it offered.
        heap.saturating_mul(2).saturating_add(1) < self.heap_limit
    }

    fn try_spawn(&mut self, child: &Child<'_>, at: LinkPoint) -> bool {
        if child.heap >= self.heap_limit {
            return false;
        }
        let slot = self.slot_base + child.heap as usize;
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        let task = Task {
            id,
            kind: TaskKind::Spawned(slot as u32),
        };
        // Queue the task, then copy its list, both under the lock the worker
        // that takes it waits on: an offer the full pool refuses copies
        // nothing.
        let mut offers = self.offers.lock();
        let taken = self.ctx.try_push(task).is_ok();
        if let Some((log, start)) = &mut self.log {
            log.push(report::Offer {
                at: start.elapsed(),
                child: id,
                taken,
            });
        }
        if !taken {
            offers.refused += child.prims.len();
            return false;
        }
        let Offers { prims, slots, .. } = &mut *offers;
        let start = prims.len();
        prims.extend_from_slice(child.prims);
        slots[slot] = Offer {
            cell: child.cell,
            geom: child.geom,
            depth: child.depth,
            heap: child.heap,
            dup: child.dup,
            start,
            len: child.prims.len(),
            parent: self.task_id,
        };
        drop(offers);
        self.links.push(Link {
            at,
            right: true,
            rootless: false,
            child: id,
        });
        true
    }
}

impl ParallelState {
    /// Size the per-worker and per-slot state for `threads` workers and up
    /// to `regions` regions.
    fn prepare(
        &mut self,
        config: &BuildConfig,
        threads: usize,
        regions: usize,
        n: usize,
        take_every_offer: bool,
    ) -> Result<(), Error> {
        if self.workers.len() < threads {
            let chunks = &self.chunks;
            self.workers
                .resize_with(threads, || Mutex::new(WorkerState::new(chunks.workspace())));
        }
        // Done after every frame that ends well: nothing to do here unless
        // the last one failed.
        self.recycle(config)?;
        let per_region = 1usize << (spawn_levels(config, n, regions) + 1);
        let slots = regions * per_region;
        let offers = self.offers.get_mut();
        if offers.slots.len() < slots {
            offers.slots.resize(slots, Offer::default());
        }
        let max_tasks = regions + slots;
        // A schedule profile's pool holds every task a frame can make.
        let capacity = if take_every_offer {
            max_tasks
        } else {
            config.task_pool_capacity
        };
        let capacity_ok = self
            .tasks
            .as_ref()
            .is_some_and(|t| t.capacity() == capacity);
        if !capacity_ok {
            self.tasks = Some(TaskPool::with_capacity(capacity)?);
        }
        for w in &mut self.workers {
            let w = w.get_mut();
            w.blocks.clear();
            w.links.clear();
            w.records.clear();
            // Room for every task and link a frame can make: no growth later.
            w.blocks.reserve(max_tasks);
            w.links.reserve(max_tasks);
        }
        self.placed.clear();
        self.placed.reserve(max_tasks);
        self.pending.reserve(max_tasks);
        self.shifts.reserve(max_tasks + 1);
        // The top levels: fewer planes and nodes than regions, a link each.
        self.clusters.planes.clear();
        self.clusters.planes.reserve(regions);
        self.top_nodes.clear();
        self.top_nodes.reserve(regions);
        self.top_links.clear();
        self.top_links.reserve(regions);
        self.region_depth.clear();
        self.region_depth.reserve(regions);
        Ok(())
    }

    /// Forget a frame, keeping its memory, and grow the memory where the
    /// frame passed the room kept (see `grow_to`). Called as soon as a
    /// frame's tree is out, so the frame that needed more pays for the
    /// growth and the next one, if it needs no more, allocates nothing.
    fn recycle(&mut self, config: &BuildConfig) -> Result<(), Error> {
        // What the frame made in all, and the most index lists any worker
        // held at once: any worker may get the largest task.
        let (mut made, mut stack_peak) = ([0; 2], [0; 2]);
        for w in &mut self.workers {
            let ws = &w.get_mut().ws;
            let [nodes, prims] = ws.made();
            made = [made[0] + nodes, made[1] + prims];
            let [lists, events] = ws.stack_peak();
            stack_peak = [stack_peak[0].max(lists), stack_peak[1].max(events)];
        }
        self.chunks.prepare(made, self.workers.len())?;
        for w in &mut self.workers {
            w.get_mut()
                .ws
                .reset(config.bins, config.sweep_threshold, stack_peak)?;
        }
        let offers = self.offers.get_mut();
        let offered = offers.prims.len() + offers.refused;
        offers.prims.clear();
        offers.refused = 0;
        if let Some(room) = grow_to(self.offer_room, offered) {
            offers.prims.reserve_exact(room);
            self.offer_room = room;
        }
        Ok(())
    }
}

/// How many levels of a region's subtree may offer children to the task
/// pool: `spawn_depth`, but no more than keep the spawn slots (a heap of
/// that depth for each of `regions` regions) within `8 max(n, 1024)`, in
/// proportion to the input. A config of 180 regions and spawn depth 15
/// over 256 triangles asked for 12 million slots and 5 GB with the
/// workers' task lists (found by the `build_tree` fuzzer). Which worker
/// builds a subtree never changes the tree, so neither does this; the
/// default config over a large mesh keeps its spawn depth.
fn spawn_levels(config: &BuildConfig, n: usize, regions: usize) -> usize {
    let budget = 8 * n.max(1024);
    let mut levels = config.spawn_depth;
    while levels > 0 && regions.saturating_mul(1 << (levels + 1)) > budget {
        levels -= 1;
    }
    levels
}

/// Fill `boxes` from `bounds(i)` for `n` primitives in parallel, workers
/// taking chunks in turn; returns the scene box.
pub(crate) fn parallel_bounds(
    pool: &WorkerPool,
    n: usize,
    bounds: impl Fn(usize) -> Aabb + Sync,
    boxes: &mut PrimBoxes,
) -> Aabb {
    boxes.resize(n);
    let chunks = Mutex::new(boxes.as_mut_slice().chunks_mut(CHUNK).enumerate());
    let scene = Mutex::new(Aabb::EMPTY);
    pool.broadcast(|_| {
        let mut local = Aabb::EMPTY;
        // Take chunks until none is left: each is written by one worker.
        // The lock is let go before the chunk is filled (a guard in the
        // `while let` itself would be held through the loop's body, and
        // the workers would fill their chunks one at a time).
        loop {
            let next = chunks.lock().next();
            let Some((c, chunk)) = next else { break };
            for (k, slot) in chunk.iter_mut().enumerate() {
                let b = bounds(c * CHUNK + k);
                *slot = PrimBox::from(b);
                if !b.is_empty() {
                    local = local.union(b);
                }
            }
        }
        let mut s = scene.lock();
        *s = s.union(local);
    });
    scene.into_inner()
}

/// Copy the mesh's triangles into `out` in parallel.
pub(crate) fn parallel_triangles(pool: &WorkerPool, mesh: &Mesh, out: &mut Vec<[glam::Vec3; 3]>) {
    out.resize(mesh.len(), [glam::Vec3::ZERO; 3]);
    pool.for_each_chunk_mut(out, CHUNK, |first, tris| {
        for (k, t) in tris.iter_mut().enumerate() {
            *t = mesh.triangle(first + k);
        }
    });
}

/// Primitives per chunk of the parallel passes.
const CHUNK: usize = 8192;

/// How a parallel build is laid out over its workers.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Plan {
    /// The workers the clustering is planned for (regions, bins): the
    /// pool's, except in a schedule profile.
    pub threads: usize,
    /// A schedule profile: the task pool holds every task the frame can
    /// make, so every offer is taken and timed as a task of its own.
    pub take_every_offer: bool,
}

/// Build the node tree over `input` (scene box `scene`) with the pool's
/// workers into `out`, laid out by `plan`; each phase and task is timed on
/// `clock` if there is one.
#[allow(clippy::too_many_arguments)]
pub(crate) fn build_parallel(
    pool: &WorkerPool,
    config: &BuildConfig,
    plan: Plan,
    input: Input<'_>,
    scene: Aabb,
    state: &mut ParallelState,
    meter: &MemoryMeter,
    out: &mut NodeTree,
    mut clock: Option<&mut Clock>,
) -> Result<(), Error> {
    let boxes = input.boxes;
    let n = boxes.len();
    let threads = plan.threads;
    let params = Params::new(config, n);
    let wanted_regions = threads * config.cluster_factor;
    let bins = (config.cluster_bins_per_thread * threads).max(2);
    let axis = scene.longest_axis();

    // Cluster: per-worker min-max bins along the longest axis, summed.
    state.prepare(config, threads, wanted_regions, n, plan.take_every_offer)?;
    for w in &mut state.workers {
        let b = &mut w.get_mut().bins;
        b.clear();
        b.resize(2 * bins, 0);
    }
    lap(&mut clock, "prepare", PhaseKind::Serial);
    let workers = &state.workers;
    pool.for_each_slice(n, |w, range| {
        bin_slice(boxes, range, &scene, axis, &mut workers[w].lock().bins)
    });
    lap(&mut clock, "cluster", PhaseKind::DataParallel);
    state.bins.clear();
    state.bins.resize(2 * bins, 0);
    for w in &state.workers[..threads] {
        for (s, &c) in state.bins.iter_mut().zip(w.lock().bins.iter()) {
            *s += c;
        }
    }
    choose_planes(
        &state.bins,
        &scene,
        axis,
        wanted_regions,
        &mut state.clusters,
    );
    let regions = state.clusters.regions();
    let held: usize = workers.iter().map(|w| w.lock().ws.capacity_bytes()).sum();
    meter.charge(held)?;

    // The top levels: one inner node per clustering plane, regions linked in.
    state.top_nodes.clear();
    state.top_links.clear();
    state.region_depth.clear();
    state.region_depth.resize(regions, 0);
    top_tree(
        &state.clusters,
        0,
        regions,
        0,
        &mut state.top_nodes,
        &mut state.top_links,
        &mut state.region_depth,
    );

    // Subtrees: every region a task; right children offered while shallow.
    let tasks = state.tasks.as_ref().expect("prepared");
    for _ in 0..regions.min(tasks.capacity()) {
        tasks
            .try_push(Task {
                id: 0,
                kind: TaskKind::Regions,
            })
            .expect("the pool was empty and has room for this many");
    }
    let next_region = AtomicU32::new(0);
    let next_id = AtomicU32::new(regions as u32);
    let error = Mutex::new(None::<Error>);
    let levels = spawn_levels(config, n, wanted_regions);
    let per_region = 1usize << (levels + 1);
    let heap_limit = 1u32 << (levels + 1);
    let clusters = &state.clusters;
    let offers = &state.offers;
    let region_depth = &state.region_depth;
    lap(&mut clock, "plan", PhaseKind::Serial);
    // Tasks are timed from the start of their phase.
    let phase_start = clock.as_ref().map(|c| c.phase_start());
    let run = |ctx: &TaskContext<'_, Task>, task: Task| {
        if error.lock().is_some() {
            return;
        }
        let task_start = phase_start.map(|_| Instant::now());
        let mut guard = workers[ctx.worker()].lock();
        let WorkerState {
            ws,
            blocks,
            links,
            records,
            ..
        } = &mut *guard;
        let node_start = ws.nodes.len();
        let prim_start = ws.leaf_prims.len();
        let link_start = links.len();
        // The task's cell, geometry and list (in the worker's left stack).
        let (cell, geom, depth, heap, dup, region, span, parent) = match task.kind {
            TaskKind::Region(j) => {
                let j = j as usize;
                let cell = clusters.cell(&scene, j);
                let span = ws.stacks[LEFT].alloc(n);
                let list = ws.stacks[LEFT].get_mut(span);
                let mut count = 0;
                let mut geom = PrimBox::default();
                let mut top = glam::Vec3A::INFINITY;
                let cell_box = PrimBox::from(cell);
                for (i, b) in boxes.as_slice().iter().enumerate() {
                    if clusters.contains(j, b.lo[axis], b.hi[axis]) && !b.is_empty() {
                        list[count] = i as u32;
                        count += 1;
                        let c = b.clip(&cell_box);
                        geom = geom.union(&c);
                        top = top.min(c.hi);
                    }
                }
                let geom = Geom::of(geom, top);
                let mut span = span;
                ws.stacks[LEFT].shrink(&mut span, count);
                // The clustering's reference growth, shared out so that the
                // regions' `count / dup` sum to `n` (see `max_duplication`).
                let dup = (regions * count) as f32 / n.max(1) as f32;
                (cell, geom, region_depth[j], 1u32, dup, j, span, None)
            }
            TaskKind::Regions => unreachable!("region tokens are unpacked before a block starts"),
            TaskKind::Spawned(s) => {
                // Waits for the offering worker to finish writing the list.
                let offers = offers.lock();
                let o = offers.slots[s as usize];
                let span = ws.stacks[LEFT].alloc(o.len);
                ws.stacks[LEFT]
                    .get_mut(span)
                    .copy_from_slice(&offers.prims[o.start..o.start + o.len]);
                (
                    o.cell,
                    o.geom,
                    o.depth,
                    o.heap,
                    o.dup,
                    s as usize / per_region,
                    span,
                    Some(o.parent),
                )
            }
        };
        let ws_bytes = ws.capacity_bytes();
        let mut offer_log = Vec::new();
        let mut sub = Subtree {
            params: &params,
            input,
            ws,
            spawn: TaskSpawner {
                ctx,
                offers,
                links,
                next_id: &next_id,
                slot_base: region * per_region,
                heap_limit,
                task_id: task.id,
                log: task_start.map(|t| (&mut offer_log, t)),
            },
            node_base: node_start,
            prim_base: prim_start,
            memory: Charged::resume(meter, ws_bytes),
            visits: 0,
            big_visits: 0,
            kept_bins: None,
        };
        // A failed build leaves its lists on the stacks, unreleased (the
        // spans it took below this one are still live, so releasing this
        // one would not be last in, first out): the next build starts from
        // a reset workspace.
        if let Err(e) = sub.build(cell, geom, LEFT, span, depth, heap, dup) {
            error.lock().get_or_insert(e);
            return;
        }
        let (visits, big_visits) = (sub.visits, sub.big_visits);
        ws.stacks[LEFT].release(span);
        let block = Block {
            id: task.id,
            node_start,
            node_count: ws.nodes.len() - node_start,
            prim_start,
            prim_count: ws.leaf_prims.len() - prim_start,
            link_start,
            link_count: links.len() - link_start,
        };
        blocks.push(block);
        if let (Some(phase), Some(start)) = (phase_start, task_start) {
            records.push(TaskTime {
                id: task.id,
                parent,
                region: region as u32,
                worker: ctx.worker() as u32,
                start: start - phase,
                end: phase.elapsed(),
                refs: span.len(),
                visits,
                big_visits,
                nodes: block.node_count,
                leaf_refs: block.prim_count,
                offers: offer_log,
            });
        }
    };
    pool.run_tasks(tasks, |ctx, task| match task.kind {
        TaskKind::Regions => loop {
            let j = next_region.fetch_add(1, Ordering::Relaxed);
            if j as usize >= regions {
                break;
            }
            run(
                ctx,
                Task {
                    id: j,
                    kind: TaskKind::Region(j),
                },
            );
        },
        _ => run(ctx, task),
    });
    if let Some(e) = error.into_inner() {
        return Err(e);
    }
    lap(&mut clock, "subtrees", PhaseKind::Tasks);
    merge(state, next_id.into_inner() as usize, scene, meter, n, out)?;
    lap(&mut clock, "merge", PhaseKind::Serial);
    state.recycle(config)?;
    lap(&mut clock, "recycle", PhaseKind::Serial);
    if let Some(c) = clock {
        let r = &mut c.report;
        r.threads = pool.threads();
        r.planned_threads = threads;
        r.task_pool_capacity = config.task_pool_capacity;
        r.regions = regions;
        for w in &mut state.workers {
            r.tasks.append(&mut w.get_mut().records);
        }
    }
    Ok(())
}

/// Pre-order top levels over regions `a..b`: inner nodes at the clustering
/// planes, each region linked in as a block.
fn top_tree(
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
fn merge(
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
    place_block(
        |i| top_nodes[i],
        |_| 0,
        top_nodes.len(),
        0,
        top_links,
        (0, 0),
        placed,
        shifts,
        pending,
        out,
    );
    while let Some((id, node_base, prim_base)) = pending.pop() {
        let p = placed[id as usize];
        let w = workers[p.worker as usize].get_mut();
        let block = w.blocks[p.block as usize];
        let links = &w.links[block.link_start..block.link_start + block.link_count];
        let ws = &w.ws;
        place_block(
            |i| *ws.nodes.get(block.node_start + i),
            |i| *ws.leaf_prims.get(block.prim_start + i),
            block.node_count,
            block.prim_count,
            links,
            (node_base, prim_base),
            placed,
            shifts,
            pending,
            out,
        );
    }
    Ok(())
}

/// Write one block's nodes and leaf references at `base` (first node, first
/// reference), each shifted past the linked subtrees inserted before it, and
/// queue its linked blocks at their own bases.
#[allow(clippy::too_many_arguments)]
fn place_block(
    node: impl Fn(usize) -> Node,
    prim: impl Fn(usize) -> u32,
    node_count: usize,
    prim_count: usize,
    links: &[Link],
    base: (usize, usize),
    placed: &[Placed],
    shifts: &mut Vec<(usize, usize)>,
    pending: &mut Vec<(u32, usize, usize)>,
    out: &mut NodeTree,
) {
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
