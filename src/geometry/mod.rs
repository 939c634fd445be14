//! Value types shared by every part of kdray: boxes, rays, meshes, the
//! watertight ray-triangle test and the SAH cost model.

mod aabb;
mod cost;
mod mesh;
mod ray;
pub(crate) mod shapes;
mod triangle;

pub use aabb::Aabb;
pub use cost::CostModel;
pub use mesh::{Mesh, MAX_TRIANGLES};
pub use ray::{CanonicalRay, Hit, Ray};
pub(crate) use triangle::intersect_lane;
pub use triangle::{intersect_triangle, RayShear, TriangleHit};
