//! Value types shared by every part of kdray: boxes, rays, meshes and the
//! watertight ray-triangle test.

mod aabb;
mod mesh;
mod ray;
mod triangle;

pub use aabb::Aabb;
pub use mesh::{Mesh, MAX_TRIANGLES};
pub use ray::{CanonicalRay, Hit, Ray};
pub(crate) use triangle::intersect_lane;
pub use triangle::{intersect_triangle, RayShear, TriangleHit};
