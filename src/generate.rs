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

use std::collections::HashMap;

use glam::Vec3;

use crate::geometry::{Aabb, Mesh, Ray};

/// A small deterministic random generator (xorshift64*), so generated
/// scenes are the same on every machine.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed (any value).
    pub fn new(seed: u64) -> Rng {
        Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// Uniform in `[0, 1)`.
    pub fn f32(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in `[lo, hi)`.
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }

    /// Uniform in `0..n` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// Uniform in the unit cube.
    pub fn vec3(&mut self) -> Vec3 {
        Vec3::new(self.f32(), self.f32(), self.f32())
    }

    /// Uniform direction on the unit sphere.
    pub fn direction(&mut self) -> Vec3 {
        loop {
            let v = self.vec3() * 2.0 - Vec3::ONE;
            let l = v.length_squared();
            if l > 1e-4 && l <= 1.0 {
                return v / l.sqrt();
            }
        }
    }
}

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
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let (p, t) = subdivide_once(&positions, &triangles);
        positions = p.into_iter().map(|v| v.normalize()).collect();
        triangles = t;
    }
    Mesh::new(positions, triangles).expect("generated geometry is finite")
}

/// One round of 1-to-4 midpoint subdivision with shared midpoints welded.
fn subdivide_once(positions: &[Vec3], triangles: &[[u32; 3]]) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut positions = positions.to_vec();
    let mut mids: HashMap<(u32, u32), u32> = HashMap::with_capacity(triangles.len() * 3 / 2);
    let mut out = Vec::with_capacity(triangles.len() * 4);
    let mut mid = |a: u32, b: u32, positions: &mut Vec<Vec3>| {
        let key = (a.min(b), a.max(b));
        *mids.entry(key).or_insert_with(|| {
            positions.push((positions[a as usize] + positions[b as usize]) * 0.5);
            (positions.len() - 1) as u32
        })
    };
    for &[a, b, c] in triangles {
        let ab = mid(a, b, &mut positions);
        let bc = mid(b, c, &mut positions);
        let ca = mid(c, a, &mut positions);
        out.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    (positions, out)
}

/// The protocol's scaled meshes: 1-to-4 midpoint subdivision (every
/// triangle split at its edge midpoints, shared midpoints welded), `k`
/// times. The bunny (69,451 triangles) gives 1,111,216 at `k = 2`.
pub fn subdivide_midpoint(mesh: &Mesh, k: u32) -> Mesh {
    let mut positions = mesh.positions().to_vec();
    let mut triangles = mesh.triangles().to_vec();
    for _ in 0..k {
        (positions, triangles) = subdivide_once(&positions, &triangles);
    }
    Mesh::new(positions, triangles).expect("midpoints of finite points are finite")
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

/// The mesh scaled by `scale` about the origin, then moved by `offset`.
/// Fails if that makes a coordinate infinite.
pub fn transformed(mesh: &Mesh, scale: f32, offset: Vec3) -> Result<Mesh, crate::Error> {
    let positions = mesh
        .positions()
        .iter()
        .map(|&p| p * scale + offset)
        .collect();
    Mesh::new(positions, mesh.triangles().to_vec())
}

/// All meshes in one, triangles in order.
pub fn merged(meshes: &[&Mesh]) -> Mesh {
    let mut positions = Vec::new();
    let mut triangles = Vec::new();
    for m in meshes {
        let base = positions.len() as u32;
        positions.extend_from_slice(m.positions());
        triangles.extend(m.triangles().iter().map(|t| t.map(|v| v + base)));
    }
    Mesh::new(positions, triangles).expect("inputs were checked")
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
