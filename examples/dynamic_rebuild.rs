//! A deforming mesh rebuilt from scratch every frame, on one worker pool
//! shared by the builder and the tracing, with per-frame timings.
//!
//! `cargo run --release --example dynamic_rebuild`

use std::sync::Arc;
use std::time::Instant;

use kdray::build::{BuildConfig, Builder};
use kdray::render::Camera;
use kdray::runtime::WorkerPool;
use kdray::{generate, KdTree};

fn main() -> Result<(), kdray::Error> {
    let pool = Arc::new(WorkerPool::new(0)?);
    let builder = Builder::with_pool(BuildConfig::default(), pool.clone());
    let rest = generate::subdivide_midpoint(&generate::icosphere(4), 2); // 81,920 triangles
    let mut mesh = rest.clone();
    let mut tree = KdTree::empty();
    let camera = Camera::standard_view(rest.bounds(), 256, 256);
    let rays: Vec<_> = camera.rays().collect();
    println!("{} triangles, {} threads", mesh.len(), pool.threads());
    for frame in 0..10 {
        // Twist the sphere about y by an angle growing with height and time.
        let time = frame as f32 * 0.2;
        mesh.update_positions(|p| {
            for (q, r) in p.iter_mut().zip(rest.positions()) {
                let a = time * r.y;
                let (s, c) = a.sin_cos();
                *q = kdray::Vec3::new(c * r.x - s * r.z, r.y, s * r.x + c * r.z);
            }
        })?;
        let t = Instant::now();
        builder.rebuild(&mesh, &mut tree)?;
        let build_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let hits = std::sync::atomic::AtomicUsize::new(0);
        pool.for_each_slice(rays.len(), |_, range| {
            let n = rays[range]
                .iter()
                .filter(|r| tree.intersect(r).is_some())
                .count();
            hits.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
        });
        let trace_ms = t.elapsed().as_secs_f64() * 1e3;
        println!(
            "frame {frame}: build {build_ms:.1} ms, trace {trace_ms:.1} ms ({} hits of {})",
            hits.into_inner(),
            rays.len()
        );
    }
    Ok(())
}
