//! Static and dynamic geometry as two trees (paper section 5): the static
//! part is built once, with the exact SAH builder, and the moving part is
//! rebuilt from scratch every frame with the fast parallel builder; both
//! are traced together as [`Layers`], the static triangles numbered first,
//! so a frame renders exactly as the merged mesh does.
//!
//! ```
//! use kdray::build::{Builder, BuildConfig};
//! use kdray::render::{Camera, Renderer, RenderSettings};
//! use kdray::scene::SceneParts;
//! use kdray::scene::animation::{Deform, Deformer};
//! use kdray::scene::dynamic::{DynamicPart, DynamicScene};
//! let floor = kdray::generate::axis_grid(4);
//! let ball = kdray::generate::icosphere(2).transformed(0.2, kdray::Vec3::Y)?;
//! let wave = Deformer::new(&ball, Deform::by_name("wave")?)?;
//! let statics = SceneParts { mesh: floor, ..SceneParts::default() };
//! let mut scene = DynamicScene::new(statics, vec![DynamicPart::new(Box::new(wave))])?;
//! let builder = Builder::new(BuildConfig::default());
//! let mut renderer = Renderer::new(RenderSettings::default(), 1)?;
//! let camera = Camera::standard_view(scene.scene().mesh().bounds(), 16, 16);
//! for frame in 0..3 {
//!     scene.set_time(frame as f32 / 2.0)?;
//!     scene.rebuild(&builder)?;
//!     renderer.render(&scene.layers(), scene.scene(), &camera)?;
//! }
//! assert_eq!(scene.static_builds(), 1);
//! # Ok::<(), kdray::Error>(())
//! ```

use glam::{Affine3A, Vec2, Vec3};

use super::animation::Animation;
use super::crowd::CrowdWalk;
use super::instance::Instances;
use super::{Material, Scene, SceneParts, DEFAULT_CREASE_DEGREES};
use crate::build::{build_exact, BuildConfig, Builder};
use crate::geometry::Mesh;
use crate::kdtree::{Layers, Traceable};
use crate::{Error, KdTree};

/// A moving part of a scene: an animation and how it looks.
pub struct DynamicPart {
    /// The motion (its rest mesh gives the topology).
    pub animation: Box<dyn Animation + Send + Sync>,
    /// Its materials; empty: the default material.
    pub materials: Vec<Material>,
    /// The material of each triangle of the rest mesh, an index into
    /// `materials`; empty: material 0 everywhere.
    pub triangle_materials: Vec<u32>,
}

impl DynamicPart {
    /// A part in the default material.
    pub fn new(animation: Box<dyn Animation + Send + Sync>) -> DynamicPart {
        DynamicPart {
            animation,
            materials: Vec::new(),
            triangle_materials: Vec::new(),
        }
    }

    /// A part in one material.
    pub fn with_material(
        animation: Box<dyn Animation + Send + Sync>,
        material: Material,
    ) -> DynamicPart {
        DynamicPart {
            animation,
            materials: vec![material],
            triangle_materials: Vec::new(),
        }
    }
}

/// A crowd traced as instances (paper section 5): one object tree of its
/// model, built once, and a top-level tree over the copies, rebuilt every
/// frame from their transforms, instead of a tree over every triangle.
pub struct InstancedCrowd {
    /// The crowd and its motion.
    pub walk: CrowdWalk,
    /// Its material.
    pub material: Material,
}

/// The instanced crowd of a scene and its frame's transforms.
struct CrowdLayer {
    walk: CrowdWalk,
    instances: Instances,
    transforms: Vec<Affine3A>,
    /// Where its vertices start in the scene's positions.
    start: usize,
}

/// A scene of a static part, built once, and moving parts, rebuilt every
/// frame; see the module docs.
pub struct DynamicScene {
    /// Shading data of every triangle: the static ones, then each part's.
    scene: Scene,
    parts: Vec<DynamicPart>,
    /// Where each part's vertices start in `dynamic_mesh`.
    part_starts: Vec<usize>,
    static_vertices: usize,
    static_mesh: Mesh,
    static_tree: KdTree,
    static_builds: usize,
    dynamic_mesh: Mesh,
    dynamic_tree: KdTree,
    /// The positions of every vertex, static then dynamic, for the scene.
    positions: Vec<Vec3>,
    crowd: Option<CrowdLayer>,
    /// The third layer when there is no instanced crowd.
    empty: KdTree,
}

impl DynamicScene {
    /// The scene of `statics` (its lights and textures are the scene's)
    /// and `parts` at time 0. No tree is built yet: the first
    /// [`DynamicScene::rebuild`] builds the static one, once, with
    /// [`build_exact`], and every rebuild the dynamic one. Shading normals are derived from the
    /// positions ([`Scene::with_derived_normals`]) and follow the motion.
    pub fn new(statics: SceneParts, parts: Vec<DynamicPart>) -> Result<DynamicScene, Error> {
        DynamicScene::assemble(statics, parts, None)
    }

    /// [`DynamicScene::new`] with a crowd traced as instances, its
    /// triangles numbered after every other (as the last part would be).
    pub fn with_instanced_crowd(
        statics: SceneParts,
        parts: Vec<DynamicPart>,
        crowd: InstancedCrowd,
    ) -> Result<DynamicScene, Error> {
        DynamicScene::assemble(statics, parts, Some(crowd))
    }

    fn assemble(
        statics: SceneParts,
        parts: Vec<DynamicPart>,
        crowd: Option<InstancedCrowd>,
    ) -> Result<DynamicScene, Error> {
        let static_vertices = statics.mesh.positions().len();
        let static_len = statics.mesh.len();
        // The dynamic triangles, part after part.
        let rests: Vec<&Mesh> = parts.iter().map(|p| p.animation.rest()).collect();
        let dynamic_mesh = Mesh::concat(&rests)?;
        let mut part_starts = Vec::with_capacity(parts.len());
        let mut start = 0;
        for rest in &rests {
            part_starts.push(start);
            start += rest.positions().len();
        }
        // The merged mesh and its shading parts.
        let crowd_rest = crowd.as_ref().map(|c| c.walk.rest().clone());
        let mut pieces = vec![&statics.mesh, &dynamic_mesh];
        pieces.extend(crowd_rest.as_ref());
        let all = Mesh::concat(&pieces)?;
        let crowd_start = static_vertices + dynamic_mesh.positions().len();
        let statics_mesh = statics.mesh;
        let mut materials = statics.materials;
        if materials.is_empty() {
            materials.push(Material::default());
        }
        let mut triangle_materials = statics.triangle_materials;
        triangle_materials.resize(static_len, 0);
        // The crowd's material (its triangles come last, below).
        let crowd_material = crowd.as_ref().map(|c| {
            materials.push(c.material.clone());
            materials.len() as u32 - 1
        });
        for part in &parts {
            let base = materials.len() as u32;
            let count = part.animation.rest().len();
            if !part.triangle_materials.is_empty() && part.triangle_materials.len() != count {
                return Err(Error::Geometry(format!(
                    "{} triangle materials for a moving part of {count} triangles",
                    part.triangle_materials.len()
                )));
            }
            if part.materials.is_empty() {
                materials.push(Material::default());
            } else {
                materials.extend(part.materials.iter().cloned());
            }
            if part.triangle_materials.is_empty() {
                triangle_materials.extend(std::iter::repeat_n(base, count));
            } else {
                triangle_materials.extend(part.triangle_materials.iter().map(|&m| base + m));
            }
        }
        if let (Some(c), Some(m)) = (&crowd, crowd_material) {
            triangle_materials.extend(std::iter::repeat_n(m, c.walk.rest().len()));
        }
        let uvs = statics.uvs.map(|mut uvs| {
            uvs.resize(all.len(), [Vec2::NAN; 3]);
            uvs
        });
        let positions = all.positions().to_vec();
        let scene = Scene::from_parts(SceneParts {
            mesh: all,
            materials,
            triangle_materials,
            normals: None,
            uvs,
            textures: statics.textures,
            lights: statics.lights,
        })?
        .with_derived_normals(DEFAULT_CREASE_DEGREES);
        let crowd = match crowd {
            Some(InstancedCrowd { walk, .. }) => {
                // The top-level tree is over a few boxes: one worker.
                let top = Builder::new(BuildConfig::default().with_threads(1));
                let mut transforms = Vec::with_capacity(walk.crowd().len());
                walk.crowd().transforms_at(0.0, &mut transforms)?;
                Some(CrowdLayer {
                    instances: Instances::from_crowd(walk.crowd(), 0.0, top)?,
                    transforms,
                    walk,
                    start: crowd_start,
                })
            }
            None => None,
        };
        Ok(DynamicScene {
            scene,
            parts,
            part_starts,
            static_vertices,
            static_mesh: statics_mesh,
            static_tree: KdTree::empty(),
            static_builds: 0,
            dynamic_mesh,
            dynamic_tree: KdTree::empty(),
            positions,
            crowd,
            empty: KdTree::empty(),
        })
    }

    /// Move every part to `time` (0 to 1): the dynamic mesh and the scene's
    /// positions and normals. The trees are not touched: call
    /// [`DynamicScene::rebuild`] next.
    pub fn set_time(&mut self, time: f32) -> Result<(), Error> {
        let dynamic = &mut self.positions[self.static_vertices..];
        for (part, &start) in self.parts.iter().zip(&self.part_starts) {
            let n = part.animation.rest().positions().len();
            part.animation
                .positions_at(time.clamp(0.0, 1.0), &mut dynamic[start..start + n]);
        }
        self.dynamic_mesh
            .set_positions(&dynamic[..self.dynamic_mesh.positions().len()])?;
        if let Some(c) = &mut self.crowd {
            c.walk
                .positions_at(time.clamp(0.0, 1.0), &mut self.positions[c.start..]);
            c.walk
                .crowd()
                .transforms_at(c.walk.seconds_at(time), &mut c.transforms)?;
        }
        self.scene.set_positions(&self.positions)
    }

    /// Rebuild the dynamic tree from scratch with `builder` (its memory is
    /// reused from frame to frame). The static tree is built by the first
    /// call, with the exact builder on `builder`'s threads, and then kept.
    pub fn rebuild(&mut self, builder: &Builder) -> Result<(), Error> {
        if self.static_builds == 0 {
            let config = BuildConfig::default().with_threads(builder.config().threads);
            self.static_tree = build_exact(&self.static_mesh, &config)?;
            self.static_builds += 1;
        }
        builder.rebuild(&self.dynamic_mesh, &mut self.dynamic_tree)?;
        if let Some(c) = &mut self.crowd {
            c.instances.update(&c.transforms)?;
        }
        Ok(())
    }

    /// The trees, to trace as one: static triangles first, then the moving
    /// parts', then the instanced crowd's (an empty third layer without).
    pub fn layers(&self) -> Layers<'_, 3> {
        let crowd: &dyn Traceable = match &self.crowd {
            Some(c) => &c.instances,
            None => &self.empty,
        };
        Layers::new([&self.static_tree, &self.dynamic_tree, crowd])
    }

    /// The instanced crowd's two-level structure, if the scene has one.
    pub fn instances(&self) -> Option<&Instances> {
        self.crowd.as_ref().map(|c| &c.instances)
    }

    /// The scene to shade: every triangle, static then dynamic.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The static tree (built once).
    pub fn static_tree(&self) -> &KdTree {
        &self.static_tree
    }

    /// The dynamic tree (of the last [`DynamicScene::rebuild`]).
    pub fn dynamic_tree(&self) -> &KdTree {
        &self.dynamic_tree
    }

    /// The moving triangles at the current time.
    pub fn dynamic_mesh(&self) -> &Mesh {
        &self.dynamic_mesh
    }

    /// The static triangles.
    pub fn static_mesh(&self) -> &Mesh {
        &self.static_mesh
    }

    /// How many times the static tree has been built: 0 before the first
    /// rebuild, then 1 for good.
    pub fn static_builds(&self) -> usize {
        self.static_builds
    }
}
