//! The memory budget of a build (`BuildConfig::memory_budget`): every
//! structure the build holds is charged to a meter, and a build that would
//! pass the budget stops with `Error::ResourceLimit` instead of growing
//! until the process is killed.

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::Error;

/// Bytes charged against a budget, shared by every worker of a build.
#[derive(Debug)]
pub(super) struct MemoryMeter {
    limit: usize,
    used: AtomicUsize,
}

impl MemoryMeter {
    /// A meter for `budget` bytes (`None`: unlimited).
    pub(super) fn new(budget: Option<usize>) -> MemoryMeter {
        MemoryMeter {
            limit: budget.unwrap_or(usize::MAX),
            used: AtomicUsize::new(0),
        }
    }

    /// Charge `bytes` more; fails once the total passes the budget.
    pub(super) fn charge(&self, bytes: usize) -> Result<(), Error> {
        let before = self.used.fetch_add(bytes, Ordering::Relaxed);
        let total = before.saturating_add(bytes);
        if total > self.limit {
            return Err(Error::ResourceLimit {
                what: "build memory in bytes",
                limit: self.limit as u64,
                requested: total as u64,
            });
        }
        Ok(())
    }
}

/// Charges a workspace's growth to a meter, checked every so many nodes.
#[derive(Debug)]
pub(super) struct Charged<'a> {
    meter: &'a MemoryMeter,
    charged: usize,
}

impl<'a> Charged<'a> {
    /// Start charging from `bytes` already held (charged now).
    pub(super) fn new(meter: &'a MemoryMeter, bytes: usize) -> Result<Charged<'a>, Error> {
        meter.charge(bytes)?;
        Ok(Charged {
            meter,
            charged: bytes,
        })
    }

    /// Go on charging a workspace whose `bytes` are charged already.
    pub(super) fn resume(meter: &'a MemoryMeter, bytes: usize) -> Charged<'a> {
        Charged {
            meter,
            charged: bytes,
        }
    }

    /// The workspace now holds `bytes`: charge the growth.
    #[inline]
    pub(super) fn update(&mut self, bytes: usize) -> Result<(), Error> {
        if bytes > self.charged {
            self.meter.charge(bytes - self.charged)?;
            self.charged = bytes;
        }
        Ok(())
    }
}

/// The room a buffer should grow to when `need` elements do not fit its
/// room `have`: half again as much as `need`; `None` when they fit.
///
/// A moving input of a fixed size still makes frames of different sizes,
/// and the first frames are not the largest. Over 40 frames on two or four
/// workers: a crowd of 5,000 walking cubes makes 18,000 to 30,000 nodes
/// (the largest 38% above the first frame), a twisting bunny 119,000 to
/// 166,000 nodes and 215,000 to 275,000 leaf references, an exploding one
/// 148,000 nodes at first and 219,000 three frames later; the index-list
/// stacks' high-water marks swing by a third. Memory grown to one frame's
/// size grows again at the next larger frame; half again as much covers the
/// swing of such scenes, and it grows again only when a frame passes that.
pub(super) fn grow_to(have: usize, need: usize) -> Option<usize> {
    (need > have).then(|| need.saturating_add(need / 2))
}

/// Make room in one of a tree's arrays for `need` elements (before it is
/// filled): exactly that in a fresh array (room for one element at most:
/// the empty tree's root leaf, a one-off build), and in one being rebuilt
/// the room `kept` that the builder keeps for its own nodes or references
/// (see [`grow_to`]), or half again as much as `need` if that passes it. A
/// rebuild within the builder's room then allocates nothing in the tree
/// either; the second frame of a tree grows it to that room once.
pub(super) fn reserve_in_tree<T>(v: &mut Vec<T>, need: usize, kept: usize) {
    let room = if v.capacity() <= 1 {
        need
    } else {
        grow_to(kept, need).unwrap_or(kept)
    };
    if v.capacity() < room {
        v.reserve_exact(room.saturating_sub(v.len()));
    }
}
