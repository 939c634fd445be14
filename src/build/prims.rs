//! Where the passes read each primitive's box: a mesh's triangles, each
//! box made from its triangle as it is read (three loads and four
//! min/max), or the boxes of other primitives stored as an array of
//! structures, each its lower and upper corner as two SIMD vectors (32
//! bytes, 16-aligned).
//!
//! A mesh keeps no box array: the passes that read a box through the
//! index list read the triangle anyway (the splitting pass, to send a
//! straddler only where its triangle reaches) or cost about as much
//! reading it (36 bytes against 32), and the array was 32 of the 116 bytes
//! a triangle of a first build's peak on bunny-1M at two threads.

use glam::{Vec3, Vec3A};

use crate::geometry::Aabb;

/// How many references ahead the binning and splitting passes ask for the
/// box they will read (through the index list, where the hardware
/// prefetcher cannot guess it): 24 took 5% off a one- and a two-thread
/// bunny-1M build against none, 8 half as much, 64 no more.
pub(super) const PREFETCH_AHEAD: usize = 24;

/// One primitive's box: corners as SIMD lanes (the fourth lane unused).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub(super) struct PrimBox {
    /// The lower corner.
    pub(super) lo: Vec3A,
    /// The upper corner.
    pub(super) hi: Vec3A,
}

impl Default for PrimBox {
    fn default() -> Self {
        PrimBox::from(Aabb::EMPTY)
    }
}

impl From<Aabb> for PrimBox {
    #[inline]
    fn from(b: Aabb) -> PrimBox {
        PrimBox {
            lo: b.min.into(),
            hi: b.max.into(),
        }
    }
}

impl PrimBox {
    /// The box of a triangle: for finite corners the bounds of
    /// [`Aabb::of_triangle`], with the unused lanes unspecified.
    #[inline(always)]
    pub(super) fn of_triangle(t: &[Vec3; 3]) -> PrimBox {
        let (lo, hi) = kdray_runtime::triangle_bounds(t);
        PrimBox { lo, hi }
    }

    /// The box as an [`Aabb`].
    #[inline]
    pub(super) fn aabb(&self) -> Aabb {
        Aabb::new(self.lo.into(), self.hi.into())
    }

    /// True when the box holds no point (a primitive that is never hit,
    /// and never referenced).
    #[inline]
    pub(super) fn is_empty(&self) -> bool {
        self.lo.cmpgt(self.hi).any()
    }

    /// The common part of this box and `cell`.
    #[inline]
    pub(super) fn clip(&self, cell: &PrimBox) -> PrimBox {
        PrimBox {
            lo: self.lo.max(cell.lo),
            hi: self.hi.min(cell.hi),
        }
    }

    /// The smallest box holding both.
    #[inline]
    pub(super) fn union(&self, other: &PrimBox) -> PrimBox {
        PrimBox {
            lo: self.lo.min(other.lo),
            hi: self.hi.max(other.hi),
        }
    }
}

/// The boxes of all primitives, in primitive order.
#[derive(Clone, Debug, Default)]
pub(super) struct PrimBoxes {
    boxes: Vec<PrimBox>,
}

impl PrimBoxes {
    /// Resize to `n` boxes (keeping capacity, so a rebuild of the same size
    /// allocates nothing).
    pub(super) fn resize(&mut self, n: usize) {
        self.boxes.resize(n, PrimBox::default());
    }

    /// The boxes.
    #[inline]
    pub(super) fn as_slice(&self) -> &[PrimBox] {
        &self.boxes
    }

    /// The boxes, to fill.
    #[inline]
    pub(super) fn as_mut_slice(&mut self) -> &mut [PrimBox] {
        &mut self.boxes
    }

    /// The box of primitive `i`.
    #[inline]
    #[cfg(test)]
    pub(super) fn get(&self, i: usize) -> &PrimBox {
        &self.boxes[i]
    }

    /// Fill the boxes from a bounds function, serially; returns the union.
    pub(super) fn fill(&mut self, n: usize, mut bounds: impl FnMut(usize) -> Aabb) -> Aabb {
        self.resize(n);
        let mut scene = Aabb::EMPTY;
        for (i, slot) in self.boxes.iter_mut().enumerate() {
            let b = bounds(i);
            *slot = PrimBox::from(b);
            if !b.is_empty() {
                scene = scene.union(b);
            }
        }
        scene
    }
}

/// Every primitive's box, as the passes read them: made from a mesh's
/// triangles, or stored.
#[derive(Clone, Copy, Debug)]
pub(super) enum Boxes<'a> {
    /// A mesh's triangles: each box is its triangle's
    /// ([`PrimBox::of_triangle`]).
    Triangles(&'a [[Vec3; 3]]),
    /// Stored boxes (primitives of other kinds).
    Stored(&'a [PrimBox]),
}

impl Boxes<'_> {
    /// Number of primitives.
    #[inline]
    pub(super) fn len(&self) -> usize {
        match self {
            Boxes::Triangles(t) => t.len(),
            Boxes::Stored(b) => b.len(),
        }
    }

    /// The box of primitive `i`.
    #[inline(always)]
    pub(super) fn get(&self, i: usize) -> PrimBox {
        with_source!(*self, |b| BoxSource::get(b, i))
    }
}

/// A box source a hot pass is compiled for, one copy for each (the
/// [`Boxes`] it was given decides which runs, once a call): its loop then
/// has no branch on where the boxes are.
pub(super) trait BoxSource: Copy {
    /// The box of primitive `i`.
    fn get(self, i: usize) -> PrimBox;
    /// Ask for primitive `i`'s box to be brought into cache.
    fn prefetch(self, i: usize);
}

impl BoxSource for &[[Vec3; 3]] {
    #[inline(always)]
    fn get(self, i: usize) -> PrimBox {
        PrimBox::of_triangle(&self[i])
    }
    #[inline(always)]
    fn prefetch(self, i: usize) {
        kdray_runtime::prefetch(&self[i]);
    }
}

impl BoxSource for &[PrimBox] {
    #[inline(always)]
    fn get(self, i: usize) -> PrimBox {
        self[i]
    }
    #[inline(always)]
    fn prefetch(self, i: usize) {
        kdray_runtime::prefetch(&self[i]);
    }
}

/// `$body` with `$b` the [`BoxSource`] of `$boxes` (a [`Boxes`]): compiled
/// once for triangles and once for stored boxes.
macro_rules! with_source {
    ($boxes:expr, |$b:ident| $body:expr) => {
        match $boxes {
            $crate::build::prims::Boxes::Triangles($b) => $body,
            $crate::build::prims::Boxes::Stored($b) => $body,
        }
    };
}
pub(super) use with_source;

/// What a build reads of its primitives: their boxes, and for a mesh its
/// triangles (a reference whose box straddles a split then goes only to
/// the children its triangle reaches, see
/// [`straddler_sides`](crate::geometry::straddler_sides)).
#[derive(Clone, Copy, Debug)]
pub(super) struct Input<'a> {
    /// Every primitive's box (a mesh's made from its triangles).
    pub boxes: Boxes<'a>,
}

impl<'a> Input<'a> {
    /// A mesh's input: its triangles, which are its boxes too.
    pub(super) fn triangles(tris: &'a [[Vec3; 3]]) -> Input<'a> {
        Input {
            boxes: Boxes::Triangles(tris),
        }
    }

    /// The input of primitives with stored boxes.
    pub(super) fn stored(boxes: &'a PrimBoxes) -> Input<'a> {
        Input {
            boxes: Boxes::Stored(boxes.as_slice()),
        }
    }

    /// The triangles, for a mesh.
    #[inline(always)]
    pub(super) fn tris(&self) -> Option<&'a [[Vec3; 3]]> {
        match self.boxes {
            Boxes::Triangles(t) => Some(t),
            Boxes::Stored(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    /// A triangle's box as the passes read it is the box the stored
    /// boxes held for it, lane for lane (`Aabb::of_triangle`), on corners
    /// of every sign and scale, with ties and zeros of both signs; and the
    /// scene box found as a mesh's triangles are copied is the union of
    /// those boxes.
    #[test]
    fn triangle_boxes_are_the_stored_boxes() {
        let mut rng = Rng::new(11);
        let mut coord = || {
            let v = [0.0, -0.0, 1.0, -1.0, 3.5e-39, -2.5e30, 7.25][rng.below(7)];
            v * (1 + rng.below(3)) as f32
        };
        let tris: Vec<[Vec3; 3]> = (0..5000)
            .map(|_| std::array::from_fn(|_| Vec3::new(coord(), coord(), coord())))
            .collect();
        let mut scene = Aabb::EMPTY;
        for t in &tris {
            let (made, stored) = (PrimBox::of_triangle(t), PrimBox::from(Aabb::of_triangle(t)));
            for a in 0..3 {
                assert_eq!(made.lo[a].to_bits(), stored.lo[a].to_bits(), "{t:?}");
                assert_eq!(made.hi[a].to_bits(), stored.hi[a].to_bits(), "{t:?}");
            }
            assert!(!made.is_empty());
            scene = scene.union(Aabb::of_triangle(t));
        }
        let positions: Vec<Vec3> = tris.iter().flatten().copied().collect();
        let indices = (0..tris.len() as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]);
        let mesh = crate::Mesh::new(positions, indices.collect()).unwrap();
        let mut copied = vec![[Vec3::ZERO; 3]; tris.len()];
        assert_eq!(crate::build::copy_triangles(&mesh, 0, &mut copied), scene);
        assert_eq!(copied, tris);
        assert_eq!(crate::build::copy_triangles(&mesh, 0, &mut []), Aabb::EMPTY);
    }
}
