//! Dynamic scenes, as in the paper's Table 4: frames per second of an
//! animation whose moving part is rebuilt from scratch every frame and
//! rendered with shadows, at 1 and all threads, at 512 x 512 and
//! 1024 x 1024, and the build's share of each frame. Scenes: the built-in
//! one and the bunny under each deformer.
//!
//! `cargo bench --bench animate` (`-- --quick`: fewer frames, 512 only).
//! A frame is update (moving vertices and normals) + build + render; the
//! static tree of the built-in scene is built once before the first frame
//! and not counted, as in the paper's section 5.

mod util;

use std::sync::Arc;
use std::time::{Duration, Instant};

use kdray::build::{BuildConfig, Builder};
use kdray::kdtree::brute_force_intersect;
use kdray::kdtree::Traceable;
use kdray::render::{Camera, RenderSettings, Renderer};
use kdray::runtime::WorkerPool;
use kdray::scene::animation::{frame_time, Deform, Deformer};
use kdray::scene::demo;
use kdray::scene::dynamic::{DynamicPart, DynamicScene};
use kdray::scene::SceneParts;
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

/// Sums over the frames of one run.
#[derive(Default)]
struct Run {
    frames: usize,
    total: Duration,
    build: Duration,
}

fn animate(case: &Case, threads: usize, size: u32, frames: usize) -> Run {
    let pool = Arc::new(WorkerPool::new(threads).unwrap());
    let builder = Builder::with_pool(BuildConfig::default(), pool.clone());
    let mut renderer = Renderer::with_pool(pool, RenderSettings::default());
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
        scene.set_time(frame_time(f, frames)).unwrap();
        let before_build = Instant::now();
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
    // The last frame's trees against brute force, after the clock.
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

    let mut cases = vec![Case {
        name: "built-in scene".into(),
        make: Box::new(|| demo::default_scene().unwrap()),
        camera: Box::new(|size| Camera::from_view(&demo::default_view(), size, size)),
    }];
    match kdray::scene::obj::load_mesh("../shared/data/stanford-bunny.obj") {
        Ok(bunny) => {
            for deform in ["twist", "wave", "explode"] {
                cases.push(bunny_case(&bunny, deform));
            }
        }
        Err(e) => eprintln!("skipping the bunny: {e}"),
    }

    println!(
        "# Dynamic scenes (Table 4): {frames} frames each, shadows on, nproc = {}",
        util::nproc()
    );
    println!();
    let mut header = String::from("| scene | moving / static triangles | threads |");
    let mut rule = String::from("|---|---|---|");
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
            probe.dynamic_mesh().len(),
            probe.static_mesh().len()
        );
        drop(probe);
        for &t in &threads {
            let mut row = format!("| {} | {counts} | {t} |", case.name);
            for &size in sizes {
                let run = animate(case, t, size, frames);
                let fps = run.frames as f64 / run.total.as_secs_f64();
                let share = 100.0 * run.build.as_secs_f64() / run.total.as_secs_f64();
                row += &format!(" {fps:.2} | {share:.0}% |");
            }
            println!("{row}");
        }
    }
}
