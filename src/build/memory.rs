//! The memory budget of a build (`BuildConfig::memory_budget`): every
//! structure the build holds is charged to a meter, and a build that would
//! pass the budget stops with `Error::ResourceLimit` instead of growing
//! until the process is killed.

use std::sync::atomic::{AtomicUsize, Ordering};

use crate::Error;

/// Bytes charged against a budget, shared by every worker of a build.
#[derive(Debug)]
pub struct MemoryMeter {
    limit: usize,
    used: AtomicUsize,
}

impl MemoryMeter {
    /// A meter for `budget` bytes (`None`: unlimited).
    pub fn new(budget: Option<usize>) -> MemoryMeter {
        MemoryMeter {
            limit: budget.unwrap_or(usize::MAX),
            used: AtomicUsize::new(0),
        }
    }

    /// Charge `bytes` more; fails once the total passes the budget.
    pub fn charge(&self, bytes: usize) -> Result<(), Error> {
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

    /// Bytes charged so far.
    pub fn used(&self) -> usize {
        self.used.load(Ordering::Relaxed)
    }

    /// True when there is no budget (charging can never fail).
    pub fn is_unlimited(&self) -> bool {
        self.limit == usize::MAX
    }
}

/// Charges a workspace's growth to a meter, checked every so many nodes.
#[derive(Debug)]
pub struct Charged<'a> {
    meter: &'a MemoryMeter,
    charged: usize,
}

impl<'a> Charged<'a> {
    /// Start charging from `bytes` already held (charged now).
    pub fn new(meter: &'a MemoryMeter, bytes: usize) -> Result<Charged<'a>, Error> {
        meter.charge(bytes)?;
        Ok(Charged {
            meter,
            charged: bytes,
        })
    }

    /// Go on charging a workspace whose `bytes` are charged already.
    pub fn resume(meter: &'a MemoryMeter, bytes: usize) -> Charged<'a> {
        Charged {
            meter,
            charged: bytes,
        }
    }

    /// The workspace now holds `bytes`: charge the growth.
    #[inline]
    pub fn update(&mut self, bytes: usize) -> Result<(), Error> {
        if bytes > self.charged {
            self.meter.charge(bytes - self.charged)?;
            self.charged = bytes;
        }
        Ok(())
    }
}
