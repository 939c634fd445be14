//! The scene model: what a renderer shades. A mesh with materials,
//! per-corner shading normals and texture coordinates, textures and point
//! lights, and a viewpoint to see it from.

use std::ops::Range;

use glam::{Affine3A, Mat3A, Vec2, Vec3};

use super::instance::{check_transforms, inverse_linear};
use super::normals::{NormalDeriver, DEFAULT_CREASE_DEGREES};
use super::texture::Texture;
use crate::geometry::{Hit, Mesh, Ray, Transform, MAX_TRIANGLES};
use crate::runtime::WorkerPool;
use crate::Error;

/// A point light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    /// Where it is.
    pub position: Vec3,
    /// Linear RGB colour times intensity.
    pub color: Vec3,
}

/// Where a scene is seen from, whatever the image size: an eye looking at a
/// target with `up` roughly up and a vertical field of view. A renderer
/// makes its camera from it (`Camera::from_view`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Eye position.
    pub eye: Vec3,
    /// The point looked at.
    pub target: Vec3,
    /// Roughly up (need not be orthogonal to the view direction).
    pub up: Vec3,
    /// Vertical field of view, degrees.
    pub fov_y_degrees: f32,
}

/// A surface's look: Lambert diffuse, a Blinn-Phong highlight and an
/// optional mirror reflection (colours in linear RGB).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Its name (from the MTL file, or `default`).
    pub name: String,
    /// Diffuse colour (`Kd`), multiplied by the texture when there is one.
    pub diffuse: Vec3,
    /// Highlight colour (`Ks`).
    pub specular: Vec3,
    /// Highlight exponent (`Ns`), at least 1.
    pub shininess: f32,
    /// Weight of the mirror reflection; zero for a surface that reflects
    /// nothing (then no reflection ray is traced).
    pub reflectivity: Vec3,
    /// Index of the diffuse texture (`map_Kd`) in the scene's textures.
    pub diffuse_texture: Option<usize>,
}

impl Default for Material {
    /// Light grey plastic: diffuse 0.8, a faint white highlight, no mirror.
    fn default() -> Self {
        Material {
            name: "default".to_owned(),
            diffuse: Vec3::splat(0.8),
            specular: Vec3::splat(0.1),
            shininess: 32.0,
            reflectivity: Vec3::ZERO,
            diffuse_texture: None,
        }
    }
}

impl Material {
    /// True when the material traces reflection rays.
    pub fn is_reflective(&self) -> bool {
        self.reflectivity.max_element() > 0.0
    }
}

/// The parts of a [`Scene`], checked by [`Scene::from_parts`].
#[derive(Clone, Debug, Default)]
pub struct SceneParts {
    /// The geometry.
    pub mesh: Mesh,
    /// The materials; an empty list means one default material.
    pub materials: Vec<Material>,
    /// The material of each triangle (empty: material 0 everywhere).
    pub triangle_materials: Vec<u32>,
    /// Shading normals at the three corners of each triangle (need not be
    /// unit length); `None` for flat shading.
    pub normals: Option<Vec<[Vec3; 3]>>,
    /// Texture coordinates at the three corners of each triangle; a corner
    /// without coordinates is NaN. `None` when no triangle has any.
    pub uvs: Option<Vec<[Vec2; 3]>>,
    /// The textures that materials point to.
    pub textures: Vec<Texture>,
    /// The point lights.
    pub lights: Vec<PointLight>,
}

/// A renderable scene. Triangle `i` of [`Scene::mesh`] is primitive `i` of a
/// tree built over that mesh.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    mesh: Mesh,
    materials: Vec<Material>,
    triangle_materials: Vec<u32>,
    normals: Option<Vec<[Vec3; 3]>>,
    uvs: Option<Vec<[Vec2; 3]>>,
    textures: Vec<Texture>,
    /// The point lights; each hit sends one shadow ray to each of them.
    pub lights: Vec<PointLight>,
    reflective: bool,
    /// The crease angle when the normals are derived from the positions
    /// (and so follow them when they move), with the adjacency reused.
    derived: Option<(f32, NormalDeriver)>,
    /// Copies of one object after the mesh's triangles, shaded from the
    /// object ([`Scene::with_instances`]).
    instanced: Option<InstancedShading>,
}

/// The object that [`Scene::with_instances`] places: its surface in object
/// space, kept once however many copies there are.
#[derive(Clone, Debug, Default)]
pub struct InstancedObject {
    /// The object's triangles, in object space.
    pub mesh: Mesh,
    /// The material of every copy, an index into the scene's materials.
    pub material: u32,
    /// Shading normals at the corners of each triangle, in object space;
    /// `None`: derived from the positions ([`derive_normals`](super::derive_normals),
    /// [`DEFAULT_CREASE_DEGREES`]).
    pub normals: Option<Vec<[Vec3; 3]>>,
    /// Texture coordinates at the corners of each triangle (NaN: none), or
    /// `None`.
    pub uvs: Option<Vec<[Vec2; 3]>>,
}

/// The instanced part of a scene: the object and each copy's placement.
#[derive(Clone, Debug)]
struct InstancedShading {
    object: InstancedObject,
    /// Unit corner normals in object space.
    normals: Vec<[Vec3; 3]>,
    placements: Vec<Placement>,
}

/// Where one copy is: object to world, and the matrix that carries its
/// normals (the inverse transpose of the linear part).
#[derive(Clone, Copy, Debug)]
struct Placement {
    to_world: Affine3A,
    normal_matrix: Mat3A,
}

impl InstancedShading {
    /// Which copy holds instanced triangle `local`, and its object triangle.
    #[inline]
    fn locate(&self, local: usize) -> (&Placement, usize) {
        let n = self.object.mesh.len();
        (&self.placements[local / n], local % n)
    }

    /// The placements of `transforms`, or the first that is not finite and
    /// invertible.
    fn place<T: Transform>(&mut self, transforms: &[T]) -> Result<(), Error> {
        check_transforms(transforms, self.placements.len())?;
        for (p, t) in self.placements.iter_mut().zip(transforms) {
            let to_world = t.to_affine();
            let (inverse, _) = inverse_linear(&to_world).expect("checked above");
            *p = Placement {
                to_world,
                normal_matrix: inverse.transpose(),
            };
        }
        Ok(())
    }
}

/// What shading needs to know about a hit.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Surface {
    /// The hit point, on the triangle.
    pub position: Vec3,
    /// Unit geometric normal, on the side the ray came from.
    pub normal: Vec3,
    /// Unit shading normal, on the same side as `normal`.
    pub shading_normal: Vec3,
    /// The triangle's material.
    pub material: u32,
    /// Texture coordinates, when the triangle has them.
    pub uv: Option<Vec2>,
}

impl Scene {
    /// A scene with nothing in it: renders the background.
    pub fn empty() -> Scene {
        Scene::from_mesh(Mesh::default())
    }

    /// A mesh in the default material, with smooth normals derived from
    /// shared vertices ([`derive_normals`](super::derive_normals)), no textures and no light.
    pub fn from_mesh(mesh: Mesh) -> Scene {
        let parts = SceneParts {
            mesh,
            ..SceneParts::default()
        };
        Scene::from_parts(parts)
            .expect("a mesh alone is a valid scene")
            .with_derived_normals(DEFAULT_CREASE_DEGREES)
    }

    /// The scene with smooth normals derived from its positions
    /// ([`derive_normals`](super::derive_normals)) in place of any it had; they are derived again
    /// whenever the positions change ([`Scene::set_positions`]).
    pub fn with_derived_normals(mut self, crease_degrees: f32) -> Scene {
        let mut deriver = NormalDeriver::new(&self.mesh);
        let mut normals = vec![[Vec3::ZERO; 3]; self.mesh.len()];
        deriver.derive(&self.mesh, crease_degrees, &mut normals);
        self.normals = Some(normals);
        self.derived = Some((crease_degrees, deriver));
        self
    }

    /// Move the vertices (one frame of an animation): the topology, the
    /// materials and the texture coordinates stay. Derived normals are
    /// derived again, with no allocation; normals given in [`SceneParts`]
    /// are kept as they are. Fails, changing nothing, when the count differs
    /// from the mesh's or a coordinate is not finite.
    pub fn set_positions(&mut self, positions: &[Vec3]) -> Result<(), Error> {
        self.mesh.set_positions(positions)?;
        if let (Some((crease, deriver)), Some(normals)) = (&mut self.derived, &mut self.normals) {
            deriver.derive(&self.mesh, *crease, normals);
        }
        Ok(())
    }

    /// The positions of the vertices `vertices`, to write in place (crate
    /// code keeps them finite); call [`Scene::derive_part_normals`] after.
    pub(crate) fn part_positions_mut(&mut self, vertices: Range<usize>) -> &mut [Vec3] {
        &mut self.mesh.positions_mut()[vertices]
    }

    /// Derive the normals of `triangles` again on `pool` after their
    /// vertices `vertices` moved ([`Scene::part_positions_mut`]), touching
    /// nothing else: the triangles must be the ones that use those
    /// vertices, and no other triangle may use them (a part joined with
    /// [`Mesh::concat`]). The same bits as [`Scene::set_positions`] of the
    /// whole, with no allocation.
    pub(crate) fn derive_part_normals(
        &mut self,
        pool: &WorkerPool,
        vertices: Range<usize>,
        triangles: Range<usize>,
    ) {
        if let (Some((crease, deriver)), Some(normals)) = (&mut self.derived, &mut self.normals) {
            deriver.derive_part(pool, &self.mesh, *crease, vertices, triangles, normals);
        }
    }

    /// The scene with `transforms.len()` copies of `object` after its own
    /// triangles, each placed by its transform (glam's `Affine3A` or
    /// `Mat4`, or a mint matrix with the `mint` feature). Copy `k`'s
    /// triangle `j` is primitive `mesh().len() + k * object.mesh.len() + j`:
    /// the numbering of a tree over [`Scene::mesh`] and an
    /// [`Instances`](super::instance::Instances) of the object, traced as
    /// [`Layers`](crate::kdtree::Layers) in that order. A hit on a copy is
    /// shaded from the object: its corners moved by the transform (the bits
    /// [`Crowd::flatten_at`](super::crowd::Crowd::flatten_at) writes), its
    /// normals by the inverse transpose. Moving the copies is
    /// [`Scene::set_instance_transforms`], `O(copies)`.
    ///
    /// Fails with [`Error::Geometry`] when the scene already has instances,
    /// the material does not exist, the normals or texture coordinates do
    /// not match the object, the copies hold more than [`MAX_TRIANGLES`]
    /// triangles with the mesh, or a transform is not finite and invertible
    /// (see [`MAX_CONDITION`](super::instance::MAX_CONDITION)).
    pub fn with_instances<T: Transform>(
        mut self,
        object: InstancedObject,
        transforms: &[T],
    ) -> Result<Scene, Error> {
        if self.instanced.is_some() {
            return Err(Error::Geometry("the scene already has instances".into()));
        }
        let n = object.mesh.len();
        if object.material as usize >= self.materials.len() {
            return Err(Error::Geometry(format!(
                "the instanced object has material {}, but there are {} materials",
                object.material,
                self.materials.len()
            )));
        }
        for (what, len) in [
            ("normal triples", object.normals.as_ref().map(Vec::len)),
            (
                "texture coordinate triples",
                object.uvs.as_ref().map(Vec::len),
            ),
        ] {
            if let Some(len) = len.filter(|&len| len != n) {
                return Err(Error::Geometry(format!(
                    "{len} {what} for an instanced object of {n} triangles"
                )));
            }
        }
        let total = (n as u128) * (transforms.len() as u128) + self.mesh.len() as u128;
        if total > MAX_TRIANGLES as u128 {
            return Err(Error::Geometry(format!(
                "{} copies of {n} triangles and {} more are over {MAX_TRIANGLES} triangles",
                transforms.len(),
                self.mesh.len()
            )));
        }
        let normals = match &object.normals {
            Some(given) => given
                .iter()
                .map(|c| c.map(Vec3::normalize_or_zero))
                .collect(),
            None => super::derive_normals(&object.mesh, DEFAULT_CREASE_DEGREES),
        };
        let placement = Placement {
            to_world: Affine3A::IDENTITY,
            normal_matrix: Mat3A::IDENTITY,
        };
        let mut shading = InstancedShading {
            placements: vec![placement; transforms.len()],
            object,
            normals,
        };
        shading.place(transforms)?;
        if n > 0 && !transforms.is_empty() {
            self.reflective |= self.materials[shading.object.material as usize].is_reflective();
        }
        self.instanced = Some(shading);
        Ok(self)
    }

    /// New transforms for the copies of [`Scene::with_instances`] (one
    /// frame): `O(copies)`, no allocation. Fails with [`Error::Geometry`],
    /// changing nothing, when the scene has no instances, the count
    /// differs, or a transform is not finite and invertible (see
    /// [`MAX_CONDITION`](super::instance::MAX_CONDITION)).
    pub fn set_instance_transforms<T: Transform>(&mut self, transforms: &[T]) -> Result<(), Error> {
        match &mut self.instanced {
            Some(shading) => shading.place(transforms),
            None => Err(Error::Geometry("the scene has no instances".into())),
        }
    }

    /// How many primitives a tree to render this scene with must hold: the
    /// mesh's triangles and the instanced copies'.
    pub fn prim_count(&self) -> usize {
        self.mesh.len()
            + self
                .instanced
                .as_ref()
                .map_or(0, |i| i.object.mesh.len() * i.placements.len())
    }

    /// The world-space corners of primitive `prim` (a triangle of the mesh,
    /// or of an instanced copy). Panics if `prim >= prim_count()`.
    pub fn triangle(&self, prim: u32) -> [Vec3; 3] {
        let prim = prim as usize;
        match prim.checked_sub(self.mesh.len()) {
            None => self.mesh.triangle(prim),
            Some(local) => {
                let shading = self.instanced.as_ref().expect("a primitive of the scene");
                let (p, j) = shading.locate(local);
                shading
                    .object
                    .mesh
                    .triangle(j)
                    .map(|q| p.to_world.transform_point3(q))
            }
        }
    }

    /// Every primitive as one world-space mesh: the mesh, then each
    /// instanced copy (what a tree over everything would be built from; it
    /// allocates, for checks and conversions).
    pub fn flattened_mesh(&self) -> Result<Mesh, Error> {
        let Some(shading) = &self.instanced else {
            return Ok(self.mesh.clone());
        };
        let object = &shading.object.mesh;
        let copies: Vec<Mesh> = shading
            .placements
            .iter()
            .map(|p| {
                let positions = object
                    .positions()
                    .iter()
                    .map(|&q| p.to_world.transform_point3(q))
                    .collect();
                Mesh::new(positions, object.triangles().to_vec())
            })
            .collect::<Result<_, _>>()?;
        let mut all: Vec<&Mesh> = vec![&self.mesh];
        all.extend(&copies);
        Mesh::concat(&all)
    }

    /// A scene from its parts, checked: per-triangle arrays match the mesh,
    /// material and texture indices are in range.
    pub fn from_parts(parts: SceneParts) -> Result<Scene, Error> {
        let SceneParts {
            mesh,
            mut materials,
            triangle_materials,
            normals,
            uvs,
            textures,
            lights,
        } = parts;
        let n = mesh.len();
        if materials.is_empty() {
            materials.push(Material::default());
        }
        let check_len = |what: &str, len: usize| {
            if len == n {
                Ok(())
            } else {
                Err(Error::Geometry(format!(
                    "{len} {what} for a mesh of {n} triangles"
                )))
            }
        };
        if !triangle_materials.is_empty() {
            check_len("triangle materials", triangle_materials.len())?;
        }
        if let Some(normals) = &normals {
            check_len("normal triples", normals.len())?;
        }
        if let Some(uvs) = &uvs {
            check_len("texture coordinate triples", uvs.len())?;
        }
        if let Some((i, &m)) = triangle_materials
            .iter()
            .enumerate()
            .find(|&(_, &m)| m as usize >= materials.len())
        {
            return Err(Error::Geometry(format!(
                "triangle {i} has material {m}, but there are {} materials",
                materials.len()
            )));
        }
        if let Some(m) = materials
            .iter()
            .find(|m| m.diffuse_texture.is_some_and(|t| t >= textures.len()))
        {
            return Err(Error::Geometry(format!(
                "material {} uses a texture that does not exist",
                m.name
            )));
        }
        let normals = normals.map(|mut normals| {
            for corner in normals.iter_mut().flatten() {
                *corner = corner.normalize_or_zero();
            }
            normals
        });
        // Reflection rays only where a triangle uses a reflective material.
        let mut used = vec![false; materials.len()];
        if triangle_materials.is_empty() {
            used[0] = n > 0;
        }
        for &m in &triangle_materials {
            used[m as usize] = true;
        }
        let reflective = materials
            .iter()
            .zip(used)
            .any(|(m, used)| used && m.is_reflective());
        Ok(Scene {
            mesh,
            materials,
            triangle_materials,
            normals,
            uvs,
            textures,
            lights,
            reflective,
            derived: None,
            instanced: None,
        })
    }

    /// Take the scene apart (derived normals come out as given ones). The
    /// copies of [`Scene::with_instances`] are not among the parts;
    /// [`Scene::flattened_mesh`] gives their triangles.
    pub fn into_parts(self) -> SceneParts {
        SceneParts {
            mesh: self.mesh,
            materials: self.materials,
            triangle_materials: self.triangle_materials,
            normals: self.normals,
            uvs: self.uvs,
            textures: self.textures,
            lights: self.lights,
        }
    }

    /// The geometry (build the tree over this), without the copies of
    /// [`Scene::with_instances`], which come after it.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The materials (at least one).
    pub fn materials(&self) -> &[Material] {
        &self.materials
    }

    /// The material index of triangle `prim`.
    #[inline]
    pub fn triangle_material(&self, prim: u32) -> u32 {
        self.triangle_materials
            .get(prim as usize)
            .copied()
            .unwrap_or(0)
    }

    /// The textures.
    pub fn textures(&self) -> &[Texture] {
        &self.textures
    }

    /// The per-corner shading normals, if any.
    pub fn normals(&self) -> Option<&[[Vec3; 3]]> {
        self.normals.as_deref()
    }

    /// The per-corner texture coordinates, if any.
    pub fn uvs(&self) -> Option<&[[Vec2; 3]]> {
        self.uvs.as_deref()
    }

    /// True when some triangle's material reflects: only then are
    /// reflection rays traced.
    pub fn has_reflective_material(&self) -> bool {
        self.reflective
    }

    /// True when some material has a texture and some triangle has texture
    /// coordinates: only then is a texture ever looked up.
    pub fn has_textures(&self) -> bool {
        let instanced_uvs = self
            .instanced
            .as_ref()
            .is_some_and(|i| i.object.uvs.is_some());
        (self.uvs.is_some() || instanced_uvs)
            && self.materials.iter().any(|m| m.diffuse_texture.is_some())
    }

    /// The surface at `hit` of `ray` (on primitive `hit.prim`), a
    /// triangle of the mesh with the corners `traced` where the tree traced
    /// has them at hand (its copy of the mesh's triangles), else read from
    /// the mesh.
    #[inline]
    pub(crate) fn surface(&self, ray: &Ray, hit: &Hit, traced: Option<[Vec3; 3]>) -> Surface {
        let prim = hit.prim as usize;
        let Some(local) = prim.checked_sub(self.mesh.len()) else {
            return shade(
                ray,
                hit,
                traced.unwrap_or_else(|| self.mesh.triangle(prim)),
                self.normals.as_ref().map(|n| n[prim]),
                self.uvs.as_ref().map(|uvs| uvs[prim]),
                self.triangle_material(hit.prim),
            );
        };
        let shading = self.instanced.as_ref().expect("a primitive of the scene");
        let (p, j) = shading.locate(local);
        let object = &shading.object;
        let corners = object
            .mesh
            .triangle(j)
            .map(|q| p.to_world.transform_point3(q));
        let normals = shading.normals[j].map(|n| p.normal_matrix * n);
        let uvs = object.uvs.as_ref().map(|uvs| uvs[j]);
        shade(ray, hit, corners, Some(normals), uvs, object.material)
    }
}

/// The surface at `hit` of `ray` on the triangle with corners `[a, b, c]`,
/// corner normals (need not be unit length) and texture coordinates.
#[inline]
fn shade(
    ray: &Ray,
    hit: &Hit,
    [a, b, c]: [Vec3; 3],
    normals: Option<[Vec3; 3]>,
    uvs: Option<[Vec2; 3]>,
    material: u32,
) -> Surface {
    let (u, v) = (hit.u, hit.v);
    let w = 1.0 - u - v;
    let position = a * w + b * u + c * v;
    let mut normal = (b - a).cross(c - a).normalize_or_zero();
    if normal.dot(ray.dir) > 0.0 {
        normal = -normal;
    }
    let shading_normal = match normals {
        Some([n0, n1, n2]) => {
            let n = (n0 * w + n1 * u + n2 * v).normalize_or(normal);
            if n.dot(normal) < 0.0 {
                -n
            } else {
                n
            }
        }
        None => normal,
    };
    let uv = uvs.and_then(|[t0, t1, t2]| {
        let uv = t0 * w + t1 * u + t2 * v;
        uv.is_finite().then_some(uv)
    });
    Surface {
        position,
        normal,
        shading_normal,
        material,
        uv,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn instances_are_checked() {
        let object = || InstancedObject {
            mesh: crate::generate::icosphere(1),
            ..InstancedObject::default()
        };
        let t = [Affine3A::IDENTITY; 3];
        let cube = || Scene::from_mesh(crate::generate::cube());
        let geometry = |r: Result<Scene, Error>| matches!(r, Err(Error::Geometry(_)));
        let bad_material = InstancedObject {
            material: 1,
            ..object()
        };
        assert!(geometry(cube().with_instances(bad_material, &t)));
        let bad_normals = InstancedObject {
            normals: Some(vec![]),
            ..object()
        };
        assert!(geometry(cube().with_instances(bad_normals, &t)));
        let singular = Affine3A::from_scale(Vec3::new(1.0, 0.0, 1.0));
        assert!(geometry(cube().with_instances(object(), &[singular])));
        let mut plain = cube();
        assert!(plain.set_instance_transforms(&t).is_err());
        let mut s = cube().with_instances(object(), &t).unwrap();
        assert!(geometry(s.clone().with_instances(object(), &t)));
        assert_eq!(s.prim_count(), 12 + 3 * 80);
        assert!(s.set_instance_transforms(&t[..2]).is_err());
        assert!(s.set_instance_transforms(&[t[0], t[1], singular]).is_err());
        // A failed update changes nothing.
        assert_eq!(s.triangle(12 + 80), object().mesh.triangle(0));
    }

    #[test]
    fn copies_shade_as_their_flattened_triangles() {
        let object = crate::generate::icosphere(2);
        let transforms = [
            Affine3A::from_translation(Vec3::X * 3.0),
            Affine3A::from_scale_rotation_translation(
                Vec3::splat(2.0),
                glam::Quat::from_rotation_y(0.7),
                Vec3::new(0.0, 1.0, -4.0),
            ),
        ];
        let floor = crate::generate::cube();
        let inst = Scene::from_mesh(floor.clone())
            .with_instances(
                InstancedObject {
                    mesh: object.clone(),
                    ..InstancedObject::default()
                },
                &transforms,
            )
            .unwrap();
        let flat = Scene::from_mesh(inst.flattened_mesh().unwrap());
        assert_eq!(flat.mesh().len(), inst.prim_count());
        let ray = Ray::new(Vec3::new(0.1, 10.0, 0.2), -Vec3::Y);
        for prim in 0..inst.prim_count() as u32 {
            assert_eq!(inst.triangle(prim), flat.mesh().triangle(prim as usize));
            let hit = Hit {
                prim,
                t: 1.0,
                u: 0.2,
                v: 0.3,
            };
            let (a, b) = (
                inst.surface(&ray, &hit, None),
                flat.surface(&ray, &hit, None),
            );
            assert_eq!(
                (a.position, a.normal, a.material),
                (b.position, b.normal, b.material)
            );
            assert!(
                (a.shading_normal - b.shading_normal).length() < 1e-5,
                "{prim}: {} against {}",
                a.shading_normal,
                b.shading_normal
            );
        }
    }

    #[test]
    fn parts_are_checked() {
        let mesh = crate::generate::cube();
        let bad = SceneParts {
            triangle_materials: vec![3; mesh.len()],
            mesh: mesh.clone(),
            ..SceneParts::default()
        };
        assert!(Scene::from_parts(bad).is_err());
        let bad = SceneParts {
            uvs: Some(vec![]),
            mesh,
            ..SceneParts::default()
        };
        assert!(Scene::from_parts(bad).is_err());
        assert!(!Scene::empty().has_reflective_material());
    }
}
