//! The `build_tree` fuzz target (cargo forbids a binary named `build`): see `kdray_fuzz::check_build`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray_fuzz::check_build(data));
