//! The numerical stress suite: hostile scales, geometry in split planes,
//! degenerate triangles and rays, each checked with the validator and
//! brute-force equality, at one and at several threads.

mod common;

use common::*;
use kdray::build::{build_exact, BuildConfig, Builder};
use kdray::generate;
use kdray::geometry::{intersect_triangle, RayShear};
use kdray::kdtree::packet::{ALL_LANES, PACKET_LANES};
use kdray::kdtree::Node;
use kdray::testing::TriangleKind;
use kdray::{Hit, Mesh, NodeTree, Ray, Vec3};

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
        let mesh = bunny.transformed(scale, offset).unwrap();
        let mut rays = standard_rays(&mesh, campaign(32, 96));
        rays.extend(aimed(&mesh, campaign(500, 3000)));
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
    let mixed = Mesh::concat(&[
        &generate::zero_area_mix(10_000, 3),
        &generate::random_soup(2_000, 4),
    ])
    .unwrap();
    check("zero-area mix", &mixed, &aimed(&mixed, 3000));
    let needles = generate::needles(3_000, 5);
    check("needles", &needles, &aimed(&needles, 3000));
}

#[test]
fn overlapping_coplanar_triangles_keep_references_bounded() {
    // Large triangles overlapping in one plane: the root cell is flat, so no
    // split costs area, and the SAH alone cuts it to the depth cap (137,000
    // references a triangle, 8 GB and 13 s for these 1,390, before the
    // bound on reference growth).
    let mesh = kdray::testing::make_soup(1390, 7, &[TriangleKind::Coplanar], 1.0, Vec3::ZERO);
    for bound in [BuildConfig::default().max_duplication, 16.0] {
        let mut config = BuildConfig::default().with_threads(1);
        config.max_duplication = bound;
        let mut parallel = config.clone().with_threads(3);
        parallel.serial_threshold = 0;
        let trees = [
            Builder::new(config.clone()).build(&mesh).unwrap(),
            Builder::new(parallel.clone()).build(&mesh).unwrap(),
            build_exact(&mesh, &config).unwrap(),
            build_exact(&mesh, &parallel).unwrap(),
        ];
        for (i, tree) in trees.iter().enumerate() {
            tree.validate(&mesh).unwrap();
            let refs = tree.stats().refs_per_prim;
            assert!(
                refs <= bound as f64,
                "tree {i}: {refs} references a triangle, bound {bound}"
            );
        }
        let what = format!("coplanar soup, bound {bound}");
        assert_all_match_brute_force(
            &what,
            &mesh,
            &trees.iter().collect::<Vec<_>>(),
            &aimed(&mesh, 400),
        );
    }
}

#[test]
fn degenerate_rays() {
    let mesh = Mesh::concat(&[&generate::icosphere(3), &generate::axis_grid(4)]).unwrap();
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

/// Rays into the unit cube through the lattice lines and planes of
/// `generate::axis_grid(4)` (where a kd-tree splits), starting on a face or
/// a denormal or two before it, whose main component is `big` and whose
/// others are from `small`: the directions of extreme size that the
/// `traverse` fuzz target found.
fn extreme_rays(big: &[f32], small: &[f32]) -> Vec<Ray> {
    let grid = [0.0, 0.25, 0.5, 1.0];
    let before = [0.0, 2.938736e-39, 1.4430272e-38, 1e-3];
    let mut rays = Vec::new();
    for axis in 0..3 {
        let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
        for (k, (&u, &v)) in grid
            .iter()
            .flat_map(|u| grid.iter().map(move |v| (u, v)))
            .enumerate()
        {
            for &back in &before {
                let mut origin = Vec3::ZERO;
                (origin[axis], origin[a], origin[b]) = (-back, u, v);
                for (j, &main) in big.iter().enumerate() {
                    // Two of the small components per ray, in turn.
                    let (da, db) = (
                        small[(j + k) % small.len()],
                        small[(2 * j + k + 1) % small.len()],
                    );
                    let mut dir = Vec3::ZERO;
                    (dir[axis], dir[a], dir[b]) = (main, da, db);
                    rays.push(Ray::new(origin, dir));
                }
            }
        }
    }
    rays
}

#[test]
fn directions_of_extreme_size() {
    // Found by the `traverse` fuzz target: a direction like (-3e-39, 1e38,
    // -1e-30), whose shear d[k] / d[kz] underflowed (the triangle test traced
    // an axis-aligned ray, traversal the real one); f32::MAX along an axis,
    // hits at denormal t off by more than traversal's widening; and (0,
    // 7e-40, 1e-38), whose infinite reciprocal made plane crossings
    // infinite or NaN. Every query now traces the ray's canonical form.
    let mesh = Mesh::concat(&[&generate::cube(), &generate::axis_grid(4)]).unwrap();
    let big = [
        f32::MAX,
        -f32::MAX,
        1e38,
        9.999845e37,
        3e30,
        1.0,
        1e-30,
        1.0738807e-38,
        1e-44,
    ];
    let small = [
        0.0,
        -0.0,
        1e-45,
        -2.938736e-39,
        6.71176e-40,
        -1.1865999e-30,
        1e-20,
        -7e-3,
    ];
    check("extreme directions", &mesh, &extreme_rays(&big, &small));
}

#[test]
fn ties_in_denormal_t_go_to_the_smaller_index() {
    // Direction f32::MAX: canonical parameters are about 2^127 times the
    // ray's. Two squares 2^-23 apart along the ray, 2^-10 from its origin,
    // are hit at canonical parameters 2^-24 apart but at one denormal t,
    // 2^-138 (the spacing there is 2^-149). The far square has the smaller
    // index, so its hit is the closest.
    let s = 2f32.powi(-10);
    let (near, far) = (s, s + 2f32.powi(-23));
    let square = |x: f32| {
        let p = [(0.0, 0.0), (s, 0.0), (s, s), (0.0, s)].map(|(y, z)| Vec3::new(x, y, z));
        [[p[0], p[1], p[2]], [p[0], p[2], p[3]]]
    };
    let triangles: Vec<[Vec3; 3]> = [far, near].into_iter().flat_map(square).collect();
    let positions: Vec<Vec3> = triangles.iter().flatten().copied().collect();
    let indices = (0..4).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
    let mesh = Mesh::new(positions, indices).unwrap();
    let ray = Ray::new(
        Vec3::new(0.0, 0.3 * s, 0.6 * s),
        Vec3::new(f32::MAX, 0.0, 0.0),
    );
    // The ray passes the second triangle of each square: 1 (far), 3 (near).
    let hit = kdray::kdtree::BruteForce::new(&mesh)
        .intersect(&ray)
        .unwrap();
    assert_eq!((hit.prim, hit.t), (1, 2f32.powi(-138)), "{hit:?}");
    let tree = Builder::new(BuildConfig::default().with_threads(1))
        .build(&mesh)
        .unwrap();
    assert_eq!(tree.intersect(&ray), Some(hit));
    let packet = tree.intersect_packet(&[ray; PACKET_LANES], ALL_LANES);
    assert!(packet.hits.iter().all(|&h| h == Some(hit)), "{packet:?}");

    // A tree that splits between the squares: the near cell's hit (3) is
    // found first, and the far cell, entered beyond it in canonical
    // parameters, must still be visited for the tie.
    let nodes = vec![
        Node::inner(0, near + 2f32.powi(-24), 2),
        Node::leaf(0, 2),
        Node::leaf(2, 2),
    ];
    let split = NodeTree::from_parts(nodes, vec![2, 3, 0, 1], mesh.bounds(), 4);
    split.validate_with(4, |i| mesh.triangle_bounds(i)).unwrap();
    let c = ray.canonical().unwrap();
    let shear = RayShear::new(&c.ray);
    let got = split.intersect_with(&ray, |prim| {
        let [a, b, v] = mesh.triangle(prim as usize);
        intersect_triangle(&shear, a, b, v, c.ray.t_min, c.ray.t_max).map(|h| Hit {
            t: c.original_t(h.t),
            prim,
            u: h.u,
            v: h.v,
        })
    });
    assert_eq!(got, Some(hit));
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
    let size = campaign(192, 512);
    let rays = standard_rays(&mesh, size);
    check(&format!("fandisk {size}x{size}"), &mesh, &rays);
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

#[test]
fn empty_boxes_are_in_no_leaf() {
    // Boxes of the Primitives path: empty ones (the empty box, inverted on
    // one axis) among real ones, few (a root leaf) and many (splits and the
    // parallel clustering), and nothing but empty ones.
    let real = |i: usize| {
        let p = Vec3::new((i % 13) as f32, (i / 13 % 11) as f32, (i / 143) as f32);
        kdray::Aabb::new(p, p + Vec3::splat(0.75))
    };
    let empty = |i: usize| match i % 2 {
        0 => kdray::Aabb::EMPTY,
        _ => kdray::Aabb::new(Vec3::new(0.0, 2.0, 0.0), Vec3::new(1.0, 1.0, 1.0)),
    };
    for n in [1, 3, 40, 5_000] {
        let boxes: Vec<kdray::Aabb> = (0..n)
            .map(|i| if i % 3 == 0 { empty(i) } else { real(i) })
            .collect();
        let none: Vec<kdray::Aabb> = (0..n).map(empty).collect();
        for builder in builders() {
            for set in [&boxes, &none] {
                let tree = builder.build_prims(&set[..]).unwrap();
                tree.validate_with(n, |i| set[i])
                    .unwrap_or_else(|e| panic!("{n} boxes: {e}"));
            }
        }
    }
}

#[test]
fn ray_along_a_flat_scene_far_from_the_origin() {
    // Found by the `prims` fuzzer: two triangles in the plane x = -5.45e23
    // (a flat scene box), and a ray from that plane almost parallel to it.
    // The triangle test hits at t = 1e-16, 4 units off the plane in x where
    // floats are 7e16 apart; the traversal took the box's faces as exact
    // planes and missed the hit.
    let c = -5.452018e23f32;
    let positions = vec![
        Vec3::new(c, -2.7176619e23, -1.3630045e23),
        Vec3::new(c, -4.0764927e23, -2.726009e23),
        Vec3::new(c, -1.3588309e23, -4.0890134e23),
        Vec3::new(c, c, c),
        Vec3::new(c, 8.2831e-41, 0.0),
        Vec3::new(c, c, 0.0),
    ];
    let mesh = Mesh::new(positions, vec![[3, 4, 5], [0, 1, 2]]).unwrap();
    let ray = Ray::with_interval(
        Vec3::new(c, -2.726009e23, -2.726009e23),
        Vec3::new(3.6028797e16, -9.086697e22, 9.086697e22),
        0.0,
        1.0000001,
    );
    // Rays alike: nudged off the plane, and parallel to it (x = 0).
    let mut rays = vec![ray];
    for k in 1..6 {
        let mut r = ray;
        r.dir.x = 3.6e16 * k as f32 * if k % 2 == 0 { -1.0 } else { 1.0 };
        rays.push(r);
    }
    let mut parallel = ray;
    parallel.dir.x = 0.0;
    rays.push(parallel);
    assert!(kdray::kdtree::brute_force_intersect(&mesh, &ray).is_some());
    check("a flat scene at 5e23", &mesh, &rays);
}
