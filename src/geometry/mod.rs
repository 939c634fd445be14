//! Value types shared by every part of kdray: boxes, rays, meshes (and the
//! engine buffers they are read from), instance placements, the watertight
//! ray-triangle test and the SAH cost model.

mod aabb;
mod buffers;
mod cost;
mod mesh;
mod overlap;
mod ray;
pub(crate) mod shapes;
mod transform;
mod triangle;

pub use aabb::Aabb;
pub use buffers::{Indices, Strided, VertexPositions};
pub use cost::CostModel;
pub use mesh::{Mesh, MAX_TRIANGLES};
pub use overlap::{straddler_sides, triangle_touches_box};
pub use ray::{CanonicalRay, Hit, Ray};
pub use transform::Transform;
pub use triangle::{exact_redos, intersect_triangle, RayShear, TriangleHit};
pub(crate) use triangle::{intersect_lane, lane_edges, LaneEdges};

/// `v` as an array of four, the fourth zero: indexed by an axis `& 3`, a
/// load with no bounds check, where `Vec3`'s index is a three-way branch
/// on the axis (which mispredicts when the axis changes from use to use).
#[inline(always)]
pub(crate) fn axes4(v: glam::Vec3) -> [f32; 4] {
    [v.x, v.y, v.z, 0.0]
}
