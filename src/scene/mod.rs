//! Scenes: OBJ loading (feature `obj`), animation sources, static and
//! dynamic parts, and instances.

#[cfg(feature = "obj")]
pub mod obj;
