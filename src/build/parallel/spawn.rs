//! Offering right children to other workers: the offers of a frame and
//! their index lists, the spawner a subtree hands its right children to,
//! and how many levels of a region may offer.

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Instant;

use kdray_runtime::TaskContext;
use parking_lot::Mutex;

use super::{Task, TaskKind};
use crate::build::blocks::{Link, LinkPoint};
use crate::build::report::{self};
use crate::build::split::Geom;
use crate::build::subtree::{Child, Spawn};
use crate::build::BuildConfig;
use crate::geometry::Aabb;

/// An offered child waiting for a worker; its index list is
/// `Offers::prims[start..start + len]`.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Offer {
    pub(super) cell: Aabb,
    pub(super) geom: Geom,
    pub(super) depth: usize,
    pub(super) heap: u32,
    pub(super) dup: f32,
    pub(super) start: usize,
    pub(super) len: usize,
    /// The offering task's id.
    pub(super) parent: u32,
}

/// The children offered in one frame. Their index lists are copies (the
/// offering worker releases its own at once), one after another in one
/// buffer: it needs room for what a frame offers in all, which changes
/// little from frame to frame, where a list per slot would need room for
/// the largest child ever offered at that slot.
#[derive(Debug, Default)]
pub(super) struct Offers {
    /// Every offered list of the frame, in the order offered.
    pub(super) prims: Vec<u32>,
    /// The offered child of each spawn slot (region, heap position).
    pub(super) slots: Vec<Offer>,
    /// References of the children offered this frame that a full pool
    /// refused: with `prims`, what every offer of the frame holds, which
    /// the tree alone decides (the same nodes are offered whoever builds
    /// them), so the room kept for `prims` does not depend on how many
    /// offers the schedule let through.
    pub(super) refused: usize,
}

/// Hands right children to the task pool (or refuses, and the subtree
/// builds them itself).
pub(super) struct TaskSpawner<'a> {
    pub(super) ctx: &'a TaskContext<'a, Task>,
    pub(super) offers: &'a Mutex<Offers>,
    pub(super) links: &'a mut Vec<Link>,
    pub(super) next_id: &'a AtomicU32,
    /// First slot of this region's subtree.
    pub(super) slot_base: usize,
    /// Offers stop below this heap position (the subtree's top levels).
    pub(super) heap_limit: u32,
    /// The id of the task this subtree is.
    pub(super) task_id: u32,
    /// When the build is recorded: the task's offers and its start.
    pub(super) log: Option<(&'a mut Vec<report::Offer>, Instant)>,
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

/// How many levels of a region's subtree may offer children to the task
/// pool: `spawn_depth`, but no more than keep the spawn slots (a heap of
/// that depth for each of `regions` regions) within `8 max(n, 1024)`, in
/// proportion to the input. A config of 180 regions and spawn depth 15
/// over 256 triangles asked for 12 million slots and 5 GB with the
/// workers' task lists (found by the `build_tree` fuzzer). Which worker
/// builds a subtree never changes the tree, so neither does this; the
/// default config over a large mesh keeps its spawn depth.
pub(super) fn spawn_levels(config: &BuildConfig, n: usize, regions: usize) -> usize {
    let budget = 8 * n.max(1024);
    let mut levels = config.spawn_depth;
    while levels > 0 && regions.saturating_mul(1 << (levels + 1)) > budget {
        levels -= 1;
    }
    levels
}
