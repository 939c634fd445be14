//! The `instances` fuzz target: see `kdray_fuzz::check_instances`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray_fuzz::check_instances(data));
