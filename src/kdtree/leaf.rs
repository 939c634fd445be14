//! A leaf's triangles against one ray, several triangles at a time.
//!
//! The leaves of a fast tree over a finely tessellated mesh are large: on
//! bunny-1M they hold 13 triangles on average, and a primary ray that hits
//! tests 51. One at a time, each test branches on its edge functions' signs
//! (a branch a predictor cannot learn) and evaluates them in scalar code.
//! Here a leaf's triangles are gathered `BATCH` at a time, one triangle a
//! lane, and the edge functions of all of them are evaluated in one pass
//! that the compiler vectorises: the packet kernel's branch-free halves of
//! the watertight test (`lane_edges`, `LaneEdges::finish`), with the
//! triangle in place of the ray varying across lanes. Each lane's decision
//! and hit are those of `intersect_triangle` (the same operations on the
//! same values), and a lane that `f32` cannot decide goes to
//! `intersect_triangle` itself, so every answer stays the scalar test's.

use std::ops::ControlFlow;

use super::KdTree;
use crate::geometry::{intersect_triangle, lane_edges, LaneEdges, RayShear, TriangleHit};

/// Triangles tested together: two 4-wide vectors in the portable build,
/// one 8-wide vector where the packet kernels run with AVX2.
const BATCH: usize = 8;

/// Leaves with fewer triangles than this are tested one by one (a lone
/// triangle gains nothing from a batch).
const MIN_BATCHED: usize = 2;

impl KdTree {
    /// Calls `hit(prim, h)`, in the leaf's order, for every triangle of
    /// `prims` that the ray of `shear` hits in `(t_min, t_max)`, with the
    /// hit `intersect_triangle` gives; stops when `hit` breaks, and then
    /// returns true.
    #[inline(always)]
    pub(crate) fn leaf_hits<F>(
        &self,
        shear: &RayShear,
        t_min: f32,
        t_max: f32,
        prims: &[u32],
        mut hit: F,
    ) -> bool
    where
        F: FnMut(u32, TriangleHit) -> ControlFlow<()>,
    {
        let scalar = |prim: u32| {
            let [a, b, c] = self.triangles[prim as usize];
            intersect_triangle(shear, a, b, c, t_min, t_max)
        };
        if prims.len() < MIN_BATCHED {
            for &prim in prims {
                if let Some(h) = scalar(prim) {
                    if hit(prim, h).is_break() {
                        return true;
                    }
                }
            }
            return false;
        }
        // The vertices as stored, `v[vertex][axis][lane]`, zeroed once a
        // leaf (lanes past a batch's end keep what they held, and their
        // answers are never read); then each lane's vertices relative to the
        // origin in the shear's axis order, the values `RayShear::relative`
        // gives.
        let mut v = [[[0.0f32; BATCH]; 3]; 3];
        let (kx, ky, kz) = (shear.kx, shear.ky, shear.kz);
        let o = shear.origin;
        let (ox, oy, oz) = (o[kx], o[ky], o[kz]);
        for batch in prims.chunks(BATCH) {
            for (j, &prim) in batch.iter().enumerate() {
                for (k, p) in self.triangles[prim as usize].iter().enumerate() {
                    (v[k][0][j], v[k][1][j], v[k][2][j]) = (p.x, p.y, p.z);
                }
            }
            let [a, b, c] = &v;
            let abc = |j: usize| {
                [
                    [a[kx][j] - ox, a[ky][j] - oy, a[kz][j] - oz],
                    [b[kx][j] - ox, b[ky][j] - oy, b[kz][j] - oz],
                    [c[kx][j] - ox, c[ky][j] - oy, c[kz][j] - oz],
                ]
            };
            let mut edges = [LaneEdges::NONE; BATCH];
            let mut may_hit = [false; BATCH];
            for j in 0..BATCH {
                edges[j] = lane_edges(shear.sx, shear.sy, &abc(j));
                may_hit[j] = edges[j].may_hit();
            }
            let live = (1u32 << batch.len()) - 1;
            let m = live & mask_of(&may_hit);
            if m == 0 {
                continue;
            }
            let mut t = [0.0f32; BATCH];
            let mut u = [0.0f32; BATCH];
            let mut w = [0.0f32; BATCH];
            let mut hits = [false; BATCH];
            let mut exact = [false; BATCH];
            for j in 0..BATCH {
                let h = edges[j].finish(shear.sz, &abc(j), t_min, t_max);
                (t[j], u[j], w[j], hits[j], exact[j]) = (h.t, h.u, h.v, h.hit, h.exact);
            }
            let (hits, exact) = (m & mask_of(&hits), m & mask_of(&exact));
            // In lane order, so in the leaf's order.
            let mut todo = hits | exact;
            while todo != 0 {
                let j = todo.trailing_zeros() as usize;
                todo &= todo - 1;
                let prim = batch[j];
                let h = if hits & (1 << j) != 0 {
                    Some(TriangleHit {
                        t: t[j],
                        u: u[j],
                        v: w[j],
                    })
                } else {
                    scalar(prim)
                };
                if let Some(h) = h {
                    if hit(prim, h).is_break() {
                        return true;
                    }
                }
            }
        }
        false
    }
}

/// The bit mask of the lanes that are true.
#[inline(always)]
fn mask_of(b: &[bool; BATCH]) -> u32 {
    let mut m = 0u32;
    for (j, &b) in b.iter().enumerate() {
        m |= (b as u32) << j;
    }
    m
}

#[cfg(test)]
mod tests {
    use std::ops::ControlFlow;

    use crate::build::{BuildConfig, Builder};
    use crate::generate;
    use crate::geometry::{intersect_lane, intersect_triangle, RayShear};
    use crate::rng::Rng;

    /// Every hit `leaf_hits` reports, as bits, in its order.
    type Bits = Vec<(u32, u32, u32, u32)>;

    #[test]
    fn batches_report_what_the_scalar_test_does() {
        let meshes = [
            generate::zero_area_mix(300, 7),
            generate::coincident(40),
            generate::axis_grid(4),
            generate::icosphere(2),
        ];
        let mut rng = Rng::new(11);
        let mut checked = [0usize; 2];
        // Hits that only the scalar test finds (lanes `f32` cannot decide).
        let mut decided_exactly = 0usize;
        for mesh in &meshes {
            let tree = Builder::new(BuildConfig::default()).build(mesh).unwrap();
            let n = mesh.len() as u32;
            let mut rays = generate::rays_at(mesh.bounds(), 300, 5);
            rays.extend(crate::render::Camera::standard_view(mesh.bounds(), 8, 8).rays());
            // Rays through vertices and near edges, which the `f32` test
            // cannot decide: the lanes that go to the scalar test.
            let far = mesh.bounds().center() + mesh.bounds().extent() * 2.0;
            for i in (0..mesh.len()).step_by(3) {
                let [a, b, _] = mesh.triangle(i);
                rays.push(crate::Ray::new(far, a - far));
                rays.push(crate::Ray::new(far, (a + b) * 0.5 - far));
            }
            for ray in &rays {
                let Some(c) = ray.canonical() else { continue };
                let shear = RayShear::new(&c.ray);
                let (t_min, t_max) = (c.ray.t_min, c.ray.t_max);
                // Leaves of every length up to three batches, triangles
                // in any order and repeated, as the lone lanes and single
                // rays pass them.
                for len in 0..=20 {
                    let prims: Vec<u32> = (0..len).map(|_| rng.below(n as usize) as u32).collect();
                    let want: Bits = prims
                        .iter()
                        .filter_map(|&p| {
                            let [a, b, v] = tree.triangles[p as usize];
                            let h = intersect_triangle(&shear, a, b, v, t_min, t_max)?;
                            let abc = [a, b, v].map(|q| shear.relative(q));
                            let lane =
                                intersect_lane(shear.sx, shear.sy, shear.sz, &abc, t_min, t_max);
                            decided_exactly += usize::from(lane.exact);
                            Some((p, h.t.to_bits(), h.u.to_bits(), h.v.to_bits()))
                        })
                        .collect();
                    let mut got = Bits::new();
                    let stopped = tree.leaf_hits(&shear, t_min, t_max, &prims, |p, h| {
                        got.push((p, h.t.to_bits(), h.u.to_bits(), h.v.to_bits()));
                        ControlFlow::Continue(())
                    });
                    assert!(!stopped);
                    assert_eq!(got, want, "{ray:?} on {prims:?}");
                    // Breaking at the first hit stops there.
                    let mut first = Bits::new();
                    let stopped = tree.leaf_hits(&shear, t_min, t_max, &prims, |p, h| {
                        first.push((p, h.t.to_bits(), h.u.to_bits(), h.v.to_bits()));
                        ControlFlow::Break(())
                    });
                    assert_eq!(stopped, !want.is_empty());
                    assert_eq!(first, want.first().copied().into_iter().collect::<Bits>());
                    checked[usize::from(!want.is_empty())] += 1;
                }
            }
        }
        // Both outcomes were exercised, many times, and lanes went to the
        // scalar test.
        assert!(checked.iter().all(|&k| k > 1000), "{checked:?}");
        assert!(decided_exactly > 100, "{decided_exactly}");
    }
}
