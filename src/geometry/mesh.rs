//! Indexed triangle meshes, checked on the way in.

use glam::Vec3;

use super::Aabb;
use crate::Error;

/// An indexed triangle mesh: vertex positions and triangles as three vertex
/// indices. Every coordinate is finite and every index is in range; that is
/// checked once, by [`Mesh::new`], so the builder need not.
///
/// A mesh may be empty: it builds an empty tree that hits nothing.
/// Zero-area triangles are kept (they are never hit but they are valid).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
}

/// The most triangles a mesh may hold: primitive indices are `u32` and the
/// top value is kept free.
pub const MAX_TRIANGLES: usize = (u32::MAX - 1) as usize;

impl Mesh {
    /// A mesh from positions and triangles. Fails with an error naming the
    /// first non-finite vertex or the first triangle with an index out of
    /// range.
    pub fn new(positions: Vec<Vec3>, triangles: Vec<[u32; 3]>) -> Result<Mesh, Error> {
        check_positions(&positions)?;
        if triangles.len() > MAX_TRIANGLES {
            return Err(Error::Geometry(format!(
                "{} triangles, more than the {MAX_TRIANGLES} a mesh may hold",
                triangles.len()
            )));
        }
        let n = positions.len();
        for (i, tri) in triangles.iter().enumerate() {
            if let Some(&bad) = tri.iter().find(|&&v| v as usize >= n) {
                return Err(Error::IndexOutOfRange {
                    triangle: i,
                    index: bad,
                    vertex_count: n,
                });
            }
        }
        Ok(Mesh {
            positions,
            triangles,
        })
    }

    /// The vertex positions.
    #[inline]
    pub fn positions(&self) -> &[Vec3] {
        &self.positions
    }

    /// The triangles, three vertex indices each.
    #[inline]
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }

    /// Number of triangles.
    #[inline]
    pub fn len(&self) -> usize {
        self.triangles.len()
    }

    /// True when the mesh has no triangle.
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.triangles.is_empty()
    }

    /// The three corners of triangle `i`.
    #[inline]
    pub fn triangle(&self, i: usize) -> [Vec3; 3] {
        let [a, b, c] = self.triangles[i];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// The box of triangle `i`.
    #[inline]
    pub fn triangle_bounds(&self, i: usize) -> Aabb {
        Aabb::of_triangle(&self.triangle(i))
    }

    /// The box of every vertex that a triangle uses.
    pub fn bounds(&self) -> Aabb {
        (0..self.len()).fold(Aabb::EMPTY, |b, i| b.union(self.triangle_bounds(i)))
    }

    /// Replace the vertex positions (one animation frame) keeping the
    /// topology: the count must match and every coordinate be finite.
    pub fn set_positions(&mut self, positions: &[Vec3]) -> Result<(), Error> {
        if positions.len() != self.positions.len() {
            return Err(Error::Geometry(format!(
                "{} new positions for a mesh of {} vertices",
                positions.len(),
                self.positions.len()
            )));
        }
        check_positions(positions)?;
        self.positions.copy_from_slice(positions);
        Ok(())
    }

    /// Mutable access to positions for code that keeps them finite; checked
    /// again by the closure's result.
    pub fn update_positions(&mut self, f: impl FnOnce(&mut [Vec3])) -> Result<(), Error> {
        f(&mut self.positions);
        check_positions(&self.positions)
    }

    /// The positions to write in place, for crate code that keeps them
    /// finite itself (the animation passes check every vertex they write).
    pub(crate) fn positions_mut(&mut self) -> &mut [Vec3] {
        &mut self.positions
    }

    /// Take the mesh apart.
    pub fn into_parts(self) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        (self.positions, self.triangles)
    }

    /// All `meshes` in one, in order: the triangles of `meshes[0]` first,
    /// then those of `meshes[1]` (their vertex indices moved past the
    /// vertices before them), and so on. Fails when the sum has more
    /// vertices than a `u32` index reaches or more triangles than
    /// [`MAX_TRIANGLES`].
    ///
    /// ```
    /// use kdray::{Mesh, Vec3};
    /// let one = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]])?;
    /// let two = Mesh::concat(&[&one, &one.transformed(1.0, Vec3::Z)?])?;
    /// assert_eq!(two.triangles(), &[[0, 1, 2], [3, 4, 5]]);
    /// # Ok::<(), kdray::Error>(())
    /// ```
    pub fn concat(meshes: &[&Mesh]) -> Result<Mesh, Error> {
        let vertices: usize = meshes.iter().map(|m| m.positions.len()).sum();
        let triangles: usize = meshes.iter().map(|m| m.len()).sum();
        if vertices > u32::MAX as usize {
            return Err(Error::Geometry(format!(
                "{vertices} vertices, more than a u32 index reaches"
            )));
        }
        if triangles > MAX_TRIANGLES {
            return Err(Error::Geometry(format!(
                "{triangles} triangles, more than the {MAX_TRIANGLES} a mesh may hold"
            )));
        }
        let mut out = Mesh {
            positions: Vec::with_capacity(vertices),
            triangles: Vec::with_capacity(triangles),
        };
        for m in meshes {
            // Fits: the total was checked above.
            let base = out.positions.len() as u32;
            out.positions.extend_from_slice(&m.positions);
            out.triangles
                .extend(m.triangles.iter().map(|t| t.map(|v| v + base)));
        }
        Ok(out)
    }

    /// The mesh scaled by `scale` about the origin, then moved by `offset`.
    /// Fails if that makes a coordinate infinite.
    pub fn transformed(&self, scale: f32, offset: Vec3) -> Result<Mesh, Error> {
        let positions: Vec<Vec3> = self.positions.iter().map(|&p| p * scale + offset).collect();
        check_positions(&positions)?;
        Ok(Mesh {
            positions,
            triangles: self.triangles.clone(),
        })
    }
}

fn check_positions(positions: &[Vec3]) -> Result<(), Error> {
    match positions.iter().position(|p| !p.is_finite()) {
        Some(i) => Err(Error::NonFiniteVertex {
            vertex: i,
            position: positions[i].to_array(),
        }),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_input_by_name() {
        let e = Mesh::new(vec![Vec3::ZERO, Vec3::new(f32::NAN, 0.0, 0.0)], vec![]).unwrap_err();
        assert!(matches!(e, Error::NonFiniteVertex { vertex: 1, .. }), "{e}");
        let e = Mesh::new(vec![Vec3::ZERO; 3], vec![[0, 1, 2], [0, 3, 1]]).unwrap_err();
        assert!(
            matches!(
                e,
                Error::IndexOutOfRange {
                    triangle: 1,
                    index: 3,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("triangle 1"));
        let m = Mesh::new(vec![], vec![]).unwrap();
        assert!(m.is_empty() && m.bounds().is_empty());
    }

    #[test]
    fn concat_renumbers_and_transformed_checks() {
        let a = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
        let b = a.transformed(2.0, Vec3::Z).unwrap();
        assert_eq!(b.positions()[1], Vec3::new(2.0, 0.0, 1.0));
        let ab = Mesh::concat(&[&a, &Mesh::default(), &b]).unwrap();
        assert_eq!(ab.triangles(), &[[0, 1, 2], [3, 4, 5]]);
        assert_eq!(ab.triangle(1), b.triangle(0));
        assert!(Mesh::concat(&[]).unwrap().is_empty());
        let e = a.transformed(f32::MAX, Vec3::splat(f32::MAX)).unwrap_err();
        assert!(matches!(e, Error::NonFiniteVertex { vertex: 1, .. }), "{e}");
    }
}
