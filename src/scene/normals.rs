//! Smooth shading normals derived from positions, with creases kept, and
//! the adjacency that lets a moving mesh be shaded again without an
//! allocation.

use glam::Vec3;

use crate::geometry::Mesh;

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
/// room for the face normals; kept so that a moving mesh is shaded again
/// without an allocation.
#[derive(Clone, Debug, Default)]
pub(crate) struct NormalDeriver {
    start: Vec<u32>,
    around: Vec<u32>,
    weighted: Vec<Vec3>,
    unit: Vec<Vec3>,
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
            weighted: vec![Vec3::ZERO; mesh.len()],
            unit: vec![Vec3::ZERO; mesh.len()],
        }
    }

    /// The corner normals of `mesh` (of the topology this was made for).
    pub(crate) fn derive(&mut self, mesh: &Mesh, crease_degrees: f32, out: &mut [[Vec3; 3]]) {
        // Face normals: area-weighted and unit.
        for (i, (weighted, unit)) in self.weighted.iter_mut().zip(&mut self.unit).enumerate() {
            let [a, b, c] = mesh.triangle(i);
            *weighted = (b - a).cross(c - a);
            *unit = weighted.normalize_or_zero();
        }
        let cos_crease = crease_degrees.to_radians().cos();
        let (start, around) = (&self.start, &self.around);
        let (weighted, unit) = (&self.weighted, &self.unit);
        for (f, (t, corners)) in mesh.triangles().iter().zip(out).enumerate() {
            *corners = t.map(|v| {
                let faces = &around[start[v as usize] as usize..start[v as usize + 1] as usize];
                let sum: Vec3 = faces
                    .iter()
                    .filter(|&&g| unit[f].dot(unit[g as usize]) >= cos_crease)
                    .map(|&g| weighted[g as usize])
                    .sum();
                sum.normalize_or(unit[f])
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
