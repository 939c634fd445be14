//! kdray builds SAH kd-trees over dynamic triangle scenes from scratch every
//! frame, in parallel on its own thread runtime, and ray traces them: the
//! system of Shevtsov, Soupikov and Kapustin, "Highly Parallel Fast KD-tree
//! Construction for Interactive Ray Tracing of Dynamic Scenes" (2007).
//!
//! ```
//! use kdray::{build::{Builder, BuildConfig}, Mesh, Ray, Vec3};
//! // Two triangles making the unit square in the z = 0 plane.
//! let mesh = Mesh::new(
//!     vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0), Vec3::Y],
//!     vec![[0, 1, 2], [0, 2, 3]],
//! )?;
//! let tree = Builder::new(BuildConfig::default()).build(&mesh)?;
//! let hit = tree.intersect(&Ray::new(Vec3::new(0.25, 0.75, 2.0), -Vec3::Z)).unwrap();
//! assert_eq!((hit.prim, hit.t), (1, 2.0));
//! tree.validate(&mesh)?;
//! # Ok::<(), kdray::Error>(())
//! ```
#![deny(unsafe_code)]
// Every `pub` item is part of the public face; the rest says `pub(crate)`.
#![warn(unreachable_pub)]

pub mod build;
mod error;
pub mod generate;
pub mod geometry;
pub mod kdtree;
pub mod metrics;
pub mod render;
mod rng;
pub mod scene;
#[cfg(feature = "proptest")]
pub mod testing;

pub use error::{Error, Result};

/// The README's examples, compiled and run as doctests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
pub use geometry::{Aabb, Hit, Mesh, Ray};
/// The glam kdray's public types come from (`Vec3`, `Affine3A`, `Mat4`),
/// for code that must name them without depending on that glam version.
pub use glam;
pub use glam::{Vec2, Vec3};
pub use kdray_runtime as runtime;
pub use kdtree::{KdTree, NodeTree, TreeStats};
