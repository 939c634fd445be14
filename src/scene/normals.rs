//! Smooth shading normals derived from positions, with creases kept, and
//! the adjacency that lets a moving mesh be shaded again without an
//! allocation.

use std::ops::Range;

use glam::Vec3;

use crate::geometry::Mesh;
use crate::runtime::WorkerPool;

/// The crease angle for derived normals: faces meeting at a sharper angle
/// than this keep a hard edge.
pub const DEFAULT_CREASE_DEGREES: f32 = 60.0;

/// Smooth shading normals at the corners of every triangle: at each corner,
/// the area-weighted sum of the normals of the triangles that share its
/// vertex and meet this triangle at less than `crease_degrees` (so sharp
/// edges stay sharp). A mesh whose triangles share no vertex gets its face
/// normals.
pub fn derive_normals(mesh: &Mesh, crease_degrees: f32) -> Vec<[Vec3; 3]> {
    let mut normals = vec![[Vec3::ZERO; 3]; mesh.len()];
    NormalDeriver::new(mesh).derive(mesh, crease_degrees, &mut normals);
    normals
}

/// What deriving normals needs besides the positions: the triangles around
/// each vertex (compressed rows), which depend only on the topology, and
/// room for the face and vertex normals; kept so that a moving mesh is
/// shaded again without an allocation, on one thread or on a pool.
///
/// A corner's normal is the unit sum of the area-weighted normals of the
/// faces around its vertex that pass the crease test against the corner's
/// face. Where every face around a vertex passes against every other (a
/// smooth vertex, the common case), that sum is the same for all the
/// vertex's corners: it is computed once per vertex, in the same order and
/// so to the same bits, and each corner only reads it.
#[derive(Clone, Debug, Default)]
pub(crate) struct NormalDeriver {
    start: Vec<u32>,
    around: Vec<u32>,
    faces: Vec<Face>,
    /// Per vertex: the unit sum of every face around it when the vertex is
    /// smooth (see [`smooth_bound`]), NaN when its corners need the
    /// per-corner test.
    smooth: Vec<Vec3>,
}

/// A face's normal: area-weighted and unit.
#[derive(Clone, Copy, Debug, Default)]
struct Face {
    weighted: Vec3,
    unit: Vec3,
}

/// Items per chunk of the parallel passes.
const CHUNK: usize = 4096;

/// Angle (radians) kept off the half crease angle by the smooth-vertex
/// test, so rounding cannot make the test pass where the per-corner test
/// fails.
const SMOOTH_MARGIN: f32 = 1e-3;

/// When every face normal around a vertex is within this cosine of their
/// unit sum `m`, every two of them are within the crease angle of each
/// other: the angle between faces `f` and `g` is at most the angle from `f`
/// to `m` plus that from `m` to `g`, at most `crease - 2 SMOOTH_MARGIN`,
/// so their dot product exceeds the crease cosine by about `2 SMOOTH_MARGIN
/// sin(crease)`, orders of magnitude above the rounding of unit vectors and
/// dot products (`~1e-6`). `None` (no vertex is taken as smooth) for crease
/// angles where that margin thins out: under 0.6 or over 179.4 degrees, or
/// not a number.
fn smooth_bound(crease_degrees: f32) -> Option<f32> {
    let crease = crease_degrees.to_radians();
    (0.01..=std::f32::consts::PI - 0.01)
        .contains(&crease)
        .then(|| (0.5 * crease - SMOOTH_MARGIN).cos())
}

impl NormalDeriver {
    pub(crate) fn new(mesh: &Mesh) -> NormalDeriver {
        let (positions, triangles) = (mesh.positions(), mesh.triangles());
        let mut start = vec![0u32; positions.len() + 1];
        for t in triangles {
            for &v in t {
                start[v as usize + 1] += 1;
            }
        }
        for i in 0..positions.len() {
            start[i + 1] += start[i];
        }
        let mut fill = start.clone();
        let mut around = vec![0u32; start[positions.len()] as usize];
        for (f, t) in triangles.iter().enumerate() {
            for &v in t {
                around[fill[v as usize] as usize] = f as u32;
                fill[v as usize] += 1;
            }
        }
        NormalDeriver {
            start,
            around,
            faces: vec![Face::default(); mesh.len()],
            smooth: vec![Vec3::NAN; positions.len()],
        }
    }

    /// The corner normals of `mesh` (of the topology this was made for),
    /// on the calling thread.
    pub(crate) fn derive(&mut self, mesh: &Mesh, crease_degrees: f32, out: &mut [[Vec3; 3]]) {
        let bound = smooth_bound(crease_degrees);
        face_normals(mesh, 0, &mut self.faces);
        let (start, around, faces) = (&self.start, &self.around, &self.faces);
        smooth_normals(start, around, faces, bound, 0, &mut self.smooth);
        let cos_crease = crease_degrees.to_radians().cos();
        let corners = Corners {
            start,
            around,
            faces,
            smooth: &self.smooth,
            cos_crease,
        };
        corners.write(mesh, 0, out);
    }

    /// The corner normals of the triangles `triangles` of `mesh` on `pool`'s
    /// workers, the others left as they are: the same bits as
    /// [`NormalDeriver::derive`] gives them. `vertices` must be the
    /// vertices those triangles use, and no other triangle may use them (a
    /// part of a mesh joined with [`Mesh::concat`]); `out` holds the
    /// corners of every triangle.
    pub(crate) fn derive_part(
        &mut self,
        pool: &WorkerPool,
        mesh: &Mesh,
        crease_degrees: f32,
        vertices: Range<usize>,
        triangles: Range<usize>,
        out: &mut [[Vec3; 3]],
    ) {
        let bound = smooth_bound(crease_degrees);
        let first = triangles.start;
        pool.for_each_chunk_mut(&mut self.faces[triangles.clone()], CHUNK, |i, part| {
            face_normals(mesh, first + i, part)
        });
        let (start, around, faces) = (&self.start, &self.around, &self.faces);
        let first = vertices.start;
        pool.for_each_chunk_mut(&mut self.smooth[vertices], CHUNK, |i, part| {
            smooth_normals(start, around, faces, bound, first + i, part)
        });
        let corners = Corners {
            start,
            around,
            faces,
            smooth: &self.smooth,
            cos_crease: crease_degrees.to_radians().cos(),
        };
        let first = triangles.start;
        pool.for_each_chunk_mut(&mut out[triangles], CHUNK, |i, part| {
            corners.write(mesh, first + i, part)
        });
    }
}

/// The normals of faces `first..first + out.len()`.
fn face_normals(mesh: &Mesh, first: usize, out: &mut [Face]) {
    for (i, face) in out.iter_mut().enumerate() {
        let [a, b, c] = mesh.triangle(first + i);
        let weighted = (b - a).cross(c - a);
        *face = Face {
            weighted,
            unit: weighted.normalize_or_zero(),
        };
    }
}

/// The smooth normals of vertices `first..first + out.len()` (see
/// [`NormalDeriver`]): the unit sum of their faces' weighted normals, or
/// NaN where a face strays past `bound` from it, the sum cannot be made
/// unit, or there is no bound.
fn smooth_normals(
    start: &[u32],
    around: &[u32],
    faces: &[Face],
    bound: Option<f32>,
    first: usize,
    out: &mut [Vec3],
) {
    let Some(bound) = bound else {
        out.fill(Vec3::NAN);
        return;
    };
    for (i, smooth) in out.iter_mut().enumerate() {
        let v = first + i;
        let ring = &around[start[v] as usize..start[v + 1] as usize];
        // Summed in ring order, as the per-corner sum is.
        let sum: Vec3 = ring.iter().map(|&g| faces[g as usize].weighted).sum();
        let m = sum.normalize_or_zero();
        let all_close =
            m != Vec3::ZERO && ring.iter().all(|&g| faces[g as usize].unit.dot(m) >= bound);
        *smooth = if all_close { m } else { Vec3::NAN };
    }
}

/// What the corner pass reads.
struct Corners<'a> {
    start: &'a [u32],
    around: &'a [u32],
    faces: &'a [Face],
    smooth: &'a [Vec3],
    cos_crease: f32,
}

impl Corners<'_> {
    /// The corner normals of triangles `first..first + out.len()`.
    fn write(&self, mesh: &Mesh, first: usize, out: &mut [[Vec3; 3]]) {
        let triangles = &mesh.triangles()[first..first + out.len()];
        for (i, (t, corners)) in triangles.iter().zip(out).enumerate() {
            let f = first + i;
            *corners = t.map(|v| {
                let smooth = self.smooth[v as usize];
                if !smooth.is_nan() {
                    return smooth;
                }
                let ring = &self.around
                    [self.start[v as usize] as usize..self.start[v as usize + 1] as usize];
                let unit = self.faces[f].unit;
                let sum: Vec3 = ring
                    .iter()
                    .map(|&g| self.faces[g as usize])
                    .filter(|g| unit.dot(g.unit) >= self.cos_crease)
                    .map(|g| g.weighted)
                    .sum();
                sum.normalize_or(unit)
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate;
    use crate::scene::animation::{Animation, Deform, Deformer};

    /// The per-corner definition, with no smooth-vertex shortcut.
    fn per_corner(mesh: &Mesh, crease_degrees: f32) -> Vec<[Vec3; 3]> {
        let mut d = NormalDeriver::new(mesh);
        face_normals(mesh, 0, &mut d.faces);
        d.smooth.fill(Vec3::NAN);
        let corners = Corners {
            start: &d.start,
            around: &d.around,
            faces: &d.faces,
            smooth: &d.smooth,
            cos_crease: crease_degrees.to_radians().cos(),
        };
        let mut out = vec![[Vec3::ZERO; 3]; mesh.len()];
        corners.write(mesh, 0, &mut out);
        out
    }

    fn bits(normals: &[[Vec3; 3]]) -> Vec<[u32; 3]> {
        normals
            .iter()
            .flatten()
            .map(|n| n.to_array().map(f32::to_bits))
            .collect()
    }

    #[test]
    fn smooth_vertices_give_the_per_corner_bits() {
        let sphere = generate::icosphere(4);
        let twist = Deformer::new(&sphere, Deform::Twist { turns: 2.0 }).unwrap();
        let mut twisted = sphere.clone();
        twist.animate(0.3, &mut twisted).unwrap();
        // Grown by the bunny where the OBJ reader is built.
        #[cfg_attr(not(feature = "obj"), allow(unused_mut, clippy::useless_vec))]
        let mut meshes = vec![
            sphere,
            twisted,
            generate::cube(),
            generate::axis_grid(12),
            generate::random_soup(300, 1),
            generate::zero_area_mix(300, 2),
            generate::coincident(40),
            generate::needles(100, 3),
        ];
        #[cfg(feature = "obj")]
        if let Ok(bunny) = crate::scene::obj::load_mesh("../shared/data/stanford-bunny.obj") {
            meshes.push(bunny);
        }
        let mut smooth_seen = 0;
        for (m, mesh) in meshes.iter().enumerate() {
            for crease in [
                0.0,
                0.3,
                1.0,
                30.0,
                60.0,
                90.0,
                179.0,
                179.9,
                180.0,
                360.0,
                f32::NAN,
            ] {
                let want = per_corner(mesh, crease);
                let mut d = NormalDeriver::new(mesh);
                let mut got = vec![[Vec3::ZERO; 3]; mesh.len()];
                d.derive(mesh, crease, &mut got);
                assert!(bits(&got) == bits(&want), "mesh {m}, crease {crease}");
                smooth_seen += d.smooth.iter().filter(|n| !n.is_nan()).count();
            }
        }
        // The shortcut is taken (so the comparison covers it).
        assert!(smooth_seen > 1000, "{smooth_seen}");
    }

    #[test]
    fn a_part_on_a_pool_gives_the_bits_of_the_whole() {
        let a = generate::cube();
        let b = generate::icosphere(3)
            .transformed(0.5, Vec3::X * 3.0)
            .unwrap();
        let c = generate::zero_area_mix(500, 4);
        let joined = Mesh::concat(&[&a, &b, &c]).unwrap();
        let mut want = vec![[Vec3::ZERO; 3]; joined.len()];
        NormalDeriver::new(&joined).derive(&joined, 60.0, &mut want);
        for threads in [1, 2, 3] {
            let pool = WorkerPool::new(threads).unwrap();
            let mut d = NormalDeriver::new(&joined);
            let mut got = vec![[Vec3::NAN; 3]; joined.len()];
            // The part of b and c; a's corners are left alone.
            let (v0, t0) = (a.positions().len(), a.len());
            d.derive_part(
                &pool,
                &joined,
                60.0,
                v0..joined.positions().len(),
                t0..joined.len(),
                &mut got,
            );
            assert!(got[..t0].iter().flatten().all(|n| n.is_nan()));
            assert!(bits(&got[t0..]) == bits(&want[t0..]), "{threads} threads");
        }
    }

    #[test]
    fn derived_normals_are_smooth_but_keep_creases() {
        // A cube: every corner meets faces at 90 degrees, so all stay flat.
        let cube = crate::generate::cube();
        for (i, corners) in derive_normals(&cube, DEFAULT_CREASE_DEGREES)
            .iter()
            .enumerate()
        {
            let [a, b, c] = cube.triangle(i);
            let face = (b - a).cross(c - a).normalize();
            assert!(corners.iter().all(|n| n.dot(face) > 0.999), "triangle {i}");
        }
        // A sphere: corners point outward, away from the face normal.
        let sphere = crate::generate::icosphere(2);
        let normals = derive_normals(&sphere, DEFAULT_CREASE_DEGREES);
        let t = sphere.triangles()[0];
        for k in 0..3 {
            let p = sphere.positions()[t[k] as usize].normalize();
            assert!(normals[0][k].dot(p) > 0.99);
        }
    }
}
