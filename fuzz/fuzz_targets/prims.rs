//! The `prims` fuzz target: see `kdray_fuzz::check_prims`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray_fuzz::check_prims(data));
