//! A crowd frame after the first makes no heap allocation: new transforms,
//! the two-level structure's update (top-level rebuild), the flattened
//! mesh, and tracing. Counted by a global allocator that tallies every
//! allocation of this test binary, so it runs without the test harness
//! (`harness = false` in Cargo.toml): the harness's own thread allocates
//! when it gets the core, which on a loaded machine fell inside a counted
//! frame.

use kdray::build::{BuildConfig, Builder};
use kdray::runtime::CountingAllocator;
use kdray::scene::{crowd::Crowd, instance::Instances};
use kdray::{generate, Mesh, Ray};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator::new();

/// One frame's buffers.
struct Frame {
    crowd: Crowd,
    scene: Instances,
    transforms: Vec<glam::Affine3A>,
    flat: Mesh,
    rays: Vec<Ray>,
}

impl Frame {
    /// Allocations of each step of the frame at `time`: transforms,
    /// update, flattening, tracing.
    fn run(&mut self, time: f32) -> [usize; 4] {
        let (crowd, scene) = (&self.crowd, &mut self.scene);
        let (transforms, flat, rays) = (&mut self.transforms, &mut self.flat, &self.rays);
        [
            GLOBAL.allocations_during(|| crowd.transforms_at(time, transforms).unwrap()),
            GLOBAL.allocations_during(|| scene.update(transforms).unwrap()),
            GLOBAL.allocations_during(|| crowd.flatten_at(time, flat).unwrap()),
            GLOBAL.allocations_during(|| {
                let hits = rays.iter().filter(|r| scene.intersect(r).is_some()).count();
                let blocked = rays.iter().filter(|r| scene.occluded(r)).count();
                assert_eq!(hits, blocked);
            }),
        ]
    }
}

fn main() {
    // The counter sees allocations (so a zero below means something).
    let probe = GLOBAL.allocations_during(|| drop(std::hint::black_box(Box::new(1u64))));
    assert_eq!(probe, 1, "the counting allocator counts nothing");
    crowd_frames_after_the_first_allocate_nothing();
    println!("crowd_frames_after_the_first_allocate_nothing: ok");
}

fn crowd_frames_after_the_first_allocate_nothing() {
    // 30 copies build the top tree on the caller; 25,000 go over the
    // builder's serial threshold and build it on two workers.
    for (count, threads) in [(30, 1), (25_000, 2)] {
        let crowd = Crowd::new(generate::cube(), count, 200.0, 1).unwrap();
        let builder = Builder::new(BuildConfig::default().with_threads(threads));
        let scene = Instances::from_crowd(&crowd, 0.0, builder).unwrap();
        let rays = generate::rays_at(scene.bounds(), 64, 2);
        let mut f = Frame {
            crowd,
            scene,
            transforms: Vec::new(),
            flat: Mesh::default(),
            rays,
        };
        // Warm-up frames: buffers and the builder's chunks reach their sizes.
        for k in 0..3 {
            f.run(0.1 * k as f32);
        }
        // Moving boxes: the builder's memory has grown to what they need,
        // on any number of workers.
        for k in 3..40 {
            let steps = f.run(0.1 * k as f32);
            assert_eq!(steps, [0; 4], "{count} copies, frame {k}");
        }
        // The same frame again: nothing, on any number of workers.
        let n = GLOBAL.allocations_during(|| f.scene.update(&f.transforms).unwrap());
        assert_eq!(
            n, 0,
            "{count} copies: a repeated update allocated {n} times"
        );
        f.scene.validate().unwrap();
    }
}
