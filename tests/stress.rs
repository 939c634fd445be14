//! The numerical stress suite: hostile scales, geometry in split planes,
//! degenerate triangles and rays, each checked with the validator and
//! brute-force equality, at one and at several threads.

mod common;

use common::*;
use kdray::build::{BuildConfig, Builder};
use kdray::generate;
use kdray::{Mesh, Ray, Vec3};

fn builders() -> [Builder; 2] {
    let mut parallel = BuildConfig::default().with_threads(3);
    parallel.serial_threshold = 0;
    [
        Builder::new(BuildConfig::default().with_threads(1)),
        Builder::new(parallel),
    ]
}

fn check(what: &str, mesh: &Mesh, rays: &[Ray]) {
    let trees: Vec<_> = builders()
        .iter()
        .map(|b| {
            let tree = b.build(mesh).unwrap_or_else(|e| panic!("{what}: {e}"));
            tree.validate(mesh)
                .unwrap_or_else(|e| panic!("{what}: {e}"));
            tree
        })
        .collect();
    assert_all_match_brute_force(what, mesh, &trees.iter().collect::<Vec<_>>(), rays);
}

fn aimed(mesh: &Mesh, n: usize) -> Vec<Ray> {
    let mut rays = kdray::testing::aimed_rays(mesh, n, 17);
    rays.extend(generate::rays_at(mesh.bounds(), n, 18));
    rays
}

#[test]
fn bunny_at_extreme_scales_and_offsets() {
    let bunny = load_shared("stanford-bunny.obj");
    for (what, scale, offset) in [
        ("scaled by 1e-6", 1e-6, Vec3::ZERO),
        ("scaled by 1e7", 1e7, Vec3::ZERO),
        ("translated by 1e6", 1.0, Vec3::splat(1e6)),
    ] {
        let mesh = generate::transformed(&bunny, scale, offset).unwrap();
        let mut rays = standard_rays(&mesh, 96);
        rays.extend(aimed(&mesh, 3000));
        check(what, &mesh, &rays);
    }
}

#[test]
fn geometry_in_split_planes() {
    // A lattice of axis-aligned quads: planes where the builder will split.
    let grid = generate::axis_grid(8);
    let mut rays = aimed(&grid, 4000);
    // Rays travelling inside the quads' planes, along the lattice lines.
    for i in 0..=8 {
        let c = i as f32 / 8.0;
        for dir in [
            Vec3::X,
            Vec3::Y,
            Vec3::Z,
            -Vec3::X,
            Vec3::new(1.0, 1.0, 0.0),
        ] {
            rays.push(Ray::new(Vec3::new(c, c, c) - dir * 2.0, dir));
            rays.push(Ray::new(Vec3::new(c, 0.5, c) - dir * 2.0, dir));
        }
    }
    check("axis grid", &grid, &rays);
    // A cube's faces seen edge-on, and rays inside a face's plane.
    let cube = generate::cube();
    let mut rays = aimed(&cube, 2000);
    for k in 0..=20 {
        let s = k as f32 / 20.0;
        rays.push(Ray::new(Vec3::new(-1.0, s, 0.0), Vec3::X));
        rays.push(Ray::new(Vec3::new(-1.0, 0.0, s), Vec3::X));
        rays.push(Ray::new(Vec3::new(s, -1.0, 1.0), Vec3::Y));
        rays.push(Ray::new(
            Vec3::new(0.5, 0.5, -1.0),
            Vec3::new(s - 0.5, 0.0, 1.0),
        ));
    }
    check("cube edge-on", &cube, &rays);
}

#[test]
fn degenerate_triangles() {
    let copies = generate::coincident(10_000);
    check("10,000 copies", &copies, &aimed(&copies, 2000));
    let mixed = generate::merged(&[
        &generate::zero_area_mix(10_000, 3),
        &generate::random_soup(2_000, 4),
    ]);
    check("zero-area mix", &mixed, &aimed(&mixed, 3000));
    let needles = generate::needles(3_000, 5);
    check("needles", &needles, &aimed(&needles, 3000));
}

#[test]
fn degenerate_rays() {
    let mesh = generate::merged(&[&generate::icosphere(3), &generate::axis_grid(4)]);
    let b = Builder::new(BuildConfig::default().with_threads(1));
    let tree = b.build(&mesh).unwrap();
    let mut rays = Vec::new();
    // Direction components of 0.0 and -0.0, origins on split planes.
    for &z in &[0.0f32, -0.0] {
        for k in 0..=16 {
            let c = k as f32 / 16.0;
            rays.push(Ray::new(Vec3::new(-3.0, c, c), Vec3::new(1.0, z, z)));
            rays.push(Ray::new(Vec3::new(c, c, 3.0), Vec3::new(z, z, -1.0)));
            rays.push(Ray::new(Vec3::new(c, 0.5, c), Vec3::new(z, 1.0, z)));
        }
    }
    // Rays starting on a surface: with t_min = 0 the start point itself may
    // count; with a small t_min it must not.
    for v in mesh.positions().iter().step_by(7) {
        rays.push(Ray::new(*v, -*v));
        rays.push(Ray::with_interval(*v, *v, 1e-4, f32::INFINITY));
    }
    // Starting inside a leaf cell, and bounded intervals.
    rays.extend(
        generate::rays_at(mesh.bounds(), 2000, 9)
            .into_iter()
            .map(|mut r| {
                r.t_max = 0.7;
                r
            }),
    );
    assert_matches_brute_force("degenerate rays", &mesh, &tree, &rays);
    // NaN and infinite rays miss, quickly and without panicking.
    for bad in [
        Ray::new(Vec3::NAN, Vec3::X),
        Ray::new(Vec3::ZERO, Vec3::new(f32::NAN, 1.0, 0.0)),
        Ray::new(Vec3::ZERO, Vec3::ZERO),
        Ray::new(Vec3::splat(f32::INFINITY), -Vec3::X),
        Ray::new(Vec3::ZERO, Vec3::new(f32::INFINITY, 0.0, 0.0)),
        Ray::with_interval(Vec3::ZERO, Vec3::X, f32::NAN, 1.0),
        Ray::with_interval(Vec3::ZERO, Vec3::X, 2.0, 1.0),
    ] {
        assert!(tree.intersect(&bad).is_none(), "{bad:?}");
        assert!(!tree.occluded(&bad), "{bad:?}");
    }
}

#[test]
fn ray_one_ulp_out_of_a_triangles_plane() {
    // Found by the `build_tree` fuzz target: a ray one ulp out of a
    // triangle's plane got a hit whose f32 distance was noise over noise, a
    // point far from the triangle, which brute force reported and a tree
    // (which never passed the triangle's cells) did not.
    let tri = [
        Vec3::new(3.75, 2.75, 3.0),
        Vec3::new(4.0, 3.0, -13.5),
        Vec3::new(4.0, 3.0, 2.0),
    ];
    let one = Mesh::new(tri.to_vec(), vec![[0, 1, 2]]).unwrap();
    let dir = Vec3::from_array([3212137814u32, 3212137813, 1068848469].map(f32::from_bits));
    let origin = Vec3::new(2.875, 1.875, -3.25);
    let rays = [
        Ray::new(origin, dir),
        Ray::with_interval(origin, dir, 0.0, 1.0000001),
        Ray::with_interval(origin, dir, f32::NEG_INFINITY, f32::INFINITY),
    ];
    check("the fuzzer's triangle", &one, &rays);
}

#[test]
fn closed_mesh_through_every_shared_vertex() {
    let mesh = generate::icosphere(4);
    let tree = Builder::new(BuildConfig::default().with_threads(1))
        .build(&mesh)
        .unwrap();
    let mut rng = generate::Rng::new(3);
    for &p in mesh.positions() {
        let n = p.normalize();
        let origin = p + (n + rng.direction() * 0.4).normalize() * 3.0;
        let ray = Ray::new(origin, p - origin);
        assert!(
            tree.intersect(&ray).is_some(),
            "a ray through vertex {p} slipped through"
        );
    }
}

#[test]
fn fandisk_standard_view_has_no_mismatch() {
    let mesh = load_shared("fandisk.obj");
    let rays = standard_rays(&mesh, 512);
    check("fandisk 512x512", &mesh, &rays);
}

#[test]
fn one_tree_many_threads() {
    let mesh = generate::random_soup(20_000, 6);
    let tree = std::sync::Arc::new(Builder::new(BuildConfig::default()).build(&mesh).unwrap());
    let rays = std::sync::Arc::new(generate::rays_at(mesh.bounds(), 4000, 2));
    let serial: Vec<_> = rays.iter().map(|r| tree.intersect(r)).collect();
    let handles: Vec<_> = (0..4)
        .map(|_| {
            let (tree, rays) = (tree.clone(), rays.clone());
            std::thread::spawn(move || rays.iter().map(|r| tree.intersect(r)).collect::<Vec<_>>())
        })
        .collect();
    for h in handles {
        assert_eq!(h.join().unwrap(), serial);
    }
}

#[test]
fn memory_budget_stops_a_build_with_an_error() {
    let mesh = generate::random_soup(30_000, 12);
    for threads in [1, 2] {
        let mut config = BuildConfig::default()
            .with_threads(threads)
            .with_memory_budget(Some(2_000_000));
        config.serial_threshold = 0;
        let b = Builder::new(config);
        let e = b.build(&mesh).unwrap_err();
        assert!(matches!(e, kdray::Error::ResourceLimit { .. }), "{e}");
        assert!(e.to_string().contains("limit"), "{e}");
        // A generous budget builds the same tree as none.
        let roomy = BuildConfig::default()
            .with_threads(threads)
            .with_memory_budget(Some(1 << 30));
        let free = BuildConfig::default().with_threads(threads);
        assert!(
            Builder::new(roomy).build(&mesh).unwrap() == Builder::new(free).build(&mesh).unwrap()
        );
    }
}

#[test]
fn kdtree_and_builder_are_send_and_sync() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<kdray::KdTree>();
    send_sync::<kdray::Mesh>();
    send_sync::<Builder>();
    send_sync::<kdray::runtime::WorkerPool>();
}

#[test]
fn mtl_colour_with_too_few_numbers_is_a_warning_not_a_panic() {
    // Found by the `obj` fuzz target: tobj 4.0.5 unwraps in `parse_float3`.
    let dir = std::env::temp_dir().join(format!("kdray-short-kd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("m.mtl"), "newmtl a\nKd 1 0\n").unwrap();
    std::fs::write(
        dir.join("m.obj"),
        "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
    )
    .unwrap();
    let loaded = kdray::scene::obj::load_scene(dir.join("m.obj")).unwrap();
    assert_eq!(loaded.scene.mesh().len(), 1);
    assert!(
        loaded
            .warnings
            .iter()
            .any(|w| w.message.contains("three numbers")),
        "{:?}",
        loaded.warnings
    );
    std::fs::remove_dir_all(&dir).ok();
}
