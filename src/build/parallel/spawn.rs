//! Offering right children to other workers: the offers of a frame and
//! their index lists, the spawner a subtree hands its right children to,
//! and how many levels of a region may offer.

use std::collections::VecDeque;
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
/// `Offers::list(offer)`.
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

/// The room for offered lists a build over `n` primitives keeps: a quarter
/// more than the input. The lists waiting at once are disjoint parts of the
/// tree, within the input's references at their depth (on bunny-1M at two
/// threads, 0.98 times the input when both regions have made their offers).
pub(super) fn offer_room(n: usize) -> usize {
    n.saturating_add(n / 4)
}

/// A list in the ring: where it is, and whether its task has copied it.
#[derive(Clone, Copy, Debug)]
struct Live {
    start: usize,
    len: usize,
    taken: bool,
}

/// The children offered to other workers, waiting for one. Their index
/// lists are copies (the offering worker releases its own at once), kept in
/// a ring in the order offered: the task pool hands its tasks out oldest
/// first, so the lists are taken about in the order they were written, and
/// a list's room is free again once the worker that took it has copied it.
/// A list the ring has no room for is refused, as the full task pool
/// refuses one, and the offering worker builds the child itself: the same
/// tree (the tree never depends on which offers are taken), and a room
/// fixed by the input, which no schedule can make grow.
///
/// A schedule profile (`grow`) takes every offer: its lists go one after
/// another, the buffer growing as they come, and stay to the frame's end.
#[derive(Debug, Default)]
pub(super) struct Offers {
    /// The ring of lists (its whole length is the room), or a profile's
    /// lists one after another.
    ring: Vec<u32>,
    /// The lists not yet freed, oldest first: with `ring` wrapped (the
    /// newest before the oldest), free room lies between them.
    live: VecDeque<Live>,
    grow: bool,
    /// The offered child of each spawn slot (region, heap position).
    pub(super) slots: Vec<Offer>,
}

impl Offers {
    /// Room for the lists of a frame over `n` primitives and for `tasks`
    /// waiting at once; a schedule profile's (`grow`) lists are all kept.
    pub(super) fn prepare(&mut self, n: usize, tasks: usize, grow: bool) {
        self.grow = grow;
        self.live.clear();
        self.live.reserve(tasks);
        if grow {
            self.ring.clear();
        } else if self.ring.len() < offer_room(n) {
            self.ring.resize(offer_room(n), 0);
        }
    }

    /// Copy `list` in, or `None` when there is no room for it.
    fn push(&mut self, list: &[u32]) -> Option<usize> {
        let len = list.len();
        if self.grow {
            self.ring.extend_from_slice(list);
            return Some(self.ring.len() - len);
        }
        let start = match (self.live.front(), self.live.back()) {
            (Some(oldest), Some(newest)) => {
                let (tail, head) = (oldest.start, newest.start + newest.len);
                if tail < head {
                    // Not wrapped: after the newest, or from the ring's start.
                    if head + len <= self.ring.len() {
                        head
                    } else if len <= tail {
                        0
                    } else {
                        return None;
                    }
                } else if head + len <= tail {
                    head
                } else {
                    return None;
                }
            }
            _ if len <= self.ring.len() => 0,
            _ => return None,
        };
        self.ring[start..start + len].copy_from_slice(list);
        // A list of nothing holds no room (offered children have
        // primitives; this keeps the ring's order even so).
        if len > 0 {
            self.live.push_back(Live {
                start,
                len,
                taken: false,
            });
        }
        Some(start)
    }

    /// Drop the list just pushed, of length `len` (its task was refused).
    fn pop_newest(&mut self, len: usize) {
        if self.grow {
            self.ring.truncate(self.ring.len() - len);
        } else if len > 0 {
            self.live.pop_back();
        }
    }

    /// The index list of `offer`.
    pub(super) fn list(&self, offer: &Offer) -> &[u32] {
        &self.ring[offer.start..offer.start + offer.len]
    }

    /// Free `offer`'s list, copied by the worker that took it.
    pub(super) fn free(&mut self, offer: &Offer) {
        if self.grow || offer.len == 0 {
            return;
        }
        if let Some(l) = self.live.iter_mut().find(|l| l.start == offer.start) {
            l.taken = true;
        }
        while self.live.front().is_some_and(|l| l.taken) {
            self.live.pop_front();
        }
    }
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
        // Copy its list, then queue the task, both under the lock the worker
        // that takes it waits on: a list with no room is not offered, and
        // one the full pool refuses is dropped again.
        let mut offers = self.offers.lock();
        let start = offers.push(child.prims);
        let taken = start.is_some() && self.ctx.try_push(task).is_ok();
        if start.is_some() && !taken {
            offers.pop_newest(child.prims.len());
        }
        if let Some((log, start)) = &mut self.log {
            log.push(report::Offer {
                at: start.elapsed(),
                child: id,
                taken,
            });
        }
        let Some(start) = start.filter(|_| taken) else {
            return false;
        };
        offers.slots[slot] = Offer {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A list of `len` entries that says which it is.
    fn list(tag: u32, len: usize) -> Vec<u32> {
        (0..len as u32).map(|i| tag * 1000 + i).collect()
    }

    fn offer(start: usize, len: usize) -> Offer {
        Offer {
            start,
            len,
            ..Offer::default()
        }
    }

    #[test]
    fn ring_frees_in_order_and_wraps() {
        let mut o = Offers::default();
        // Room for 10 a frame of 8.
        o.prepare(8, 16, false);
        assert_eq!(o.ring.len(), 10);
        let a = o.push(&list(1, 4)).unwrap();
        let b = o.push(&list(2, 4)).unwrap();
        assert_eq!((a, b), (0, 4));
        // Two left at the end, none at the start: no room for three.
        assert_eq!(o.push(&list(3, 3)), None);
        // Freeing the newer list frees nothing while the older waits.
        o.free(&offer(b, 4));
        assert_eq!(o.push(&list(3, 3)), None);
        // Then both go: the ring is empty, a list of all its room fits.
        o.free(&offer(a, 4));
        assert_eq!(o.push(&list(4, 10)), Some(0));
        o.free(&offer(0, 10));
        // A list that does not fit after the newest goes to the start once
        // the oldest has left room there, and the lists stay as written.
        let c = o.push(&list(5, 3)).unwrap();
        let d = o.push(&list(6, 5)).unwrap();
        o.free(&offer(c, 3));
        let e = o.push(&list(7, 3)).unwrap();
        assert_eq!((c, d, e), (0, 3, 0));
        assert_eq!(o.list(&offer(d, 5)), &list(6, 5)[..]);
        assert_eq!(o.list(&offer(e, 3)), &list(7, 3)[..]);
        // Wrapped: room only between the newest and the oldest.
        assert_eq!(o.push(&list(8, 1)), None);
        // A refused task's list is dropped again.
        o.free(&offer(d, 5));
        let f = o.push(&list(9, 2)).unwrap();
        o.pop_newest(2);
        assert_eq!(o.push(&list(10, 2)), Some(f));
        // A list longer than the room never fits.
        let mut o = Offers::default();
        o.prepare(8, 16, false);
        assert_eq!(o.push(&list(1, 11)), None);
    }

    #[test]
    fn ring_lists_never_overlap() {
        // Random pushes and frees against a model of the live lists.
        let mut rng = Rng::new(7);
        let mut o = Offers::default();
        o.prepare(80, 256, false);
        let mut live: Vec<(u32, usize, usize)> = Vec::new();
        let mut refused = 0;
        for tag in 0..20_000u32 {
            if !live.is_empty() && rng.below(2) == 0 {
                // Take one of the oldest few, as workers do.
                let k = rng.below(live.len().min(3));
                let (t, start, len) = live.remove(k);
                assert_eq!(o.list(&offer(start, len)), &list(t, len)[..]);
                o.free(&offer(start, len));
            } else {
                let len = 1 + rng.below(40);
                match o.push(&list(tag, len)) {
                    Some(start) => {
                        assert!(start + len <= o.ring.len());
                        for &(_, s, l) in &live {
                            assert!(start + len <= s || s + l <= start, "lists overlap");
                        }
                        live.push((tag, start, len));
                    }
                    None => refused += 1,
                }
            }
        }
        for &(t, start, len) in &live {
            assert_eq!(o.list(&offer(start, len)), &list(t, len)[..]);
        }
        assert!(refused > 0 && refused < 10_000, "{refused} refused");
    }

    #[test]
    fn profile_keeps_every_list() {
        let mut o = Offers::default();
        o.prepare(8, 16, true);
        let a = o.push(&list(1, 30)).unwrap();
        let b = o.push(&list(2, 30)).unwrap();
        o.free(&offer(a, 30));
        assert_eq!((a, b), (0, 30));
        assert_eq!(o.list(&offer(a, 30)), &list(1, 30)[..]);
        assert_eq!(o.list(&offer(b, 30)), &list(2, 30)[..]);
    }
}
