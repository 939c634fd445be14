//! Dynamic scenes: every frame of every animation source gives a valid tree
//! that answers exactly as brute force; the static tree is built once and
//! the two-tree render equals the merged mesh's render pixel for pixel.

mod common;

use common::{assert_matches_brute_force, campaign, load_shared};
use kdray::build::{BuildConfig, Builder};
use kdray::generate::{icosphere, rays_at};
use kdray::kdtree::Traceable;
use kdray::kdtree::{brute_force_intersect, BruteForce};
use kdray::render::{Camera, RenderSettings, Renderer};
use kdray::scene::animation::{frame_time, Animation, Deform, Deformer, Keyframes};
use kdray::scene::demo;
use kdray::scene::Scene;
use kdray::{Mesh, Ray, Vec3};

/// Frames of each animation, over its whole time range.
fn frames() -> usize {
    campaign(3, 5)
}

/// A few thousand rays at `mesh`: random ones and the standard view's.
fn rays_for(mesh: &Mesh, seed: u64) -> Vec<Ray> {
    let bounds = mesh.bounds();
    let mut rays = rays_at(bounds, campaign(700, 2000), seed);
    rays.extend(Camera::standard_view(bounds, 40, 40).rays());
    rays
}

/// Five frames of `animation`, each rebuilt from scratch (at 2 threads,
/// so the parallel build runs) and checked.
fn check_frames(what: &str, animation: &dyn Animation) {
    let builder = Builder::new(BuildConfig::default().with_threads(2));
    let mut mesh = animation.rest().clone();
    let mut tree = builder.build(&mesh).unwrap();
    for f in 0..frames() {
        animation
            .animate(frame_time(f, frames()), &mut mesh)
            .unwrap();
        builder.rebuild(&mesh, &mut tree).unwrap();
        tree.validate(&mesh).unwrap();
        let what = format!("{what}, frame {f}");
        assert_matches_brute_force(&what, &mesh, &tree, &rays_for(&mesh, f as u64));
    }
}

#[test]
fn every_deformer_of_the_bunny_traces_exactly() {
    let bunny = load_shared("stanford-bunny.obj");
    for name in ["twist", "wave", "explode"] {
        let d = Deformer::new(&bunny, Deform::by_name(name).unwrap()).unwrap();
        assert_eq!(d.rest().len(), bunny.len());
        check_frames(&format!("bunny under {name}"), &d);
    }
}

#[test]
fn keyframes_trace_exactly_and_load_in_name_order() {
    // Three keys of a sphere: as OBJ files in a folder, named out of order.
    let dir = std::env::temp_dir().join(format!("kdray-keys-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sphere = icosphere(3);
    let keys: Vec<Mesh> = [1.0f32, 1.5, 0.7]
        .iter()
        .enumerate()
        .map(|(i, &s)| {
            let moved = sphere
                .positions()
                .iter()
                .map(|&p| p * Vec3::new(s, 1.0 / s, 1.0) + Vec3::X * i as f32);
            Mesh::new(moved.collect(), sphere.triangles().to_vec()).unwrap()
        })
        .collect();
    for (name, key) in ["a-00.obj", "b-05.obj", "c-10.obj"].iter().zip(&keys) {
        std::fs::write(dir.join(name), obj_text(key)).unwrap();
    }
    let loaded = Keyframes::load_dir(&dir).unwrap();
    assert_eq!(loaded.len(), 3);
    // At the key times: exactly the keys, as the loader reads each file.
    let mut out = vec![Vec3::ZERO; sphere.positions().len()];
    for (time, name) in [(0.0, "a-00.obj"), (0.5, "b-05.obj"), (1.0, "c-10.obj")] {
        loaded.positions_at(time, &mut out);
        let key = kdray::scene::obj::load_mesh(dir.join(name)).unwrap();
        assert!(out == key.positions(), "key {name} at {time}");
    }
    // The loader may renumber vertices, but the same way in every file.
    let first = kdray::scene::obj::load_mesh(dir.join("a-00.obj")).unwrap();
    assert_eq!(first.bounds(), keys[0].bounds());
    check_frames("keyframes", &loaded);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A mesh as OBJ text, with enough digits to round-trip every `f32`.
fn obj_text(mesh: &Mesh) -> String {
    let mut s = String::new();
    for p in mesh.positions() {
        s += &format!("v {:?} {:?} {:?}\n", p.x, p.y, p.z);
    }
    for t in mesh.triangles() {
        s += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    s
}

#[test]
fn the_default_scene_traces_exactly_and_builds_its_static_tree_once() {
    let mut scene = demo::default_scene().unwrap();
    let builder = Builder::new(BuildConfig::default().with_threads(2));
    assert_eq!(scene.static_builds(), 0);
    let camera = Camera::from_view(&demo::default_view(), 64, 48);
    let mut renderer = Renderer::new(RenderSettings::default(), 2).unwrap();
    for f in 0..frames() {
        scene.set_time(frame_time(f, frames())).unwrap();
        scene.rebuild(&builder).unwrap();
        assert_eq!(scene.static_builds(), 1, "frame {f}");
        scene.dynamic_tree().validate(scene.dynamic_mesh()).unwrap();
        // Both trees traced together answer as a loop over every triangle.
        let all = scene.scene().mesh();
        let mut rays = rays_at(all.bounds(), 600, 10 + f as u64);
        rays.extend(Camera::from_view(&demo::default_view(), 40, 30).rays());
        assert_matches_brute_force(
            &format!("default scene, frame {f}"),
            all,
            &scene.layers(),
            &rays,
        );
        // And render as one tree over the merged mesh does, pixel for pixel.
        let two = renderer
            .render(&scene.layers(), scene.scene(), &camera)
            .unwrap();
        let one_tree = builder.build(all).unwrap();
        let one = renderer.render(&one_tree, scene.scene(), &camera).unwrap();
        assert_eq!(two.pixels(), one.pixels(), "frame {f}");
        assert!(two.counts.shadow > 0 && two.counts.reflection > 0);
        assert!(two.counts.texture_lookups > 0);
    }
    assert_eq!(scene.static_builds(), 1);
    scene.static_tree().validate(scene.static_mesh()).unwrap();
}

#[test]
fn layers_number_static_triangles_first() {
    let a = icosphere(2);
    let b = icosphere(2)
        .transformed(1.0, Vec3::new(0.5, 0.0, 0.0))
        .unwrap();
    let builder = Builder::new(BuildConfig::default());
    let (ta, tb) = (builder.build(&a).unwrap(), builder.build(&b).unwrap());
    let layers = kdray::kdtree::Layers::new([&ta, &tb]);
    assert_eq!(layers.prim_count(), a.len() + b.len());
    let both = Mesh::concat(&[&a, &b]).unwrap();
    // The corners the renderer shades from are the merged mesh's.
    for prim in 0..both.len() {
        assert_eq!(
            layers.traced_triangle(prim as u32),
            Some(both.triangle(prim))
        );
    }
    assert_eq!(layers.traced_triangle(both.len() as u32), None);
    let rays = rays_for(&both, 3);
    assert_matches_brute_force("two overlapping spheres as layers", &both, &layers, &rays);
    // The packet form agrees with the single rays lane for lane.
    for chunk in rays.chunks_exact(16) {
        let packet: [Ray; 16] = chunk.try_into().unwrap();
        let p = layers.intersect_packet(&packet, u16::MAX);
        for (i, ray) in packet.iter().enumerate() {
            assert_eq!(p.hits[i], brute_force_intersect(&both, ray));
        }
        let o = layers.occluded_packet(&packet, u16::MAX);
        for (i, ray) in packet.iter().enumerate() {
            assert_eq!(o.occluded >> i & 1 == 1, layers.occluded(ray));
        }
    }
}

#[test]
fn a_moving_scene_renders_as_a_scene_of_its_positions() {
    // Scene::set_positions re-derives normals: the same image as a scene
    // made from the moved mesh afresh.
    let sphere = icosphere(3);
    let twist = Deformer::new(&sphere, Deform::Twist { turns: 1.0 }).unwrap();
    let mut moved = sphere.clone();
    twist.animate(0.25, &mut moved).unwrap();
    let mut scene = Scene::from_mesh(sphere);
    scene.set_positions(moved.positions()).unwrap();
    let fresh = Scene::from_mesh(moved);
    assert_eq!(scene.normals(), fresh.normals());
    assert!(scene.set_positions(&[Vec3::ZERO]).is_err());
}

#[test]
fn the_instanced_crowd_traces_as_its_brute_force_and_renders_as_the_flattened_one() {
    let builder = Builder::new(BuildConfig::default().with_threads(2));
    let mut flat = demo::default_scene().unwrap();
    let mut inst = demo::default_scene_instanced().unwrap();
    assert_eq!(flat.scene().prim_count(), inst.scene().prim_count());
    // The instanced crowd is not in the instanced scene's mesh: its copies
    // are shaded from the one model.
    let crowd = inst.instances().unwrap().prim_count();
    assert_eq!(inst.scene().mesh().len() + crowd, inst.scene().prim_count());
    let camera = Camera::from_view(&demo::default_view(), 96, 72);
    let mut renderer = Renderer::new(RenderSettings::default(), 2).unwrap();
    for f in [0, 3] {
        let time = frame_time(f, 5);
        for s in [&mut flat, &mut inst] {
            s.set_time(time).unwrap();
            s.rebuild(&builder).unwrap();
        }
        // The same triangles, bit for bit, in the same order.
        let merged = inst.merged_mesh().unwrap();
        assert!(*flat.scene().mesh() == merged, "frame {f}");
        for prim in (0..merged.len() as u32).step_by(97) {
            assert_eq!(inst.scene().triangle(prim), merged.triangle(prim as usize));
        }
        let instances = inst.instances().unwrap();
        instances.validate().unwrap();
        // Exact against the two-level brute force: static and moving parts
        // by a loop over their triangles, the crowd by a loop over every
        // copy and triangle in object space.
        let static_mesh = inst.static_mesh();
        let moving = inst.dynamic_mesh();
        let base = (static_mesh.len() + moving.len()) as u32;
        let layers = inst.layers();
        let (fixed, moving_bf) = (BruteForce::new(static_mesh), BruteForce::new(moving));
        for ray in crowd_rays(&merged, base, 20 + f as u64) {
            let mut want = fixed.intersect(&ray);
            let candidates = [
                moving_bf.intersect(&ray).map(|h| kdray::Hit {
                    prim: h.prim + static_mesh.len() as u32,
                    ..h
                }),
                instances.brute_force_intersect(&ray).map(|h| kdray::Hit {
                    prim: h.prim + base,
                    ..h
                }),
            ];
            for h in candidates.into_iter().flatten() {
                if want.is_none_or(|w| h.is_before(&w)) {
                    want = Some(h);
                }
            }
            assert_eq!(layers.intersect(&ray), want, "frame {f}, {ray:?}");
            assert_eq!(layers.occluded(&ray), want.is_some(), "frame {f}, {ray:?}");
        }
        // The image: as the flattened crowd's but for rounding at edges.
        let a = renderer
            .render(&flat.layers(), flat.scene(), &camera)
            .unwrap();
        let b = renderer
            .render(&inst.layers(), inst.scene(), &camera)
            .unwrap();
        let differ = a
            .pixels()
            .iter()
            .zip(b.pixels())
            .filter(|(x, y)| x != y)
            .count();
        eprintln!("frame {f}: {differ} of {} pixels differ", a.pixels().len());
        assert!(
            differ * 200 < a.pixels().len(),
            "frame {f}: {differ} pixels differ"
        );
    }
}

/// 300 rays at the scene and 300 aimed at triangles from `first` on (the
/// crowd's), through points inside them, from all around.
fn crowd_rays(mesh: &Mesh, first: u32, seed: u64) -> Vec<Ray> {
    let bounds = mesh.bounds();
    let mut rays = rays_at(bounds, 300, seed);
    let mut rng = kdray::generate::Rng::new(seed);
    let span = mesh.len() - first as usize;
    for _ in 0..300 {
        let [a, b, c] = mesh.triangle(first as usize + rng.below(span));
        let (u, v) = (rng.f32() * 0.5, rng.f32() * 0.5);
        let target = a + (b - a) * u + (c - a) * v;
        let origin = target + rng.direction() * bounds.extent().length();
        rays.push(Ray::new(origin, target - origin));
    }
    rays
}

/// The bits of every corner normal of a scene.
fn normal_bits(scene: &Scene) -> Vec<[u32; 3]> {
    scene
        .normals()
        .unwrap()
        .iter()
        .flatten()
        .map(|n| n.to_array().map(f32::to_bits))
        .collect()
}

#[test]
fn the_update_is_the_same_at_any_thread_count_and_derives_the_whole_scene_s_normals() {
    use kdray::runtime::WorkerPool;
    use kdray::scene::{derive_normals, DEFAULT_CREASE_DEGREES};
    let time = 0.6;
    let mut serial = demo::default_scene().unwrap();
    serial.set_time(time).unwrap();
    let want = normal_bits(serial.scene());
    // The moving parts' normals are derived as a scene of the moved mesh
    // derives them (the static ones were, once).
    let fresh = derive_normals(serial.scene().mesh(), DEFAULT_CREASE_DEGREES);
    let fresh_bits: Vec<[u32; 3]> = fresh
        .iter()
        .flatten()
        .map(|n| n.to_array().map(f32::to_bits))
        .collect();
    assert!(want == fresh_bits);
    for threads in [2, 3] {
        let pool = WorkerPool::new(threads).unwrap();
        let mut scene = demo::default_scene().unwrap();
        scene.set_time_on(&pool, 0.2).unwrap();
        scene.set_time_on(&pool, time).unwrap();
        assert!(
            scene.scene().mesh() == serial.scene().mesh(),
            "{threads} threads"
        );
        assert!(
            scene.dynamic_mesh() == serial.dynamic_mesh(),
            "{threads} threads"
        );
        assert!(normal_bits(scene.scene()) == want, "{threads} threads");
    }
}

/// An animation that leaves the finite numbers after half its time.
struct Overflowing(Mesh);

impl Animation for Overflowing {
    fn rest(&self) -> &Mesh {
        &self.0
    }
    fn positions_range(&self, time: f32, first: usize, out: &mut [Vec3]) {
        let scale = if time > 0.5 {
            f32::INFINITY
        } else {
            1.0 + time
        };
        for (o, p) in out.iter_mut().zip(&self.0.positions()[first..]) {
            *o = *p * scale;
        }
    }
}

#[test]
fn a_failed_update_is_an_error_and_goes_back_to_the_last_good_time() {
    use kdray::scene::dynamic::{DynamicPart, DynamicScene};
    use kdray::scene::SceneParts;
    let sphere = icosphere(2);
    let part = DynamicPart::new(Box::new(Overflowing(sphere.clone())));
    let statics = SceneParts {
        mesh: kdray::generate::cube(),
        ..SceneParts::default()
    };
    let mut scene = DynamicScene::new(statics, vec![part]).unwrap();
    scene.set_time(0.25).unwrap();
    let before = (scene.scene().clone(), scene.dynamic_mesh().clone());
    let err = scene.set_time(0.75).unwrap_err();
    assert!(
        matches!(err, kdray::Error::NonFiniteVertex { vertex: 0, .. }),
        "{err}"
    );
    assert!(scene.set_time(f32::NAN).is_err());
    assert!(*scene.dynamic_mesh() == before.1);
    assert!(*scene.scene().mesh() == *before.0.mesh());
    assert_eq!(normal_bits(scene.scene()), normal_bits(&before.0));
    let builder = Builder::new(BuildConfig::default().with_threads(1));
    scene.rebuild(&builder).unwrap();
    scene.dynamic_tree().validate(scene.dynamic_mesh()).unwrap();
}
