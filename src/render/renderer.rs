//! The tiled ray tracer: 16 x 16 pixel tiles are the tasks of a
//! [`WorkerPool`] task phase, 4 x 4 ray packets inside a tile.

use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;

use super::camera::Camera;
use super::color::encode_rgb8;
use super::frame::{Frame, RayCounts};
use crate::geometry::{Hit, Ray};
use crate::kdtree::packet::{for_each_lane as lanes, LaneMask, PACKET_LANES};
use crate::kdtree::Traceable;
use crate::runtime::{TaskPool, WorkerPool};
use crate::scene::{Scene, Surface};
use crate::Error;

/// The side of a tile, in pixels: a tile is one task.
pub const TILE_SIZE: u32 = 16;

/// The side of a ray packet, in pixels (4 x 4 = 16 rays).
pub const PACKET_SIZE: u32 = 4;

/// The default bound on mirror bounces.
pub const DEFAULT_REFLECT_DEPTH: u32 = 2;

/// The most mirror bounces a render follows, whatever it asks for (each
/// bounce is a level of recursion on a worker's stack).
pub const MAX_REFLECT_DEPTH: u32 = 16;

/// Secondary rays start this far off the surface, relative to the scene's
/// size plus the hit point's distance from the origin (float precision).
const SURFACE_OFFSET_REL: f32 = 1e-5;

/// How rays are traced through the tree. Both give the same image, pixel
/// for pixel: packet traversal returns exactly the single-ray answers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Tracing {
    /// 4 x 4 packets ([`KdTree::intersect_packet`](crate::KdTree::intersect_packet), [`KdTree::occluded_packet`](crate::KdTree::occluded_packet)).
    #[default]
    Packets,
    /// One ray at a time ([`KdTree::intersect`](crate::KdTree::intersect), [`KdTree::occluded`](crate::KdTree::occluded)).
    SingleRays,
}

/// What a render does. Every field says its default.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderSettings {
    /// Packets or single rays (default packets).
    pub tracing: Tracing,
    /// Trace a shadow ray from each hit toward each light (default true);
    /// without, every light reaches every surface that faces it.
    pub shadows: bool,
    /// Mirror bounces for reflective materials (default 2, at most
    /// [`MAX_REFLECT_DEPTH`]).
    pub reflect_depth: u32,
    /// Look up diffuse textures (default true).
    pub textures: bool,
    /// Ambient light, as a fraction of each surface's diffuse colour
    /// (default 0.1).
    pub ambient: f32,
    /// Linear colour of rays that hit nothing (default a dark blue-grey).
    pub background: Vec3,
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            tracing: Tracing::Packets,
            shadows: true,
            reflect_depth: DEFAULT_REFLECT_DEPTH,
            textures: true,
            ambient: 0.1,
            background: Vec3::new(0.02, 0.025, 0.035),
        }
    }
}

/// Renders frames of a [`Scene`] through its [`KdTree`](crate::KdTree) on a worker pool.
/// It keeps its task pool and pixel buffer from frame to frame.
///
/// ```
/// use kdray::build::{Builder, BuildConfig};
/// use kdray::render::{Camera, Renderer, RenderSettings};
/// use kdray::scene::Scene;
/// let scene = Scene::from_mesh(kdray::generate::icosphere(2));
/// let tree = Builder::new(BuildConfig::default()).build(scene.mesh())?;
/// let camera = Camera::standard_view(scene.mesh().bounds(), 32, 32);
/// let mut renderer = Renderer::new(RenderSettings::default(), 1)?;
/// let frame = renderer.render(&tree, &scene, &camera)?;
/// assert_eq!(frame.counts.primary, 32 * 32);
/// assert_eq!(frame.counts.shadow, 0); // the scene has no light
/// # Ok::<(), kdray::Error>(())
/// ```
#[derive(Debug)]
pub struct Renderer {
    pool: Arc<WorkerPool>,
    tiles: TaskPool<u32>,
    pixels: Vec<AtomicU32>,
    settings: RenderSettings,
}

impl Renderer {
    /// A renderer on a pool of its own with `threads` workers (0: all cores).
    pub fn new(settings: RenderSettings, threads: usize) -> Result<Renderer, Error> {
        Ok(Renderer::with_pool(
            Arc::new(WorkerPool::new(threads)?),
            settings,
        ))
    }

    /// A renderer on a shared pool (the builder's, say).
    pub fn with_pool(pool: Arc<WorkerPool>, settings: RenderSettings) -> Renderer {
        Renderer {
            pool,
            tiles: TaskPool::new(),
            pixels: Vec::new(),
            settings,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &RenderSettings {
        &self.settings
    }

    /// The settings, to change between frames.
    pub fn settings_mut(&mut self) -> &mut RenderSettings {
        &mut self.settings
    }

    /// The worker pool.
    pub fn pool(&self) -> &Arc<WorkerPool> {
        &self.pool
    }

    /// Render one frame of `scene`, whose mesh `tree` was built over, seen
    /// by `camera` (its size is the frame's). `tree` is a [`KdTree`](crate::KdTree) or
    /// anything else [`Traceable`] whose primitive `i` is the scene's
    /// triangle `i`: [`Layers`](crate::kdtree::Layers) of a static and a dynamic tree,
    /// say, over the scene that merges their meshes, or of a tree and an
    /// [`Instances`](crate::scene::instance::Instances) over a scene with
    /// instanced copies ([`Scene::with_instances`]).
    pub fn render<T: Traceable + ?Sized>(
        &mut self,
        tree: &T,
        scene: &Scene,
        camera: &Camera,
    ) -> Result<Frame, Error> {
        if tree.prim_count() != scene.prim_count() {
            return Err(Error::Geometry(format!(
                "the tree holds {} triangles but the scene has {}",
                tree.prim_count(),
                scene.prim_count()
            )));
        }
        let (width, height) = (camera.width, camera.height);
        let tiles_x = width.div_ceil(TILE_SIZE);
        let tile_count = tiles_x as usize * height.div_ceil(TILE_SIZE) as usize;
        // The ring holds every tile of the frame.
        if self.tiles.capacity() < tile_count {
            self.tiles = TaskPool::with_capacity(tile_count)?;
        }
        let pixel_count = width as usize * height as usize;
        if self.pixels.len() != pixel_count {
            self.pixels = (0..pixel_count).map(|_| AtomicU32::new(0)).collect();
        }
        let tracer = Tracer::new(tree, scene, &self.settings);
        let totals = SharedCounts::default();
        let start = Instant::now();
        // Seed the ring with the tiles; any it cannot take (none, as it is
        // sized for the frame) the caller renders after the phase.
        let tiles = &self.tiles;
        let seeded = (0..tile_count as u32)
            .take_while(|&tile| tiles.try_push(tile).is_ok())
            .count() as u32;
        let pixels = &self.pixels;
        let render_tile = |tile: u32| {
            let (tx, ty) = (tile % tiles_x, tile / tiles_x);
            let counts = tracer.render_tile(camera, tx * TILE_SIZE, ty * TILE_SIZE, pixels);
            totals.add(&counts);
        };
        self.pool.run_tasks(tiles, |_, tile| render_tile(tile));
        (seeded..tile_count as u32).for_each(render_tile);
        let render_time = start.elapsed();
        let pixels = self
            .pixels
            .iter()
            .map(|p| {
                let [r, g, b, _] = p.load(Ordering::Relaxed).to_le_bytes();
                [r, g, b]
            })
            .collect();
        Ok(Frame {
            width,
            height,
            pixels,
            counts: totals.get(),
            render_time,
        })
    }
}

/// The frame's counters, summed once per tile.
#[derive(Default)]
struct SharedCounts([AtomicU64; 5]);

impl SharedCounts {
    fn add(&self, c: &RayCounts) {
        let values = [
            c.primary,
            c.shadow,
            c.reflection,
            c.texture_lookups,
            c.single_lanes,
        ];
        for (total, v) in self.0.iter().zip(values) {
            total.fetch_add(v, Ordering::Relaxed);
        }
    }

    fn get(&self) -> RayCounts {
        let [primary, shadow, reflection, texture_lookups, single_lanes] =
            std::array::from_fn(|i| self.0[i].load(Ordering::Relaxed));
        RayCounts {
            primary,
            shadow,
            reflection,
            texture_lookups,
            single_lanes,
        }
    }
}

/// Which counter a batch of rays goes to.
#[derive(Clone, Copy, PartialEq, Eq)]
enum RayKind {
    Primary,
    Reflection,
}

/// The shading state of one lane that hit something.
#[derive(Clone, Copy)]
struct Shade {
    surface: Surface,
    albedo: Vec3,
    /// Where secondary rays start: the hit point nudged off the surface on
    /// the side the ray came from.
    origin: Vec3,
    /// Unit direction toward the eye (or the previous bounce).
    view: Vec3,
}

/// One frame's tracing context, shared by all tiles.
struct Tracer<'a, T: ?Sized> {
    tree: &'a T,
    scene: &'a Scene,
    settings: &'a RenderSettings,
    /// The scene's size, for the surface offset of secondary rays.
    scale: f32,
    /// Texture work only when the scene has textures and coordinates.
    textures: bool,
    /// Reflection rays only when some material reflects.
    reflect_depth: u32,
}

const LANES: usize = PACKET_LANES;

impl<'a, T: Traceable + ?Sized> Tracer<'a, T> {
    fn new(tree: &'a T, scene: &'a Scene, settings: &'a RenderSettings) -> Tracer<'a, T> {
        // The tree's root box is the scene's, without a pass over the mesh.
        let bounds = tree.bounds();
        let scale = if bounds.is_empty() {
            1.0
        } else {
            bounds.extent().length()
        };
        let reflect_depth = if scene.has_reflective_material() {
            settings.reflect_depth.min(MAX_REFLECT_DEPTH)
        } else {
            0
        };
        Tracer {
            tree,
            scene,
            settings,
            scale,
            textures: settings.textures && scene.has_textures(),
            reflect_depth,
        }
    }

    /// Render the tile whose top-left pixel is `(x0, y0)`, packet by packet.
    fn render_tile(&self, camera: &Camera, x0: u32, y0: u32, pixels: &[AtomicU32]) -> RayCounts {
        let mut counts = RayCounts::default();
        let pixel_rays = camera.pixel_rays();
        let x_end = (x0 + TILE_SIZE).min(camera.width);
        let y_end = (y0 + TILE_SIZE).min(camera.height);
        for py in (y0..y_end).step_by(PACKET_SIZE as usize) {
            for px in (x0..x_end).step_by(PACKET_SIZE as usize) {
                // The packet's rays, lane i at (px + i % 4, py + i / 4).
                let mut rays = [Ray::new(camera.eye, camera.forward); LANES];
                let mut mask: LaneMask = 0;
                for (i, ray) in rays.iter_mut().enumerate() {
                    let (x, y) = (px + i as u32 % PACKET_SIZE, py + i as u32 / PACKET_SIZE);
                    if x < x_end && y < y_end {
                        *ray = pixel_rays.primary_ray(x, y);
                        mask |= 1 << i;
                    }
                }
                let colors = self.trace(
                    &rays,
                    mask,
                    self.reflect_depth,
                    RayKind::Primary,
                    &mut counts,
                );
                lanes(mask, |i| {
                    let (x, y) = (px + i as u32 % PACKET_SIZE, py + i as u32 / PACKET_SIZE);
                    let [r, g, b] = encode_rgb8(colors[i]);
                    let packed = u32::from_le_bytes([r, g, b, 255]);
                    pixels[y as usize * camera.width as usize + x as usize]
                        .store(packed, Ordering::Relaxed);
                });
            }
        }
        counts
    }

    /// The colour seen along each ray of `mask`, following up to `depth`
    /// mirror bounces.
    fn trace(
        &self,
        rays: &[Ray; LANES],
        mask: LaneMask,
        depth: u32,
        kind: RayKind,
        counts: &mut RayCounts,
    ) -> [Vec3; LANES] {
        let n = u64::from(mask.count_ones());
        match kind {
            RayKind::Primary => counts.primary += n,
            RayKind::Reflection => counts.reflection += n,
        }
        let hits = self.closest(rays, mask, counts);
        let mut colors = [Vec3::ZERO; LANES];
        let mut shades: [Option<Shade>; LANES] = [None; LANES];
        let materials = self.scene.materials();

        // Surfaces, textures and the ambient term.
        lanes(mask, |i| {
            let Some(hit) = &hits[i] else {
                colors[i] = self.settings.background;
                return;
            };
            let ray = &rays[i];
            let surface = self
                .scene
                .surface(ray, hit, self.tree.traced_triangle(hit.prim));
            let material = &materials[surface.material as usize];
            let mut albedo = material.diffuse;
            if self.textures {
                if let (Some(t), Some(uv)) = (material.diffuse_texture, surface.uv) {
                    albedo *= self.scene.textures()[t].sample(uv);
                    counts.texture_lookups += 1;
                }
            }
            let offset = SURFACE_OFFSET_REL * (self.scale + surface.position.abs().max_element());
            colors[i] = albedo * self.settings.ambient;
            shades[i] = Some(Shade {
                surface,
                albedo,
                origin: surface.position + surface.normal * offset,
                view: -ray.dir.normalize_or_zero(),
            });
        });
        let surfaced: LaneMask = shades
            .iter()
            .enumerate()
            .fold(0, |m, (i, s)| m | (LaneMask::from(s.is_some()) << i));

        // Each light: one shadow ray per lane that faces it.
        for light in &self.scene.lights {
            let mut shadow_rays = *rays;
            let mut facing: LaneMask = 0;
            lanes(surfaced, |i| {
                let Some(s) = &shades[i] else { return };
                let to_light = light.position - s.origin;
                if s.surface.normal.dot(to_light) > 0.0
                    && s.surface.shading_normal.dot(to_light) > 0.0
                {
                    shadow_rays[i] = Ray::with_interval(s.origin, to_light, 0.0, 1.0);
                    facing |= 1 << i;
                }
            });
            let blocked = if self.settings.shadows && facing != 0 {
                counts.shadow += u64::from(facing.count_ones());
                self.occluded(&shadow_rays, facing, counts)
            } else {
                0
            };
            lanes(facing & !blocked, |i| {
                let Some(s) = &shades[i] else { return };
                let material = &materials[s.surface.material as usize];
                let l = shadow_rays[i].dir.normalize();
                let n = s.surface.shading_normal;
                let mut c = s.albedo * n.dot(l);
                if material.specular != Vec3::ZERO {
                    let h = (l + s.view).normalize_or_zero();
                    c += material.specular * n.dot(h).max(0.0).powf(material.shininess.max(1.0));
                }
                colors[i] += light.color * c;
            });
        }

        // Mirror reflection, by a packet of the reflected rays.
        if depth > 0 {
            let mut reflected = *rays;
            let mut mirror: LaneMask = 0;
            lanes(surfaced, |i| {
                let Some(s) = &shades[i] else { return };
                if !materials[s.surface.material as usize].is_reflective() {
                    return;
                }
                let d = -s.view;
                let n = s.surface.shading_normal;
                let mut r = d - 2.0 * d.dot(n) * n;
                if r.dot(s.surface.normal) <= 0.0 {
                    let g = s.surface.normal;
                    r = d - 2.0 * d.dot(g) * g;
                }
                reflected[i] = Ray::new(s.origin, r);
                mirror |= 1 << i;
            });
            if mirror != 0 {
                let bounced =
                    self.trace(&reflected, mirror, depth - 1, RayKind::Reflection, counts);
                lanes(mirror, |i| {
                    if let Some(s) = &shades[i] {
                        colors[i] +=
                            materials[s.surface.material as usize].reflectivity * bounced[i];
                    }
                });
            }
        }
        colors
    }

    /// Closest hits of the lanes of `mask`.
    fn closest(
        &self,
        rays: &[Ray; LANES],
        mask: LaneMask,
        counts: &mut RayCounts,
    ) -> [Option<Hit>; LANES] {
        match self.settings.tracing {
            Tracing::Packets => {
                let p = self.tree.intersect_packet(rays, mask);
                counts.single_lanes += u64::from(p.single.count_ones());
                p.hits
            }
            Tracing::SingleRays => {
                let mut hits = [None; LANES];
                lanes(mask, |i| hits[i] = self.tree.intersect(&rays[i]));
                hits
            }
        }
    }

    /// The lanes of `mask` whose ray hits something.
    fn occluded(&self, rays: &[Ray; LANES], mask: LaneMask, counts: &mut RayCounts) -> LaneMask {
        match self.settings.tracing {
            Tracing::Packets => {
                let p = self.tree.occluded_packet(rays, mask);
                counts.single_lanes += u64::from(p.single.count_ones());
                p.occluded
            }
            Tracing::SingleRays => {
                let mut blocked = 0;
                lanes(mask, |i| {
                    blocked |= LaneMask::from(self.tree.occluded(&rays[i])) << i
                });
                blocked
            }
        }
    }
}
