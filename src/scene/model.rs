//! The scene model: what a renderer shades. A mesh with materials,
//! per-corner shading normals and texture coordinates, textures and point
//! lights, and a viewpoint to see it from.

use glam::{Vec2, Vec3};

use super::normals::{NormalDeriver, DEFAULT_CREASE_DEGREES};
use super::texture::Texture;
use crate::geometry::{Hit, Mesh, Ray};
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
        })
    }

    /// Take the scene apart (derived normals come out as given ones).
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

    /// The geometry (build the tree over this).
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
        self.uvs.is_some() && self.materials.iter().any(|m| m.diffuse_texture.is_some())
    }

    /// The surface at `hit` of `ray` on the triangle with corners
    /// `[a, b, c]` (triangle `hit.prim` of the mesh).
    #[inline]
    pub(crate) fn surface(&self, ray: &Ray, hit: &Hit, [a, b, c]: [Vec3; 3]) -> Surface {
        let prim = hit.prim as usize;
        let (u, v) = (hit.u, hit.v);
        let w = 1.0 - u - v;
        let position = a * w + b * u + c * v;
        let mut normal = (b - a).cross(c - a).normalize_or_zero();
        if normal.dot(ray.dir) > 0.0 {
            normal = -normal;
        }
        let shading_normal = match &self.normals {
            Some(normals) => {
                let [n0, n1, n2] = normals[prim];
                let n = (n0 * w + n1 * u + n2 * v).normalize_or(normal);
                if n.dot(normal) < 0.0 {
                    -n
                } else {
                    n
                }
            }
            None => normal,
        };
        let uv = self.uvs.as_ref().and_then(|uvs| {
            let [t0, t1, t2] = uvs[prim];
            let uv = t0 * w + t1 * u + t2 * v;
            uv.is_finite().then_some(uv)
        });
        Surface {
            position,
            normal,
            shading_normal,
            material: self.triangle_material(hit.prim),
            uv,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
