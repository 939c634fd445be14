//! The parallel build: valid, exact against brute force, and deterministic at
//! every thread count, oversubscribed included.

mod common;

use common::*;
use kdray::build::{BuildConfig, Builder};
use kdray::generate;
use kdray::kdtree::BruteForce;
use kdray::{Hit, KdTree, Mesh, Ray};

/// Force the parallel path even for small meshes.
fn config(threads: usize) -> BuildConfig {
    let mut c = BuildConfig::default().with_threads(threads);
    c.serial_threshold = 0;
    c
}

/// Brute-force answers computed once, checked against many trees.
struct Reference {
    rays: Vec<Ray>,
    hits: Vec<Option<Hit>>,
}

impl Reference {
    fn new(mesh: &Mesh, rays: Vec<Ray>) -> Reference {
        let bf = BruteForce::new(mesh);
        let pool = kdray::runtime::WorkerPool::new(0).unwrap();
        let hits = parking_lot::Mutex::new(vec![None; rays.len()]);
        pool.for_each_slice(rays.len(), |_, range| {
            let local: Vec<Option<Hit>> = rays[range.clone()]
                .iter()
                .map(|r| bf.intersect(r))
                .collect();
            hits.lock()[range].copy_from_slice(&local);
        });
        Reference {
            rays,
            hits: hits.into_inner(),
        }
    }

    fn check(&self, what: &str, tree: &KdTree) {
        let mut bad = 0;
        let mut first = None;
        for (ray, want) in self.rays.iter().zip(&self.hits) {
            let got = tree.intersect(ray);
            if !same_hit(*want, got) || tree.occluded(ray) != want.is_some() {
                bad += 1;
                first.get_or_insert(format!("{ray:?}: want {want:?}, got {got:?}"));
            }
        }
        assert_eq!(
            bad,
            0,
            "{what}: {bad} of {} rays disagree; first {first:?}",
            self.rays.len()
        );
    }
}

#[test]
fn every_thread_count_matches_brute_force_on_shared_meshes() {
    for name in SHARED_MESHES {
        let mesh = load_shared(name);
        let mut rays = standard_rays(&mesh, campaign(64, 256));
        rays.extend(generate::rays_at(mesh.bounds(), campaign(2_000, 10_000), 7));
        let reference = Reference::new(&mesh, rays);
        for threads in [1, 2, 3, 4, 8] {
            let tree = Builder::new(config(threads)).build(&mesh).unwrap();
            let what = format!("{name} at {threads} threads");
            tree.validate(&mesh)
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            reference.check(&what, &tree);
        }
    }
}

#[test]
fn same_tree_every_time_for_each_thread_count() {
    let mesh = generate::random_soup(20_000, 3);
    for threads in [1, 2, 3, 4, 8] {
        let builder = Builder::new(config(threads));
        let first = builder.build(&mesh).unwrap();
        for _ in 0..2 {
            let mut again = KdTree::empty();
            builder.rebuild(&mesh, &mut again).unwrap();
            assert!(
                again == first,
                "{threads} threads: the tree changed between builds"
            );
            // A fresh builder (new pool, new scheduling) too.
            assert!(Builder::new(config(threads)).build(&mesh).unwrap() == first);
        }
    }
}

#[test]
fn task_pool_capacity_and_spawn_depth_do_not_change_validity() {
    let mesh = generate::random_soup(5_000, 8);
    let reference = Reference::new(&mesh, generate::rays_at(mesh.bounds(), 3_000, 9));
    for capacity in [1, 16, 256, 4096] {
        for spawn_depth in [0, 3, 6] {
            let mut c = config(3).with_task_pool_capacity(capacity);
            c.spawn_depth = spawn_depth;
            let tree = Builder::new(c).build(&mesh).unwrap();
            tree.validate(&mesh).unwrap();
            reference.check(
                &format!("capacity {capacity}, spawn depth {spawn_depth}"),
                &tree,
            );
        }
    }
}

#[test]
fn scheduling_never_changes_the_tree() {
    // Task-pool capacity changes which offers are taken, not the tree.
    let mesh = generate::random_soup(8_000, 5);
    let base = Builder::new(config(2).with_task_pool_capacity(1))
        .build(&mesh)
        .unwrap();
    for capacity in [2, 256] {
        let tree = Builder::new(config(2).with_task_pool_capacity(capacity))
            .build(&mesh)
            .unwrap();
        assert!(tree == base, "capacity {capacity} changed the tree");
    }
}

#[test]
fn hostile_scenes_in_parallel() {
    let scenes = [
        ("coincident", generate::coincident(1000)),
        ("axis grid", generate::axis_grid(6)),
        ("planar", generate::planar_soup(3000, 1)),
        ("zero area", generate::zero_area_mix(3000, 2)),
        ("needles", generate::needles(2000, 4)),
    ];
    for (what, mesh) in &scenes {
        let reference = Reference::new(mesh, generate::rays_at(mesh.bounds(), 3_000, 1));
        for threads in [2, 4] {
            let tree = Builder::new(config(threads)).build(mesh).unwrap();
            tree.validate(mesh)
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            reference.check(what, &tree);
        }
    }
}
