//! The parallel build (paper, section 4): bounds, clustering, subtree tasks
//! on the runtime's task pool, and the merge into one flat tree.
//!
//! Every region of the initial clustering is a task. A worker builds its
//! task's subtree left-first into its own chunk pools; while the subtree is
//! shallow (`spawn_depth` levels, where a cut-off of empty space on a
//! node's right does not count) it offers each right child that holds
//! primitives to the task pool, building the child itself when the pool is
//! full.
//! Each task's nodes form one contiguous *block* in its worker's node pool,
//! pre-ordered, with *links* where an offered child was taken.
//!
//! The merge lays every block out exactly where a sequential pre-order build
//! would have put its nodes (a linked subtree is inserted at the point where
//! its parent's left subtree ends), so the tree is byte for byte the same
//! whichever worker built what and whether an offer was taken. The task
//! runner, the blocks and their layout are the core this builder shares with
//! the exact one (`build::blocks`).
//!
//! This file drives a frame; its parts live by job: the data-parallel
//! passes (`passes`), the memory kept between frames (`state`), the offers
//! of right children (`spawn`) and the top levels over the regions with the
//! merge (`merge`).

mod merge;
mod passes;
mod spawn;
mod state;

pub(crate) use passes::{parallel_bounds, parallel_triangles};
pub(crate) use state::ParallelState;

use merge::{merge, top_tree};
use spawn::{spawn_levels, TaskSpawner};
use state::WorkerState;

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Instant;

use kdray_runtime::{TaskContext, WorkerPool};

use crate::build::blocks::{run_tasks, Output};
use crate::build::cluster::{bin_slice, choose_planes, counters};
use crate::build::memory::{Charged, MemoryMeter};
use crate::build::prims::{with_source, BoxSource, Input, PrimBox};
use crate::build::report::{lap, Clock, PhaseKind, TaskTime};
use crate::build::split::{Geom, Params};
use crate::build::subtree::Subtree;
use crate::build::BuildConfig;
use crate::geometry::Aabb;
use crate::kdtree::NodeTree;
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

    // Cluster: per-worker min-max bins on every axis, summed.
    state.prepare(config, threads, wanted_regions, n, plan.take_every_offer)?;
    for w in &mut state.workers {
        let b = &mut w.get_mut().bins;
        b.clear();
        b.resize(counters(bins), 0);
    }
    lap(&mut clock, "prepare", PhaseKind::Serial);
    let workers = &state.workers;
    pool.for_each_slice(n, |w, range| {
        bin_slice(boxes, range, &scene, &mut workers[w].lock().bins)
    });
    lap(&mut clock, "cluster", PhaseKind::DataParallel);
    state.bins.clear();
    state.bins.resize(counters(bins), 0);
    for w in &state.workers[..threads] {
        for (s, &c) in state.bins.iter_mut().zip(w.lock().bins.iter()) {
            *s += c;
        }
    }
    choose_planes(
        &state.bins,
        &scene,
        wanted_regions,
        &mut state.bin_sums,
        &mut state.clusters,
    );
    let regions = state.clusters.regions();
    let axis = state.clusters.axis;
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
    let levels = spawn_levels(config, n, wanted_regions);
    let per_region = 1usize << (levels + 1);
    let heap_limit = 1u32 << (levels + 1);
    let clusters = &state.clusters;
    let offers = &state.offers;
    let region_depth = &state.region_depth;
    lap(&mut clock, "plan", PhaseKind::Serial);
    // Tasks are timed from the start of their phase.
    let phase_start = clock.as_ref().map(|c| c.phase_start());
    let run = |ctx: &TaskContext<'_, Task>, worker: &mut WorkerState, task: Task| {
        let task_start = phase_start.map(|_| Instant::now());
        let start = worker.block_start();
        let WorkerState { ws, links, .. } = worker;
        // The task's cell, geometry and list (on the worker's index-list stack).
        let (cell, geom, depth, heap, dup, region, span, parent) = match task.kind {
            TaskKind::Region(j) => {
                let j = j as usize;
                let cell = clusters.cell(&scene, j);
                let span = ws.lists.alloc(n);
                let list = ws.lists.get_mut(span);
                let cell_box = PrimBox::from(cell);
                let (count, geom) = with_source!(boxes, |b| {
                    gather_region(
                        b,
                        n,
                        |b| clusters.contains(j, b.lo[axis], b.hi[axis]),
                        &cell_box,
                        list,
                    )
                });
                let mut span = span;
                ws.lists.shrink(&mut span, count);
                // The clustering's reference growth, shared out so that the
                // regions' `count / dup` sum to `n` (see `max_duplication`).
                let dup = (regions * count) as f32 / n.max(1) as f32;
                (cell, geom, region_depth[j], 1u32, dup, j, span, None)
            }
            TaskKind::Regions => unreachable!("region tokens are unpacked before a block starts"),
            TaskKind::Spawned(s) => {
                // Waits for the offering worker to finish writing the list.
                let mut offers = offers.lock();
                let o = offers.slots[s as usize];
                let span = ws.lists.alloc(o.len);
                ws.lists.get_mut(span).copy_from_slice(offers.list(&o));
                offers.free(&o);
                drop(offers);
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
            node_base: start.nodes,
            prim_base: start.prims,
            memory: Charged::resume(meter, ws_bytes),
            visits: 0,
            big_visits: 0,
            kept_bins: None,
        };
        // A failed build leaves its lists on the stack, unreleased (the
        // spans it took below this one are still live, so releasing this
        // one would not be last in, first out): the next build starts from
        // a reset workspace.
        sub.build(cell, geom, span, depth, heap, dup)?;
        let (visits, big_visits) = (sub.visits, sub.big_visits);
        ws.lists.release(span);
        let block = worker.finish_block(task.id, start);
        if let (Some(phase), Some(start)) = (phase_start, task_start) {
            worker.records.push(TaskTime {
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
        Ok(())
    };
    run_tasks(pool, tasks, workers, |ctx, worker, task| match task.kind {
        TaskKind::Regions => loop {
            let j = next_region.fetch_add(1, Ordering::Relaxed);
            if j as usize >= regions {
                break Ok(());
            }
            let region = Task {
                id: j,
                kind: TaskKind::Region(j),
            };
            run(ctx, worker, region)?;
        },
        _ => run(ctx, worker, task),
    })?;
    lap(&mut clock, "subtrees", PhaseKind::Tasks);
    merge(state, next_id.into_inner() as usize, scene, meter, n, out)?;
    lap(&mut clock, "merge", PhaseKind::Serial);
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

/// Gather the primitives of `boxes` (`n` of them) whose box is not empty
/// and is `inside` a region, in order, into `list`; returns how many, and
/// their geometry clipped to `cell`.
#[inline(always)]
fn gather_region(
    boxes: impl BoxSource,
    n: usize,
    inside: impl Fn(&PrimBox) -> bool,
    cell: &PrimBox,
    list: &mut [u32],
) -> (usize, Geom) {
    let mut count = 0;
    let mut geom = PrimBox::default();
    let mut top = glam::Vec3A::INFINITY;
    for i in 0..n {
        let b = boxes.get(i);
        if inside(&b) && !b.is_empty() {
            list[count] = i as u32;
            count += 1;
            let c = b.clip(cell);
            geom = geom.union(&c);
            top = top.min(c.hi);
        }
    }
    (count, Geom::of(geom, top))
}
