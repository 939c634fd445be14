//! The brute-force reference: every triangle tested, in index order, with
//! the same watertight test and tie rule as the trees, so its answers are
//! the ones every tree must give bit for bit.
//!
//! [`BruteForce`] packs the triangles eight to a block, structure of arrays,
//! so the compiler vectorises the loop; lanes that the `f32` test cannot
//! decide are redone by the scalar test (which decides them in `f64`), so
//! the answer is identical to [`intersect_triangle`]'s.

use glam::Vec3;

use super::original_hit;
use crate::geometry::{intersect_lane, intersect_triangle, Hit, Mesh, Ray, RayShear, TriangleHit};

const LANES: usize = 8;

#[derive(Clone, Debug, Default)]
struct Block {
    /// `v[corner][axis][lane]`.
    v: [[[f32; LANES]; 3]; 3],
    len: usize,
}

/// All triangles of a mesh, packed for a fast exact loop over all of them.
#[derive(Clone, Debug, Default)]
pub struct BruteForce {
    blocks: Vec<Block>,
    triangles: Vec<[Vec3; 3]>,
}

impl BruteForce {
    /// Pack the triangles of `mesh`.
    pub fn new(mesh: &Mesh) -> BruteForce {
        Self::from_triangles((0..mesh.len()).map(|i| mesh.triangle(i)).collect())
    }

    /// Pack triangles given by their corners; primitive `i` is `triangles[i]`.
    pub fn from_triangles(triangles: Vec<[Vec3; 3]>) -> BruteForce {
        let blocks = triangles
            .chunks(LANES)
            .map(|chunk| {
                let mut b = Block {
                    len: chunk.len(),
                    ..Block::default()
                };
                for (lane, tri) in chunk.iter().enumerate() {
                    for (corner, p) in tri.iter().enumerate() {
                        for axis in 0..3 {
                            b.v[corner][axis][lane] = p[axis];
                        }
                    }
                }
                b
            })
            .collect();
        BruteForce { blocks, triangles }
    }

    /// Number of triangles.
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// True when there is no triangle.
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The closest hit over all triangles (ties to the smaller index).
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        self.for_each_hit(ray, |h| {
            if best.is_none_or(|b| h.is_before(&b)) {
                best = Some(h);
            }
            false
        });
        best
    }

    /// True when any triangle is hit.
    pub fn occluded(&self, ray: &Ray) -> bool {
        self.for_each_hit(ray, |_| true)
    }

    /// Call `f` on every hit in index order until it returns true.
    fn for_each_hit(&self, ray: &Ray, mut f: impl FnMut(Hit) -> bool) -> bool {
        // The ray traced is the canonical one, as in the trees.
        let Some(c) = ray.canonical() else {
            return false;
        };
        let ray = &c.ray;
        let s = RayShear::new(ray);
        let (kx, ky, kz) = (s.kx, s.ky, s.kz);
        let (ox, oy, oz) = (s.origin[kx], s.origin[ky], s.origin[kz]);
        for (bi, b) in self.blocks.iter().enumerate() {
            let mut t = [0f32; LANES];
            let mut bu = [0f32; LANES];
            let mut bv = [0f32; LANES];
            let mut ok = [0u32; LANES];
            let mut redo = [0u32; LANES];
            // The watertight test on eight triangles at once, operation for
            // operation as `intersect_triangle` does it.
            let (p0x, p0y, p0z) = (&b.v[0][kx], &b.v[0][ky], &b.v[0][kz]);
            let (p1x, p1y, p1z) = (&b.v[1][kx], &b.v[1][ky], &b.v[1][kz]);
            let (p2x, p2y, p2z) = (&b.v[2][kx], &b.v[2][ky], &b.v[2][kz]);
            for i in 0..LANES {
                let abc = [
                    [p0x[i] - ox, p0y[i] - oy, p0z[i] - oz],
                    [p1x[i] - ox, p1y[i] - oy, p1z[i] - oz],
                    [p2x[i] - ox, p2y[i] - oy, p2z[i] - oz],
                ];
                let h = intersect_lane(s.sx, s.sy, s.sz, &abc, ray.t_min, ray.t_max);
                (t[i], bu[i], bv[i]) = (h.t, h.u, h.v);
                ok[i] = h.hit as u32;
                redo[i] = h.exact as u32;
            }
            if redo.iter().chain(ok.iter()).fold(0, |a, &m| a | m) == 0 {
                continue;
            }
            for i in 0..b.len {
                let prim = (bi * LANES + i) as u32;
                let hit = if redo[i] != 0 {
                    let [p0, p1, p2] = self.triangles[prim as usize];
                    intersect_triangle(&s, p0, p1, p2, ray.t_min, ray.t_max)
                } else if ok[i] != 0 {
                    Some(TriangleHit {
                        t: t[i],
                        u: bu[i],
                        v: bv[i],
                    })
                } else {
                    None
                };
                let hit = hit.map(|h| original_hit(&c, prim, h));
                if let Some(h) = hit {
                    if f(h) {
                        return true;
                    }
                }
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kdtree::brute_force_intersect;

    #[test]
    fn packed_loop_equals_scalar_loop() {
        let mesh = crate::generate::random_soup(203, 9);
        let bf = BruteForce::new(&mesh);
        let mut rays = crate::generate::rays_at(mesh.bounds(), 3000, 4);
        let grid = crate::generate::axis_grid(3);
        let gbf = BruteForce::new(&grid);
        for r in &rays {
            assert_eq!(bf.intersect(r), brute_force_intersect(&mesh, r));
        }
        rays = crate::generate::rays_at(grid.bounds(), 3000, 5);
        for r in &rays {
            assert_eq!(gbf.intersect(r), brute_force_intersect(&grid, r));
        }
    }
}
