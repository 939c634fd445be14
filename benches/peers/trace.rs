//! Tracing the rays with a library on the pool: closest hits, the primary
//! frame, and the image with its shadow rays.

use std::hint::black_box;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use kdray::runtime::WorkerPool;
use kdray::{Ray, Vec3};

use crate::accel::{Accel, PrimHit};

/// How far a shadow ray starts off the surface, relative to the scene size
/// plus the largest coordinate of the hit point (as the renderer does).
const SURFACE_OFFSET_REL: f32 = 1e-5;

/// The closest hit of every ray, in ray order.
pub(crate) fn collect_hits<A: Accel>(
    pool: &WorkerPool,
    accel: &A,
    rays: &[Ray],
) -> Vec<Option<PrimHit>> {
    let parts: Vec<Mutex<Vec<Option<PrimHit>>>> = (0..pool.threads())
        .map(|_| Mutex::new(Vec::new()))
        .collect();
    pool.for_each_slice(rays.len(), |worker, range| {
        let hits = rays[range].iter().map(|r| accel.intersect(r)).collect();
        *parts[worker].lock().unwrap() = hits;
    });
    parts
        .into_iter()
        .flat_map(|p| p.into_inner().unwrap())
        .collect()
}

/// One closest-hit query per ray; the number of hits.
pub(crate) fn trace_primary<A: Accel>(pool: &WorkerPool, accel: &A, rays: &[Ray]) -> u64 {
    let hits = AtomicU64::new(0);
    pool.for_each_slice(rays.len(), |_, range| {
        let n = rays[range]
            .iter()
            .filter(|r| black_box(accel.intersect(r)).is_some())
            .count();
        hits.fetch_add(n as u64, Ordering::Relaxed);
    });
    hits.into_inner()
}

/// The scene around the rays: triangles in mesh order (for normals), the
/// light, and the scale for the surface offset.
pub(crate) struct Shading {
    pub(crate) triangles: Vec<[Vec3; 3]>,
    pub(crate) light: Vec3,
    pub(crate) scale: f32,
}

/// What one image traced: hits, shadow rays, shadow rays blocked.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct ImageCounts {
    pub(crate) hits: u64,
    pub(crate) shadow: u64,
    pub(crate) blocked: u64,
}

/// The primary rays and one shadow ray per hit that faces the light.
pub(crate) fn trace_image<A: Accel>(
    pool: &WorkerPool,
    accel: &A,
    rays: &[Ray],
    s: &Shading,
) -> ImageCounts {
    let (hits, shadow, blocked) = (AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0));
    pool.for_each_slice(rays.len(), |_, range| {
        let mut c = ImageCounts::default();
        for ray in &rays[range] {
            let Some(h) = accel.intersect(ray) else {
                continue;
            };
            c.hits += 1;
            let p = ray.at(h.t);
            let [a, b, v2] = s.triangles[h.prim as usize];
            let mut n = (b - a).cross(v2 - a).normalize_or_zero();
            if n.dot(ray.dir) > 0.0 {
                n = -n;
            }
            let origin = p + n * (SURFACE_OFFSET_REL * (s.scale + p.abs().max_element()));
            let to_light = s.light - origin;
            if n.dot(to_light) > 0.0 {
                c.shadow += 1;
                let shadow_ray = Ray::with_interval(origin, to_light, 0.0, 1.0);
                c.blocked += u64::from(accel.occluded(&shadow_ray));
            }
        }
        hits.fetch_add(c.hits, Ordering::Relaxed);
        shadow.fetch_add(c.shadow, Ordering::Relaxed);
        blocked.fetch_add(c.blocked, Ordering::Relaxed);
    });
    ImageCounts {
        hits: hits.into_inner(),
        shadow: shadow.into_inner(),
        blocked: blocked.into_inner(),
    }
}
