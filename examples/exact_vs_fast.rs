//! The exact O(N log N) SAH builder beside the fast binned builder: build
//! time (median of 3 after a warm-up build) and SAH cost of each, and the
//! ratio fast SAH / exact SAH, for every shared mesh; `--big` adds the
//! protocol's 1.1M-triangle bunny (midpoint subdivision, k = 2).
//!
//! ```text
//! cargo run --release --example exact_vs_fast [-- --big]
//! ```
//! Run from the package root: the meshes are read from `../shared/data/`.

use kdray::build::{build_exact, BuildConfig, Builder};
use kdray::metrics::timed_median;
use kdray::Mesh;

use kdray::metrics::{PROTOCOL_DATA, PROTOCOL_MESHES as MESHES};

fn main() -> Result<(), kdray::Error> {
    let big = std::env::args().any(|a| a == "--big");
    let threads = kdray::runtime::hardware_threads();
    let mut meshes: Vec<(String, Mesh)> = Vec::new();
    for name in MESHES {
        meshes.push((
            name.to_string(),
            kdray::scene::obj::load_mesh(format!("{PROTOCOL_DATA}/{name}"))?,
        ));
    }
    if big {
        let bunny = &meshes[0].1;
        meshes.push((
            "bunny-1M".to_string(),
            kdray::generate::subdivide_midpoint(bunny, 2),
        ));
    }
    let exact_serial = BuildConfig::default().with_threads(1);
    let exact_all = BuildConfig::default().with_threads(0);
    let fast = Builder::new(BuildConfig::default().with_threads(1));
    println!("threads available: {threads}; times are medians of 3 builds after a warm-up, in ms");
    println!(
        "| mesh | triangles | exact ms (1 thread) | exact ms ({threads} threads) | exact SAH | fast ms (1 thread) | fast SAH | fast SAH / exact SAH |"
    );
    println!("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |");
    for (name, mesh) in &meshes {
        // Check the trees before timing them.
        let check = build_exact(mesh, &exact_serial)?;
        check.validate(mesh)?;
        fast.build(mesh)?.validate(mesh)?;
        let (exact_ms, exact_tree) = timed_median(3, || {
            build_exact(mesh, &exact_serial).expect("checked above")
        });
        let (exact_all_ms, exact_all_tree) =
            timed_median(3, || build_exact(mesh, &exact_all).expect("checked above"));
        assert!(
            exact_all_tree == exact_tree,
            "{name}: the parallel exact tree differs"
        );
        let (fast_ms, fast_tree) = timed_median(3, || fast.build(mesh).expect("checked above"));
        let (e, f) = (exact_tree.stats().sah_cost, fast_tree.stats().sah_cost);
        println!(
            "| {name} | {} | {exact_ms:.1} | {exact_all_ms:.1} | {e:.3} | {fast_ms:.1} | {f:.3} | {:.4} |",
            mesh.len(),
            f / e
        );
    }
    Ok(())
}
