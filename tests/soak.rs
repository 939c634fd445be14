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
    for (name, report) in ["built-in scene", "exploding bunny"]
        .iter()
        .zip(soak::soak_all(scenes, &run, &HEAP))
    {
        assert_eq!(report.validations, 5, "{name}");
    }
    println!("test soak ... ok");
}
