//! Rendering: the camera and standard view.

pub mod camera;

pub use camera::{Camera, PointLight};
