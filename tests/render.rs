//! The packet tracer and the renderer: packets equal single rays ray for ray,
//! textures show, counters see what a scene skips.

mod common;

use common::*;
use kdray::build::{BuildConfig, Builder};
use kdray::generate;
use kdray::kdtree::packet::{LaneMask, ALL_LANES, PACKET_LANES};
use kdray::render::{Camera, Frame, RenderSettings, Renderer, Tracing};
use kdray::scene::{Material, Scene, SceneParts};
use kdray::{Hit, KdTree, Mesh, Ray, Vec3};

/// The same hit to the bit: triangle, `t`, `u` and `v`.
fn same_bits(a: &Option<Hit>, b: &Option<Hit>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => {
            a.prim == b.prim
                && a.t.to_bits() == b.t.to_bits()
                && a.u.to_bits() == b.u.to_bits()
                && a.v.to_bits() == b.v.to_bits()
        }
        _ => false,
    }
}

/// Every ray in 4x4 blocks of the image (camera order), as the renderer
/// makes packets, and the rest in 16s: each lane's answer must be the
/// single ray's, bit for bit.
fn assert_packets_equal_single(
    what: &str,
    tree: &KdTree,
    packets: &[([Ray; PACKET_LANES], LaneMask)],
) {
    let mut bad = 0;
    let mut single = 0u32;
    let mut first = None;
    for (rays, mask) in packets {
        let hits = tree.intersect_packet(rays, *mask);
        let occ = tree.occluded_packet(rays, *mask);
        single += hits.single.count_ones();
        for (i, ray) in rays.iter().enumerate() {
            let on = mask & (1 << i) != 0;
            let want = if on { tree.intersect(ray) } else { None };
            let want_occ = on && tree.occluded(ray);
            let got_occ = occ.occluded & (1 << i) != 0;
            if !same_bits(&hits.hits[i], &want) || got_occ != want_occ {
                bad += 1;
                first.get_or_insert_with(|| {
                    format!(
                        "{ray:?}: single {want:?} ({want_occ}), packet {:?} ({got_occ})",
                        hits.hits[i]
                    )
                });
            }
        }
    }
    assert_eq!(
        bad,
        0,
        "{what}: {bad} lanes differ; first: {}",
        first.unwrap_or_default()
    );
    eprintln!(
        "{what}: {} packets, {single} lanes traced singly",
        packets.len()
    );
}

fn camera_packets(camera: &Camera) -> Vec<([Ray; PACKET_LANES], LaneMask)> {
    let mut out = Vec::new();
    for by in (0..camera.height).step_by(4) {
        for bx in (0..camera.width).step_by(4) {
            let mut rays = [Ray::new(Vec3::ZERO, Vec3::X); PACKET_LANES];
            let mut mask: LaneMask = 0;
            for i in 0..PACKET_LANES as u32 {
                let (x, y) = (bx + i % 4, by + i / 4);
                if x < camera.width && y < camera.height {
                    rays[i as usize] = camera.primary_ray(x, y);
                    mask |= 1 << i;
                }
            }
            out.push((rays, mask));
        }
    }
    out
}

fn chunk_packets(rays: &[Ray]) -> Vec<([Ray; PACKET_LANES], LaneMask)> {
    rays.chunks(PACKET_LANES)
        .map(|chunk| {
            let mut lanes = [Ray::new(Vec3::ZERO, Vec3::X); PACKET_LANES];
            lanes[..chunk.len()].copy_from_slice(chunk);
            let mask = if chunk.len() == PACKET_LANES {
                ALL_LANES
            } else {
                (1 << chunk.len()) - 1
            };
            (lanes, mask)
        })
        .collect()
}

#[test]
fn packets_equal_single_rays_on_shared_meshes() {
    for name in SHARED_MESHES {
        let mesh = load_shared(name);
        let tree = Builder::new(BuildConfig::default()).build(&mesh).unwrap();
        let camera = Camera::standard_view(mesh.bounds(), 256, 256);
        assert_packets_equal_single(name, &tree, &camera_packets(&camera));
        let rays = generate::rays_at(mesh.bounds(), 20_000, 17);
        assert_packets_equal_single(
            &format!("{name}, random rays"),
            &tree,
            &chunk_packets(&rays),
        );
    }
}

/// Random packets of nearly parallel rays around a random ray: origins and
/// directions jittered by `spread`, so that lanes sometimes disagree.
fn jittered_packets(
    bounds: kdray::Aabb,
    n: usize,
    spread: f32,
    seed: u64,
) -> Vec<([Ray; PACKET_LANES], LaneMask)> {
    let bases = generate::rays_at(bounds, n, seed);
    let mut rng = generate::Rng::new(seed ^ 0x5eed);
    let size = bounds.extent().length().max(1e-6);
    bases
        .iter()
        .enumerate()
        .map(|(k, base)| {
            let rays = std::array::from_fn(|_| {
                let origin = base.origin + rng.direction() * (spread * size * rng.f32());
                let dir = base.dir.normalize() + rng.direction() * (spread * rng.f32());
                match k % 3 {
                    0 => Ray::new(origin, dir),
                    // Short intervals and starts inside the scene.
                    1 => Ray::with_interval(origin, dir, 0.2 * size, 0.9 * size),
                    _ => Ray::with_interval(origin, dir, 0.0, size * rng.range(0.1, 2.0)),
                }
            });
            let mask = if k % 5 == 0 {
                rng.next_u64() as LaneMask
            } else {
                ALL_LANES
            };
            (rays, mask)
        })
        .collect()
}

#[test]
fn jittered_packets_equal_single_rays() {
    for name in ["stanford-bunny.obj", "fandisk.obj", "teapot.obj"] {
        let mesh = load_shared(name);
        let tree = Builder::new(BuildConfig::default()).build(&mesh).unwrap();
        for (k, spread) in [0.001f32, 0.02, 0.2].into_iter().enumerate() {
            let packets = jittered_packets(mesh.bounds(), 1500, spread, 40 + k as u64);
            assert_packets_equal_single(&format!("{name}, spread {spread}"), &tree, &packets);
        }
    }
}

#[test]
fn hostile_scenes_packets_equal_single_rays() {
    let scenes = [
        ("axis grid", generate::axis_grid(8)),
        ("coincident", generate::coincident(300)),
        ("zero area", generate::zero_area_mix(1000, 2)),
        ("needles", generate::needles(500, 3)),
        ("planar", generate::planar_soup(1000, 4)),
        ("cube", generate::cube()),
        ("icosphere", generate::icosphere(3)),
    ];
    for (what, mesh) in &scenes {
        let tree = Builder::new(BuildConfig::default()).build(mesh).unwrap();
        let b = mesh.bounds();
        let mut packets = jittered_packets(b, 600, 0.01, 9);
        packets.extend(camera_packets(&Camera::standard_view(b, 64, 64)));
        // Packets exactly along the grid planes and axes, through vertices.
        for i in 0..40 {
            let s = i as f32 / 39.0;
            let rays: [Ray; PACKET_LANES] = std::array::from_fn(|l| {
                let o =
                    b.min + b.extent() * Vec3::new(s, (l % 4) as f32 / 3.0, (l / 4) as f32 / 3.0);
                Ray::new(
                    o - Vec3::new(0.5, 1e-3, 2e-3),
                    Vec3::new(1.0, 1e-3 * s, 2e-3),
                )
            });
            packets.push((rays, ALL_LANES));
        }
        assert_packets_equal_single(what, &tree, &packets);
    }
}

#[test]
fn packets_of_directions_of_extreme_size_equal_single_rays() {
    // The directions the `traverse` fuzz target found hard (huge, denormal,
    // or with components whose ratios underflow), as packets whose lanes
    // agree in signs and main axis: 4x4 origins across the grid's lattice,
    // a denormal before its first plane.
    let mesh = Mesh::concat(&[&generate::cube(), &generate::axis_grid(4)]).unwrap();
    let tree = Builder::new(BuildConfig::default()).build(&mesh).unwrap();
    let dirs = [
        Vec3::new(f32::MAX, 1e-3, 2e-3),
        Vec3::new(f32::MAX, f32::MAX, 1e-45),
        Vec3::new(1e38, 6.71176e-40, 1.1865999e-30),
        Vec3::new(9.999845e37, 2.938736e-39, 1e-20),
        Vec3::new(1.0738807e-38, 6.71176e-40, 1e-45),
        Vec3::new(1e-44, 1e-45, 3e-45),
        Vec3::new(1.0, 1e-30, 1e-40),
    ];
    let mut packets = Vec::new();
    for d in dirs {
        for back in [0.0, 2.938736e-39, 1e-3] {
            for sign in [1.0, -1.0] {
                let rays: [Ray; PACKET_LANES] = std::array::from_fn(|l| {
                    let (u, v) = ((l % 4) as f32 / 4.0, (l / 4) as f32 / 4.0);
                    let start = if sign > 0.0 { -back } else { 1.0 + back };
                    Ray::new(Vec3::new(start, u, v), d * Vec3::new(sign, 1.0, 1.0))
                });
                packets.push((rays, ALL_LANES));
            }
        }
    }
    assert_packets_equal_single("extreme directions", &tree, &packets);
}

// ---------------------------------------------------------------- rendering

fn render(scene: &Scene, size: u32, settings: RenderSettings) -> Frame {
    let tree = Builder::new(BuildConfig::default())
        .build(scene.mesh())
        .unwrap();
    let camera = Camera::standard_view(scene.mesh().bounds(), size, size);
    let mut renderer = Renderer::new(settings, 2).unwrap();
    renderer.render(&tree, scene, &camera).unwrap()
}

fn single_rays() -> RenderSettings {
    RenderSettings {
        tracing: Tracing::SingleRays,
        ..RenderSettings::default()
    }
}

fn lit(mut scene: Scene, lights: usize) -> Scene {
    scene.lights = Camera::standard_lights(scene.mesh().bounds(), lights);
    scene
}

#[test]
fn spot_shows_its_texture_and_packets_match_single_rays() {
    let loaded = kdray::scene::obj::load_scene(shared_path("spot/spot.obj")).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let scene = lit(loaded.scene, 1);
    assert!(scene.has_textures());
    let textured = render(&scene, 256, RenderSettings::default());
    let plain = render(
        &scene,
        256,
        RenderSettings {
            textures: false,
            ..RenderSettings::default()
        },
    );
    let single = render(&scene, 256, single_rays());
    assert!(textured.counts.texture_lookups > 0);
    assert_eq!(plain.counts.texture_lookups, 0);
    let differing = textured
        .pixels()
        .iter()
        .zip(plain.pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert!(differing > 1000, "only {differing} pixels show the texture");
    assert_eq!(
        textured.pixels(),
        single.pixels(),
        "packets and single rays differ"
    );
    assert_eq!(textured.counts.rays(), single.counts.rays());
    assert_eq!(single.counts.single_lanes, 0);
}

#[test]
fn counters_see_what_a_scene_skips() {
    let bunny = Scene::from_mesh(load_shared("stanford-bunny.obj"));
    // No light: no shadow rays. No reflective material: no reflection rays.
    // No texture coordinates: no texture lookups.
    let dark = render(&bunny, 64, RenderSettings::default());
    assert_eq!(dark.counts.primary, 64 * 64);
    assert_eq!(
        (
            dark.counts.shadow,
            dark.counts.reflection,
            dark.counts.texture_lookups
        ),
        (0, 0, 0)
    );
    // One light: one shadow ray per hit that faces it, at most.
    let bunny = lit(bunny, 2);
    let frame = render(&bunny, 64, RenderSettings::default());
    assert!(frame.counts.shadow > 0 && frame.counts.shadow <= 2 * 64 * 64);
    assert_eq!(frame.counts.reflection, 0);
    // Shadows off: lights still shade, no shadow rays.
    let unshadowed = render(
        &bunny,
        64,
        RenderSettings {
            shadows: false,
            ..RenderSettings::default()
        },
    );
    assert_eq!(unshadowed.counts.shadow, 0);
    assert_ne!(unshadowed.pixels(), dark.pixels());
}

#[test]
fn empty_scene_renders_the_background() {
    let scene = lit(Scene::empty(), 1);
    let settings = RenderSettings::default();
    let frame = render(&scene, 40, settings.clone());
    let background = kdray::render::color::encode_rgb8(settings.background);
    assert!(frame.pixels().iter().all(|&p| p == background));
    assert_eq!(frame.counts.primary, 40 * 40);
    assert_eq!(frame.counts.rays(), 40 * 40);
}

/// A mirror ball over a grey floor.
fn mirror_scene() -> Scene {
    let ball = generate::icosphere(3);
    let floor = kdray::Mesh::new(
        vec![
            Vec3::new(-4.0, -1.0, -4.0),
            Vec3::new(4.0, -1.0, -4.0),
            Vec3::new(4.0, -1.0, 4.0),
            Vec3::new(-4.0, -1.0, 4.0),
        ],
        vec![[0, 2, 1], [0, 3, 2]],
    )
    .unwrap();
    let mesh = Mesh::concat(&[&ball, &floor]).unwrap();
    let mut triangle_materials = vec![1; ball.len()];
    triangle_materials.extend([0, 0]);
    let mirror = Material {
        name: "mirror".into(),
        reflectivity: Vec3::splat(0.8),
        ..Material::default()
    };
    let scene = Scene::from_parts(SceneParts {
        normals: Some(kdray::scene::derive_normals(&mesh, 60.0)),
        mesh,
        materials: vec![Material::default(), mirror],
        triangle_materials,
        ..SceneParts::default()
    })
    .unwrap();
    lit(scene, 3)
}

#[test]
fn reflections_are_traced_to_the_depth_and_match_single_rays() {
    let scene = mirror_scene();
    assert!(scene.has_reflective_material());
    let frame = render(&scene, 96, RenderSettings::default());
    let single = render(&scene, 96, single_rays());
    assert!(frame.counts.reflection > 0);
    assert_eq!(frame.pixels(), single.pixels());
    assert_eq!(frame.counts.rays(), single.counts.rays());
    let flat = render(
        &scene,
        96,
        RenderSettings {
            reflect_depth: 0,
            ..RenderSettings::default()
        },
    );
    assert_eq!(flat.counts.reflection, 0);
    assert_ne!(flat.pixels(), frame.pixels());
    // One bounce traces fewer reflection rays than two.
    let once = render(
        &scene,
        96,
        RenderSettings {
            reflect_depth: 1,
            ..RenderSettings::default()
        },
    );
    assert!(0 < once.counts.reflection && once.counts.reflection <= frame.counts.reflection);
}

// ---------------------------------------------------------------- loading

fn scratch(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("kdray-render-{}-{name}", std::process::id()));
    std::fs::create_dir_all(dir.join("mats")).unwrap();
    dir
}

#[test]
fn obj_with_objects_materials_and_textures_beside_the_mtl() {
    let dir = scratch("objects");
    std::fs::copy(
        shared_path("spot/spot_texture.png"),
        dir.join("mats/wood.png"),
    )
    .unwrap();
    // The texture path is relative to the MTL file, which is in `mats/`.
    std::fs::write(
        dir.join("mats/two.mtl"),
        "newmtl wood\nKd 1 1 1\nmap_Kd wood.png\n\nnewmtl chrome\nKd 0.1 0.1 0.1\nKs 0.9 0.9 0.9\nillum 3\n",
    )
    .unwrap();
    let obj = "mtllib mats/two.mtl\n\
        o floor\nusemtl wood\n\
        v -1 0 -1\nv 1 0 -1\nv 1 0 1\nv -1 0 1\n\
        vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n\
        f 1/1 2/2 3/3 4/4\n\
        o wedge\nusemtl chrome\n\
        v 0 0.2 0\nv 0.5 0.2 0\nv 0 0.7 0\nv 0 0.2 0.5\n\
        f 6 7 8\nf 5 7 8\nf 5 8 6\n\
        o loose\nusemtl undefined\n\
        f 5 6 7\n";
    std::fs::write(dir.join("scene.obj"), obj).unwrap();
    let loaded = kdray::scene::obj::load_scene(dir.join("scene.obj")).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let scene = loaded.scene;
    // Quads triangulated: 2 + 3 + 1 triangles.
    assert_eq!(scene.mesh().len(), 6);
    let names: Vec<&str> = scene.materials().iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, ["wood", "chrome", "default"]);
    let per_triangle: Vec<u32> = (0..6).map(|i| scene.triangle_material(i)).collect();
    assert_eq!(per_triangle, [0, 0, 1, 1, 1, 2]);
    assert_eq!(scene.textures().len(), 1);
    assert_eq!(scene.materials()[0].diffuse_texture, Some(0));
    assert!(scene.has_textures() && scene.has_reflective_material());
    let uvs = scene.uvs().unwrap();
    assert!(uvs[0].iter().all(|uv| uv.is_finite()) && uvs[2].iter().all(|uv| uv.is_nan()));
    // It renders: textured floor, mirror wedge.
    let frame = render(&lit(scene, 1), 48, RenderSettings::default());
    assert!(
        frame.counts.texture_lookups > 0 && frame.counts.reflection > 0,
        "{:?}",
        frame.counts
    );
}

#[test]
fn missing_mtl_and_texture_are_warnings() {
    let dir = scratch("missing");
    std::fs::write(
        dir.join("a.obj"),
        "mtllib nowhere.mtl\nusemtl x\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n",
    )
    .unwrap();
    let loaded = kdray::scene::obj::load_scene(dir.join("a.obj")).unwrap();
    assert_eq!(loaded.warnings.len(), 1);
    assert!(
        loaded.warnings[0].to_string().contains("nowhere.mtl"),
        "{}",
        loaded.warnings[0]
    );
    assert_eq!(loaded.scene.materials().len(), 1);
    std::fs::write(dir.join("b.mtl"), "newmtl x\nmap_Kd gone.png\n").unwrap();
    std::fs::write(
        dir.join("b.obj"),
        "mtllib b.mtl\nusemtl x\nv 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1\n",
    )
    .unwrap();
    let loaded = kdray::scene::obj::load_scene(dir.join("b.obj")).unwrap();
    assert_eq!(loaded.warnings.len(), 1);
    assert!(
        loaded.warnings[0].to_string().contains("gone.png"),
        "{}",
        loaded.warnings[0]
    );
    assert_eq!(loaded.scene.materials()[0].diffuse_texture, None);
    assert!(!loaded.scene.has_textures());
}

#[test]
fn no_uvs_no_texture_work() {
    // Spot's geometry with its material but its texture coordinates cut:
    // the texture is not even loaded.
    let dir = scratch("no-uvs");
    let text = std::fs::read_to_string(shared_path("spot/spot.obj")).unwrap();
    let stripped: String = text
        .lines()
        .filter(|l| !l.starts_with("vt "))
        .map(|l| {
            if let Some(face) = l.strip_prefix("f ") {
                let corners: Vec<&str> = face
                    .split_whitespace()
                    .map(|c| c.split('/').next().unwrap())
                    .collect();
                format!("f {}\n", corners.join(" "))
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    std::fs::write(dir.join("spot.obj"), stripped).unwrap();
    std::fs::copy(shared_path("spot/spot.mtl"), dir.join("spot.mtl")).unwrap();
    let loaded = kdray::scene::obj::load_scene(dir.join("spot.obj")).unwrap();
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    assert!(loaded.scene.uvs().is_none() && loaded.scene.textures().is_empty());
    let frame = render(&lit(loaded.scene, 1), 64, RenderSettings::default());
    assert_eq!(frame.counts.texture_lookups, 0);
}
