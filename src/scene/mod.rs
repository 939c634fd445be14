//! The scene model and where scenes come from: meshes with materials,
//! normals, texture coordinates, textures and lights ([`Scene`]); OBJ + MTL
//! loading (feature `obj`); animation sources; static and dynamic parts;
//! instances; and the built-in scene.
//!
//! ```
//! use kdray::scene::{Material, Scene, SceneParts};
//! let mirror = Material { reflectivity: kdray::Vec3::splat(0.9), ..Material::default() };
//! let scene = Scene::from_parts(SceneParts {
//!     mesh: kdray::generate::cube(),
//!     materials: vec![mirror],
//!     ..SceneParts::default()
//! })?;
//! assert!(scene.has_reflective_material() && !scene.has_textures());
//! # Ok::<(), kdray::Error>(())
//! ```

pub mod animation;
pub mod crowd;
pub mod demo;
pub mod dynamic;
pub mod instance;
mod model;
mod normals;
#[cfg(feature = "obj")]
pub mod obj;
pub(crate) mod texture;

pub(crate) use model::Surface;
pub use model::{InstancedObject, Material, PointLight, Scene, SceneParts, View};
pub use normals::{derive_normals, DEFAULT_CREASE_DEGREES};
pub use texture::Texture;
