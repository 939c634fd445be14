//! The `traverse` fuzz target: see `kdray_fuzz::check_traverse`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray_fuzz::check_traverse(data));
