//! Scenes: OBJ loading.

pub mod obj;
