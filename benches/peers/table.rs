//! The measurement of one library at one thread count, and the table of
//! rows it prints.

use std::time::Instant;

use kdray::metrics::{median, ms};
use kdray::runtime::WorkerPool;
use kdray::{Mesh, Ray};

use crate::accel::{Library, PrimHit};
use crate::agreement::Agreement;
use crate::trace::{collect_hits, trace_image, trace_primary, ImageCounts, Shading};
use crate::util;

/// Timed runs after the warm-up (the protocol's 5).
const RUNS: usize = 5;

/// One library's figures at one thread count.
pub(crate) struct Row {
    label: String,
    build_ms: f64,
    mrays: f64,
    image_ms: f64,
    agreement: Agreement,
    counts: ImageCounts,
}

/// The rays and reference of one mesh.
pub(crate) struct Case<'a> {
    pub(crate) mesh: &'a Mesh,
    pub(crate) rays: &'a [Ray],
    pub(crate) sample: &'a [Ray],
    pub(crate) reference: &'a [Option<PrimHit>],
    pub(crate) shading: &'a Shading,
}

pub(crate) fn measure<L: Library>(lib: &mut L, case: &Case<'_>, pool: &WorkerPool) -> Row {
    let threads = pool.threads();
    // Check before timing: the warm-up build against brute force.
    let accel = lib.build(case.mesh, threads);
    let agreement = Agreement::of(case.reference, &collect_hits(pool, &accel, case.sample));
    let counts = trace_image(pool, &accel, case.rays, case.shading);
    drop(accel);

    // Build + image, RUNS times: the build part alone is the build time.
    let (mut builds, mut images) = (Vec::new(), Vec::new());
    let mut accel = None;
    for _ in 0..RUNS {
        drop(accel.take());
        let start = Instant::now();
        let built = lib.build(case.mesh, threads);
        let build = start.elapsed();
        let c = trace_image(pool, &built, case.rays, case.shading);
        let image = start.elapsed();
        assert_eq!(c, counts, "{}: the image changed between runs", lib.label());
        builds.push(ms(build));
        images.push(ms(image));
        accel = Some(built);
    }
    let accel = accel.expect("RUNS > 0");
    let frame_ms = util::median_ms(RUNS, || trace_primary(pool, &accel, case.rays));
    Row {
        label: lib.label(),
        build_ms: median(&mut builds),
        mrays: case.rays.len() as f64 / frame_ms / 1e3,
        image_ms: median(&mut images),
        agreement,
        counts,
    }
}

pub(crate) fn print_table(rows: &[Row]) {
    println!(
        "| library | build ms | primary Mrays/s | time to image ms | agreement % \
         | build kdray/peer | Mrays/s kdray/peer | image kdray/peer |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let k = &rows[0];
    for (i, r) in rows.iter().enumerate() {
        let ratios = if i == 0 {
            "| | | |".to_string()
        } else {
            format!(
                "| {:.2} | {:.2} | {:.2} |",
                k.build_ms / r.build_ms,
                k.mrays / r.mrays,
                k.image_ms / r.image_ms
            )
        };
        println!(
            "| {} | {:.1} | {:.2} | {:.1} | {:.3} {ratios}",
            r.label,
            r.build_ms,
            r.mrays,
            r.image_ms,
            r.agreement.percent()
        );
    }
    println!();
    for r in rows {
        let a = &r.agreement;
        println!(
            "- {}: of {} rays checked, {} same triangle, {} ties, {} both miss, \
             {} missed, {} extra hits, {} other triangle; image: {} hits, {} shadow rays, {} blocked",
            r.label, a.rays, a.same, a.ties, a.both_miss, a.missed, a.extra, a.other,
            r.counts.hits, r.counts.shadow, r.counts.blocked
        );
    }
}
