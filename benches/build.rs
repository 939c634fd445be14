//! Build benchmarks (`cargo bench --bench build`, `-- --quick` for a short
//! run): the fast builder at one thread against the exact builder on every
//! shared mesh and the 1.1M-triangle bunny, then thread scaling on bunny-1M
//! and bunny-4M with speedup, SAH ratio, peak memory per triangle, and a
//! sweep of the task-pool capacity. Figures per `../shared/bench-protocol.md`.

mod util;

use kdray::build::{build_exact, BuildConfig, Builder};
use kdray::metrics::{peak_bytes, sah_ratio};
use kdray::runtime::CountingAllocator;
use kdray::{KdTree, Mesh};
use util::*;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator::new();

fn fast(threads: usize) -> BuildConfig {
    BuildConfig::default().with_threads(threads)
}

/// Peak heap bytes a first build takes beyond what was live before it.
fn peak_build_bytes(config: BuildConfig, mesh: &Mesh) -> (usize, KdTree) {
    let (tree, peak) = peak_bytes(&ALLOC, || Builder::new(config).build(mesh).unwrap());
    (peak, tree)
}

fn main() {
    let quick = quick();
    let runs = if quick { 3 } else { 5 };
    println!(
        "# kdray build benchmark (nproc = {}, {} runs per median)\n",
        nproc(),
        runs
    );

    // Fast against exact, one thread, every mesh.
    let mut meshes = shared_meshes();
    if let Some(b) = bunny(2) {
        meshes.push(b);
    }
    println!("| mesh | triangles | fast ms (1 thread) | fast SAH | exact ms | exact SAH | fast/exact SAH | exact/fast time |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for (name, mesh) in &meshes {
        let builder = Builder::new(fast(1));
        let mut tree = builder.build(mesh).unwrap();
        check(
            name,
            mesh,
            &tree,
            if mesh.len() > 200_000 { 100 } else { 500 },
        );
        let fast_ms = median_ms(runs, || builder.rebuild(mesh, &mut tree).unwrap());
        let fast_sah = tree.stats().sah_cost;
        let big = mesh.len() > 200_000;
        if quick && big {
            println!(
                "| {name} | {} | {fast_ms:.1} | {fast_sah:.2} | (skipped: --quick) | | | |",
                mesh.len()
            );
            continue;
        }
        let exact = build_exact(mesh, &fast(1)).unwrap();
        check(name, mesh, &exact, 100);
        let exact_ms = median_ms(if big { 1 } else { runs.min(3) }, || {
            build_exact(mesh, &fast(1)).unwrap()
        });
        let exact_sah = exact.stats().sah_cost;
        println!(
            "| {name} | {} | {fast_ms:.1} | {fast_sah:.2} | {exact_ms:.0} | {exact_sah:.2} | {:.3} | {:.0}x |",
            mesh.len(),
            sah_ratio(&tree, &exact),
            exact_ms / fast_ms
        );
    }

    // Thread scaling.
    println!("\n## Thread scaling\n");
    println!("| mesh | threads | build ms | speedup | SAH | SAH ratio to 1 thread | peak build bytes/triangle |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    let big: Vec<(String, Mesh)> = if quick {
        bunny(2).into_iter().collect()
    } else {
        [bunny(2), bunny(3)].into_iter().flatten().collect()
    };
    for (name, mesh) in &big {
        let mut one_ms = 0.0;
        let mut one_sah = 0.0;
        for threads in [1usize, 2, 4, 8] {
            let (peak, tree) = peak_build_bytes(fast(threads), mesh);
            if threads == 2 {
                check(name, mesh, &tree, 100);
            }
            let builder = Builder::new(fast(threads));
            let mut tree = builder.build(mesh).unwrap();
            let ms = median_ms(runs, || builder.rebuild(mesh, &mut tree).unwrap());
            let sah = tree.stats().sah_cost;
            if threads == 1 {
                (one_ms, one_sah) = (ms, sah);
            }
            println!(
                "| {name} | {threads} | {ms:.1} | {:.2}x | {sah:.2} | {:.3} | {:.0} |",
                one_ms / ms,
                sah / one_sah,
                peak as f64 / mesh.len() as f64
            );
        }
    }

    // Task-pool capacity sweep.
    println!("\n## Task-pool capacity (2 threads)\n");
    println!("| mesh | capacity | build ms | SAH |");
    println!("|---|---:|---:|---:|");
    if let Some((name, mesh)) = bunny(2) {
        for capacity in [1usize, 16, 256, 4096] {
            let builder = Builder::new(fast(2).with_task_pool_capacity(capacity));
            let mut tree = builder.build(&mesh).unwrap();
            let ms = median_ms(runs, || builder.rebuild(&mesh, &mut tree).unwrap());
            println!(
                "| {name} | {capacity} | {ms:.1} | {:.2} |",
                tree.stats().sah_cost
            );
        }
    }
}
