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

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use glam::{Affine3A, Vec2};

use super::animation::Animation;
use super::crowd::CrowdWalk;
use super::instance::Instances;
use super::{InstancedObject, Material, Scene, SceneParts, DEFAULT_CREASE_DEGREES};
use crate::build::{build_exact, build_exact_in, BuildConfig, Builder};
use crate::geometry::Mesh;
use crate::kdtree::{Layers, Traceable};
use crate::runtime::WorkerPool;
use crate::{Error, KdTree};

/// Vertices per chunk of the parallel animation pass.
const CHUNK: usize = 4096;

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
}

/// A scene of a static part, built once, and moving parts, rebuilt every
/// frame; see the module docs.
///
/// A frame's update ([`DynamicScene::set_time_on`]) touches only what
/// moves: the moving parts' vertices and normals, written on the worker
/// pool, and the instanced crowd's transforms (one per copy, whatever the
/// model's size: its copies are shaded from the one object-space model,
/// [`Scene::with_instances`]). The static part's positions and normals are
/// written once, when the scene is made.
pub struct DynamicScene {
    /// Shading data of every triangle: the static ones, then each part's,
    /// then the instanced crowd's copies.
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
    crowd: Option<CrowdLayer>,
    /// The time of the last update that succeeded (a failed one goes back
    /// to it).
    time: f32,
    /// The pool of [`DynamicScene::set_time`]: one worker, inline.
    inline: Arc<WorkerPool>,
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
        // The merged mesh of the static and moving triangles, and its
        // shading parts.
        let all = Mesh::concat(&[&statics.mesh, &dynamic_mesh])?;
        let statics_mesh = statics.mesh;
        let mut materials = statics.materials;
        if materials.is_empty() {
            materials.push(Material::default());
        }
        let mut triangle_materials = statics.triangle_materials;
        triangle_materials.resize(static_len, 0);
        // The crowd's material (its copies come last, below).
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
        let uvs = statics.uvs.map(|mut uvs| {
            uvs.resize(all.len(), [Vec2::NAN; 3]);
            uvs
        });
        let mut scene = Scene::from_parts(SceneParts {
            mesh: all,
            materials,
            triangle_materials,
            normals: None,
            uvs,
            textures: statics.textures,
            lights: statics.lights,
        })?
        .with_derived_normals(DEFAULT_CREASE_DEGREES);
        let crowd = match (crowd, crowd_material) {
            (Some(InstancedCrowd { walk, .. }), Some(material)) => {
                // The top-level tree is over a few boxes: one worker.
                let top = Builder::new(BuildConfig::default().with_threads(1));
                let mut transforms = Vec::with_capacity(walk.crowd().len());
                walk.crowd().transforms_at(0.0, &mut transforms)?;
                let object = InstancedObject {
                    mesh: walk.crowd().model().clone(),
                    material,
                    normals: None,
                    uvs: None,
                };
                scene = scene.with_instances(object, &transforms)?;
                Some(CrowdLayer {
                    instances: Instances::from_crowd(walk.crowd(), 0.0, top)?,
                    transforms,
                    walk,
                })
            }
            _ => None,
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
            crowd,
            time: 0.0,
            inline: Arc::new(WorkerPool::new(1)?),
            empty: KdTree::empty(),
        })
    }

    /// [`DynamicScene::set_time_on`] on the calling thread alone.
    pub fn set_time(&mut self, time: f32) -> Result<(), Error> {
        let inline = self.inline.clone();
        self.set_time_on(&inline, time)
    }

    /// Move every part to `time` (0 to 1; clamped), on `pool`'s workers:
    /// the moving parts' vertices in the dynamic mesh and the scene, their
    /// normals derived again, and the instanced crowd's transforms. The
    /// static part and the trees are not touched: call
    /// [`DynamicScene::rebuild`] next. The result is the same, bit for
    /// bit, at any thread count; after the first frame it allocates
    /// nothing.
    ///
    /// Fails with [`Error::Config`] for a time that is not a number and
    /// with [`Error::NonFiniteVertex`] (the index is the dynamic mesh's) if
    /// an animation writes a coordinate that is not finite; the scene is
    /// then moved back to the last time that succeeded.
    pub fn set_time_on(&mut self, pool: &WorkerPool, time: f32) -> Result<(), Error> {
        if time.is_nan() {
            return Err(Error::Config {
                field: "time",
                message: "the animation time is not a number".into(),
            });
        }
        let time = time.clamp(0.0, 1.0);
        match self.move_to(pool, time) {
            Ok(()) => {
                self.time = time;
                Ok(())
            }
            Err(e) => {
                // The last time worked, and works again.
                let _ = self.move_to(pool, self.time);
                Err(e)
            }
        }
    }

    /// [`DynamicScene::set_time_on`] without the way back.
    fn move_to(&mut self, pool: &WorkerPool, time: f32) -> Result<(), Error> {
        if let Some(c) = &mut self.crowd {
            let seconds = c.walk.seconds_at(time);
            c.walk.crowd().transforms_at(seconds, &mut c.transforms)?;
            self.scene.set_instance_transforms(&c.transforms)?;
        }
        // The moving vertices, chunk by chunk, each chunk checked and
        // copied into the scene.
        let (parts, starts) = (&self.parts, &self.part_starts);
        let vertices =
            self.static_vertices..self.static_vertices + self.dynamic_mesh.positions().len();
        let triangles = self.static_mesh.len()..self.static_mesh.len() + self.dynamic_mesh.len();
        let bad = AtomicUsize::new(usize::MAX);
        pool.for_each_chunk_pair_mut(
            self.dynamic_mesh.positions_mut(),
            self.scene.part_positions_mut(vertices.clone()),
            CHUNK,
            |first, out, copy| {
                let end = first + out.len();
                for (part, &start) in parts.iter().zip(starts) {
                    let n = part.animation.rest().positions().len();
                    let (lo, hi) = (first.max(start), end.min(start + n));
                    if lo < hi {
                        part.animation.positions_range(
                            time,
                            lo - start,
                            &mut out[lo - first..hi - first],
                        );
                    }
                }
                if let Some(k) = out.iter().position(|p| !p.is_finite()) {
                    bad.fetch_min(first + k, Ordering::Relaxed);
                }
                copy.copy_from_slice(out);
            },
        );
        let vertex = bad.into_inner();
        if let Some(p) = self.dynamic_mesh.positions().get(vertex) {
            return Err(Error::NonFiniteVertex {
                vertex,
                position: p.to_array(),
            });
        }
        // Their normals.
        self.scene.derive_part_normals(pool, vertices, triangles);
        Ok(())
    }

    /// Rebuild the dynamic tree from scratch with `builder` (its memory is
    /// reused from frame to frame). The static tree is built by the first
    /// call, with the exact builder on `builder`'s workers, and then kept.
    pub fn rebuild(&mut self, builder: &Builder) -> Result<(), Error> {
        let config = BuildConfig::default().with_threads(builder.config().threads);
        let pool = builder.pool()?;
        self.rebuild_with(
            |mesh| build_exact_in(mesh, &config, pool.as_deref()),
            |mesh, tree| builder.rebuild(mesh, tree),
        )
    }

    /// [`DynamicScene::rebuild`] with the exact O(N log N) SAH builder for
    /// the dynamic tree (`config`'s threads and leaf rules): the best trees,
    /// built slower and with fresh memory every frame (for comparing
    /// builders, as `kdray view` does; not allocation-free).
    pub fn rebuild_exact(&mut self, config: &BuildConfig) -> Result<(), Error> {
        self.rebuild_with(
            |mesh| build_exact(mesh, config),
            |mesh, tree| {
                *tree = build_exact(mesh, config)?;
                Ok(())
            },
        )
    }

    /// The static tree (the first time, by `static_build`), the dynamic
    /// tree by `dynamic`, and the crowd's top-level tree.
    fn rebuild_with(
        &mut self,
        static_build: impl FnOnce(&Mesh) -> Result<KdTree, Error>,
        dynamic: impl FnOnce(&Mesh, &mut KdTree) -> Result<(), Error>,
    ) -> Result<(), Error> {
        if self.static_builds == 0 {
            self.static_tree = static_build(&self.static_mesh)?;
            self.static_builds += 1;
        }
        dynamic(&self.dynamic_mesh, &mut self.dynamic_tree)?;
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

    /// Every triangle of the frame as one world-space mesh: static, moving,
    /// then the instanced crowd's copies (what one tree over the whole
    /// scene would be built from; it allocates, for checks).
    pub fn merged_mesh(&self) -> Result<Mesh, Error> {
        self.scene.flattened_mesh()
    }

    /// The instanced crowd's two-level structure, if the scene has one.
    pub fn instances(&self) -> Option<&Instances> {
        self.crowd.as_ref().map(|c| &c.instances)
    }

    /// The scene to shade: every triangle, static then dynamic, then the
    /// instanced crowd's copies (shaded as instances).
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
