//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::sync::atomic::{AtomicUsize, Ordering};

use kdray::kdtree::BruteForce;
use kdray::kdtree::Traceable;
use kdray::render::Camera;
use kdray::runtime::WorkerPool;
use kdray::{Hit, Mesh, Ray};
use parking_lot::Mutex;

/// The shared test meshes, relative to the package root.
#[allow(unused_imports)]
pub use kdray::metrics::PROTOCOL_MESHES as SHARED_MESHES;

pub fn shared_path(name: &str) -> String {
    format!("{}/{name}", kdray::metrics::PROTOCOL_DATA)
}

pub fn load_shared(name: &str) -> Mesh {
    kdray::scene::obj::load_mesh(shared_path(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// True for the full campaign (`KDRAY_TEST_FULL` set, as `.ci/run` sets
/// it): the suites then trace every ray and every frame they were written
/// with. Unset, each runs the same checks on a smaller sample (fewer rays,
/// frames and cases), so `cargo test` stays quick on a laptop.
pub fn full_campaign() -> bool {
    std::env::var_os("KDRAY_TEST_FULL").is_some_and(|v| v != "0")
}

/// `light` in the default run, `full` in the full campaign.
pub fn campaign<T>(light: T, full: T) -> T {
    if full_campaign() {
        full
    } else {
        light
    }
}

/// The standard view's primary rays at `size` x `size`.
pub fn standard_rays(mesh: &Mesh, size: u32) -> Vec<Ray> {
    Camera::standard_view(mesh.bounds(), size, size)
        .rays()
        .collect()
}

/// Exact agreement: same triangle, same bits of `t`.
pub fn same_hit(a: Option<Hit>, b: Option<Hit>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => a.prim == b.prim && a.t.to_bits() == b.t.to_bits(),
        _ => false,
    }
}

/// Check `tree` against the brute-force loop on every ray (closest hit and
/// any hit); panics with the first disagreement and the count.
pub fn assert_matches_brute_force<T: Traceable + ?Sized>(
    what: &str,
    mesh: &Mesh,
    tree: &T,
    rays: &[Ray],
) {
    assert_all_match_brute_force(what, mesh, &[tree], rays);
}

/// [`assert_matches_brute_force`] for several trees of one mesh (or
/// anything else traceable whose primitives are its triangles), with one
/// brute-force answer per ray.
pub fn assert_all_match_brute_force<T: Traceable + ?Sized>(
    what: &str,
    mesh: &Mesh,
    trees: &[&T],
    rays: &[Ray],
) {
    let reference = BruteForce::new(mesh);
    let pool = WorkerPool::new(0).unwrap();
    let bad = AtomicUsize::new(0);
    let first = Mutex::new(None::<String>);
    pool.for_each_slice(rays.len(), |_, range| {
        for ray in &rays[range] {
            let want = reference.intersect(ray);
            let occ_want = want.is_some();
            for (k, tree) in trees.iter().enumerate() {
                let got = tree.intersect(ray);
                let occ_got = tree.occluded(ray);
                if !same_hit(want, got) || occ_want != occ_got {
                    bad.fetch_add(1, Ordering::Relaxed);
                    first.lock().get_or_insert_with(|| {
                        format!("tree {k}, ray {ray:?}: brute force {want:?} (occluded {occ_want}), tree {got:?} (occluded {occ_got})")
                    });
                }
            }
        }
    });
    let bad = bad.into_inner();
    assert_eq!(
        bad,
        0,
        "{what}: {bad} of {} rays disagree; first: {}",
        rays.len(),
        first.into_inner().unwrap_or_default()
    );
}
