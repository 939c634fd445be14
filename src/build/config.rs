//! `BuildConfig`: every knob of the builders, with the paper's defaults.

use kdray_runtime::MAX_THREADS;

use crate::geometry::CostModel;
use crate::Error;

/// Every knob of the kd-tree builders. Start from a preset
/// ([`BuildConfig::fast`], [`BuildConfig::balanced`], or `Default`, which
/// is `fast`) and change fields or use the setters.
/// [`BuildConfig::validate`] rejects values out of range; every builder calls
/// it first. [`build_exact`](super::build_exact) reads the cost model, the
/// leaf rules, the thread count, `serial_threshold`, `task_pool_capacity`
/// and the memory budget; the binning knobs are the fast builder's alone.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct BuildConfig {
    /// Worker threads; 0 means all the machine has (default 0). At most
    /// [`MAX_THREADS`](crate::runtime::MAX_THREADS).
    pub threads: usize,
    /// The SAH costs (default [`CostModel::PAPER`]: `C_trav` = 1,
    /// `C_isect` = 1.5).
    pub cost: CostModel,
    /// Fraction of the split cost waived when one side is empty, as in pbrt
    /// (default 0.5; 0 turns it off; must be in `[0, 1)`). It steers which
    /// plane the fast builder picks; whether a node is split at all is
    /// decided on costs without it (a node whose only gain is a sliver of
    /// empty space becomes a leaf). The exact builder uses it for both.
    pub empty_bonus: f32,
    /// Min-max bins per axis in large nodes (default 32; 2 to 4096).
    pub bins: usize,
    /// Adaptive skipping: bin only every `max(1, floor(log10 N))`-th
    /// primitive of a node (default on).
    pub skipping: bool,
    /// Nodes with at most this many primitives get an exact SAH sweep over
    /// every box boundary instead of bins (default 32, the bin count).
    pub sweep_threshold: usize,
    /// A node with at most this many primitives becomes a leaf (default 1).
    pub max_leaf_prims: usize,
    /// Deepest leaf; `None` means `8 + 1.3 * log2 N` (default). Never more
    /// than 64.
    pub max_depth: Option<usize>,
    /// The most references per primitive the tree may hold (default 1024,
    /// at least 1): a split is made only while the product, along its path
    /// from the root, of each split's children's references over its
    /// parent's stays at or below this. Real meshes never come near it (the
    /// shared meshes' paths reach a few dozen at most); it stops the SAH from
    /// cutting flat cells full of overlapping triangles (where splitting
    /// costs no area) into millions of references. `f32::INFINITY` turns the
    /// bound off.
    pub max_duplication: f32,
    /// Bins per thread on each axis for the initial clustering (default
    /// 512).
    pub cluster_bins_per_thread: usize,
    /// Clustering makes `threads * cluster_factor` regions (default 1),
    /// slabs along one axis cut where the SAH over the clustering's bins is
    /// least.
    pub cluster_factor: usize,
    /// Entries of the task pool (default 256).
    pub task_pool_capacity: usize,
    /// Depth, counted inside a region's subtree (a cut-off of empty space
    /// on the right of a node does not count), down to which
    /// a worker offers the right child of each split to the task pool
    /// (default 5: with cut-offs not counted, a sixth level offered as many
    /// children again for no shorter build on two workers).
    pub spawn_depth: usize,
    /// Meshes with fewer triangles are built on one worker without
    /// clustering (default 20,000).
    pub serial_threshold: usize,
    /// Largest heap memory the build may hold for its own structures, in
    /// bytes; `None` is unlimited (default). A build that would pass it
    /// stops with [`Error::ResourceLimit`].
    pub memory_budget: Option<usize>,
}

impl Default for BuildConfig {
    fn default() -> Self {
        Self::fast()
    }
}

/// The most bins a build may ask for.
pub const MAX_BINS: usize = 4096;

impl BuildConfig {
    /// The paper's builder: 32 min-max bins, adaptive skipping, exact SAH at
    /// 32 primitives and below.
    pub const fn fast() -> BuildConfig {
        BuildConfig {
            threads: 0,
            cost: CostModel::PAPER,
            empty_bonus: 0.5,
            bins: 32,
            skipping: true,
            sweep_threshold: 32,
            max_leaf_prims: 1,
            max_depth: None,
            max_duplication: 1024.0,
            cluster_bins_per_thread: 512,
            cluster_factor: 1,
            task_pool_capacity: 256,
            spawn_depth: 5,
            serial_threshold: 20_000,
            memory_budget: None,
        }
    }

    /// Between fast and exact, the cost reduction chosen by node size (what
    /// the paper leaves for future work, and Mitsuba's kd-tree does):
    /// binning with adaptive skipping at the top of the tree, where nodes
    /// are large, and the exact SAH sweep over every box boundary in every
    /// node of 1,024 primitives or fewer. On two threads it built bunny-1M
    /// in 1.8x the fast preset's time with an SAH ratio of 1.042 against
    /// `build_exact`'s tree (fast: 1.150), and the shared meshes in 1.0-1.4x
    /// with ratios 0.99-1.14 (fast: 1.06-1.19).
    pub const fn balanced() -> BuildConfig {
        let mut c = Self::fast();
        c.sweep_threshold = 1024;
        c
    }

    /// Set the thread count (0 = all).
    pub const fn with_threads(mut self, threads: usize) -> Self {
        self.threads = threads;
        self
    }

    /// Set the bin count.
    pub const fn with_bins(mut self, bins: usize) -> Self {
        self.bins = bins;
        self
    }

    /// Turn adaptive skipping on or off.
    pub const fn with_skipping(mut self, skipping: bool) -> Self {
        self.skipping = skipping;
        self
    }

    /// Set the task-pool capacity.
    pub const fn with_task_pool_capacity(mut self, capacity: usize) -> Self {
        self.task_pool_capacity = capacity;
        self
    }

    /// Set the memory budget in bytes.
    pub const fn with_memory_budget(mut self, bytes: Option<usize>) -> Self {
        self.memory_budget = bytes;
        self
    }

    /// The depth cap for a mesh of `n` primitives.
    pub fn max_depth_for(&self, n: usize) -> usize {
        let d = self
            .max_depth
            .unwrap_or_else(|| (8.0 + 1.3 * (n.max(1) as f64).log2()).round() as usize);
        d.min(crate::kdtree::MAX_DEPTH)
    }

    /// Check every field's range.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field, message: String| Err(Error::Config { field, message });
        if self.threads > MAX_THREADS {
            return bad(
                "threads",
                format!("{} is more than {MAX_THREADS}", self.threads),
            );
        }
        if !(self.cost.cost_traversal.is_finite() && self.cost.cost_traversal >= 0.0) {
            return bad(
                "cost.cost_traversal",
                format!("{} is not a finite cost >= 0", self.cost.cost_traversal),
            );
        }
        if !(self.cost.cost_intersect.is_finite() && self.cost.cost_intersect > 0.0) {
            return bad(
                "cost.cost_intersect",
                format!("{} is not a finite cost > 0", self.cost.cost_intersect),
            );
        }
        if !(self.empty_bonus >= 0.0 && self.empty_bonus < 1.0) {
            return bad(
                "empty_bonus",
                format!("{} is not in [0, 1)", self.empty_bonus),
            );
        }
        if !(2..=MAX_BINS).contains(&self.bins) {
            return bad("bins", format!("{} is not in 2..={MAX_BINS}", self.bins));
        }
        if self.sweep_threshold > MAX_BINS {
            return bad(
                "sweep_threshold",
                format!("{} is more than {MAX_BINS}", self.sweep_threshold),
            );
        }
        if self.max_leaf_prims == 0 || self.max_leaf_prims > 1 << 20 {
            return bad(
                "max_leaf_prims",
                format!("{} is not in 1..=2^20", self.max_leaf_prims),
            );
        }
        if self.max_duplication.is_nan() || self.max_duplication < 1.0 {
            return bad(
                "max_duplication",
                format!("{} is not a number >= 1", self.max_duplication),
            );
        }
        if let Some(d) = self.max_depth {
            if d > crate::kdtree::MAX_DEPTH {
                return bad(
                    "max_depth",
                    format!("{d} is more than {}", crate::kdtree::MAX_DEPTH),
                );
            }
        }
        if !(1..=1 << 16).contains(&self.cluster_bins_per_thread) {
            return bad(
                "cluster_bins_per_thread",
                format!("{} is not in 1..=65536", self.cluster_bins_per_thread),
            );
        }
        if !(1..=64).contains(&self.cluster_factor) {
            return bad(
                "cluster_factor",
                format!("{} is not in 1..=64", self.cluster_factor),
            );
        }
        if !(1..=1 << 20).contains(&self.task_pool_capacity) {
            return bad(
                "task_pool_capacity",
                format!("{} is not in 1..=2^20", self.task_pool_capacity),
            );
        }
        if self.spawn_depth > 16 {
            return bad(
                "spawn_depth",
                format!("{} is more than 16", self.spawn_depth),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_values_are_errors() {
        assert!(BuildConfig::default().validate().is_ok());
        assert!(BuildConfig::balanced().validate().is_ok());
        for c in [
            BuildConfig::default().with_bins(0),
            BuildConfig::default().with_bins(4097),
            BuildConfig::default().with_threads(1025),
            BuildConfig {
                cost: CostModel::new(1.0, -1.0),
                ..BuildConfig::default()
            },
            BuildConfig {
                cost: CostModel::new(f32::NAN, 1.5),
                ..BuildConfig::default()
            },
            BuildConfig {
                empty_bonus: 1.0,
                ..BuildConfig::default()
            },
            BuildConfig::default().with_task_pool_capacity(0),
            BuildConfig {
                max_depth: Some(65),
                ..BuildConfig::default()
            },
            BuildConfig {
                max_duplication: 0.5,
                ..BuildConfig::default()
            },
            BuildConfig {
                max_duplication: f32::NAN,
                ..BuildConfig::default()
            },
        ] {
            let e = c.validate().unwrap_err();
            assert!(matches!(e, Error::Config { .. }), "{e}");
        }
    }

    #[test]
    fn depth_cap_follows_pbrt() {
        let c = BuildConfig::default();
        assert_eq!(c.max_depth_for(1 << 20), 34);
        assert_eq!(c.max_depth_for(usize::MAX), 64);
    }
}
