//! Replays every committed fuzz corpus file (`fuzz/corpus/<target>/*`)
//! through the same checks the fuzz targets run, so the ordinary test suite
//! on the stable toolchain covers the seeds and every crash found so far.

#[path = "../fuzz/src/checks.rs"]
mod checks;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

/// The corpus files of one target, sorted by name.
fn corpus(target: &str) -> Vec<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|entry| entry.expect("a corpus entry").path())
        .filter(|path| path.is_file())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} has no corpus file", dir.display());
    files
}

/// Run every corpus file of `target` through `check`; fail naming each
/// file whose check panicked.
fn replay(target: &str, check: fn(&[u8])) {
    let failed: Vec<String> = corpus(target)
        .into_iter()
        .filter_map(|path| {
            let data = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            catch_unwind(AssertUnwindSafe(|| check(&data)))
                .err()
                .map(|_| path.display().to_string())
        })
        .collect();
    assert!(
        failed.is_empty(),
        "{target}: the check panicked on {failed:?}"
    );
}

#[test]
fn obj_corpus() {
    replay("obj", checks::check_obj);
}

#[test]
fn build_corpus() {
    replay("build_tree", checks::check_build);
}

#[test]
fn traverse_corpus() {
    replay("traverse", checks::check_traverse);
}

#[test]
fn prims_corpus() {
    replay("prims", checks::check_prims);
}

#[test]
fn instances_corpus() {
    replay("instances", checks::check_instances);
}
