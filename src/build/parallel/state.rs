//! The parallel builder's memory, kept from frame to frame: each worker's
//! workspace and outputs, and its sizing before a frame and recycling
//! after one.

use kdray_runtime::TaskPool;
use parking_lot::Mutex;

use super::spawn::{spawn_levels, Offer, Offers};
use super::Task;
use crate::build::blocks::{Block, LayoutScratch, Link, Output};
use crate::build::cluster::Clusters;
use crate::build::report::TaskTime;
use crate::build::subtree::{SharedChunks, Workspace};
use crate::build::BuildConfig;
use crate::kdtree::Node;
use crate::Error;

/// One worker's state, kept between frames.
#[derive(Debug)]
pub(super) struct WorkerState {
    pub(super) ws: Workspace,
    pub(super) blocks: Vec<Block>,
    pub(super) links: Vec<Link>,
    pub(super) bins: Vec<u32>,
    /// The tasks it ran, when the build is recorded.
    pub(super) records: Vec<TaskTime>,
}

impl WorkerState {
    pub(super) fn new(ws: Workspace) -> WorkerState {
        WorkerState {
            ws,
            blocks: Vec::new(),
            links: Vec::new(),
            bins: Vec::new(),
            records: Vec::new(),
        }
    }
}

impl Output for WorkerState {
    fn node_count(&self) -> usize {
        self.ws.nodes.len()
    }
    fn prim_count(&self) -> usize {
        self.ws.leaf_prims.len()
    }
    fn copy_nodes(&self, start: usize, out: &mut [Node]) {
        self.ws.nodes.copy_range_to(start, out);
    }
    fn copy_prims(&self, start: usize, out: &mut [u32]) {
        self.ws.leaf_prims.copy_range_to(start, out);
    }
    fn links(&self) -> &[Link] {
        &self.links
    }
    fn blocks(&self) -> &[Block] {
        &self.blocks
    }
    fn push_block(&mut self, block: Block) {
        self.blocks.push(block);
    }
}

/// Memory of the parallel builder, kept from frame to frame.
#[derive(Debug, Default)]
pub(crate) struct ParallelState {
    pub(super) workers: Vec<Mutex<WorkerState>>,
    /// The workers' node and leaf-reference chunks.
    pub(super) chunks: SharedChunks,
    /// The children offered to other workers, waiting for one.
    pub(super) offers: Mutex<Offers>,
    pub(super) tasks: Option<TaskPool<Task>>,
    pub(super) clusters: Clusters,
    pub(super) bins: Vec<u32>,
    /// The summed bins' running sums, for the clustering's choice.
    pub(super) bin_sums: Vec<u64>,
    pub(super) top_nodes: Vec<Node>,
    pub(super) top_links: Vec<Link>,
    pub(super) region_depth: Vec<usize>,
    pub(super) layout: LayoutScratch,
}

impl ParallelState {
    /// Size the per-worker and per-slot state for `threads` workers and up
    /// to `regions` regions.
    pub(super) fn prepare(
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
        // The last frame's memory, kept and grown where that frame passed
        // the room kept.
        self.recycle(config, n)?;
        let per_region = 1usize << (spawn_levels(config, n, regions) + 1);
        let slots = regions * per_region;
        let max_tasks = regions + slots;
        let offers = self.offers.get_mut();
        if offers.slots.len() < slots {
            offers.slots.resize(slots, Offer::default());
        }
        offers.prepare(n, max_tasks, take_every_offer);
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
        self.layout.reserve(max_tasks);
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

    /// Forget the last frame, keeping its memory, and grow the memory where
    /// that frame passed the room kept (see `grow_to`), for a frame of `n`
    /// primitives. Called when the next frame starts, not when a frame
    /// ends: a one-off build keeps no room for a rebuild that may never
    /// come (on bunny-1M at two threads that room was 7 bytes a triangle
    /// of node and reference chunks), and the frame after one that needed
    /// more pays for the growth, once.
    pub(super) fn recycle(&mut self, config: &BuildConfig, n: usize) -> Result<(), Error> {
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
        // Room for index lists of at least twice the input (a peak of 4/3
        // of it, and the half again of `grow_to`): a region's path holds
        // its list and the right lists below it, about twice the region
        // (bunny-1M at 2 threads 1.13 times the input), more in the frames
        // of the exploding bunny where the clustering plane goes along
        // another axis (1.54 times the input), and the largest region
        // changes as the input moves.
        stack_peak[0] = stack_peak[0].max(n.saturating_add(n / 3));
        self.chunks.prepare(made, self.workers.len())?;
        for w in &mut self.workers {
            w.get_mut()
                .ws
                .reset(config.bins, config.sweep_threshold, stack_peak)?;
        }
        Ok(())
    }
}
