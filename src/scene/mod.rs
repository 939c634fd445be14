//! Scenes: OBJ loading (feature `obj`), animation sources, static and
//! dynamic parts, and instances.

pub mod crowd;
pub mod instance;
#[cfg(feature = "obj")]
pub mod obj;
