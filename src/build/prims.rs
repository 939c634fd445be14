//! Primitive boxes as an array of structures: each box is its lower and
//! upper corner as two SIMD vectors (32 bytes, 16-aligned), so a pass that
//! reads a primitive's box loads one half cache line instead of touching six
//! arrays.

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
    /// Number of primitives.
    #[inline]
    pub(super) fn len(&self) -> usize {
        self.boxes.len()
    }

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

/// What a build reads of its primitives: their boxes, and for a mesh its
/// triangles (a reference whose box straddles a split then goes only to
/// the children its triangle reaches, see
/// [`straddler_sides`](crate::geometry::straddler_sides)).
#[derive(Clone, Copy, Debug)]
pub(super) struct Input<'a> {
    /// Every primitive's box.
    pub boxes: &'a PrimBoxes,
    /// The triangles, for a mesh.
    pub tris: Option<&'a [[Vec3; 3]]>,
}
