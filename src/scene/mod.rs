//! Scenes: OBJ loading (feature `obj`), animation sources, static and
//! dynamic parts, and instances.

pub mod animation;
pub mod demo;
pub mod dynamic;
#[cfg(feature = "obj")]
pub mod obj;
