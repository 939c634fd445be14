//! Dynamic scenes, as in the paper's Table 4: frames per second of an
//! animation whose moving part is rebuilt from scratch every frame and
//! rendered with shadows, at 1 and all threads, at 512 x 512 and
//! 1024 x 1024, and the build's share of each frame. Scenes: the built-in
//! one and the bunny under each deformer.
//!
//! `cargo bench --bench animate` (`-- --quick`: fewer frames, 512 only).
//! A frame is update (moving vertices and normals, on the pool) + build +
//! render, and the update's median is its own column (it does not depend
//! on the image size); the
//! static tree of the built-in scene is built once before the first frame
//! and not counted, as in the paper's section 5.

mod util;

use std::sync::Arc;
use std::time::{Duration, Instant};

use kdray::build::{BuildConfig, Builder};
use kdray::kdtree::brute_force_intersect;
use kdray::kdtree::Traceable;
use kdray::metrics::{median, ms};
use kdray::render::{Camera, RenderSettings, Renderer};
use kdray::runtime::WorkerPool;
use kdray::scene::animation::Animation;
use kdray::scene::animation::{frame_time, Deform, Deformer};
use kdray::scene::crowd::Crowd;
use kdray::scene::demo;
use kdray::scene::dynamic::{DynamicPart, DynamicScene, InstancedCrowd};
use kdray::scene::{Material, SceneParts};
use kdray::{generate, Mesh};

/// One scene to animate: how to make it afresh and its camera.
struct Case {
    name: String,
    make: Box<dyn Fn() -> DynamicScene>,
    camera: Box<dyn Fn(u32) -> Camera>,
}

fn bunny_case(bunny: &Mesh, deform: &str) -> Case {
    let bunny = bunny.clone();
    let bounds = bunny.bounds();
    let name = deform.to_string();
    Case {
        name: format!("bunny, {deform}"),
        make: Box::new(move || {
            let d = Deformer::new(&bunny, Deform::by_name(&name).unwrap()).unwrap();
            let statics = SceneParts {
                lights: Camera::standard_lights(bounds, 1),
                ..SceneParts::default()
            };
            DynamicScene::new(statics, vec![DynamicPart::new(Box::new(d))]).unwrap()
        }),
        camera: Box::new(move |size| Camera::standard_view(bounds, size, size)),
    }
}

/// A crowd of 16 bunnies walking, flattened into the moving part or
/// instanced (as `kdray animate BUNNY --crowd 16 [--instanced]`).
fn crowd_case(bunny: &Mesh, instanced: bool) -> Case {
    let walk = || {
        let b = bunny.bounds();
        let footprint = 0.5 * b.extent().x.max(b.extent().z);
        Crowd::new(bunny.clone(), 16, 1.5 * footprint * 4.0, 7)
            .unwrap()
            .walk(8.0)
            .unwrap()
    };
    let bounds = walk().rest().bounds();
    let statics = move || SceneParts {
        lights: Camera::standard_lights(bounds, 1),
        ..SceneParts::default()
    };
    let make: Box<dyn Fn() -> DynamicScene> = if instanced {
        let walk = walk();
        Box::new(move || {
            let crowd = InstancedCrowd {
                walk: walk.clone(),
                material: Material::default(),
            };
            DynamicScene::with_instanced_crowd(statics(), Vec::new(), crowd).unwrap()
        })
    } else {
        let walk = walk();
        Box::new(move || {
            let part = DynamicPart::new(Box::new(walk.clone()));
            DynamicScene::new(statics(), vec![part]).unwrap()
        })
    };
    Case {
        name: format!("16 bunnies{}", if instanced { ", instanced" } else { "" }),
        make,
        camera: Box::new(move |size| Camera::standard_view(bounds, size, size)),
    }
}

/// Sums over the frames of one run, and each frame's update.
#[derive(Default)]
struct Run {
    frames: usize,
    total: Duration,
    build: Duration,
    updates: Vec<Duration>,
}

fn animate(case: &Case, threads: usize, size: u32, frames: usize) -> Run {
    let pool = Arc::new(WorkerPool::new(threads).unwrap());
    let builder = Builder::with_pool(BuildConfig::default(), pool.clone());
    let mut renderer = Renderer::with_pool(pool.clone(), RenderSettings::default());
    let camera = (case.camera)(size);
    let mut scene = (case.make)();
    // The static tree, and one warm-up frame, before the clock.
    scene.set_time(0.0).unwrap();
    scene.rebuild(&builder).unwrap();
    renderer
        .render(&scene.layers(), scene.scene(), &camera)
        .unwrap();
    let mut run = Run::default();
    for f in 0..frames {
        let start = Instant::now();
        scene.set_time_on(&pool, frame_time(f, frames)).unwrap();
        let before_build = Instant::now();
        run.updates.push(before_build - start);
        scene.rebuild(&builder).unwrap();
        let build = before_build.elapsed();
        let frame = renderer
            .render(&scene.layers(), scene.scene(), &camera)
            .unwrap();
        std::hint::black_box(&frame);
        run.total += start.elapsed();
        run.build += build;
        run.frames += 1;
    }
    // The last frame's trees against brute force, after the clock (an
    // instanced crowd answers as its two-level loop, which the tests
    // check; here its structure is validated).
    if let Some(instances) = scene.instances() {
        instances.validate().unwrap();
        scene.dynamic_tree().validate(scene.dynamic_mesh()).unwrap();
        return run;
    }
    let all = scene.scene().mesh();
    let layers = scene.layers();
    for ray in generate::rays_at(all.bounds(), 300, 5) {
        assert_eq!(
            layers.intersect(&ray),
            brute_force_intersect(all, &ray),
            "{}: mismatch on {ray:?}",
            case.name
        );
    }
    run
}

fn main() {
    let quick = util::quick();
    let frames = if quick { 4 } else { 10 };
    let sizes: &[u32] = if quick { &[512] } else { &[512, 1024] };
    let all_threads = kdray::runtime::hardware_threads();
    let mut threads = vec![1];
    if all_threads > 1 {
        threads.push(all_threads);
    }

    let view = |size| Camera::from_view(&demo::default_view(), size, size);
    let mut cases = vec![
        Case {
            name: "built-in scene".into(),
            make: Box::new(|| demo::default_scene().unwrap()),
            camera: Box::new(view),
        },
        Case {
            name: "built-in scene, instanced".into(),
            make: Box::new(|| demo::default_scene_instanced().unwrap()),
            camera: Box::new(view),
        },
    ];
    match kdray::scene::obj::load_mesh("../shared/data/stanford-bunny.obj") {
        Ok(bunny) => {
            for deform in ["twist", "wave", "explode"] {
                cases.push(bunny_case(&bunny, deform));
            }
            cases.push(crowd_case(&bunny, false));
            cases.push(crowd_case(&bunny, true));
        }
        Err(e) => eprintln!("skipping the bunny: {e}"),
    }

    println!(
        "# Dynamic scenes (Table 4): {frames} frames each, shadows on, nproc = {}",
        util::nproc()
    );
    println!();
    let mut header =
        String::from("| scene | moving / static triangles | threads | update ms (median) |");
    let mut rule = String::from("|---|---|---|---:|");
    for size in sizes {
        header += &format!(" FPS {size}² | build share {size}² |");
        rule += "---|---|";
    }
    println!("{header}");
    println!("{rule}");
    for case in &cases {
        let probe = (case.make)();
        let counts = format!(
            "{} / {}",
            probe.scene().prim_count() - probe.static_mesh().len(),
            probe.static_mesh().len()
        );
        drop(probe);
        for &t in &threads {
            let mut cells = String::new();
            let mut updates = Vec::new();
            for &size in sizes {
                let run = animate(case, t, size, frames);
                let fps = run.frames as f64 / run.total.as_secs_f64();
                let share = 100.0 * run.build.as_secs_f64() / run.total.as_secs_f64();
                cells += &format!(" {fps:.2} | {share:.0}% |");
                updates.extend(run.updates);
            }
            let update = ms(median(&mut updates));
            println!("| {} | {counts} | {t} | {update:.2} |{cells}", case.name);
        }
    }
}
