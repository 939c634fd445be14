//! Timing helpers shared by the benches: medians of repeated runs, the
//! protocol's meshes, and a check against brute force before any timing.
#![allow(dead_code)]

use kdray::kdtree::BruteForce;
#[allow(unused_imports)]
pub use kdray::metrics::median_ms;
use kdray::metrics::{PROTOCOL_DATA, PROTOCOL_MESHES};
use kdray::{generate, KdTree, Mesh};

/// True when the bench was asked for its quick mode (`-- --quick` or
/// `KDRAY_BENCH_QUICK=1`).
pub fn quick() -> bool {
    std::env::args().any(|a| a == "--quick") || std::env::var_os("KDRAY_BENCH_QUICK").is_some()
}

/// The shared meshes, by file name, as `(name, mesh)`.
pub fn shared_meshes() -> Vec<(String, Mesh)> {
    PROTOCOL_MESHES
        .iter()
        .filter_map(|name| {
            let path = format!("{PROTOCOL_DATA}/{name}");
            match kdray::scene::obj::load_mesh(&path) {
                Ok(m) => Some((name.trim_end_matches(".obj").to_string(), m)),
                Err(e) => {
                    eprintln!("skipping {path}: {e}");
                    None
                }
            }
        })
        .collect()
}

/// The protocol's subdivided bunny: k = 2 gives `bunny-1M`, k = 3 `bunny-4M`.
pub fn bunny(k: u32) -> Option<(String, Mesh)> {
    let base = kdray::scene::obj::load_mesh(format!("{PROTOCOL_DATA}/stanford-bunny.obj")).ok()?;
    let name = match k {
        2 => "bunny-1M".to_string(),
        3 => "bunny-4M".to_string(),
        _ => format!("bunny-x{k}"),
    };
    Some((name, generate::subdivide_midpoint(&base, k)))
}

/// Check `tree` against brute force on `rays` random rays before timing it;
/// panics on any mismatch (a fast wrong tree is not worth timing).
pub fn check(name: &str, mesh: &Mesh, tree: &KdTree, rays: usize) {
    tree.validate(mesh)
        .unwrap_or_else(|e| panic!("{name}: invalid tree: {e}"));
    let bf = BruteForce::new(mesh);
    for ray in generate::rays_at(mesh.bounds(), rays, 99) {
        assert_eq!(
            tree.intersect(&ray),
            bf.intersect(&ray),
            "{name}: mismatch on {ray:?}"
        );
    }
}

/// The machine's hardware threads.
pub use kdray::runtime::hardware_threads as nproc;
