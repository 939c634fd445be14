//! Render benchmark, per `../shared/bench-protocol.md`: the standard view
//! and light, 1024 x 1024, all threads.
//!
//! For the bunny and bunny-1M (`subdivide_midpoint(&bunny, 2)`) it prints
//! - Mrays/s of primary rays alone and of primary + shadow rays, single rays
//!   against 4x4 packets (whole frames: tiles, shading, sRGB), median of 5
//!   frames after one warm-up frame;
//! - the same for tracing alone (camera rays through the tree in 4x4 blocks,
//!   no shading), which isolates the traversal kernels;
//! - the triangle tests redone in `f64` in one frame with shadows
//!   (`exact_redos`), single rays and packets;
//! - time to image: build + render of one frame with shadows, median of 3.
//!
//! Before anything is timed, the packet image is checked against the
//! single-ray image, pixel for pixel, and packet hits against single-ray
//! hits. `cargo bench --bench render -- --quick` (or `KDRAY_BENCH_QUICK=1`)
//! renders 256 x 256 with fewer repetitions. `KDRAY_PACKET_KERNEL=portable`
//! measures the SSE2 build of the packet kernels instead of AVX2.

use std::hint::black_box;
use std::time::{Duration, Instant};

use kdray::build::{BuildConfig, Builder};
use kdray::geometry::exact_redos;
use kdray::kdtree::packet::{packet_kernel, LaneMask, PACKET_LANES};
use kdray::metrics::{self, ms};
use kdray::render::{Camera, Frame, RenderSettings, Renderer, Tracing};
use kdray::runtime::WorkerPool;
use kdray::scene::Scene;
use kdray::{KdTree, Mesh, Ray};

/// CPU time used so far by every thread of this process (Linux: the
/// scheduler's per-thread run time, in nanoseconds), or `None` elsewhere.
fn process_cpu() -> Option<Duration> {
    let mut total = 0u64;
    for task in std::fs::read_dir("/proc/self/task").ok()? {
        let stat = std::fs::read_to_string(task.ok()?.path().join("schedstat")).ok()?;
        total += stat.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(Duration::from_nanos(total))
}

/// A timed figure: the median wall time of the runs and the median CPU
/// time over all threads (the machine is shared, so wall time includes
/// time other processes had the cores; CPU time does not).
#[derive(Clone, Copy)]
struct Timing {
    wall: Duration,
    cpu: Option<Duration>,
}

/// Times `f(0)` and `f(1)` (single rays and packets, say): one untimed
/// warm-up run of each, then `runs` rounds that alternate them, so both see
/// the same share of a busy machine. The median times and the last result
/// of each.
fn median_pair<R>(runs: usize, mut f: impl FnMut(usize) -> R) -> [(Timing, R); 2] {
    let mut last = [f(0), f(1)];
    let mut walls = [Vec::new(), Vec::new()];
    let mut cpus = [Vec::new(), Vec::new()];
    for _ in 0..runs {
        for k in 0..2 {
            let cpu = process_cpu();
            let start = Instant::now();
            last[k] = black_box(f(k));
            walls[k].push(start.elapsed());
            cpus[k].push(process_cpu().zip(cpu).map(|(b, a)| b.saturating_sub(a)));
        }
    }
    let [a, b] = last;
    let timing = |k: usize| Timing {
        wall: metrics::median(&mut walls[k].clone()),
        cpu: cpus[k]
            .iter()
            .copied()
            .collect::<Option<Vec<_>>>()
            .map(|mut c| metrics::median(&mut c)),
    };
    [(timing(0), a), (timing(1), b)]
}

/// Runs `f` `runs` times after one untimed warm-up run; the median times and
/// the last result.
fn median<R>(runs: usize, mut f: impl FnMut() -> R) -> (Timing, R) {
    let mut last = f();
    let (mut walls, mut cpus) = (Vec::new(), Vec::new());
    for _ in 0..runs {
        let cpu = process_cpu();
        let start = Instant::now();
        last = black_box(f());
        walls.push(start.elapsed());
        cpus.push(process_cpu().zip(cpu).map(|(b, a)| b.saturating_sub(a)));
    }
    let cpu = cpus
        .into_iter()
        .collect::<Option<Vec<_>>>()
        .map(|mut c| metrics::median(&mut c));
    (
        Timing {
            wall: metrics::median(&mut walls),
            cpu,
        },
        last,
    )
}

fn cpu_ms(d: Option<Duration>) -> String {
    d.map_or("n/a".to_owned(), |d| format!("{:.1} ms", ms(d)))
}

/// `wall Mrays/s (Mrays per CPU-second)`.
fn rate(rays: u64, t: Timing) -> String {
    let per = |d: Duration| rays as f64 / d.as_secs_f64() / 1e6;
    match t.cpu {
        Some(cpu) => format!("{:.2} ({:.2})", per(t.wall), per(cpu)),
        None => format!("{:.2}", per(t.wall)),
    }
}

struct Options {
    size: u32,
    frames: usize,
    builds: usize,
}

/// Camera rays in 4x4 blocks, as the renderer makes its packets.
fn camera_packets(camera: &Camera) -> Vec<([Ray; PACKET_LANES], LaneMask)> {
    let mut out = Vec::new();
    for by in (0..camera.height).step_by(4) {
        for bx in (0..camera.width).step_by(4) {
            let mut rays = [Ray::new(camera.eye, camera.forward); PACKET_LANES];
            let mut mask: LaneMask = 0;
            for (i, ray) in rays.iter_mut().enumerate() {
                let (x, y) = (bx + i as u32 % 4, by + i as u32 / 4);
                if x < camera.width && y < camera.height {
                    *ray = camera.primary_ray(x, y);
                    mask |= 1 << i;
                }
            }
            out.push((rays, mask));
        }
    }
    out
}

/// Trace every packet on the pool (no shading); returns the hit count.
fn trace_all(
    pool: &WorkerPool,
    tree: &KdTree,
    packets: &[([Ray; PACKET_LANES], LaneMask)],
    packed: bool,
) -> u64 {
    pool.map_reduce(
        packets.len(),
        |_, range| {
            let mut hits = 0u64;
            for (rays, mask) in &packets[range] {
                if packed {
                    let p = tree.intersect_packet(rays, *mask);
                    hits += p.hits.iter().filter(|h| h.is_some()).count() as u64;
                } else {
                    for (i, ray) in rays.iter().enumerate() {
                        if mask & (1 << i) != 0 {
                            hits += u64::from(tree.intersect(ray).is_some());
                        }
                    }
                }
            }
            hits
        },
        |a, b| a + b,
    )
}

fn bench_mesh(name: &str, mesh: Mesh, pool: &std::sync::Arc<WorkerPool>, opt: &Options) {
    let threads = pool.threads();
    let start = Instant::now();
    let mut scene = Scene::from_mesh(mesh);
    let prepare = start.elapsed();
    let bounds = scene.mesh().bounds();
    let builder = Builder::with_pool(BuildConfig::default(), pool.clone());
    let (build, tree) = median(opt.builds, || {
        builder.build(scene.mesh()).expect("the mesh builds")
    });
    let camera = Camera::standard_view(bounds, opt.size, opt.size);
    let pixels = u64::from(opt.size) * u64::from(opt.size);

    let size = opt.size;
    println!(
        "\n## {name}: {} triangles, {threads} threads, {size} x {size}",
        scene.mesh().len()
    );
    println!(
        "build {:.1} ms wall, {} CPU (median of {}); shading normals {:.1} ms (not timed below)\n",
        ms(build.wall),
        cpu_ms(build.cpu),
        opt.builds,
        ms(prepare)
    );

    // Check before timing: the packet kernels against single rays.
    let packets = camera_packets(&camera);
    for (rays, mask) in &packets {
        let p = tree.intersect_packet(rays, *mask);
        for (i, ray) in rays.iter().enumerate() {
            if mask & (1 << i) != 0 {
                assert_eq!(
                    p.hits[i],
                    tree.intersect(ray),
                    "{name}: packet lane {i} differs from single ray"
                );
            }
        }
    }

    let mut renderer = Renderer::with_pool(pool.clone(), RenderSettings::default());
    let mut frames = |scene: &Scene| -> [(Timing, Frame); 2] {
        median_pair(opt.frames, |k| {
            renderer.settings_mut().tracing = [Tracing::SingleRays, Tracing::Packets][k];
            renderer
                .render(&tree, scene, &camera)
                .expect("the frame renders")
        })
    };

    println!("Mrays/s over wall time at {threads} threads; in brackets, Mrays per CPU-second (all threads).\n");
    println!("| rays | single rays | packets | packets / single (wall, CPU) | rays per frame | traced alone |");
    println!("|---|---:|---:|---:|---:|---:|");
    let row = |what: &str, rays: u64, single: Timing, packed: Timing, alone: String| {
        println!(
            "| {what} | {} | {} | {:.2}x, {} | {rays} | {alone} |",
            rate(rays, single),
            rate(rays, packed),
            single.wall.as_secs_f64() / packed.wall.as_secs_f64(),
            match (single.cpu, packed.cpu) {
                (Some(s), Some(p)) => format!("{:.2}x", s.as_secs_f64() / p.as_secs_f64()),
                _ => "n/a".to_owned(),
            }
        );
    };
    // Tracing alone: the kernels.
    let [(t_single, hits_single), (t_packet, hits_packet)] =
        median_pair(opt.frames, |k| trace_all(pool, &tree, &packets, k == 1));
    assert_eq!(hits_single, hits_packet, "{name}: hit counts differ");
    row(
        "primary, trace only",
        pixels,
        t_single,
        t_packet,
        String::new(),
    );
    // Whole frames, without and with the standard light.
    for (what, lights) in [("primary, rendered", 0), ("primary + shadow, rendered", 1)] {
        scene.lights = Camera::standard_lights(bounds, lights);
        let [(ts, single), (tp, packed)] = frames(&scene);
        assert_eq!(
            single.pixels(),
            packed.pixels(),
            "{name}: packet image differs from single-ray image"
        );
        assert_eq!(single.counts.rays(), packed.counts.rays());
        row(
            what,
            packed.counts.rays(),
            ts,
            tp,
            packed.counts.single_lanes.to_string(),
        );
    }

    // The exactness tax: triangle tests redone in f64, one frame each way.
    for tracing in [Tracing::SingleRays, Tracing::Packets] {
        renderer.settings_mut().tracing = tracing;
        let before = exact_redos();
        let frame = renderer
            .render(&tree, &scene, &camera)
            .expect("the frame renders");
        let redos = exact_redos() - before;
        println!(
            "\nf64 redos of the triangle test, one frame with shadows, {tracing:?}: {redos} ({:.0} per million rays)",
            redos as f64 * 1e6 / frame.counts.rays() as f64
        );
    }

    // Time to image: build + one frame with shadows.
    scene.lights = Camera::standard_lights(bounds, 1);
    renderer.settings_mut().tracing = Tracing::Packets;
    let (image, _) = median(3, || {
        let tree = builder.build(scene.mesh()).expect("the mesh builds");
        renderer
            .render(&tree, &scene, &camera)
            .expect("the frame renders")
    });
    println!(
        "\ntime to image (build + render, shadows, packets): {:.1} ms wall, {} CPU (median of 3)",
        ms(image.wall),
        cpu_ms(image.cpu)
    );
}

fn main() {
    let quick =
        std::env::args().any(|a| a == "--quick") || std::env::var_os("KDRAY_BENCH_QUICK").is_some();
    let opt = if quick {
        Options {
            size: 256,
            frames: 3,
            builds: 1,
        }
    } else {
        Options {
            size: 1024,
            frames: 5,
            builds: 5,
        }
    };
    let pool = std::sync::Arc::new(WorkerPool::new(0).expect("the worker pool starts"));
    println!(
        "# kdray render benchmark{}",
        if quick { " (quick)" } else { "" }
    );
    println!("packet kernel: {:?}", packet_kernel());
    let bunny =
        kdray::scene::obj::load_mesh("../shared/data/stanford-bunny.obj").expect("the bunny loads");
    let bunny_1m = kdray::generate::subdivide_midpoint(&bunny, 2);
    bench_mesh("bunny", bunny, &pool, &opt);
    bench_mesh("bunny-1M", bunny_1m, &pool, &opt);
}
