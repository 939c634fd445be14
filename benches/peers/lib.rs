//! The package of `cargo bench -p kdray-peers`: kdray beside the `bvh` and
//! `obvhs` crates under the benchmark protocol. The bench is `main.rs` and
//! its modules; this library is empty (a package needs one target that is
//! not a bench).
