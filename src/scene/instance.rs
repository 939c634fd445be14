//! Two-level instancing: a top-level kd-tree over object kd-trees placed
//! by transforms, the paper's "kd-trees as primitives" (section 5).
//!
//! Each object's tree is built once (over its own triangles, in object
//! space); an instance is an object with a transform (object to world).
//! Per frame only the transforms change: [`Instances::update`] rebuilds the
//! small top-level tree over the instances' world boxes, and nothing else.
//!
//! # Tracing
//! A ray is carried into an instance's object space by the inverse of its
//! transform: the origin as `L⁻¹ (o - p)` (the inverse affine map, with the
//! translation taken off first so the rounding scales with the distance
//! from the ray origin to the instance, not with the coordinates' size),
//! the direction as `L⁻¹ d`, **not normalised**, so `t` is the same
//! parameter in both spaces and hits of different instances compare
//! directly. A hit's `prim` is the global triangle index
//! `prim_base(instance) + local triangle`: instances in order, each
//! object's triangles in its mesh order, the numbering of a flattened mesh
//! of the whole scene (for a crowd, [`Crowd::flatten_at`]'s).
//!
//! # Exactness
//! [`Instances::intersect`] gives exactly what [`Instances::brute_force_intersect`]
//! gives (a loop over every instance and every triangle with the same ray
//! transform): the same triangle, the same bits of `t`. Each object tree
//! answers the transformed ray as a loop over its triangles does; the
//! top-level tree then needs only never to skip an instance whose object
//! the transformed ray hits. That is what the rounding margin of the world
//! boxes is for (see [`PAD_MAGNITUDE`] and [`PAD_REACH`]). Against a
//! flattened world-space mesh the answers differ in the last bits of `t`
//! (its vertices were rounded by the transform) and, where that rounding
//! decides, in the triangle: at shared edges, silhouettes and near-ties.
//!
//! ```
//! use kdray::build::{BuildConfig, Builder};
//! use kdray::scene::{crowd::Crowd, instance::Instances};
//! use kdray::{generate, Ray, Vec3};
//!
//! // 16 icospheres walking over a 20 x 20 square.
//! let crowd = Crowd::new(generate::icosphere(2), 16, 10.0, 1)?;
//! let builder = Builder::new(BuildConfig::default().with_threads(1));
//! let mut scene = Instances::from_crowd(&crowd, 0.0, builder)?;
//! let mut transforms = Vec::new();
//! for frame in 1..4 {
//!     crowd.transforms_at(frame as f32 / 24.0, &mut transforms)?;
//!     scene.update(&transforms)?; // rebuilds only the top-level tree
//! }
//! // A ray from above the copy 5's centre straight down.
//! let centre = transforms[5].transform_point3(crowd.model().bounds().center());
//! let ray = Ray::new(centre + 10.0 * Vec3::Y, -Vec3::Y);
//! let hit = scene.intersect(&ray).unwrap();
//! assert_eq!(scene.locate(hit.prim).0, 5);
//! assert_eq!(Some(hit), scene.brute_force_intersect(&ray));
//! assert!(scene.occluded(&ray));
//! scene.validate()?;
//! # Ok::<(), kdray::Error>(())
//! ```

use glam::{Affine3A, Mat3A, Vec3, Vec3A};

use super::crowd::Crowd;
use crate::build::{build_exact_in, Builder};
use crate::geometry::Transform;
use crate::geometry::{Aabb, Hit, Ray, MAX_TRIANGLES};
use crate::kdtree::brute_force_intersect_triangles;
use crate::kdtree::Traceable;
use crate::{Error, KdTree, NodeTree};

/// Rounding margin of an instance's world box relative to the size of its
/// coordinates (`2^-17`, 128 units in the last place of `f32`).
///
/// The box is the object's box with its 8 corners transformed, then grown
/// on every side by `κ (PAD_MAGNITUDE S + PAD_REACH E)`, where `S` is the
/// largest coordinate magnitude of the instance's world box and of its
/// object box, `E` the largest extent of the scene (all instances' boxes),
/// and `κ = ‖L‖∞ ‖L⁻¹‖∞ ≥ 1` the condition number of the transform's linear
/// part (1 to 3 for a rotation).
///
/// Why: the top-level tree must not skip an instance that the object-space
/// ray hits, so the world point `o + t d` of every object-space hit must lie
/// in the instance's box (up to the traversal's own tolerance along the
/// ray, which does not help across it). It can miss the exactly
/// transformed box only by the rounding of the corners (`R c + p`: about
/// `4u (|c| + |p|)` per axis, `u = 2^-24`) and of the ray transform
/// (`L⁻¹ (o - p)`, `L⁻¹ d`: about `16u |o - p| + 14u t|d|` to first order):
/// under `u (23 S + 40 L)` for a rigid transform, where `L` is the distance
/// from the ray origin to the hit. This term covers the `S` part with a
/// factor of five to spare.
pub const PAD_MAGNITUDE: f32 = 1.0 / 131_072.0;

/// Rounding margin of an instance's world box relative to the scene's
/// extent (`2^-16`, 256 `u`): the `40 u L` term of [`PAD_MAGNITUDE`]'s
/// first-order count for hits up to 6 scene extents from the ray origin.
/// The error measured on random rays is under `4 u L`, which leaves it
/// exact to about 60 extents (the tests trace from 50). A ray from farther
/// could miss a hit that lies within the ray transform's own rounding of an
/// object's bounding box: a hit no more certain than that rounding. It
/// grows a box by 0.0015% of the scene's extent (1.5% of a unit object in
/// a crowd 1000 units wide).
pub const PAD_REACH: f32 = 1.0 / 65_536.0;

/// The largest condition number `‖L‖∞ ‖L⁻¹‖∞` of a transform's linear part
/// that instances accept (`2^20`).
///
/// The rounding margin of the world boxes ([`PAD_MAGNITUDE`]) is a
/// first-order bound, scaled by the condition number: it holds while the
/// inverse computed in `f32` is close to the true one, that is while the
/// condition number times the unit roundoff (`2^-24`) is small; at `2^20`
/// it is `1/16`. Past that the computed inverse, and so the ray carried
/// into object space, can be off by more than its own size, and no margin
/// keeps the answers exact: such a transform is refused. (Found by the
/// `instances` fuzzer: a matrix of condition number about `1e21` sent the
/// object-space ray through a triangle whose world place the ray never
/// came near.) A rotation has 1 to 3, a scale by `(a, b, c)` has
/// `max / min` of them.
pub const MAX_CONDITION: f32 = 1_048_576.0;

/// One placed copy of an object: which object, its transform and the
/// transform's inverse, and where its triangles start in the global
/// numbering.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    object: u32,
    prim_base: u32,
    to_world: Affine3A,
    /// The inverse of `to_world`'s linear part.
    to_object: Mat3A,
    /// `‖L‖∞ ‖L⁻¹‖∞` of the linear part `L`.
    condition: f32,
}

impl Instance {
    /// The index of its object.
    pub fn object(&self) -> usize {
        self.object as usize
    }

    /// The global index of its object's triangle 0.
    pub fn prim_base(&self) -> u32 {
        self.prim_base
    }

    /// Its transform, object to world.
    pub fn to_world(&self) -> Affine3A {
        self.to_world
    }

    /// An object-space normal `n` in world space: by the inverse transpose
    /// of the linear part (for a rotation, the rotation itself), not
    /// normalised.
    #[inline]
    pub fn normal_to_world(&self, n: Vec3) -> Vec3 {
        self.to_object.transpose() * n
    }

    /// `ray` in object space: origin `L⁻¹ (o - p)`, direction `L⁻¹ d` (not
    /// normalised, so `t` means the same point in both spaces), the same
    /// interval. Every query of [`Instances`] transforms rays by this.
    #[inline]
    pub fn ray_to_object(&self, ray: &Ray) -> Ray {
        let origin = self.to_object * (Vec3A::from(ray.origin) - self.to_world.translation);
        let dir = self.to_object * Vec3A::from(ray.dir);
        Ray::with_interval(origin, dir, ray.t_min, ray.t_max)
    }
}

/// Object trees placed by transforms under one top-level kd-tree (see the
/// module docs). It is `Send + Sync`: tiles on worker threads trace one
/// structure together.
#[derive(Debug)]
pub struct Instances {
    builder: Builder,
    objects: Vec<KdTree>,
    instances: Vec<Instance>,
    /// The instances' world boxes with the rounding margin: the top-level
    /// tree's primitives.
    boxes: Vec<Aabb>,
    top: NodeTree,
    prim_count: usize,
}

impl Instances {
    /// Instance `i` of object `instance_objects[i]` placed by
    /// `transforms[i]` (glam's `Affine3A` or `Mat4`, or with the `mint`
    /// feature any mint matrix: see [`Transform`]), the top-level tree built
    /// by `builder` (which keeps its memory for [`Instances::update`]).
    ///
    /// Fails with [`Error::Geometry`] when the two slices differ in length,
    /// an instance names an object that does not exist, the instances hold
    /// more than [`MAX_TRIANGLES`] triangles in all, or a transform is not
    /// finite and invertible (with a condition number of at most
    /// [`MAX_CONDITION`]) or takes its object's box out of the finite
    /// numbers; and with the builder's errors.
    pub fn new<T: Transform>(
        builder: Builder,
        objects: Vec<KdTree>,
        instance_objects: &[usize],
        transforms: &[T],
    ) -> Result<Instances, Error> {
        let mut prim_count = 0usize;
        let mut instances = Vec::with_capacity(instance_objects.len());
        for (i, &object) in instance_objects.iter().enumerate() {
            let Some(tree) = objects.get(object) else {
                return Err(Error::Geometry(format!(
                    "instance {i} is of object {object}, but there are {} objects",
                    objects.len()
                )));
            };
            instances.push(Instance {
                object: object as u32,
                prim_base: prim_count as u32,
                to_world: Affine3A::IDENTITY,
                to_object: Mat3A::IDENTITY,
                condition: 1.0,
            });
            prim_count += tree.triangles().len();
            if prim_count > MAX_TRIANGLES {
                return Err(Error::Geometry(format!(
                    "the first {} instances hold more than {MAX_TRIANGLES} triangles",
                    i + 1
                )));
            }
        }
        let mut scene = Instances {
            builder,
            objects,
            boxes: vec![Aabb::EMPTY; instances.len()],
            instances,
            top: NodeTree::empty(),
            prim_count,
        };
        scene.update(transforms)?;
        Ok(scene)
    }

    /// A crowd's copies at `time` as instances of one object: the crowd's
    /// model, its tree built once with the exact SAH builder
    /// ([`build_exact`](crate::build::build_exact), with `builder`'s settings, on its workers). Instance
    /// `i` is copy `i`, and the global triangle numbers are
    /// [`Crowd::flatten_at`]'s.
    pub fn from_crowd(crowd: &Crowd, time: f32, builder: Builder) -> Result<Instances, Error> {
        let object = build_exact_in(crowd.model(), builder.config(), builder.pool()?.as_deref())?;
        let mut transforms = Vec::with_capacity(crowd.len());
        crowd.transforms_at(time, &mut transforms)?;
        Instances::new(builder, vec![object], &vec![0; crowd.len()], &transforms)
    }

    /// New transforms for every instance (one frame): rebuilds the
    /// top-level tree and nothing else, reusing every buffer, so after the
    /// first frame it makes no heap allocation. Fails with
    /// [`Error::Geometry`], leaving the structure as it was, when the count
    /// differs or a transform is not finite and invertible (with a condition
    /// number of at most [`MAX_CONDITION`]).
    pub fn update<T: Transform>(&mut self, transforms: &[T]) -> Result<(), Error> {
        // Check every transform, and that every world box with its margin
        // stays finite, before changing anything.
        check_transforms(transforms, self.instances.len())?;
        let object_box = |inst: &Instance| self.objects[inst.object()].bounds();
        let scene = self
            .instances
            .iter()
            .zip(transforms)
            .fold(Aabb::EMPTY, |scene, (inst, a)| {
                scene.union(transformed_box(&a.to_affine(), object_box(inst)))
            });
        // The rounding margin (see PAD_MAGNITUDE).
        let extent = if scene.is_empty() {
            0.0
        } else {
            scene.extent().max_element()
        };
        let padded = |inst: &Instance, a: &Affine3A| {
            let object = object_box(inst);
            let b = transformed_box(a, object);
            if b.is_empty() {
                return b;
            }
            let (_, condition) = inverse_linear(a).expect("checked above");
            let magnitude = max_abs(b).max(max_abs(object));
            let pad = condition * (PAD_MAGNITUDE * magnitude + PAD_REACH * extent);
            Aabb::new(b.min - Vec3::splat(pad), b.max + Vec3::splat(pad))
        };
        for (i, (inst, a)) in self.instances.iter().zip(transforms).enumerate() {
            let b = padded(inst, &a.to_affine());
            if !b.is_empty() && !b.is_finite() {
                return Err(Error::Geometry(format!(
                    "instance {i}: the transform {:?} takes its object's box out of the \
                     finite numbers ({b:?} with the rounding margin)",
                    a.to_affine()
                )));
            }
        }
        // Now the frame: the instances and their boxes.
        for ((inst, b), a) in self
            .instances
            .iter_mut()
            .zip(&mut self.boxes)
            .zip(transforms)
        {
            let a = &a.to_affine();
            let (to_object, condition) = inverse_linear(a).expect("checked above");
            *b = padded(inst, a);
            *inst = Instance {
                to_world: *a,
                to_object,
                condition,
                ..*inst
            };
        }
        self.builder.rebuild_prims(&self.boxes[..], &mut self.top)
    }

    /// The object trees.
    pub fn objects(&self) -> &[KdTree] {
        &self.objects
    }

    /// The instances, in order.
    pub fn instances(&self) -> &[Instance] {
        &self.instances
    }

    /// Each instance's world box with the rounding margin (the top-level
    /// tree's primitives).
    pub fn world_boxes(&self) -> &[Aabb] {
        &self.boxes
    }

    /// The top-level tree over [`Instances::world_boxes`].
    pub fn top_tree(&self) -> &NodeTree {
        &self.top
    }

    /// The box of the whole scene (the top-level tree's root cell).
    pub fn bounds(&self) -> Aabb {
        self.top.bounds()
    }

    /// How many triangles all instances hold together (the global numbers
    /// run from 0 to this).
    pub fn prim_count(&self) -> usize {
        self.prim_count
    }

    /// The instance that holds global triangle `prim`, and the triangle's
    /// index in its object. Panics if `prim >= prim_count()`.
    pub fn locate(&self, prim: u32) -> (usize, u32) {
        assert!(
            (prim as usize) < self.prim_count,
            "triangle {prim} of {}",
            self.prim_count
        );
        // The last instance starting at or before `prim` that holds any
        // triangle (instances of empty objects share their successor's base).
        let i = self
            .instances
            .partition_point(|inst| inst.prim_base <= prim)
            - 1;
        (i, prim - self.instances[i].prim_base)
    }

    /// The world-space corners of global triangle `prim` (the object's
    /// triangle by the instance's transform: the same bits as
    /// [`Crowd::flatten_at`] writes for a crowd). Panics if
    /// `prim >= prim_count()`.
    pub fn triangle(&self, prim: u32) -> [Vec3; 3] {
        let (i, local) = self.locate(prim);
        let inst = &self.instances[i];
        self.objects[inst.object()].triangles()[local as usize]
            .map(|p| inst.to_world.transform_point3(p))
    }

    /// The closest hit in `(ray.t_min, ray.t_max)` over all instances, with
    /// the global triangle index: exactly what
    /// [`Instances::brute_force_intersect`] gives.
    pub fn intersect(&self, ray: &Ray) -> Option<Hit> {
        if !ray.is_traceable() {
            return None;
        }
        // An instance's tree is asked only for hits at or before the best
        // so far: below the next float up, so a tie is still found (the tie
        // rule may prefer it). Each answer is still the closest in its
        // instance, so the best over all instances is unchanged.
        let mut t_max = ray.t_max;
        self.top.intersect_with(ray, |i| {
            let inst = &self.instances[i as usize];
            let mut local = inst.ray_to_object(ray);
            local.t_max = t_max;
            let h = self.objects[inst.object()].intersect(&local)?;
            t_max = t_max.min(h.t.next_up());
            Some(Hit {
                prim: inst.prim_base + h.prim,
                ..h
            })
        })
    }

    /// True when any instance is hit in `(ray.t_min, ray.t_max)`.
    pub fn occluded(&self, ray: &Ray) -> bool {
        if !ray.is_traceable() {
            return false;
        }
        self.top.occluded_with(ray, |i| {
            let inst = &self.instances[i as usize];
            self.objects[inst.object()].occluded(&inst.ray_to_object(ray))
        })
    }

    /// The reference for [`Instances::intersect`]: every instance in order,
    /// the ray carried into its object space by
    /// [`Instance::ray_to_object`], every triangle of its object tested;
    /// the nearest hit, ties to the smaller global index.
    pub fn brute_force_intersect(&self, ray: &Ray) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for inst in &self.instances {
            let triangles = self.objects[inst.object()].triangles();
            let local = inst.ray_to_object(ray);
            let numbered = (0..).zip(triangles.iter().copied());
            if let Some(h) = brute_force_intersect_triangles(numbered, &local) {
                let h = Hit {
                    prim: inst.prim_base + h.prim,
                    ..h
                };
                if best.is_none_or(|b| h.is_before(&b)) {
                    best = Some(h);
                }
            }
        }
        best
    }

    /// Check the top-level tree against the world boxes and every object
    /// tree against its triangles ([`NodeTree::validate_with`]).
    pub fn validate(&self) -> Result<(), Error> {
        self.top
            .validate_with(self.boxes.len(), |i| self.boxes[i])?;
        for object in &self.objects {
            let triangles = object.triangles();
            object.node_tree().validate_with(triangles.len(), |i| {
                let [a, b, c] = triangles[i];
                Aabb::new(a.min(b).min(c), a.max(b).max(c))
            })?;
        }
        Ok(())
    }
}

const _: () = {
    const fn shared<T: Send + Sync>() {}
    shared::<Instances>();
};

/// `Ok` when there are `count` transforms and each is finite and
/// invertible; otherwise an [`Error::Geometry`] that names the first bad
/// one.
pub(crate) fn check_transforms<T: Transform>(transforms: &[T], count: usize) -> Result<(), Error> {
    if transforms.len() != count {
        return Err(Error::Geometry(format!(
            "{} transforms for {count} instances",
            transforms.len(),
        )));
    }
    match transforms
        .iter()
        .position(|a| inverse_linear(&a.to_affine()).is_none())
    {
        Some(i) => Err(Error::Geometry(format!(
            "instance {i}: the transform {:?} is not finite and invertible with a \
             condition number of at most {MAX_CONDITION}",
            transforms[i].to_affine()
        ))),
        None => Ok(()),
    }
}

/// The inverse of `a`'s linear part and its condition number
/// `‖L‖∞ ‖L⁻¹‖∞`, or `None` when `a` is not finite, not invertible, or
/// conditioned worse than [`MAX_CONDITION`].
pub(crate) fn inverse_linear(a: &Affine3A) -> Option<(Mat3A, f32)> {
    let l = a.matrix3;
    if !(l.is_finite() && a.translation.is_finite()) || l.determinant() == 0.0 {
        return None;
    }
    let inv = l.inverse();
    let condition = norm_inf(&l) * norm_inf(&inv);
    (inv.is_finite() && condition <= MAX_CONDITION).then_some((inv, condition.max(1.0)))
}

/// The largest row sum of absolute values.
fn norm_inf(m: &Mat3A) -> f32 {
    (m.x_axis.abs() + m.y_axis.abs() + m.z_axis.abs()).max_element()
}

/// The box of the 8 corners of `b` moved by `a` (empty stays empty).
fn transformed_box(a: &Affine3A, b: Aabb) -> Aabb {
    if b.is_empty() {
        return Aabb::EMPTY;
    }
    (0..8).fold(Aabb::EMPTY, |acc, k| {
        let pick = |bit: usize, axis: usize| {
            if k & bit == 0 {
                b.min[axis]
            } else {
                b.max[axis]
            }
        };
        acc.grow(a.transform_point3(Vec3::new(pick(1, 0), pick(2, 1), pick(4, 2))))
    })
}

/// The largest coordinate magnitude of a non-empty box.
fn max_abs(b: Aabb) -> f32 {
    b.min.abs().max(b.max.abs()).max_element()
}

/// A two-level structure traces like a tree over the flattened mesh, so
/// the renderer draws it over the flattened scene. Packets are the trait's
/// default: every lane traced as a single ray (`single == mask`).
impl Traceable for Instances {
    fn prim_count(&self) -> usize {
        Instances::prim_count(self)
    }
    fn bounds(&self) -> Aabb {
        Instances::bounds(self)
    }
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        Instances::intersect(self, ray)
    }
    fn occluded(&self, ray: &Ray) -> bool {
        Instances::occluded(self, ray)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::build::BuildConfig;
    use crate::generate;
    use crate::kdtree::packet::{LaneMask, PACKET_LANES};

    fn builder() -> Builder {
        Builder::new(BuildConfig::default().with_threads(1))
    }

    fn two_objects() -> Vec<KdTree> {
        let b = builder();
        vec![
            b.build(&generate::cube()).unwrap(),
            b.build(&generate::icosphere(1)).unwrap(),
        ]
    }

    #[test]
    fn bad_inputs_are_errors() {
        let t = [Affine3A::IDENTITY; 2];
        let geometry = |r: Result<Instances, Error>| matches!(r, Err(Error::Geometry(_)));
        assert!(geometry(Instances::new(
            builder(),
            two_objects(),
            &[0, 2],
            &t
        )));
        assert!(geometry(Instances::new(builder(), two_objects(), &[0], &t)));
        let singular = Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0));
        let nan = Affine3A::from_translation(Vec3::new(f32::NAN, 0.0, 0.0));
        for bad in [singular, nan] {
            assert!(geometry(Instances::new(
                builder(),
                two_objects(),
                &[0, 1],
                &[t[0], bad]
            )));
        }
        // A failed update leaves the structure as it was.
        let mut s = Instances::new(builder(), two_objects(), &[0, 1], &t).unwrap();
        let before = (s.instances().to_vec(), s.world_boxes().to_vec());
        assert!(s.update(&[t[0], nan]).is_err());
        assert!(s.update(&t[..1]).is_err());
        assert_eq!(before, (s.instances().to_vec(), s.world_boxes().to_vec()));
        s.validate().unwrap();
    }

    #[test]
    fn ill_conditioned_transforms_are_refused() {
        // Condition number 1e5: accepted, and exact.
        let flat = Affine3A::from_scale(Vec3::new(1000.0, 1.0, 0.01));
        let s = Instances::new(builder(), two_objects(), &[0], &[flat]).unwrap();
        let ray = Ray::new(Vec3::new(500.0, 0.5, 1.0), -Vec3::Z);
        assert_eq!(s.intersect(&ray), s.brute_force_intersect(&ray));
        assert!(s.intersect(&ray).is_some());
        // 1e8, past MAX_CONDITION: refused by name.
        let worse = Affine3A::from_scale(Vec3::new(1e4, 1.0, 1e-4));
        let e = Instances::new(builder(), two_objects(), &[0], &[worse]).unwrap_err();
        assert!(e.to_string().contains("condition number"), "{e}");
    }

    #[test]
    fn numbering_runs_over_instances_in_order() {
        let t = [
            Affine3A::from_translation(Vec3::X * 3.0),
            Affine3A::IDENTITY,
            Affine3A::from_translation(Vec3::Z * 3.0),
        ];
        let s = Instances::new(builder(), two_objects(), &[1, 0, 1], &t).unwrap();
        let sphere = s.objects()[1].triangles().len() as u32;
        let bases: Vec<u32> = s.instances().iter().map(Instance::prim_base).collect();
        assert_eq!(bases, [0, sphere, sphere + 12]);
        assert_eq!(s.prim_count(), 2 * sphere as usize + 12);
        assert_eq!(s.locate(sphere + 5), (1, 5));
        assert_eq!(s.locate(sphere + 12), (2, 0));
        assert_eq!(
            s.triangle(sphere + 12)[0],
            s.objects()[1].triangles()[0][0] + Vec3::Z * 3.0
        );
    }

    #[test]
    fn empty_objects_and_no_instances_trace_cleanly() {
        let objects = vec![KdTree::empty(), builder().build(&generate::cube()).unwrap()];
        let t = [
            Affine3A::IDENTITY,
            Affine3A::from_translation(Vec3::X * 2.0),
        ];
        let s = Instances::new(builder(), objects, &[0, 1], &t).unwrap();
        assert!(s.world_boxes()[0].is_empty());
        // The empty instance's box is in no leaf.
        s.validate().unwrap();
        assert_eq!(s.locate(0), (1, 0));
        let ray = Ray::new(Vec3::new(2.5, 0.5, 5.0), -Vec3::Z);
        let hit = s.intersect(&ray).unwrap();
        assert_eq!(
            (hit.prim, hit.t),
            (s.brute_force_intersect(&ray).unwrap().prim, 4.0)
        );
        let none = Instances::new::<Affine3A>(builder(), vec![], &[], &[]).unwrap();
        assert_eq!(none.intersect(&ray), None);
        assert!(!none.occluded(&ray));
        none.validate().unwrap();
    }

    #[test]
    fn scaled_and_turned_instances_keep_t() {
        // t is the world parameter even through a scale: the direction is
        // not normalised.
        let objects = vec![builder().build(&generate::cube()).unwrap()];
        let a = Affine3A::from_scale_rotation_translation(
            Vec3::splat(2.0),
            glam::Quat::from_rotation_y(0.3),
            Vec3::new(0.0, 0.0, -10.0),
        );
        let s = Instances::new(builder(), objects, &[0], &[a]).unwrap();
        let centre = a.transform_point3(Vec3::splat(0.5));
        let ray = Ray::new(centre + Vec3::Y * 10.0, -Vec3::Y);
        let hit = s.intersect(&ray).unwrap();
        assert!((hit.t - 9.0).abs() < 1e-5, "{hit:?}");
        assert_eq!(Some(hit), s.brute_force_intersect(&ray));
        // The top face's normal, turned and scaled, is still the world's up.
        let up = s.instances()[0].normal_to_world(Vec3::Y).normalize();
        assert!((up - Vec3::Y).length() < 1e-6, "{up}");
        let side = s.instances()[0].normal_to_world(Vec3::X).normalize();
        assert!((side - glam::Quat::from_rotation_y(0.3) * Vec3::X).length() < 1e-6);
    }

    #[test]
    fn packets_answer_lane_for_lane() {
        let crowd = Crowd::new(generate::icosphere(1), 9, 6.0, 2).unwrap();
        let s = Instances::from_crowd(&crowd, 0.3, builder()).unwrap();
        let rays = generate::rays_at(s.bounds(), 64, 5);
        for chunk in rays.chunks_exact(PACKET_LANES) {
            let rays: &[Ray; PACKET_LANES] = chunk.try_into().unwrap();
            let mask: LaneMask = 0b1011_0111_1111_0110;
            let (p, o) = (
                s.intersect_packet(rays, mask),
                s.occluded_packet(rays, mask),
            );
            assert_eq!((p.single, o.single), (mask, mask));
            for (i, (ray, hit)) in rays.iter().zip(p.hits).enumerate() {
                let on = mask >> i & 1 == 1;
                assert_eq!(hit, if on { s.intersect(ray) } else { None });
                assert_eq!(o.occluded >> i & 1 == 1, on && s.occluded(ray));
            }
        }
    }
}
