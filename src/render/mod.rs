//! Rendering: a tiled packet ray tracer over a [`KdTree`](crate::KdTree).
//!
//! A frame is cut into 16 x 16 pixel tiles, the tasks of a task phase on
//! the [`WorkerPool`](crate::runtime::WorkerPool); inside a tile, camera
//! rays go through the tree as 4 x 4 packets
//! ([`KdTree::intersect_packet`](crate::KdTree::intersect_packet)). Shading
//! is Lambert plus a Blinn-Phong highlight and an ambient term, any number
//! of point lights with one shadow ray each, mirror reflection for
//! reflective materials up to a depth, smooth normals and bilinear diffuse
//! textures; the result is encoded to sRGB.
//!
//! The renderer skips what a scene does not need, and counts what it does
//! ([`RayCounts`]): no light, no shadow rays; no reflective material, no
//! reflection rays; no texture coordinates, no texture lookups.
//!
//! ```
//! use kdray::build::{Builder, BuildConfig};
//! use kdray::render::{Camera, Renderer, RenderSettings, Tracing};
//! use kdray::scene::Scene;
//! let mut scene = Scene::from_mesh(kdray::generate::icosphere(3));
//! let bounds = scene.mesh().bounds();
//! scene.lights = Camera::standard_lights(bounds, 1);
//! let tree = Builder::new(BuildConfig::default()).build(scene.mesh())?;
//! let camera = Camera::standard_view(bounds, 64, 64);
//! let mut renderer = Renderer::new(RenderSettings::default(), 2)?;
//! let packets = renderer.render(&tree, &scene, &camera)?;
//! renderer.settings_mut().tracing = Tracing::SingleRays;
//! let single = renderer.render(&tree, &scene, &camera)?;
//! assert_eq!(packets.pixels(), single.pixels());
//! assert!(packets.counts.shadow > 0 && packets.counts.reflection == 0);
//! # Ok::<(), kdray::Error>(())
//! ```

mod camera;
pub mod color;
mod frame;
mod renderer;

pub use camera::{Camera, PixelRays};
pub use frame::{Frame, RayCounts};
pub use renderer::{
    RenderSettings, Renderer, Tracing, DEFAULT_REFLECT_DEPTH, MAX_REFLECT_DEPTH, PACKET_SIZE,
    TILE_SIZE,
};
