//! Vertex and index data as an engine holds it, borrowed: packed points of
//! any vector type that converts to [`Vec3`] (glam's, `[f32; 3]`, and with
//! the `mint` feature nalgebra's, cgmath's or any mint type), or a strided
//! view of an interleaved vertex buffer; indices as triangles, or flat
//! `u32` or `u16` lists. [`Mesh::from_buffers`] reads them into a mesh with
//! the checks of [`Mesh::new`], and [`Mesh::set_positions_from`] moves an
//! existing mesh's vertices from them each frame without allocating.
//!
//! ```
//! use kdray::geometry::{Indices, Strided};
//! use kdray::Mesh;
//! // Position, normal and texture coordinates: eight floats a vertex.
//! let mut buffer = vec![
//!     0.0, 0.0, 0.0,  0.0, 0.0, 1.0,  0.0, 0.0,
//!     1.0, 0.0, 0.0,  0.0, 0.0, 1.0,  1.0, 0.0,
//!     0.0, 1.0, 0.0,  0.0, 0.0, 1.0,  0.0, 1.0f32,
//! ];
//! let indices = [0u16, 1, 2];
//! let mut mesh = Mesh::from_buffers(
//!     &Strided::floats(&buffer, 0, 8, 3)?,
//!     Indices::FlatU16(&indices),
//! )?;
//! // A frame: the engine moves its vertices, the mesh follows (no allocation).
//! buffer[8] = 2.0;
//! mesh.set_positions_from(&Strided::floats(&buffer, 0, 8, 3)?)?;
//! assert_eq!(mesh.positions()[1].x, 2.0);
//! # Ok::<(), kdray::Error>(())
//! ```

use glam::Vec3;

use super::Mesh;
use crate::Error;

/// Vertex positions that a mesh can be read from: a count and the position
/// of each vertex.
pub trait VertexPositions {
    /// How many vertices there are.
    fn len(&self) -> usize;

    /// True when there is none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The position of vertex `i` (`i < len()`).
    fn position(&self, i: usize) -> Vec3;
}

/// Packed points of any type that converts to [`Vec3`].
impl<P: Copy + Into<Vec3>> VertexPositions for [P] {
    #[inline]
    fn len(&self) -> usize {
        <[P]>::len(self)
    }

    #[inline]
    fn position(&self, i: usize) -> Vec3 {
        self[i].into()
    }
}

/// Positions inside an interleaved buffer: `count` points of three `f32`,
/// the first at `offset`, one every `stride`, both counted in floats
/// ([`Strided::floats`]) or in bytes ([`Strided::bytes`], native byte
/// order).
#[derive(Clone, Copy, Debug)]
pub struct Strided<'a> {
    data: Data<'a>,
    offset: usize,
    stride: usize,
    count: usize,
}

#[derive(Clone, Copy, Debug)]
enum Data<'a> {
    Floats(&'a [f32]),
    Bytes(&'a [u8]),
}

impl<'a> Strided<'a> {
    /// Positions in a float buffer: vertex `i` is `data[offset + i * stride
    /// ..][..3]`. Fails when `stride` is less than 3 or the buffer is too
    /// short for `count` vertices.
    pub fn floats(
        data: &'a [f32],
        offset: usize,
        stride: usize,
        count: usize,
    ) -> Result<Strided<'a>, Error> {
        Strided::new(Data::Floats(data), data.len(), offset, stride, count)
    }

    /// Positions in a byte buffer (three native-endian `f32` a vertex, at
    /// any alignment): vertex `i` starts at byte `offset + i * stride`.
    /// Fails when `stride` is less than 12 or the buffer is too short for
    /// `count` vertices.
    pub fn bytes(
        data: &'a [u8],
        offset: usize,
        stride: usize,
        count: usize,
    ) -> Result<Strided<'a>, Error> {
        Strided::new(Data::Bytes(data), data.len(), offset, stride, count)
    }

    /// The view, checked: `count` positions of three floats (12 bytes), one
    /// every `stride` units from `offset`, fit the `len` units of `data`.
    fn new(
        data: Data<'a>,
        len: usize,
        offset: usize,
        stride: usize,
        count: usize,
    ) -> Result<Strided<'a>, Error> {
        let (size, unit) = match data {
            Data::Floats(_) => (3, "floats"),
            Data::Bytes(_) => (12, "bytes"),
        };
        if stride < size {
            return Err(Error::Geometry(format!(
                "a stride of {stride} {unit} is less than a position's {size}"
            )));
        }
        let end = count
            .checked_sub(1)
            .map(|last| {
                last.checked_mul(stride)
                    .and_then(|s| s.checked_add(offset))
                    .and_then(|s| s.checked_add(size))
            })
            .unwrap_or(Some(0));
        if end.is_none_or(|end| end > len) {
            return Err(Error::Geometry(format!(
                "{count} positions from {unit} {offset} every {stride} {unit} need more than the buffer's {len} {unit}"
            )));
        }
        Ok(Strided {
            data,
            offset,
            stride,
            count,
        })
    }
}

impl VertexPositions for Strided<'_> {
    #[inline]
    fn len(&self) -> usize {
        self.count
    }

    #[inline]
    fn position(&self, i: usize) -> Vec3 {
        let at = self.offset + i * self.stride;
        match self.data {
            Data::Floats(f) => Vec3::new(f[at], f[at + 1], f[at + 2]),
            Data::Bytes(b) => {
                let f = |k: usize| {
                    let k = at + 4 * k;
                    f32::from_ne_bytes([b[k], b[k + 1], b[k + 2], b[k + 3]])
                };
                Vec3::new(f(0), f(1), f(2))
            }
        }
    }
}

/// The triangles of a mesh as an engine holds them.
#[derive(Clone, Copy, Debug)]
pub enum Indices<'a> {
    /// Three vertex indices a triangle.
    Triangles(&'a [[u32; 3]]),
    /// A flat list, three a triangle (its length a multiple of 3).
    Flat(&'a [u32]),
    /// A flat list of 16-bit indices, three a triangle.
    FlatU16(&'a [u16]),
}

impl Indices<'_> {
    /// The triangles, checked for a whole number of them (not yet for
    /// range: [`Mesh::new`] does that).
    fn to_triangles(self) -> Result<Vec<[u32; 3]>, Error> {
        let whole = |len: usize| {
            if len.is_multiple_of(3) {
                Ok(())
            } else {
                Err(Error::Geometry(format!(
                    "{len} indices are not a whole number of triangles"
                )))
            }
        };
        Ok(match self {
            Indices::Triangles(t) => t.to_vec(),
            Indices::Flat(f) => {
                whole(f.len())?;
                f.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect()
            }
            Indices::FlatU16(f) => {
                whole(f.len())?;
                f.chunks_exact(3)
                    .map(|t| [t[0].into(), t[1].into(), t[2].into()])
                    .collect()
            }
        })
    }
}

impl Mesh {
    /// A mesh read from an engine's buffers: its positions and its
    /// triangles, checked as [`Mesh::new`] checks them (the first
    /// non-finite vertex, the first index out of range, a partial
    /// triangle, by name). Reads each buffer once; the mesh owns copies.
    pub fn from_buffers<V: VertexPositions + ?Sized>(
        positions: &V,
        indices: Indices<'_>,
    ) -> Result<Mesh, Error> {
        let points = (0..positions.len())
            .map(|i| positions.position(i))
            .collect();
        Mesh::new(points, indices.to_triangles()?)
    }

    /// Move the vertices to `positions` (one frame of an engine's
    /// animation), keeping the topology, with no allocation. Fails,
    /// changing nothing, when the count differs from the mesh's or a
    /// coordinate is not finite.
    pub fn set_positions_from<V: VertexPositions + ?Sized>(
        &mut self,
        positions: &V,
    ) -> Result<(), Error> {
        let n = self.positions().len();
        if positions.len() != n {
            return Err(Error::Geometry(format!(
                "{} new positions for a mesh of {n} vertices",
                positions.len()
            )));
        }
        if let Some(i) = (0..n).find(|&i| !positions.position(i).is_finite()) {
            return Err(Error::NonFiniteVertex {
                vertex: i,
                position: positions.position(i).to_array(),
            });
        }
        self.update_positions(|p| {
            for (i, q) in p.iter_mut().enumerate() {
                *q = positions.position(i);
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_read_what_they_say_and_refuse_what_does_not_fit() {
        let floats = [9.0, 1.0, 2.0, 3.0, 7.0, 5.0, 6.0, 7.0, 8.0f32];
        let v = Strided::floats(&floats, 1, 4, 2).unwrap();
        assert_eq!(
            (v.position(0), v.position(1)),
            (Vec3::new(1.0, 2.0, 3.0), Vec3::new(5.0, 6.0, 7.0))
        );
        let bytes: Vec<u8> = floats.iter().flat_map(|f| f.to_ne_bytes()).collect();
        let b = Strided::bytes(&bytes, 4, 16, 2).unwrap();
        assert_eq!(b.position(1), v.position(1));
        assert!(Strided::floats(&floats, 1, 2, 2).is_err(), "stride below 3");
        assert!(Strided::floats(&floats, 1, 4, 3).is_err(), "past the end");
        assert!(Strided::bytes(&bytes, 21, 16, 2)
            .unwrap_err()
            .to_string()
            .contains("need more"));
        assert!(
            Strided::bytes(&bytes, 0, usize::MAX, 2).is_err(),
            "overflow"
        );
        assert_eq!(Strided::floats(&[], 0, 3, 0).unwrap().len(), 0);
    }

    #[test]
    fn buffers_make_the_mesh_new_makes() {
        let points = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0f32]];
        let want = Mesh::new(points.iter().map(|&p| p.into()).collect(), vec![[0, 1, 2]]).unwrap();
        for indices in [
            Indices::Triangles(&[[0, 1, 2]]),
            Indices::Flat(&[0, 1, 2]),
            Indices::FlatU16(&[0, 1, 2]),
        ] {
            assert_eq!(Mesh::from_buffers(&points[..], indices).unwrap(), want);
        }
        assert!(Mesh::from_buffers(&points[..], Indices::Flat(&[0, 1])).is_err());
        let e = Mesh::from_buffers(&points[..], Indices::Flat(&[0, 1, 3])).unwrap_err();
        assert!(matches!(e, Error::IndexOutOfRange { index: 3, .. }), "{e}");
        let bad = [[0.0, f32::NAN, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0f32]];
        let mut mesh = want.clone();
        let e = mesh.set_positions_from(&bad[..]).unwrap_err();
        assert!(matches!(e, Error::NonFiniteVertex { vertex: 0, .. }), "{e}");
        assert_eq!(mesh, want, "a failed update changes nothing");
        assert!(mesh.set_positions_from(&points[..2]).is_err());
        let moved = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0f32]];
        mesh.set_positions_from(&moved[..]).unwrap();
        assert_eq!(mesh.triangle(0)[2], Vec3::new(0.0, 1.0, 1.0));
    }
}
