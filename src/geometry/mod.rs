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
pub(crate) use triangle::intersect_lane;
pub use triangle::{intersect_triangle, RayShear, TriangleHit};
