//! The soak run, short: 100 frames each of the built-in scene and the
//! exploding bunny at 2 threads; after the warm-up no frame allocates and
//! the live heap stays flat, and every check against brute force agrees.
//! `cargo bench --bench soak` is the 2,000-frame run. No test harness
//! (`harness = false`): its threads would allocate while frames are
//! counted.

#[path = "../benches/util/soak.rs"]
#[allow(dead_code)]
mod soak;

use kdray::runtime::CountingAllocator;
use kdray::scene::animation::{Deform, Deformer};
use kdray::scene::demo;
use kdray::scene::dynamic::{DynamicPart, DynamicScene};
use kdray::scene::SceneParts;

#[global_allocator]
static HEAP: CountingAllocator = CountingAllocator::new();

fn main() {
    let run = soak::Soak {
        frames: 100,
        period: 25,
        warm_up: 25,
        check_every: 20,
        rays: 200,
        threads: 2,
    };
    let bunny = kdray::scene::obj::load_mesh("../shared/data/stanford-bunny.obj")
        .expect("the shared bunny");
    let explode = Deformer::new(&bunny, Deform::by_name("explode").unwrap()).unwrap();
    let scenes = [
        ("built-in scene", demo::default_scene().unwrap()),
        (
            "exploding bunny",
            DynamicScene::new(
                SceneParts::default(),
                vec![DynamicPart::new(Box::new(explode))],
            )
            .unwrap(),
        ),
    ];
    let mut failures = Vec::new();
    for (name, scene) in scenes {
        let report = soak::soak(scene, &run, &HEAP);
        println!("{}", report.line(name));
        assert_eq!(report.validations, 5, "{name}");
        failures.extend(
            report
                .failures()
                .into_iter()
                .map(|f| format!("{name}: {f}")),
        );
    }
    if !failures.is_empty() {
        for f in &failures {
            eprintln!("FAILED: {f}");
        }
        std::process::exit(1);
    }
    println!("test soak ... ok");
}
