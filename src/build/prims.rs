//! Primitive boxes as structure-of-arrays: six `f32` arrays, so the binning
//! and splitting passes stream exactly the coordinates they read.

use crate::geometry::Aabb;

/// The boxes of all primitives, one array per coordinate.
#[derive(Clone, Debug, Default)]
pub(super) struct PrimBoxes {
    /// Lower corners, per axis.
    pub min: [Vec<f32>; 3],
    /// Upper corners, per axis.
    pub max: [Vec<f32>; 3],
}

impl PrimBoxes {
    /// Number of primitives.
    #[inline]
    pub(super) fn len(&self) -> usize {
        self.min[0].len()
    }

    /// Resize every array to `n` (keeping capacity, so a rebuild of the same
    /// size allocates nothing).
    pub(super) fn resize(&mut self, n: usize) {
        for a in self.min.iter_mut().chain(self.max.iter_mut()) {
            a.resize(n, 0.0);
        }
    }

    /// The box of primitive `i`.
    #[inline]
    pub(super) fn get(&self, i: usize) -> Aabb {
        Aabb::new(
            glam::Vec3::new(self.min[0][i], self.min[1][i], self.min[2][i]),
            glam::Vec3::new(self.max[0][i], self.max[1][i], self.max[2][i]),
        )
    }

    /// Store the box of primitive `i`.
    #[inline]
    pub(super) fn set(&mut self, i: usize, b: Aabb) {
        for a in 0..3 {
            self.min[a][i] = b.min[a];
            self.max[a][i] = b.max[a];
        }
    }

    /// Fill the boxes from a bounds function, serially; returns the union.
    pub(super) fn fill(&mut self, n: usize, mut bounds: impl FnMut(usize) -> Aabb) -> Aabb {
        self.resize(n);
        let mut scene = Aabb::EMPTY;
        for i in 0..n {
            let b = bounds(i);
            self.set(i, b);
            scene = scene.union(b);
        }
        scene
    }
}
