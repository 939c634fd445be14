//! The soak run: the built-in scene and the exploding bunny, 2,000 frames
//! each at 2 threads, every frame updated and rebuilt from scratch. Prints
//! frames, heap allocations after the warm-up (none), the live heap after
//! the warm-up (flat) and its peak, trees validated and rays compared with
//! brute force (no mismatch); exits non-zero on a failure.
//!
//! `cargo bench --bench soak` (`-- --quick`: 200 frames).

mod util;

#[path = "util/soak.rs"]
mod soak;

use kdray::runtime::CountingAllocator;
use kdray::scene::animation::{Deform, Deformer};
use kdray::scene::demo;
use kdray::scene::dynamic::{DynamicPart, DynamicScene};
use kdray::scene::SceneParts;

#[global_allocator]
static HEAP: CountingAllocator = CountingAllocator::new();

fn main() {
    let frames = if util::quick() { 200 } else { 2_000 };
    let run = soak::Soak {
        frames,
        period: 100,
        warm_up: 100,
        check_every: 100,
        rays: 300,
        threads: 2,
    };
    println!(
        "# Soak: {frames} frames a scene at {} threads, nproc = {}",
        run.threads,
        util::nproc()
    );
    type Make = Box<dyn Fn() -> DynamicScene>;
    let mut scenes: Vec<(&str, Make)> = vec![(
        "built-in scene",
        Box::new(|| demo::default_scene().unwrap()),
    )];
    match kdray::scene::obj::load_mesh("../shared/data/stanford-bunny.obj") {
        Ok(bunny) => scenes.push((
            "exploding bunny",
            Box::new(move || {
                let explode = Deformer::new(&bunny, Deform::by_name("explode").unwrap()).unwrap();
                DynamicScene::new(
                    SceneParts::default(),
                    vec![DynamicPart::new(Box::new(explode))],
                )
                .unwrap()
            }),
        )),
        Err(e) => eprintln!("skipping the bunny: {e}"),
    }
    soak::soak_all(
        scenes.iter().map(|(name, make)| (*name, make())),
        &run,
        &HEAP,
    );
}
