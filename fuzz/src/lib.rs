//! The checks behind kdray's fuzz targets (`obj`, `build_tree`, `traverse`,
//! `prims`, `instances`),
//! shared with the replay test of the main crate (`tests/fuzz_corpus.rs`),
//! which runs every committed corpus file through them on stable.
//!
//! ```
//! kdray_fuzz::check_build(b"");
//! kdray_fuzz::check_traverse(&[0, 1, 2, 3]);
//! kdray_fuzz::check_prims(b"");
//! kdray_fuzz::check_instances(&[3, 0, 1, 2]);
//! ```

mod checks;

pub use checks::{check_build, check_instances, check_obj, check_prims, check_traverse};
