//! The finished tree: compact nodes, traversal, statistics and the validator.
//!
//! [`NodeTree`] is the part every kd-tree shares (nodes, primitive indices,
//! scene box) and traces any primitive through a closure; [`KdTree`] adds the
//! triangles and answers `intersect` and `occluded` for a [`Mesh`].
//!
//! ```
//! use kdray::{build::{Builder, BuildConfig}, Mesh, Ray, Vec3};
//! let mesh = Mesh::new(
//!     vec![Vec3::ZERO, Vec3::X, Vec3::Y],
//!     vec![[0, 1, 2]],
//! ).unwrap();
//! let tree = Builder::new(BuildConfig::default()).build(&mesh).unwrap();
//! let hit = tree.intersect(&Ray::new(Vec3::new(0.2, 0.2, 1.0), -Vec3::Z)).unwrap();
//! assert_eq!((hit.prim, hit.t), (0, 1.0));
//! tree.validate(&mesh).unwrap();
//! ```

mod brute;
mod leaf;
mod node;
pub mod packet;
mod stats;
mod traceable;
mod traverse;
mod validate;

pub use brute::BruteForce;
pub use node::{Node, MAX_NODE_FIELD, MAX_NODE_INDEX};
pub use stats::TreeStats;
pub use traceable::{Layers, Traceable};
pub use traverse::MAX_DEPTH;

use std::ops::ControlFlow;

use glam::Vec3;

use crate::geometry::{
    intersect_triangle, Aabb, CanonicalRay, CostModel, Hit, Mesh, Ray, RayShear, TriangleHit,
};
use crate::Error;

/// The primitive-independent part of a kd-tree: nodes in depth-first
/// pre-order (root first), the primitive-index array the leaves point into,
/// and the box of the scene.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NodeTree {
    pub(crate) nodes: Vec<Node>,
    pub(crate) prim_indices: Vec<u32>,
    pub(crate) bounds: Aabb,
    pub(crate) prim_count: usize,
}

impl NodeTree {
    /// A tree that holds nothing and hits nothing.
    pub fn empty() -> NodeTree {
        NodeTree {
            nodes: vec![Node::leaf(0, 0)],
            prim_indices: Vec::new(),
            bounds: Aabb::EMPTY,
            prim_count: 0,
        }
    }

    /// Assemble a tree from its parts; [`NodeTree::validate_with`] checks it.
    pub fn from_parts(
        nodes: Vec<Node>,
        prim_indices: Vec<u32>,
        bounds: Aabb,
        prim_count: usize,
    ) -> NodeTree {
        NodeTree {
            nodes,
            prim_indices,
            bounds,
            prim_count,
        }
    }

    /// The nodes, root first.
    pub fn nodes(&self) -> &[Node] {
        &self.nodes
    }

    /// The primitive-index array that leaves point into.
    pub fn prim_indices(&self) -> &[u32] {
        &self.prim_indices
    }

    /// The box of the scene (the root cell).
    pub fn bounds(&self) -> Aabb {
        self.bounds
    }

    /// How many primitives the tree was built over.
    pub fn prim_count(&self) -> usize {
        self.prim_count
    }

    /// The primitives of a leaf.
    #[inline]
    pub fn leaf_prims(&self, leaf: &Node) -> &[u32] {
        let start = leaf.prim_offset() as usize;
        &self.prim_indices[start..start + leaf.prim_count() as usize]
    }

    /// Set every inner node's empty-child bits (see [`Node::empty_children`])
    /// from its children, in one pass over the nodes: for a tree assembled
    /// with [`NodeTree::from_parts`] (the builders set them as they split).
    pub fn mark_empty_children(&mut self) {
        let nodes = &mut self.nodes;
        for i in 0..nodes.len() {
            let n = nodes[i];
            if n.is_leaf() {
                continue;
            }
            let empty = |c: usize| nodes.get(c).is_some_and(Node::is_empty_leaf);
            let bits = [empty(i + 1), empty(n.right_child() as usize)];
            nodes[i] = n.with_empty_children(bits);
        }
    }

    /// Mutable parts, for tests that corrupt a tree on purpose to see the
    /// validator catch it (a user corrupts one with [`NodeTree::from_parts`]).
    #[cfg(test)]
    pub(crate) fn parts_mut(&mut self) -> (&mut Vec<Node>, &mut Vec<u32>, &mut Aabb) {
        (&mut self.nodes, &mut self.prim_indices, &mut self.bounds)
    }
}

/// A kd-tree over the triangles of a mesh, ready to trace. It owns a copy of
/// the triangles, so it does not borrow the mesh.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct KdTree {
    pub(crate) topo: NodeTree,
    pub(crate) triangles: Vec<[Vec3; 3]>,
}

impl KdTree {
    /// The tree of an empty mesh: hits nothing.
    pub fn empty() -> KdTree {
        KdTree {
            topo: NodeTree::empty(),
            triangles: Vec::new(),
        }
    }

    /// The primitive-independent part (nodes, indices, bounds).
    pub fn node_tree(&self) -> &NodeTree {
        &self.topo
    }

    /// The triangles as traced, in mesh order.
    pub fn triangles(&self) -> &[[Vec3; 3]] {
        &self.triangles
    }

    /// The box of the scene.
    pub fn bounds(&self) -> Aabb {
        self.topo.bounds
    }

    /// The closest hit in `(ray.t_min, ray.t_max)`: the same triangle and
    /// distance as a loop over all triangles (ties to the smaller index).
    /// The ray traced is its canonical form ([`Ray::canonical`]).
    #[inline]
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let c = ray.canonical()?;
        let shear = RayShear::new(&c.ray);
        let (t_min, t_max) = (c.ray.t_min, c.ray.t_max);
        self.topo.intersect_canonical(&c, |prims, nearest, cull| {
            self.leaf_hits(&shear, t_min, t_max, prims, |prim, h| {
                nearest.offer(original_hit(&c, prim, h), cull);
                ControlFlow::Continue(())
            });
        })
    }

    /// True when any triangle is hit in `(ray.t_min, ray.t_max)`.
    #[inline]
    pub fn occluded(&self, ray: &Ray) -> bool {
        let Some(c) = ray.canonical() else {
            return false;
        };
        let shear = RayShear::new(&c.ray);
        let (t_min, t_max) = (c.ray.t_min, c.ray.t_max);
        self.topo.occluded_canonical(&c, |prims| {
            self.leaf_hits(&shear, t_min, t_max, prims, |_, _| ControlFlow::Break(()))
        })
    }

    /// Depth, node and leaf counts, references and the SAH cost under the
    /// paper's costs ([`CostModel::PAPER`]).
    pub fn stats(&self) -> TreeStats {
        self.topo.stats(&CostModel::PAPER)
    }

    /// Check the tree's invariants against `mesh`: see
    /// [`NodeTree::validate_with`]; also that the tree holds exactly the
    /// mesh's triangles.
    pub fn validate(&self, mesh: &Mesh) -> Result<(), Error> {
        // The triangles belong to the tree as a whole: node 0, its root.
        if self.triangles.len() != mesh.len() {
            return Err(Error::InvalidTree {
                node: 0,
                message: format!(
                    "tree holds {} triangles, mesh has {}",
                    self.triangles.len(),
                    mesh.len()
                ),
            });
        }
        if let Some(i) = (0..mesh.len()).find(|&i| mesh.triangle(i) != self.triangles[i]) {
            return Err(Error::InvalidTree {
                node: 0,
                message: format!("triangle {i} of the tree differs from the mesh's"),
            });
        }
        self.topo
            .validate_with(mesh.len(), |i| mesh.triangle_bounds(i))
    }
}

/// A triangle's hit of a canonical ray as a hit of the original ray.
#[inline]
pub(crate) fn original_hit(ray: &CanonicalRay, prim: u32, h: TriangleHit) -> Hit {
    Hit {
        t: ray.original_t(h.t),
        prim,
        u: h.u,
        v: h.v,
    }
}

/// Closest hit over all triangles of a mesh by a plain loop: the reference
/// every tree is held to (same triangle test, same tie rule).
pub fn brute_force_intersect(mesh: &Mesh, ray: &Ray) -> Option<Hit> {
    brute_force_intersect_triangles(mesh_triangles(mesh), ray)
}

/// Any hit over all triangles of a mesh by a plain loop.
pub fn brute_force_occluded(mesh: &Mesh, ray: &Ray) -> bool {
    let Some(c) = ray.canonical() else {
        return false;
    };
    let shear = RayShear::new(&c.ray);
    mesh_triangles(mesh).any(|(_, [a, b, v])| {
        intersect_triangle(&shear, a, b, v, c.ray.t_min, c.ray.t_max).is_some()
    })
}

fn mesh_triangles(mesh: &Mesh) -> impl Iterator<Item = (u32, [Vec3; 3])> + '_ {
    (0..mesh.len()).map(|i| (i as u32, mesh.triangle(i)))
}

/// Closest hit over an iterator of `(index, triangle)` by a plain loop.
pub fn brute_force_intersect_triangles(
    triangles: impl Iterator<Item = (u32, [Vec3; 3])>,
    ray: &Ray,
) -> Option<Hit> {
    let c = ray.canonical()?;
    let shear = RayShear::new(&c.ray);
    let mut best: Option<Hit> = None;
    for (prim, [a, b, v]) in triangles {
        if let Some(h) = intersect_triangle(&shear, a, b, v, c.ray.t_min, c.ray.t_max) {
            let h = original_hit(&c, prim, h);
            if best.is_none_or(|b| h.is_before(&b)) {
                best = Some(h);
            }
        }
    }
    best
}
