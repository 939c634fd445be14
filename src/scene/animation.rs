//! Animation sources: meshes whose vertices move from frame to frame while
//! the topology stays, so that every frame is a new tree built from scratch
//! with no knowledge of the motion (the paper's dynamic scenes, Figure 1
//! and Table 4).
//!
//! - [`Deformer`]: any mesh twisted, waved or exploded; an explosion sends
//!   every triangle off on its own path, so nothing is coherent between
//!   frames.
//! - [`Keyframes`]: meshes of one topology (an OBJ sequence, say),
//!   interpolated linearly so that any number of frames can be asked for.
//!
//! Time runs from 0 (the first frame, the rest pose or the first key) to 1
//! (the last frame). [`frame_time`] maps frame `f` of `n` onto it.
//!
//! ```
//! use kdray::scene::animation::{Animation, Deform, Deformer};
//! use kdray::build::{Builder, BuildConfig};
//! let mut mesh = kdray::generate::icosphere(3);
//! let twist = Deformer::new(&mesh, Deform::Twist { turns: 0.5 })?;
//! let builder = Builder::new(BuildConfig::default());
//! let mut tree = builder.build(&mesh)?;
//! for frame in 0..3 {
//!     twist.animate(kdray::scene::animation::frame_time(frame, 3), &mut mesh)?;
//!     builder.rebuild(&mesh, &mut tree)?; // from scratch, every frame
//!     tree.validate(&mesh)?;
//! }
//! # Ok::<(), kdray::Error>(())
//! ```

use std::f32::consts::TAU;

use glam::{Quat, Vec3};

use crate::geometry::{Aabb, Mesh};
use crate::rng::Rng;
use crate::Error;

/// The time of frame `frame` of `frames`: 0 for the first, 1 for the last
/// (0 when there is only one).
pub fn frame_time(frame: usize, frames: usize) -> f32 {
    if frames <= 1 {
        0.0
    } else {
        frame as f32 / (frames - 1) as f32
    }
}

/// A mesh that moves: a fixed topology and positions at any time in
/// `[0, 1]` (times outside are clamped).
pub trait Animation {
    /// The mesh at rest: its topology is every frame's, its positions are
    /// the first frame's.
    fn rest(&self) -> &Mesh;

    /// Write the positions at `time` of the vertices `first..first +
    /// out.len()` (a range of the rest mesh's vertices) into `out`. Any
    /// range is allowed, and a vertex's position must not depend on the
    /// range it is asked in: [`DynamicScene`](super::dynamic::DynamicScene)
    /// moves a part in chunks on several workers and needs the same bits as
    /// one call over every vertex.
    fn positions_range(&self, time: f32, first: usize, out: &mut [Vec3]);

    /// Write the positions at `time` into `out`, which has as many entries
    /// as the rest mesh has vertices.
    fn positions_at(&self, time: f32, out: &mut [Vec3]) {
        self.positions_range(time, 0, out);
    }

    /// Move `mesh` (of the rest mesh's topology) to `time`. Fails when its
    /// vertex count is not the rest mesh's.
    fn animate(&self, time: f32, mesh: &mut Mesh) -> Result<(), Error> {
        if mesh.positions().len() != self.rest().positions().len()
            || mesh.len() != self.rest().len()
        {
            return Err(Error::Geometry(format!(
                "a mesh of {} vertices and {} triangles cannot take the frames of one \
                 of {} vertices and {} triangles",
                mesh.positions().len(),
                mesh.len(),
                self.rest().positions().len(),
                self.rest().len()
            )));
        }
        mesh.update_positions(|p| self.positions_at(time.clamp(0.0, 1.0), p))
    }
}

/// What a [`Deformer`] does to its mesh. Sizes are relative to the mesh's
/// bounding box, so each works on a model of any scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Deform {
    /// Twist about the vertical (y) axis through the box's centre: the top
    /// turns by `turns` full turns against the bottom at the height of the
    /// motion, back and forth (`sin(2 pi t)`).
    Twist {
        /// Full turns between bottom and top at the extreme (0.5: half a turn).
        turns: f32,
    },
    /// A travelling wave: every vertex moves up and down by up to
    /// `amplitude` times the box's largest side, in waves of `waves` per
    /// box width along x; the wave travels one wavelength over the
    /// animation and swells from rest and back (`sin(pi t)`).
    Wave {
        /// Height of the wave, relative to the box's largest side.
        amplitude: f32,
        /// Waves across the box along x.
        waves: f32,
    },
    /// Every triangle flies off on its own straight path, spinning about
    /// its own axis, and falls: at time 1 the fragments have travelled about
    /// `spread` times the box's size. The mesh is first cut into separate
    /// triangles (three vertices each), which the rest mesh then is.
    Explode {
        /// Flight distance at time 1, relative to the box's half diagonal.
        spread: f32,
        /// Seed of the fragments' paths.
        seed: u64,
    },
}

impl Deform {
    /// The deformer named on the command line (`twist`, `wave` or
    /// `explode`), with its default strength.
    pub fn by_name(name: &str) -> Result<Deform, Error> {
        match name {
            "twist" => Ok(Deform::Twist { turns: 0.5 }),
            "wave" => Ok(Deform::Wave {
                amplitude: 0.08,
                waves: 2.0,
            }),
            "explode" => Ok(Deform::Explode {
                spread: 1.5,
                seed: 1,
            }),
            _ => Err(Error::Config {
                field: "deform",
                message: format!("`{name}` is not one of twist, wave, explode"),
            }),
        }
    }

    fn check(&self) -> Result<(), Error> {
        let bad = |field, what: &str, v: f32| {
            Err(Error::Config {
                field,
                message: format!("{what} {v} is not a finite number"),
            })
        };
        match *self {
            Deform::Twist { turns } if !turns.is_finite() => bad("turns", "twist", turns),
            Deform::Wave { amplitude, .. } if !amplitude.is_finite() => {
                bad("amplitude", "wave amplitude", amplitude)
            }
            Deform::Wave { waves, .. } if !waves.is_finite() => bad("waves", "wave count", waves),
            Deform::Explode { spread, .. } if !spread.is_finite() => {
                bad("spread", "explosion spread", spread)
            }
            _ => Ok(()),
        }
    }
}

/// One fragment of an explosion: its flight and spin.
#[derive(Clone, Copy, Debug)]
struct Fragment {
    centroid: Vec3,
    velocity: Vec3,
    axis: Vec3,
    spin: f32,
}

/// A procedural deformation of a mesh ([`Deform`]): twist, wave or
/// explode, at any time.
#[derive(Clone, Debug)]
pub struct Deformer {
    deform: Deform,
    rest: Mesh,
    bounds: Aabb,
    fragments: Vec<Fragment>,
}

impl Deformer {
    /// A deformer of `mesh`. Fails on a parameter that is not finite.
    pub fn new(mesh: &Mesh, deform: Deform) -> Result<Deformer, Error> {
        deform.check()?;
        let bounds = mesh.bounds();
        let mut fragments = Vec::new();
        let rest = match deform {
            Deform::Explode { spread, seed } => {
                let rest = separate_triangles(mesh)?;
                let mut rng = Rng::new(seed);
                let centre = bounds.center();
                let reach = spread * bounds.extent().length() * 0.5;
                fragments = (0..rest.len())
                    .map(|i| {
                        let [a, b, c] = rest.triangle(i);
                        let centroid = (a + b + c) / 3.0;
                        // Outward from the centre, scattered, at its own speed.
                        let out = (centroid - centre).normalize_or(Vec3::Y);
                        let dir = (out + 0.6 * rng.direction()).normalize_or(out);
                        Fragment {
                            centroid,
                            velocity: dir * reach * rng.range(0.5, 1.5),
                            axis: rng.direction(),
                            spin: rng.range(-2.0, 2.0) * TAU,
                        }
                    })
                    .collect();
                rest
            }
            _ => mesh.clone(),
        };
        Ok(Deformer {
            deform,
            rest,
            bounds,
            fragments,
        })
    }

    /// What it does.
    pub fn deform(&self) -> Deform {
        self.deform
    }
}

impl Animation for Deformer {
    fn rest(&self) -> &Mesh {
        &self.rest
    }

    fn positions_range(&self, time: f32, first: usize, out: &mut [Vec3]) {
        let rest = &self.rest.positions()[first..first + out.len()];
        let (lo, size) = (self.bounds.min, self.bounds.extent());
        let centre = self.bounds.center();
        match self.deform {
            Deform::Twist { turns } => {
                let height = size.y.max(f32::MIN_POSITIVE);
                let amount = turns * TAU * (TAU * time).sin();
                for (o, &p) in out.iter_mut().zip(rest) {
                    let angle = amount * (p.y - lo.y) / height;
                    let (s, c) = angle.sin_cos();
                    let (x, z) = (p.x - centre.x, p.z - centre.z);
                    *o = Vec3::new(centre.x + c * x - s * z, p.y, centre.z + s * x + c * z);
                }
            }
            Deform::Wave { amplitude, waves } => {
                let width = size.x.max(f32::MIN_POSITIVE);
                let height = amplitude * size.max_element() * (0.5 * TAU * time).sin();
                for (o, &p) in out.iter_mut().zip(rest) {
                    let phase = TAU * (waves * (p.x - lo.x) / width - time);
                    *o = p + Vec3::Y * (height * phase.sin());
                }
            }
            Deform::Explode { .. } => {
                // Each fragment (vertices 3k, 3k + 1, 3k + 2): spin about its
                // centroid, fly, fall; one turn per fragment in the range.
                let fall = Vec3::NEG_Y * (0.5 * size.max_element() * time * time);
                let end = first + out.len();
                for k in first / 3..end.div_ceil(3) {
                    let f = &self.fragments[k];
                    let turn = Quat::from_axis_angle(f.axis, f.spin * time);
                    let moved = f.centroid + f.velocity * time + fall;
                    for i in (3 * k).max(first)..(3 * k + 3).min(end) {
                        out[i - first] = moved + turn * (rest[i - first] - f.centroid);
                    }
                }
            }
        }
    }
}

/// The mesh cut into separate triangles: triangle `i` has vertices `3i`,
/// `3i + 1`, `3i + 2`.
fn separate_triangles(mesh: &Mesh) -> Result<Mesh, Error> {
    let positions = (0..mesh.len()).flat_map(|i| mesh.triangle(i)).collect();
    let triangles = (0..mesh.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    Mesh::new(positions, triangles)
}

/// Key meshes of one topology, interpolated linearly: time 0 is the first
/// key, time 1 the last, and the keys are evenly spaced between, so that
/// at a key's time the positions are that key's exactly.
#[derive(Clone, Debug)]
pub struct Keyframes {
    rest: Mesh,
    keys: Vec<Vec<Vec3>>,
}

impl Keyframes {
    /// Keys from meshes that share one topology (the same triangles, hence
    /// vertex count); `names` name them in errors (file paths, say).
    pub fn new(meshes: Vec<Mesh>, names: &[String]) -> Result<Keyframes, Error> {
        let mut meshes = meshes.into_iter();
        let Some(rest) = meshes.next() else {
            return Err(Error::Geometry(
                "an animation needs at least one keyframe".into(),
            ));
        };
        let name = |i: usize| {
            names
                .get(i)
                .cloned()
                .unwrap_or_else(|| format!("keyframe {i}"))
        };
        let mut keys = vec![rest.positions().to_vec()];
        for (i, mesh) in meshes.enumerate() {
            if mesh.positions().len() != rest.positions().len()
                || mesh.triangles() != rest.triangles()
            {
                return Err(Error::Geometry(format!(
                    "{}: {} vertices and {} faces, but {} has {} vertices and {} faces \
                     (keyframes must share one topology)",
                    name(i + 1),
                    mesh.positions().len(),
                    mesh.len(),
                    name(0),
                    rest.positions().len(),
                    rest.len()
                )));
            }
            keys.push(mesh.positions().to_vec());
        }
        Ok(Keyframes { rest, keys })
    }

    /// Every `*.obj` file of `dir`, in name order, as keys. Fails, naming
    /// the file, on one that does not load or whose vertex or face count
    /// differs from the first's.
    #[cfg(feature = "obj")]
    pub fn load_dir(dir: impl AsRef<std::path::Path>) -> Result<Keyframes, Error> {
        let dir = dir.as_ref();
        let io = |source| Error::Io {
            path: dir.to_path_buf(),
            source,
        };
        let mut paths: Vec<_> = std::fs::read_dir(dir)
            .map_err(io)?
            .map(|entry| entry.map(|e| e.path()))
            .collect::<Result<_, _>>()
            .map_err(io)?;
        paths.retain(|p| {
            p.extension().is_some_and(|e| e.eq_ignore_ascii_case("obj")) && p.is_file()
        });
        paths.sort();
        if paths.is_empty() {
            return Err(Error::Parse {
                path: dir.to_path_buf(),
                line: None,
                message: "no .obj keyframes in this folder".into(),
            });
        }
        let meshes = paths
            .iter()
            .map(super::obj::load_mesh)
            .collect::<Result<Vec<_>, _>>()?;
        let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
        Keyframes::new(meshes, &names)
    }

    /// How many keys there are.
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    /// True when there is no key (never: construction needs one).
    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }
}

impl Animation for Keyframes {
    fn rest(&self) -> &Mesh {
        &self.rest
    }

    fn positions_range(&self, time: f32, first: usize, out: &mut [Vec3]) {
        let last = self.keys.len() - 1;
        let s = time.clamp(0.0, 1.0) * last as f32;
        let k = (s.floor() as usize).min(last);
        let f = s - k as f32;
        let range = first..first + out.len();
        if f == 0.0 || k == last {
            out.copy_from_slice(&self.keys[k][range]);
            return;
        }
        let (a, b) = (&self.keys[k][range.clone()], &self.keys[k + 1][range]);
        for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
            *o = a.lerp(b, f);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn every_deform() -> [Deform; 3] {
        ["twist", "wave", "explode"].map(|n| Deform::by_name(n).unwrap())
    }

    #[test]
    fn deformers_keep_counts_and_move() {
        let mesh = crate::generate::icosphere(2);
        for deform in every_deform() {
            let d = Deformer::new(&mesh, deform).unwrap();
            assert_eq!(d.rest().len(), mesh.len(), "{deform:?}");
            let mut frame = d.rest().clone();
            d.animate(0.0, &mut frame).unwrap();
            assert!(
                frame.positions() == d.rest().positions(),
                "{deform:?} at rest"
            );
            d.animate(0.3, &mut frame).unwrap();
            assert_eq!(frame.triangles(), d.rest().triangles());
            assert!(
                frame.positions() != d.rest().positions(),
                "{deform:?} moved"
            );
        }
        let twist = Deformer::new(&mesh, Deform::by_name("twist").unwrap()).unwrap();
        assert_eq!(twist.rest().positions().len(), mesh.positions().len());
    }

    /// Every animation gives the same bits for a vertex whatever range it
    /// is asked in (chunks of any size, not aligned to triangles or copies).
    #[test]
    fn ranges_give_the_bits_of_the_whole() {
        let mesh = crate::generate::icosphere(2);
        let mut animations: Vec<Box<dyn Animation>> = every_deform()
            .into_iter()
            .map(|d| Box::new(Deformer::new(&mesh, d).unwrap()) as Box<dyn Animation>)
            .collect();
        let moved = mesh.transformed(1.5, Vec3::X).unwrap();
        let names = ["a".to_string(), "b".to_string()];
        animations.push(Box::new(
            Keyframes::new(vec![mesh.clone(), moved], &names).unwrap(),
        ));
        let crowd = crate::scene::crowd::Crowd::new(mesh.clone(), 5, 8.0, 3).unwrap();
        animations.push(Box::new(crowd.walk(4.0).unwrap()));
        for (a, animation) in animations.iter().enumerate() {
            let n = animation.rest().positions().len();
            for time in [0.0, 0.37, 1.0] {
                let mut whole = vec![Vec3::NAN; n];
                animation.positions_at(time, &mut whole);
                for chunk in [1, 2, 7, 100, n] {
                    let mut parts = vec![Vec3::NAN; n];
                    for (c, out) in parts.chunks_mut(chunk).enumerate() {
                        animation.positions_range(time, c * chunk, out);
                    }
                    assert!(
                        parts == whole,
                        "animation {a}, time {time}, chunks of {chunk}"
                    );
                }
            }
        }
    }

    #[test]
    fn explode_moves_every_triangle() {
        let mesh = crate::generate::icosphere(2);
        let d = Deformer::new(&mesh, Deform::by_name("explode").unwrap()).unwrap();
        let mut frame = d.rest().clone();
        d.animate(0.5, &mut frame).unwrap();
        for i in 0..mesh.len() {
            let before: Vec3 = d.rest().triangle(i).iter().sum();
            let after: Vec3 = frame.triangle(i).iter().sum();
            assert!((after - before).length() > 1e-3, "triangle {i} stayed");
        }
    }

    #[test]
    fn bad_deform_parameters_are_errors() {
        let mesh = crate::generate::cube();
        assert!(Deform::by_name("melt").is_err());
        let bad = Deform::Twist { turns: f32::NAN };
        assert!(matches!(
            Deformer::new(&mesh, bad),
            Err(Error::Config { .. })
        ));
        let d = Deformer::new(&mesh, Deform::Twist { turns: 1.0 }).unwrap();
        let mut other = crate::generate::icosphere(1);
        assert!(d.animate(0.5, &mut other).is_err());
    }

    #[test]
    fn keyframes_return_keys_at_key_times() {
        let a = crate::generate::icosphere(1);
        let b = a.transformed(2.0, Vec3::new(0.1, 0.2, 0.3)).unwrap();
        let c = a.transformed(0.5, Vec3::new(-1.0, 0.0, 7.0)).unwrap();
        let keys = Keyframes::new(vec![a.clone(), b.clone(), c.clone()], &[]).unwrap();
        let mut out = vec![Vec3::ZERO; a.positions().len()];
        for (time, key) in [(0.0, &a), (0.5, &b), (1.0, &c)] {
            keys.positions_at(time, &mut out);
            assert!(out == key.positions(), "at {time}");
        }
        // Halfway between the first two keys.
        keys.positions_at(0.25, &mut out);
        let mid = (a.positions()[0] + b.positions()[0]) * 0.5;
        assert!((out[0] - mid).length() < 1e-5);
    }

    #[test]
    fn keyframes_of_another_topology_are_named() {
        let a = crate::generate::icosphere(1);
        let b = crate::generate::icosphere(2);
        let names = ["a.obj".to_string(), "b.obj".to_string()];
        let e = Keyframes::new(vec![a, b], &names).unwrap_err().to_string();
        assert!(e.contains("b.obj") && e.contains("a.obj"), "{e}");
    }
}
