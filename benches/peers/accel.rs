//! What every library under test offers the bench: [`Library`] builds an
//! [`Accel`], which answers closest-hit and any-hit queries as [`PrimHit`]s.

use kdray::{Mesh, Ray};

/// A closest hit in mesh order: triangle index and distance along the ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct PrimHit {
    pub(crate) prim: u32,
    pub(crate) t: f32,
}

/// What every library answers, on kdray's rays.
pub(crate) trait Accel: Sync {
    /// The closest hit in `(ray.t_min, ray.t_max)`.
    fn intersect(&self, ray: &Ray) -> Option<PrimHit>;
    /// Any hit in `(ray.t_min, ray.t_max)`.
    fn occluded(&self, ray: &Ray) -> bool;
}

/// A library under test: how it builds.
pub(crate) trait Library {
    type Accel: Accel;
    /// The row label.
    fn label(&self) -> String;
    /// Build over `mesh` at `threads` threads.
    fn build(&mut self, mesh: &Mesh, threads: usize) -> Self::Accel;
}
