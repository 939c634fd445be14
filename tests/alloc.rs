//! A rebuild after the first frame makes no heap allocation: counted by a
//! global allocator that tallies every allocation of this test binary.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use kdray::build::{BuildConfig, Builder};
use kdray::generate;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller upholds `GlobalAlloc::alloc`'s contract.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `alloc` above with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: the caller upholds `GlobalAlloc::realloc`'s contract.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `f`. The test binary runs one test at a time for this
/// count to mean anything: they share one `#[test]`.
fn allocations_of(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    f();
    ALLOCATIONS.load(Ordering::SeqCst) - before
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
