//! A crowd: `count` rigid copies of one model, each walking its own smooth
//! closed path on the ground plane (`y = 0`, `+y` up), deterministic from a
//! seed.
//!
//! The copies stand on a square grid of cells over `[-radius, radius]` in
//! `x` and `z`, one copy a cell. Each walks a Lissajous loop about its
//! cell's centre (an ellipse or a figure eight, chosen by the seed) with its
//! own phase, speed and direction, turns to face the way it walks (the
//! model's `+z` is its forward), and bobs up and down a little as it steps.
//! When the cell is wide enough for the model's footprint the loop stays
//! inside the cell, so copies never overlap: the paper (section 5) found a
//! top-level tree over overlapping objects much slower. In a crowded area
//! (cells narrower than the model) every copy still walks a loop a tenth of
//! its cell wide, and neighbours overlap.
//!
//! A frame is a time in seconds: [`Crowd::transforms_at`] gives every copy's
//! rigid transform (object to world), for a two-level structure
//! ([`Instances`](super::instance::Instances)); [`Crowd::flatten_at`] writes
//! the whole crowd as one world-space mesh, for a tree over all triangles.
//! Copy `i`'s triangle `j` is triangle `i * model.len() + j` of the
//! flattened mesh, the same number the two-level structure reports.
//!
//! ```
//! use kdray::{generate, scene::crowd::Crowd, Mesh};
//! let mut crowd = Crowd::new(generate::cube(), 9, 10.0, 7)?;
//! let mut transforms = Vec::new();
//! let mut mesh = Mesh::default();
//! for frame in 0..3 {
//!     let time = frame as f32 / 24.0;
//!     crowd.transforms_at(time, &mut transforms)?; // no allocation after frame 0
//!     crowd.flatten_at(time, &mut mesh)?;
//!     assert_eq!((transforms.len(), mesh.len()), (9, 9 * 12));
//! }
//! crowd = crowd.with_bob(0.0)?; // feet stay on the ground
//! # Ok::<(), kdray::Error>(())
//! ```

use std::f32::consts::{FRAC_PI_2, TAU};

use glam::{Affine3A, Mat3, Vec3};

use super::animation::Animation;
use crate::geometry::{Mesh, MAX_TRIANGLES};
use crate::rng::Rng;
use crate::Error;

/// How high a copy bobs by default, as a fraction of the model's height.
pub const DEFAULT_BOB: f32 = 0.04;

/// The narrowest loop, as a fraction of the cell, so that every copy moves
/// even in a crowded area.
const MIN_LOOP: f32 = 0.1;

/// Rigid copies of one model walking their own paths (see the module docs).
#[derive(Clone, Debug)]
pub struct Crowd {
    model: Mesh,
    /// The model point that walks the path: the centre of its box in `x`
    /// and `z`, its lowest point in `y` (so it stands on the ground).
    anchor: Vec3,
    /// Bob height as a fraction of the model's height.
    bob: f32,
    height: f32,
    walkers: Vec<Walker>,
}

/// One copy's path: `x = home.x + amp_x sin(p a + shift)`,
/// `z = home.z + amp_z sin(q a)`, with `a = omega t + phase`.
#[derive(Clone, Copy, Debug)]
struct Walker {
    home: Vec3,
    amp_x: f32,
    amp_z: f32,
    p: f32,
    q: f32,
    shift: f32,
    omega: f32,
    phase: f32,
}

impl Crowd {
    /// `count` copies of `model` over the square `[-radius, radius]` in `x`
    /// and `z`, their paths drawn from `seed`.
    ///
    /// Fails with [`Error::Geometry`] for a model without triangles, and with
    /// [`Error::Config`] for a count of 0, a count whose flattened mesh would
    /// exceed [`MAX_TRIANGLES`] or `u32` vertex indices, or a radius that is
    /// not finite and positive.
    pub fn new(model: Mesh, count: usize, radius: f32, seed: u64) -> Result<Crowd, Error> {
        if model.is_empty() {
            return Err(Error::Geometry("a crowd's model has no triangle".into()));
        }
        let config = |field, message: String| Err(Error::Config { field, message });
        if count == 0 {
            return config("count", "a crowd needs at least one copy".into());
        }
        let triangles = count.checked_mul(model.len());
        let vertices = count.checked_mul(model.positions().len());
        if triangles.is_none_or(|t| t > MAX_TRIANGLES)
            || vertices.is_none_or(|v| v > u32::MAX as usize)
        {
            return config(
                "count",
                format!(
                    "{count} copies of {} triangles and {} vertices do not fit one mesh",
                    model.len(),
                    model.positions().len()
                ),
            );
        }
        if !(radius.is_finite() && radius > 0.0) {
            return config("radius", format!("{radius}: must be finite and positive"));
        }
        let bounds = model.bounds();
        let anchor = Vec3::new(bounds.center().x, bounds.min.y, bounds.center().z);
        // The footprint: how far from the anchor the model reaches in x/z, in
        // any heading (it turns about the vertical through the anchor).
        let footprint = model
            .positions()
            .iter()
            .map(|p| (*p - anchor).with_y(0.0).length())
            .fold(0.0f32, f32::max);

        // Cells: a square grid, rows centred.
        let cols = (count as f64).sqrt().ceil() as usize;
        let rows = count.div_ceil(cols);
        let cell = 2.0 * radius / cols as f32;
        let room = (0.5 * cell - footprint).max(MIN_LOOP * 0.5 * cell);
        let mut rng = Rng::new(seed);
        let walkers = (0..count)
            .map(|i| {
                let (col, row) = (i % cols, i / cols);
                let home = Vec3::new(
                    -radius + (col as f32 + 0.5) * cell,
                    0.0,
                    (row as f32 + 0.5 - 0.5 * rows as f32) * cell,
                );
                // An ellipse (1:1, a quarter turn apart) or a figure eight.
                let (p, q, shift) = match rng.below(3) {
                    0 => (1.0, 1.0, FRAC_PI_2),
                    1 => (1.0, 2.0, 0.0),
                    _ => (2.0, 1.0, 0.0),
                };
                // One loop in 5 to 12 seconds, either way round.
                let turn = if rng.below(2) == 0 { 1.0 } else { -1.0 };
                Walker {
                    home,
                    amp_x: room * rng.range(0.6, 1.0),
                    amp_z: room * rng.range(0.6, 1.0),
                    p,
                    q,
                    shift,
                    omega: turn * TAU / rng.range(5.0, 12.0),
                    phase: rng.range(0.0, TAU),
                }
            })
            .collect();
        Ok(Crowd {
            anchor,
            bob: DEFAULT_BOB,
            height: bounds.extent().y,
            walkers,
            model,
        })
    }

    /// The same crowd bobbing `fraction` of the model's height as it steps
    /// (default [`DEFAULT_BOB`]; 0 keeps it on the ground). Fails with
    /// [`Error::Config`] unless `fraction` is finite and not negative.
    pub fn with_bob(mut self, fraction: f32) -> Result<Crowd, Error> {
        if !(fraction.is_finite() && fraction >= 0.0) {
            return Err(Error::Config {
                field: "bob",
                message: format!("{fraction}: must be finite and not negative"),
            });
        }
        self.bob = fraction;
        Ok(self)
    }

    /// The model every copy is of.
    pub fn model(&self) -> &Mesh {
        &self.model
    }

    /// How many copies there are.
    pub fn len(&self) -> usize {
        self.walkers.len()
    }

    /// Always false: a crowd has at least one copy.
    pub fn is_empty(&self) -> bool {
        self.walkers.is_empty()
    }

    /// Copy `index`'s transform (model to world) at `time` seconds: a turn
    /// about the vertical axis and a translation, so its linear part is a
    /// rotation. `time` should be finite (see [`Crowd::transforms_at`]).
    pub fn transform_at(&self, index: usize, time: f32) -> Affine3A {
        let w = &self.walkers[index];
        let a = w.omega * time + w.phase;
        let (sx, cx) = (w.p * a + w.shift).sin_cos();
        let (sz, cz) = (w.q * a).sin_cos();
        // Where it is, and the way it walks (the path's tangent; `atan2` of
        // a zero tangent is 0, never NaN).
        let pos = w.home + Vec3::new(w.amp_x * sx, 0.0, w.amp_z * sz);
        let heading = (w.omega * w.amp_x * w.p * cx).atan2(w.omega * w.amp_z * w.q * cz);
        // Two steps a loop side: up and down twice per half loop.
        let bob = self.bob * self.height * 0.5 * (1.0 - (4.0 * a).cos());
        let turn = Mat3::from_rotation_y(heading);
        let translation = pos + Vec3::new(0.0, bob, 0.0) - turn * self.anchor;
        Affine3A::from_mat3_translation(turn, translation)
    }

    /// Every copy's transform at `time` seconds into `out` (cleared first;
    /// after the first frame its buffer is reused, no allocation). Fails
    /// with [`Error::Config`] for a time that is not finite.
    pub fn transforms_at(&self, time: f32, out: &mut Vec<Affine3A>) -> Result<(), Error> {
        check_time(time)?;
        out.clear();
        out.extend((0..self.len()).map(|i| self.transform_at(i, time)));
        Ok(())
    }

    /// The crowd at `time` seconds as one world-space mesh in `mesh`: copy
    /// `i`'s triangle `j` is triangle `i * model.len() + j`, its vertex `k`
    /// is vertex `i * model.positions().len() + k`. A mesh that already
    /// holds this crowd (an earlier frame) only gets new positions; any other
    /// is replaced, reusing its buffers. Fails with [`Error::Config`] for a
    /// time that is not finite and with [`Error::NonFiniteVertex`] if a
    /// coordinate overflows.
    pub fn flatten_at(&self, time: f32, mesh: &mut Mesh) -> Result<(), Error> {
        check_time(time)?;
        let nv = self.model.positions().len();
        let write = |positions: &mut [Vec3]| self.write_positions(time, positions);
        if mesh.positions().len() == self.len() * nv && self.has_topology(mesh) {
            return mesh.update_positions(write);
        }
        let (mut positions, mut triangles) = std::mem::take(mesh).into_parts();
        positions.clear();
        positions.resize(self.len() * nv, Vec3::ZERO);
        write(&mut positions);
        triangles.clear();
        triangles.extend(self.flattened_triangles());
        *mesh = Mesh::new(positions, triangles)?;
        Ok(())
    }

    /// The flattened crowd's vertex positions at `time` seconds into `out`
    /// (one entry per vertex of every copy, copy after copy).
    fn write_positions(&self, time: f32, out: &mut [Vec3]) {
        self.write_positions_range(time, 0, out);
    }

    /// The flattened crowd's positions of vertices `first..first +
    /// out.len()` at `time` seconds: each copy's transform once, for the
    /// part of the copy in the range.
    fn write_positions_range(&self, time: f32, first: usize, out: &mut [Vec3]) {
        let model = self.model.positions();
        let nv = model.len();
        if nv == 0 {
            return;
        }
        let end = first + out.len();
        for i in first / nv..end.div_ceil(nv) {
            let to_world = self.transform_at(i, time);
            let (lo, hi) = ((i * nv).max(first), ((i + 1) * nv).min(end));
            let copy = &mut out[lo - first..hi - first];
            for (p, q) in copy.iter_mut().zip(&model[lo - i * nv..hi - i * nv]) {
                *p = to_world.transform_point3(*q);
            }
        }
    }

    /// The crowd as an [`Animation`] over `seconds` of walking: animation
    /// time 0 to 1 is crowd time 0 to `seconds`. Fails with
    /// [`Error::Config`] for a duration that is not finite.
    pub fn walk(self, seconds: f32) -> Result<CrowdWalk, Error> {
        check_time(seconds)?;
        let mut rest = Mesh::default();
        self.flatten_at(0.0, &mut rest)?;
        Ok(CrowdWalk {
            crowd: self,
            seconds,
            rest,
        })
    }

    /// The triangles of the flattened crowd, copy after copy.
    fn flattened_triangles(&self) -> impl Iterator<Item = [u32; 3]> + '_ {
        let nv = self.model.positions().len() as u32;
        (0..self.len() as u32).flat_map(move |i| {
            self.model
                .triangles()
                .iter()
                .map(move |t| t.map(|v| v + i * nv))
        })
    }

    /// True when `mesh` has the flattened crowd's triangles.
    fn has_topology(&self, mesh: &Mesh) -> bool {
        mesh.len() == self.len() * self.model.len()
            && mesh
                .triangles()
                .iter()
                .copied()
                .eq(self.flattened_triangles())
    }
}

/// A [`Crowd`] walking for a number of seconds, as an [`Animation`] of its
/// flattened mesh ([`Crowd::walk`]): the positions at animation time `t`
/// are [`Crowd::flatten_at`]'s at `t * seconds`, bit for bit.
#[derive(Clone, Debug)]
pub struct CrowdWalk {
    crowd: Crowd,
    seconds: f32,
    rest: Mesh,
}

impl CrowdWalk {
    /// The crowd.
    pub fn crowd(&self) -> &Crowd {
        &self.crowd
    }

    /// The crowd's time, in seconds, at animation time `time` (0 to 1).
    pub fn seconds_at(&self, time: f32) -> f32 {
        time.clamp(0.0, 1.0) * self.seconds
    }
}

impl Animation for CrowdWalk {
    fn rest(&self) -> &Mesh {
        &self.rest
    }

    fn positions_range(&self, time: f32, first: usize, out: &mut [Vec3]) {
        self.crowd
            .write_positions_range(self.seconds_at(time), first, out);
    }
}

fn check_time(time: f32) -> Result<(), Error> {
    if time.is_finite() {
        Ok(())
    } else {
        Err(Error::Config {
            field: "time",
            message: format!("{time}: must be finite"),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate;

    fn crowd(count: usize, radius: f32) -> Crowd {
        Crowd::new(generate::icosphere(1), count, radius, 3).unwrap()
    }

    #[test]
    fn bad_inputs_are_errors_by_name() {
        let field = |r: Result<Crowd, Error>| match r {
            Err(Error::Config { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        let m = generate::cube;
        assert_eq!(field(Crowd::new(m(), 0, 1.0, 0)), "count");
        assert_eq!(field(Crowd::new(m(), usize::MAX / 2, 1.0, 0)), "count");
        assert_eq!(
            field(Crowd::new(m(), MAX_TRIANGLES / 12 + 1, 1.0, 0)),
            "count"
        );
        for r in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            assert_eq!(field(Crowd::new(m(), 4, r, 0)), "radius");
        }
        for b in [-0.1, f32::NAN] {
            assert_eq!(field(crowd(4, 1.0).with_bob(b)), "bob");
        }
        assert!(matches!(
            Crowd::new(Mesh::default(), 4, 1.0, 0),
            Err(Error::Geometry(_))
        ));
        let c = crowd(4, 1.0);
        let mut out = Vec::new();
        assert!(matches!(
            c.transforms_at(f32::NAN, &mut out),
            Err(Error::Config { field: "time", .. })
        ));
        assert!(c.flatten_at(f32::INFINITY, &mut Mesh::default()).is_err());
    }

    #[test]
    fn same_seed_same_crowd() {
        let (a, b) = (crowd(10, 5.0), crowd(10, 5.0));
        let other = Crowd::new(generate::icosphere(1), 10, 5.0, 4).unwrap();
        for i in 0..10 {
            assert_eq!(a.transform_at(i, 1.5), b.transform_at(i, 1.5));
        }
        assert!((0..10).any(|i| a.transform_at(i, 1.5) != other.transform_at(i, 1.5)));
    }

    #[test]
    fn copies_stay_in_their_cells_and_on_the_ground() {
        // Unit icospheres (footprint 1) in cells 4 wide: loops stay inside.
        let c = crowd(16, 8.0);
        let model = c.model().bounds();
        for frame in 0..50 {
            let t = frame as f32 * 0.37;
            let boxes: Vec<_> = (0..c.len())
                .map(|i| {
                    let a = c.transform_at(i, t);
                    crate::Aabb::from_points(
                        &c.model()
                            .positions()
                            .iter()
                            .map(|&p| a.transform_point3(p))
                            .collect::<Vec<_>>(),
                    )
                })
                .collect();
            for (i, b) in boxes.iter().enumerate() {
                assert!(b.min.y >= -1e-4, "copy {i} below ground: {b:?}");
                assert!(b.min.y <= DEFAULT_BOB * model.extent().y + 1e-4);
                for (j, o) in boxes.iter().enumerate().skip(i + 1) {
                    let gap = (b.min.x - o.max.x)
                        .max(o.min.x - b.max.x)
                        .max(b.min.z - o.max.z)
                        .max(o.min.z - b.max.z);
                    assert!(gap > 0.0, "copies {i} and {j} overlap at {t}");
                }
            }
        }
    }

    #[test]
    fn flatten_reuses_the_mesh_and_numbers_by_copy() {
        let c = crowd(5, 3.0);
        let mut mesh = generate::cube();
        c.flatten_at(0.0, &mut mesh).unwrap();
        let (nv, nt) = (c.model().positions().len(), c.model().len());
        assert_eq!((mesh.positions().len(), mesh.len()), (5 * nv, 5 * nt));
        let before = (mesh.positions().as_ptr(), mesh.triangles().as_ptr());
        c.flatten_at(0.5, &mut mesh).unwrap();
        assert_eq!(
            before,
            (mesh.positions().as_ptr(), mesh.triangles().as_ptr())
        );
        let a = c.transform_at(3, 0.5);
        for j in [0, 7, nt - 1] {
            let want = c.model().triangle(j).map(|p| a.transform_point3(p));
            assert_eq!(mesh.triangle(3 * nt + j), want);
        }
    }
}
