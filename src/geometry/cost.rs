//! The cost model of the surface area heuristic: the one home of `C_trav`
//! and `C_isect`, read by the builders (to choose planes) and by the tree's
//! statistics (to price a finished tree).

/// The costs of the surface area heuristic (Goldsmith and Salmon; MacDonald
/// and Booth): a node of surface area `A(N)` under a root of area `A(R)`
/// costs `cost_traversal * A(N) / A(R)` when it is inner and
/// `cost_intersect * A(N) / A(R) * prims` when it is a leaf.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub struct CostModel {
    /// Cost of one traversal step, `C_trav` (default 1).
    pub cost_traversal: f32,
    /// Cost of one primitive intersection, `C_isect` (default 1.5).
    pub cost_intersect: f32,
}

impl Default for CostModel {
    fn default() -> Self {
        CostModel::PAPER
    }
}

impl CostModel {
    /// The costs of the paper and of the benchmark protocol: `C_trav` = 1,
    /// `C_isect` = 1.5.
    pub const PAPER: CostModel = CostModel::new(1.0, 1.5);

    /// A cost model from its two costs.
    pub const fn new(cost_traversal: f32, cost_intersect: f32) -> CostModel {
        CostModel {
            cost_traversal,
            cost_intersect,
        }
    }

    /// The cost of a leaf of `prims` primitives, per unit of relative area.
    #[inline]
    pub fn leaf_cost(&self, prims: usize) -> f32 {
        self.cost_intersect * prims as f32
    }
}
