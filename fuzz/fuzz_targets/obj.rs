//! The `obj` fuzz target: see `kdray_fuzz::check_obj`.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| kdray_fuzz::check_obj(data));
