//! Scenes: OBJ loading (feature `obj`), animation sources, static and
//! dynamic parts, and instances.

pub mod animation;
pub mod crowd;
pub mod demo;
pub mod dynamic;
pub mod instance;
#[cfg(feature = "obj")]
pub mod obj;
