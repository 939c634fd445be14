//! A rebuild after the first frame makes no heap allocation: counted by a
//! global allocator that tallies every allocation of this test binary.

use kdray::build::{BuildConfig, Builder};
use kdray::generate;
use kdray::runtime::CountingAllocator;

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator::new();

/// Allocations made by `f`. The test binary runs one test at a time for this
/// count to mean anything: they share one `#[test]`.
fn allocations_of(f: impl FnOnce()) -> usize {
    let before = GLOBAL.allocations();
    f();
    GLOBAL.allocations() - before
}

#[test]
fn second_rebuild_of_the_same_mesh_allocates_nothing() {
    let small = generate::random_soup(3_000, 1);
    let big = generate::random_soup(60_000, 2);
    for (what, mesh, threads) in [
        ("serial", &small, 1),
        ("one thread", &big, 1),
        ("two threads", &big, 2),
        ("three threads", &big, 3),
    ] {
        let builder = Builder::new(BuildConfig::default().with_threads(threads));
        let mut tree = builder.build(mesh).unwrap();
        // Warm-up frames: chunks and buffers reach their sizes.
        for _ in 0..3 {
            builder.rebuild(mesh, &mut tree).unwrap();
        }
        let n = allocations_of(|| builder.rebuild(mesh, &mut tree).unwrap());
        assert_eq!(n, 0, "{what}: the rebuild allocated {n} times");
        tree.validate(mesh).unwrap();
    }
}
