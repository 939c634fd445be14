//! The built-in scene, made in code so that it needs no file: a hall
//! (a checkered floor, walls, a mirror, two rows of columns: 43,792 static
//! triangles) around about 200,000 moving triangles that are rebuilt every
//! frame (a rippling pool, a twisting tower rising from it and a crowd of
//! 76 walking figures), lit by two lights.
//!
//! ```
//! let mut demo = kdray::scene::demo::default_scene()?;
//! assert!(demo.static_mesh().len() > 20_000);
//! demo.set_time(0.5)?;
//! demo.rebuild(&kdray::build::Builder::new(kdray::build::BuildConfig::default()))?;
//! # Ok::<(), kdray::Error>(())
//! ```

use glam::{Vec2, Vec3};

use super::animation::{Animation, Deform, Deformer};
use super::crowd::{Crowd, CrowdWalk};
use super::dynamic::{DynamicPart, DynamicScene, InstancedCrowd};
use super::{Material, PointLight, SceneParts, Texture, View};
use crate::geometry::{shapes, Mesh};
use crate::Error;

/// The viewpoint of the built-in scene.
pub fn default_view() -> View {
    View {
        eye: Vec3::new(0.0, 8.0, 17.0),
        target: Vec3::new(0.0, 1.5, -4.0),
        up: Vec3::Y,
        fov_y_degrees: 50.0,
    }
}

/// The built-in scene at time 0, its trees not yet built; the crowd is
/// flattened into the dynamic tree.
pub fn default_scene() -> Result<DynamicScene, Error> {
    let mut parts = moving_parts()?;
    parts.push(DynamicPart::with_material(
        Box::new(crowd()?),
        figure_material(),
    ));
    DynamicScene::new(hall()?, parts)
}

/// The built-in scene with its crowd traced as instances: a top-level tree
/// over the 76 figures, each an instance of one figure's tree. The
/// triangles are numbered as in [`default_scene`].
pub fn default_scene_instanced() -> Result<DynamicScene, Error> {
    let crowd = InstancedCrowd {
        walk: crowd()?,
        material: figure_material(),
    };
    DynamicScene::with_instanced_crowd(hall()?, moving_parts()?, crowd)
}

/// Every triangle of the built-in scene at time 0 as one mesh (static
/// first): the scene's geometry for benchmarks of a single build.
pub fn default_mesh() -> Result<Mesh, Error> {
    let parts = moving_parts()?;
    let (hall, crowd) = (hall()?, crowd()?);
    let mut meshes = vec![&hall.mesh];
    meshes.extend(parts.iter().map(|p| p.animation.rest()));
    meshes.push(crowd.rest());
    Mesh::concat(&meshes)
}

/// The crowd: 76 figures of 1,600 triangles walking in front of the pool,
/// 8 seconds of it over the animation.
fn crowd() -> Result<CrowdWalk, Error> {
    let body = shapes::icosphere(3);
    let body = Mesh::new(
        body.positions()
            .iter()
            .map(|&p| p * Vec3::new(0.32, 0.75, 0.32) + Vec3::Y * 0.78)
            .collect(),
        body.triangles().to_vec(),
    )?;
    let head = shapes::icosphere(2).transformed(0.2, Vec3::new(0.0, 1.72, 0.06))?;
    let figure = Mesh::concat(&[&body, &head])?;
    let crowd = Crowd::new(figure, 76, 6.5, 3)?;
    crowd.walk(8.0)
}

fn figure_material() -> Material {
    Material {
        name: "figure".into(),
        diffuse: Vec3::new(0.55, 0.6, 0.72),
        specular: Vec3::splat(0.3),
        shininess: 60.0,
        ..Material::default()
    }
}

/// Material indices of the hall.
const FLOOR: u32 = 0;
const WALL: u32 = 1;
const MIRROR: u32 = 2;
const COLUMN: u32 = 3;

/// The static hall: floor, two walls, a mirror and eight columns.
fn hall() -> Result<SceneParts, Error> {
    let mut shapes = Shapes::default();
    // The floor, its texture repeating every 4 m.
    shapes.grid(
        Vec3::new(-16.0, 0.0, 16.0),
        Vec3::new(32.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -32.0),
        [96, 96],
        8.0,
        FLOOR,
    );
    // The back and left walls, and a mirror on the back one.
    let up = Vec3::new(0.0, 10.0, 0.0);
    shapes.grid(
        Vec3::new(-16.0, 0.0, -16.0),
        Vec3::new(32.0, 0.0, 0.0),
        up,
        [24, 8],
        0.0,
        WALL,
    );
    shapes.grid(
        Vec3::new(-16.0, 0.0, 16.0),
        Vec3::new(0.0, 0.0, -32.0),
        up,
        [24, 8],
        0.0,
        WALL,
    );
    shapes.grid(
        Vec3::new(-6.0, 1.0, -15.9),
        Vec3::new(12.0, 0.0, 0.0),
        Vec3::new(0.0, 6.0, 0.0),
        [4, 2],
        0.0,
        MIRROR,
    );
    // Two rows of columns.
    for x in [-12.0, 12.0] {
        for z in [-12.0, -4.0, 4.0, 12.0] {
            shapes.cylinder(Vec3::new(x, 0.0, z), 0.6, 10.0, [64, 24], COLUMN);
        }
    }
    let shapes = shapes.finish()?;
    let tile = |l: f32| 0.04 + 0.5 * l;
    let checker = (0..64 * 64)
        .map(|i| {
            let (x, y) = (i % 64 / 8, i / 64 / 8);
            if (x + y) % 2 == 0 {
                Vec3::new(tile(0.9), tile(0.86), tile(0.78))
            } else {
                Vec3::new(0.08, 0.09, 0.11)
            }
        })
        .collect();
    let materials = vec![
        Material {
            name: "floor".into(),
            diffuse: Vec3::ONE,
            diffuse_texture: Some(0),
            ..Material::default()
        },
        Material {
            name: "wall".into(),
            diffuse: Vec3::new(0.62, 0.58, 0.52),
            ..Material::default()
        },
        Material {
            name: "mirror".into(),
            diffuse: Vec3::splat(0.05),
            specular: Vec3::splat(0.3),
            shininess: 200.0,
            reflectivity: Vec3::splat(0.8),
            ..Material::default()
        },
        Material {
            name: "column".into(),
            diffuse: Vec3::new(0.75, 0.72, 0.66),
            specular: Vec3::splat(0.25),
            shininess: 40.0,
            ..Material::default()
        },
    ];
    let lights = vec![
        PointLight {
            position: Vec3::new(-9.0, 12.0, 9.0),
            color: Vec3::new(0.85, 0.75, 0.62),
        },
        PointLight {
            position: Vec3::new(10.0, 9.0, -2.0),
            color: Vec3::new(0.42, 0.5, 0.66),
        },
    ];
    Ok(SceneParts {
        materials,
        textures: vec![Texture::from_linear(64, 64, checker)?],
        lights,
        ..shapes
    })
}

/// The moving parts: a rippling pool and a twisting tower.
fn moving_parts() -> Result<Vec<DynamicPart>, Error> {
    // A pool surface of 57,600 triangles behind the crowd, rippling.
    let mut pool = Shapes::default();
    pool.grid(
        Vec3::new(-6.0, 0.5, -8.0),
        Vec3::new(12.0, 0.0, 0.0),
        Vec3::new(0.0, 0.0, -6.0),
        [240, 120],
        0.0,
        0,
    );
    let pool = Deformer::new(
        &pool.finish()?.mesh,
        Deform::Wave {
            amplitude: 0.015,
            waves: 3.0,
        },
    )?;
    // A square tower of 20,480 triangles rising from it, twisting.
    let mut tower = Shapes::default();
    let (h, r) = (Vec3::new(0.0, 7.0, 0.0), 1.1);
    let base = Vec3::new(0.0, 0.0, -11.0);
    let corners = [
        Vec3::new(-r, 0.0, r),
        Vec3::new(r, 0.0, r),
        Vec3::new(r, 0.0, -r),
        Vec3::new(-r, 0.0, -r),
    ];
    for k in 0..4 {
        let (a, b) = (corners[k], corners[(k + 1) % 4]);
        tower.grid(base + a, b - a, h, [16, 160], 0.0, 0);
    }
    let tower = Deformer::new(&tower.finish()?.mesh, Deform::Twist { turns: 0.4 })?;
    Ok(vec![
        DynamicPart::with_material(
            Box::new(pool),
            Material {
                name: "water".into(),
                diffuse: Vec3::new(0.1, 0.28, 0.45),
                specular: Vec3::splat(0.6),
                shininess: 80.0,
                ..Material::default()
            },
        ),
        DynamicPart::with_material(
            Box::new(tower),
            Material {
                name: "tower".into(),
                diffuse: Vec3::new(0.8, 0.35, 0.18),
                specular: Vec3::splat(0.2),
                ..Material::default()
            },
        ),
    ])
}

/// Triangles with texture coordinates and materials, made shape by shape.
#[derive(Default)]
struct Shapes {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
    uvs: Vec<[Vec2; 3]>,
    materials: Vec<u32>,
}

impl Shapes {
    /// A parallelogram `origin + s * u + t * v` (s, t in 0..1) cut into
    /// `cells` quads of two triangles, facing `u x v`; texture coordinates
    /// are position / `uv_period` in the (u, v) frame (0: none needed).
    fn grid(&mut self, origin: Vec3, u: Vec3, v: Vec3, cells: [u32; 2], uv_period: f32, m: u32) {
        let [nu, nv] = cells;
        let base = self.positions.len() as u32;
        let uv_of = |i: u32, j: u32| {
            let (s, t) = (i as f32 / nu as f32, j as f32 / nv as f32);
            if uv_period > 0.0 {
                Vec2::new(s * u.length(), t * v.length()) / uv_period
            } else {
                Vec2::new(s, t)
            }
        };
        for j in 0..=nv {
            for i in 0..=nu {
                let (s, t) = (i as f32 / nu as f32, j as f32 / nv as f32);
                self.positions.push(origin + u * s + v * t);
            }
        }
        let at = |i: u32, j: u32| base + j * (nu + 1) + i;
        for j in 0..nv {
            for i in 0..nu {
                let quad = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                for [a, b, c] in [[0, 1, 2], [0, 2, 3]] {
                    let (qa, qb, qc) = (quad[a], quad[b], quad[c]);
                    self.triangles
                        .push([at(qa.0, qa.1), at(qb.0, qb.1), at(qc.0, qc.1)]);
                    self.uvs
                        .push([uv_of(qa.0, qa.1), uv_of(qb.0, qb.1), uv_of(qc.0, qc.1)]);
                    self.materials.push(m);
                }
            }
        }
    }

    /// An open upright cylinder standing on `base`, `cells` = (around, up).
    fn cylinder(&mut self, base: Vec3, radius: f32, height: f32, cells: [u32; 2], m: u32) {
        let [around, up] = cells;
        let first = self.positions.len() as u32;
        for j in 0..=up {
            for i in 0..around {
                let a = std::f32::consts::TAU * i as f32 / around as f32;
                let y = height * j as f32 / up as f32;
                self.positions
                    .push(base + Vec3::new(radius * a.cos(), y, radius * a.sin()));
            }
        }
        let at = |i: u32, j: u32| first + j * around + i % around;
        for j in 0..up {
            for i in 0..around {
                // Outward-facing (counter-clockwise seen from outside).
                for t in [
                    [at(i, j), at(i, j + 1), at(i + 1, j + 1)],
                    [at(i, j), at(i + 1, j + 1), at(i + 1, j)],
                ] {
                    self.triangles.push(t);
                    self.uvs.push([Vec2::ZERO; 3]);
                    self.materials.push(m);
                }
            }
        }
    }

    /// The shapes as scene parts: the mesh, its texture coordinates and
    /// material indices (no materials, textures or lights yet).
    fn finish(self) -> Result<SceneParts, Error> {
        Ok(SceneParts {
            mesh: Mesh::new(self.positions, self.triangles)?,
            uvs: Some(self.uvs),
            triangle_materials: self.materials,
            ..SceneParts::default()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_scene_has_its_parts() {
        let hall = hall().unwrap();
        assert!((20_000..100_000).contains(&hall.mesh.len()));
        assert_eq!(hall.lights.len(), 2);
        assert!(hall.materials.iter().any(|m| m.is_reflective()));
        let moving: usize = moving_parts()
            .unwrap()
            .iter()
            .map(|p| p.animation.rest().len())
            .sum::<usize>()
            + crowd().unwrap().rest().len();
        assert!((150_000..250_000).contains(&moving), "{moving} moving");
        assert_eq!(default_mesh().unwrap().len(), hall.mesh.len() + moving);
        let scene = default_scene().unwrap();
        assert_eq!(scene.scene().mesh().len(), hall.mesh.len() + moving);
    }
}
