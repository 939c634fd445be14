//! kdray beside two Rust BVH crates, per `../shared/bench-protocol.md`:
//! the same meshes, the same rays, the same threads (`cargo bench --bench
//! peers`; `-- --quick` or `KDRAY_BENCH_QUICK=1` renders 256 x 256 and skips
//! bunny-1M).
//!
//! For the stanford bunny and bunny-1M (`subdivide_midpoint(&bunny, 2)`), at
//! 1 and 2 threads, each library gets
//! - **build ms**: mesh in memory to a structure ready to trace, median of 5
//!   after one warm-up. For the peers this includes turning the mesh into
//!   their triangle type (kdray's build copies the triangles too);
//! - **primary Mrays/s**: the standard view (1024 x 1024), one closest-hit
//!   query per ray, the rays split over a kdray [`WorkerPool`] of T threads
//!   with `for_each_slice` for all three libraries, median of 5 frames after
//!   one warm-up;
//! - **time to image ms**: build + the primary rays + one shadow ray per hit
//!   that faces the standard light (any-hit), median of 5 after one warm-up;
//! - **agreement %**: the fraction of primary rays whose closest triangle is
//!   the brute-force one (every ray for the bunny, an even subsample of
//!   20,000 for bunny-1M); a different triangle at the same `t` (relative
//!   1e-5) is a tie and agrees, and two misses agree. The reference runs
//!   [`BruteForce`]'s exact loop over compact clusters of the mesh whose
//!   boxes the ray crosses (see [`Reference`]), checked ray for ray against
//!   one `BruteForce` over the whole mesh on 500 of the rays first.
//!
//! What each library runs (its fastest documented builder and traversal,
//! with its own recommended settings):
//! - **kdray**: `Builder::with_pool(BuildConfig::default().with_threads(T))`
//!   (the `fast` preset: 32 min-max bins, adaptive skipping, exact SAH at 32
//!   primitives and below) on the tracing pool; `KdTree::intersect` and
//!   `KdTree::occluded`.
//! - **bvh** 0.13 (features `std`, `simd`; `rayon`, a default feature, is
//!   off): `Bvh::build` (binned SAH, one triangle per leaf) at 1 thread and
//!   `Bvh::build_with_executor` at 2, with the executor the crate documents
//!   for parallel builds ("something like rayon::join") written on
//!   `std::thread::scope`: the two subtrees under the root are built on two
//!   threads. Closest hit: `nearest_traverse_iterator` (leaves in order of
//!   box entry distance), stopping at the first leaf box that starts beyond
//!   the nearest hit so far (faster than testing every candidate of the
//!   stack-based `traverse_iterator`). It has no any-hit query: shadow rays
//!   walk the lazy `traverse_iterator` and stop at the first triangle hit
//!   inside the segment. Two rows: candidates tested with the crate's own
//!   `Ray::intersects_triangle` (Moller-Trumbore that culls back faces and
//!   rejects `det < f32::EPSILON`, an absolute bound that also drops small
//!   triangles: most of bunny-1M's), and with a two-sided Moller-Trumbore
//!   without that bound, written here, which gives the same hits as the
//!   others and so a fair speed. Its README also recommends `-C
//!   target-cpu=native`; the bench builds every library with the
//!   workspace's default flags.
//! - **obvhs** 0.4 (no features; `parallel` is rayon): it builds on one
//!   thread at every thread count, since it builds in parallel only through
//!   rayon (it traces on the pool like the others).
//!   `cwbvh::builder::build_cwbvh_from_tris` (PLOC BVH2, reinsertion, then
//!   the compressed wide BVH8), with two presets: `medium_build`, the one its
//!   crate-level example uses ("around the same build time as embree but
//!   with faster traversal"), and `fastest_build`, its fastest builder.
//!   Triangles are laid out in `primitive_indices` order as `RtTriangle`
//!   ("optimized for CPU ray intersection"), as its examples do; closest hit
//!   is `CwBvh::ray_traverse`, any-hit `CwBvh::ray_traverse_miss`. Its hit
//!   ids index `primitive_indices`; they are mapped back to mesh order.
//!
//! Shadow rays are made the same way for all three from each library's own
//! hit: the hit point moved off the surface along the geometric normal
//! (turned to face the ray) by `1e-5 * (scene diagonal + |p|max)`, as the
//! renderer does, toward the light over `(0, 1)` in units of the vector to
//! the light; hits facing away from the light send none.
//!
//! Neither peer may bring rayon into `Cargo.lock`: obvhs depends on `rdst`,
//! whose releases from 0.20.12 on list `criterion` and
//! `voracious_radix_sort` (both with rayon) under a `cfg(bench)` target, and
//! a lock file holds every target's dependencies; the root `Cargo.toml`
//! therefore pins `rdst = "=0.20.11"` as a dev-dependency.

#[path = "../util/mod.rs"]
mod util;

mod accel;
mod agreement;
mod bvh_lib;
mod kdray_lib;
mod obvhs_lib;
mod reference;
mod table;
mod trace;

use std::sync::Arc;
use std::time::Instant;

use kdray::render::Camera;
use kdray::runtime::WorkerPool;
use kdray::{Mesh, Ray};

use accel::Library;
use bvh_lib::BvhLib;
use kdray_lib::KdrayLib;
use obvhs_lib::ObvhsLib;
use reference::Reference;
use table::{measure, print_table, Case};
use trace::{collect_hits, Shading};

/// Rays of the standard view checked against brute force on bunny-1M.
const BIG_MESH_SAMPLE: usize = 20_000;

fn bench_mesh(name: &str, mesh: &Mesh, size: u32, sample_limit: Option<usize>) {
    let bounds = mesh.bounds();
    let camera = Camera::standard_view(bounds, size, size);
    let rays: Vec<Ray> = camera.rays().collect();
    let sample: Vec<Ray> = match sample_limit {
        Some(n) if n < rays.len() => {
            let step = rays.len() / n;
            rays.iter().step_by(step).take(n).copied().collect()
        }
        _ => rays.clone(),
    };
    let shading = Shading {
        triangles: (0..mesh.len()).map(|i| mesh.triangle(i)).collect(),
        light: Camera::standard_light(bounds).position,
        scale: bounds.extent().length(),
    };

    // The reference, on every core, checked against one brute-force loop.
    let start = Instant::now();
    let reference = Reference::new(mesh);
    let step = (sample.len() / 500).max(1);
    let spot_checks: Vec<Ray> = sample.iter().step_by(step).copied().collect();
    reference.assert_exact(mesh, &spot_checks);
    let all = WorkerPool::new(0).expect("the worker pool starts");
    let reference = collect_hits(&all, &reference, &sample);
    drop(all);
    println!(
        "\n## {name}: {} triangles, {size} x {size} = {} primary rays",
        mesh.len(),
        rays.len()
    );
    println!(
        "brute-force reference on {} rays: {:.1} s\n",
        sample.len(),
        start.elapsed().as_secs_f64()
    );

    let case = Case {
        mesh,
        rays: &rays,
        sample: &sample,
        reference: &reference,
        shading: &shading,
    };
    for threads in [1, 2] {
        let pool = Arc::new(WorkerPool::new(threads).expect("the worker pool starts"));
        let mut kdray = KdrayLib::new(&pool);
        let tree = kdray.build(mesh, threads);
        util::check(name, mesh, &tree, 500);
        drop(tree);
        let rows = vec![
            measure(&mut kdray, &case, &pool),
            measure(&mut BvhLib::<true>, &case, &pool),
            measure(&mut BvhLib::<false>, &case, &pool),
            measure(
                &mut ObvhsLib {
                    preset: "medium_build",
                    params: obvhs::BvhBuildParams::medium_build(),
                },
                &case,
                &pool,
            ),
            measure(
                &mut ObvhsLib {
                    preset: "fastest_build",
                    params: obvhs::BvhBuildParams::fastest_build(),
                },
                &case,
                &pool,
            ),
        ];
        println!(
            "### {name}, {threads} thread{}\n",
            if threads == 1 { "" } else { "s" }
        );
        print_table(&rows);
        println!();
    }
}

fn main() {
    // Cargo runs a package's benchmarks in the package's folder, here
    // `benches/peers`; the protocol's meshes are found from the
    // repository's root (`kdray::metrics::PROTOCOL_DATA`), as kdray's own
    // benchmarks find them.
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    std::env::set_current_dir(root).expect("the repository's root is a folder");
    let quick = util::quick();
    let size = if quick { 256 } else { 1024 };
    let start = Instant::now();
    println!(
        "# kdray beside bvh and obvhs{} ({} hardware threads)",
        if quick { " (quick)" } else { "" },
        util::nproc()
    );
    println!(
        "\nRatios are kdray / peer: below 1 in build and time to image, above 1 in Mrays/s, \
         mean kdray is faster."
    );
    let bunny =
        kdray::scene::obj::load_mesh("../shared/data/stanford-bunny.obj").expect("the bunny loads");
    bench_mesh("bunny", &bunny, size, None);
    if !quick {
        let (name, big) = util::bunny(2).expect("the bunny loads");
        bench_mesh(&name, &big, size, Some(BIG_MESH_SAMPLE));
    }
    println!("whole bench: {:.0} s", start.elapsed().as_secs_f64());
}
