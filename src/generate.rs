//! Scene generators, public so that users and kdray's own tests make the
//! same ordinary and hostile inputs: random soups, closed spheres, planes of
//! axis-aligned quads, coincident, zero-area and needle triangles, the
//! protocol's midpoint subdivision, and rays aimed at a box.
//!
//! ```
//! let sphere = kdray::generate::icosphere(2);
//! assert_eq!(sphere.len(), 20 * 16);
//! let bunny_like = kdray::generate::subdivide_midpoint(&sphere, 1);
//! assert_eq!(bunny_like.len(), 4 * sphere.len());
//! ```

use glam::Vec3;

use crate::geometry::{shapes, Aabb, Mesh, Ray};
pub use crate::rng::Rng;

fn soup(tris: Vec<[Vec3; 3]>) -> Mesh {
    let positions: Vec<Vec3> = tris.iter().flatten().copied().collect();
    let triangles = (0..tris.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    Mesh::new(positions, triangles).expect("generated geometry is finite")
}

/// `n` random triangles in the unit cube, sizes log-uniform from 1e-3 to 0.3.
pub fn random_soup(n: usize, seed: u64) -> Mesh {
    let mut r = Rng::new(seed);
    soup(
        (0..n)
            .map(|_| {
                let c = r.vec3();
                let size = 10f32.powf(r.range(-3.0, -0.5));
                [c, c + r.direction() * size, c + r.direction() * size]
            })
            .collect(),
    )
}

/// A closed icosphere of radius 1: 20 * 4^subdivisions triangles, vertices
/// welded, so every edge is shared by exactly two triangles.
pub fn icosphere(subdivisions: u32) -> Mesh {
    shapes::icosphere(subdivisions)
}

/// The protocol's scaled meshes: 1-to-4 midpoint subdivision (every
/// triangle split at its edge midpoints, shared midpoints welded), `k`
/// times. The bunny (69,451 triangles) gives 1,111,216 at `k = 2`.
pub fn subdivide_midpoint(mesh: &Mesh, k: u32) -> Mesh {
    let mut positions = mesh.positions().to_vec();
    let mut triangles = mesh.triangles().to_vec();
    for _ in 0..k {
        (positions, triangles) = shapes::subdivide_once(&positions, &triangles);
    }
    Mesh::new(positions, triangles).expect("midpoints of finite points are finite")
}

/// `n` triangles with corners on a coarse grid of quarter units, so that
/// box bounds coincide often and many triangles lie flat in grid planes.
pub fn grid_soup(n: usize, seed: u64) -> Mesh {
    let mut r = Rng::new(seed);
    let mut q = move || r.below(9) as f32 / 4.0;
    let tris: Vec<[Vec3; 3]> = (0..n)
        .map(|i| {
            let a = Vec3::new(q(), q(), q());
            let mut b = Vec3::new(q(), q(), q());
            let mut c = Vec3::new(q(), q(), q());
            if i % 3 == 0 {
                // Flat on a random axis.
                let axis = i % 9 / 3;
                b[axis] = a[axis];
                c[axis] = a[axis];
            }
            [a, b, c]
        })
        .collect();
    soup(tris)
}

/// A lattice of axis-aligned unit-cell squares (two triangles each) lying
/// exactly in the planes `x, y, z = i / cells`: geometry in what will be
/// split planes.
pub fn axis_grid(cells: usize) -> Mesh {
    let mut tris = Vec::new();
    let s = 1.0 / cells.max(1) as f32;
    for axis in 0..3 {
        for i in 0..=cells {
            for j in 0..cells {
                let plane = i as f32 * s;
                let (u, v) = (j as f32 * s, ((i + j) % cells.max(1)) as f32 * s);
                let p = |a: f32, b: f32| {
                    let mut q = Vec3::ZERO;
                    q[axis] = plane;
                    q[(axis + 1) % 3] = a;
                    q[(axis + 2) % 3] = b;
                    q
                };
                tris.push([p(u, v), p(u + s, v), p(u + s, v + s)]);
                tris.push([p(u, v), p(u + s, v + s), p(u, v + s)]);
            }
        }
    }
    soup(tris)
}

/// The same triangle `n` times.
pub fn coincident(n: usize) -> Mesh {
    let t = [
        Vec3::new(0.1, 0.2, 0.3),
        Vec3::new(0.9, 0.3, 0.4),
        Vec3::new(0.4, 0.8, 0.6),
    ];
    soup(vec![t; n])
}

/// `n` triangles of which about half have zero area (points and segments).
pub fn zero_area_mix(n: usize, seed: u64) -> Mesh {
    let mut r = Rng::new(seed);
    soup(
        (0..n)
            .map(|i| {
                let c = r.vec3();
                let d = r.direction() * 0.05;
                match i % 4 {
                    0 => [c, c, c],
                    1 => [c, c + d, c + 2.0 * d],
                    _ => [c, c + d, c + r.direction() * 0.05],
                }
            })
            .collect(),
    )
}

/// `n` needles: triangles about 1e6 times longer than wide.
pub fn needles(n: usize, seed: u64) -> Mesh {
    let mut r = Rng::new(seed);
    soup(
        (0..n)
            .map(|_| {
                let c = r.vec3();
                let d = r.direction();
                let w = d.any_orthonormal_vector() * 1e-6;
                [c - d * 0.5, c + d * 0.5, c + w]
            })
            .collect(),
    )
}

/// `n` random triangles all in the plane `z = 0.5`.
pub fn planar_soup(n: usize, seed: u64) -> Mesh {
    let mut r = Rng::new(seed);
    soup(
        (0..n)
            .map(|_| {
                let mut p = || Vec3::new(r.f32(), r.f32(), 0.5);
                let c = p();
                [c, c + (p() - c) * 0.1, c + (p() - c) * 0.1]
            })
            .collect(),
    )
}

/// The 12 triangles of the unit cube `[0, 1]^3`.
pub fn cube() -> Mesh {
    let p: Vec<Vec3> = (0..8)
        .map(|i| Vec3::new((i & 1) as f32, ((i >> 1) & 1) as f32, ((i >> 2) & 1) as f32))
        .collect();
    let t = vec![
        [0, 2, 3],
        [0, 3, 1],
        [4, 5, 7],
        [4, 7, 6],
        [0, 1, 5],
        [0, 5, 4],
        [2, 6, 7],
        [2, 7, 3],
        [0, 4, 6],
        [0, 6, 2],
        [1, 3, 7],
        [1, 7, 5],
    ];
    Mesh::new(p, t).expect("finite")
}

/// `n` rays from points around `bounds` (up to one diagonal away) toward
/// random points inside it; every fourth ray starts inside the box.
pub fn rays_at(bounds: Aabb, n: usize, seed: u64) -> Vec<Ray> {
    let mut r = Rng::new(seed);
    let (c, e) = (bounds.center(), bounds.extent().max(Vec3::splat(1e-6)));
    let diag = e.length();
    (0..n)
        .map(|i| {
            let target = bounds.min + r.vec3() * e;
            let origin = if i % 4 == 0 {
                bounds.min + r.vec3() * e
            } else {
                c + r.direction() * diag * r.range(0.6, 1.5)
            };
            let dir = target - origin;
            Ray::new(origin, if dir == Vec3::ZERO { Vec3::X } else { dir })
        })
        .collect()
}
