//! Faults in a user's code and limits: a panic inside a user's
//! `Primitives::bounds` during a parallel build, or inside a `Traceable`
//! during a parallel render, reaches the caller as a panic, and the same
//! `Builder`, `Renderer` and `WorkerPool` then build and render exactly as
//! fresh ones do; a build over its memory budget is `ResourceLimit`, and
//! the pool goes on to build with a larger budget.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

use kdray::build::{BuildConfig, Builder, Primitives};
use kdray::kdtree::packet::{LaneMask, PacketHits, PacketOcclusion, PACKET_LANES};
use kdray::kdtree::Traceable;
use kdray::render::{Camera, RenderSettings, Renderer};
use kdray::runtime::WorkerPool;
use kdray::scene::Scene;
use kdray::{generate, Aabb, Error, Hit, Ray, Vec3};

/// Boxes on a grid whose `bounds` panics at one index while `armed`.
struct Boxes {
    n: usize,
    panic_at: usize,
    armed: AtomicBool,
}

impl Primitives for Boxes {
    fn len(&self) -> usize {
        self.n
    }
    fn bounds(&self, i: usize) -> Aabb {
        if i == self.panic_at && self.armed.load(Ordering::Relaxed) {
            panic!("a user's bounds failed at {i}");
        }
        let p = Vec3::new((i % 37) as f32, (i / 37 % 29) as f32, (i / 1073) as f32);
        Aabb::new(p, p + Vec3::splat(0.8))
    }
}

/// A config that builds in parallel even for small inputs.
fn parallel(threads: usize) -> BuildConfig {
    let mut config = BuildConfig::default().with_threads(threads);
    config.serial_threshold = 0;
    config
}

#[test]
fn a_panic_in_a_users_bounds_reaches_the_caller_and_the_builder_goes_on() {
    let mesh = generate::random_soup(20_000, 4);
    for threads in [2, 3] {
        let pool = Arc::new(WorkerPool::new(threads).unwrap());
        let builder = Builder::with_pool(parallel(threads), pool.clone());
        let boxes = Boxes {
            n: 30_000,
            panic_at: 17_123,
            armed: AtomicBool::new(true),
        };
        let caught = catch_unwind(AssertUnwindSafe(|| builder.build_prims(&boxes)));
        let payload = caught.expect_err("the panic reaches the caller");
        let message = payload
            .downcast_ref::<String>()
            .map(String::as_str)
            .unwrap_or("");
        assert!(message.contains("bounds failed at 17123"), "{message:?}");
        // The same builder (and its pool) builds as a fresh one does.
        boxes.armed.store(false, Ordering::Relaxed);
        let fresh = Builder::new(parallel(threads));
        let tree = builder.build_prims(&boxes).unwrap();
        tree.validate_with(boxes.n, |i| boxes.bounds(i)).unwrap();
        assert!(
            tree == fresh.build_prims(&boxes).unwrap(),
            "{threads} threads"
        );
        assert!(builder.build(&mesh).unwrap() == fresh.build(&mesh).unwrap());
        // And the pool still runs phases for others.
        let sum = pool.map_reduce(1000, |_, r| r.sum::<usize>(), |a, b| a + b);
        assert_eq!(sum, 999 * 1000 / 2);
    }
}

/// A tree that panics on its `countdown`-th query while `armed`.
struct Faulty<'a> {
    tree: &'a kdray::KdTree,
    countdown: AtomicUsize,
    armed: AtomicBool,
}

impl Faulty<'_> {
    fn tick(&self) {
        if self.armed.load(Ordering::Relaxed) && self.countdown.fetch_sub(1, Ordering::Relaxed) == 1
        {
            panic!("a user's traceable failed");
        }
    }
}

impl Traceable for Faulty<'_> {
    fn prim_count(&self) -> usize {
        self.tree.prim_count()
    }
    fn bounds(&self) -> Aabb {
        Traceable::bounds(self.tree)
    }
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        self.tick();
        self.tree.intersect(ray)
    }
    fn occluded(&self, ray: &Ray) -> bool {
        self.tick();
        self.tree.occluded(ray)
    }
    fn intersect_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketHits {
        self.tick();
        self.tree.intersect_packet(rays, mask)
    }
    fn occluded_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketOcclusion {
        self.tick();
        self.tree.occluded_packet(rays, mask)
    }
}

#[test]
fn a_panic_in_a_traceable_reaches_the_caller_and_the_renderer_goes_on() {
    let mut scene = Scene::from_mesh(generate::icosphere(3));
    scene.lights = Camera::standard_lights(scene.mesh().bounds(), 2);
    let tree = Builder::new(BuildConfig::default())
        .build(scene.mesh())
        .unwrap();
    let camera = Camera::standard_view(scene.mesh().bounds(), 96, 64);
    for threads in [2, 3] {
        let pool = Arc::new(WorkerPool::new(threads).unwrap());
        let mut renderer = Renderer::with_pool(pool.clone(), RenderSettings::default());
        let faulty = Faulty {
            tree: &tree,
            countdown: AtomicUsize::new(200),
            armed: AtomicBool::new(true),
        };
        let caught = catch_unwind(AssertUnwindSafe(|| {
            renderer.render(&faulty, &scene, &camera).map(|_| ())
        }));
        assert!(caught.is_err(), "the panic reaches the caller");
        // The same renderer and pool draw what a fresh renderer draws.
        faulty.armed.store(false, Ordering::Relaxed);
        let want = Renderer::new(RenderSettings::default(), 1)
            .unwrap()
            .render(&tree, &scene, &camera)
            .unwrap();
        for traced in [&faulty as &dyn Traceable, &tree] {
            let frame = renderer.render(traced, &scene, &camera).unwrap();
            assert_eq!(frame.pixels(), want.pixels(), "{threads} threads");
        }
        // A builder on the same pool builds as a fresh one does.
        let builder = Builder::with_pool(parallel(threads), pool);
        let fresh = Builder::new(parallel(threads));
        assert!(builder.build(scene.mesh()).unwrap() == fresh.build(scene.mesh()).unwrap());
    }
}

#[test]
fn a_build_over_its_budget_is_resource_limit_and_the_pool_goes_on() {
    let mesh = generate::random_soup(30_000, 12);
    let small = generate::random_soup(200, 3);
    for threads in [1, 2] {
        let pool = Arc::new(WorkerPool::new(threads).unwrap());
        let tight = Builder::with_pool(
            parallel(threads).with_memory_budget(Some(2_000_000)),
            pool.clone(),
        );
        let e = tight.build(&mesh).unwrap_err();
        assert!(matches!(e, Error::ResourceLimit { .. }), "{e}");
        // Again, and the same builder still builds what fits.
        assert!(matches!(
            tight.build(&mesh),
            Err(Error::ResourceLimit { .. })
        ));
        let free = Builder::new(parallel(threads));
        assert!(tight.build(&small).unwrap() == free.build(&small).unwrap());
        // A larger budget on the same pool builds the tree of no budget.
        let roomy = Builder::with_pool(
            parallel(threads).with_memory_budget(Some(1 << 30)),
            pool.clone(),
        );
        assert!(roomy.build(&mesh).unwrap() == free.build(&mesh).unwrap());
    }
}
