//! The exact O(N log N) SAH builder: validator and brute-force equality on
//! the shared meshes and on generated hostile scenes; SAH against the fast
//! builder and against an O(N^2) brute-force SAH builder; perfect splits.

mod common;

use common::*;
use kdray::build::{build_exact, BuildConfig, Builder};
use kdray::generate::{self, Rng};
use kdray::{Aabb, Error, KdTree, Mesh, NodeTree, Ray, Vec3};

fn exact(mesh: &Mesh) -> KdTree {
    build_exact(mesh, &BuildConfig::default()).unwrap()
}

fn check(what: &str, mesh: &Mesh, rays: &[Ray]) -> KdTree {
    let tree = exact(mesh);
    tree.validate(mesh)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    assert!(
        tree.stats().max_depth <= BuildConfig::default().max_depth_for(mesh.len()),
        "{what}: too deep"
    );
    assert_matches_brute_force(what, mesh, &tree, rays);
    tree
}

fn soup_mesh(tris: &[[Vec3; 3]]) -> Mesh {
    let positions = tris.iter().flatten().copied().collect();
    let triangles = (0..tris.len() as u32)
        .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
        .collect();
    Mesh::new(positions, triangles).unwrap()
}

// ---------------------------------------------------------------------------
// Validator and brute-force equality.

#[test]
fn shared_meshes_match_brute_force() {
    for name in SHARED_MESHES {
        let mesh = load_shared(name);
        let mut rays = standard_rays(&mesh, campaign(64, 256));
        rays.extend(generate::rays_at(mesh.bounds(), campaign(2_000, 10_000), 7));
        check(name, &mesh, &rays);
    }
}

#[test]
fn generated_scenes_match_brute_force() {
    let tiny = generate::random_soup(2000, 21)
        .transformed(1e-6, Vec3::splat(1e-6))
        .unwrap();
    let huge = generate::random_soup(2000, 22)
        .transformed(1e7, Vec3::splat(-5e6))
        .unwrap();
    let far_small = generate::random_soup(500, 23)
        .transformed(1.0, Vec3::splat(1e7))
        .unwrap();
    let scenes: Vec<(&str, Mesh)> = vec![
        ("soup", generate::random_soup(3000, 1)),
        ("big soup", generate::random_soup(30_000, 8)),
        ("icosphere", generate::icosphere(4)),
        ("axis grid", generate::axis_grid(8)),
        ("coincident", generate::coincident(2000)),
        ("zero area", generate::zero_area_mix(2000, 2)),
        ("needles", generate::needles(1000, 3)),
        ("planar", generate::planar_soup(2000, 4)),
        ("cube", generate::cube()),
        ("grid soup", generate::grid_soup(3000, 5)),
        ("1e-6 scale", tiny.clone()),
        ("1e7 scale", huge),
        ("1e7 offset", far_small),
        (
            "1e-6 and 1e7",
            Mesh::concat(&[
                &tiny,
                &generate::cube().transformed(1e7, Vec3::ZERO).unwrap(),
            ])
            .unwrap(),
        ),
        ("single", generate::random_soup(1, 6)),
    ];
    for (what, mesh) in &scenes {
        let mut rays = generate::rays_at(mesh.bounds(), 5000, 11);
        rays.extend(standard_rays(mesh, 64));
        check(what, mesh, &rays);
    }
}

#[test]
fn random_soups_match_brute_force() {
    for (i, n) in [2usize, 10, 50, 200, 1000, 5000].into_iter().enumerate() {
        let mesh = generate::random_soup(n, 100 + i as u64);
        let rays = generate::rays_at(mesh.bounds(), 3000, 12 + i as u64);
        check(&format!("soup of {n}"), &mesh, &rays);
    }
}

#[test]
fn thread_count_does_not_change_the_tree() {
    let mesh = load_shared("stanford-bunny.obj");
    let soup = generate::random_soup(25_000, 31);
    for mesh in [&mesh, &soup] {
        let serial = build_exact(mesh, &BuildConfig::default().with_threads(1)).unwrap();
        for threads in [2, 3] {
            let mut config = BuildConfig::default().with_threads(threads);
            config.serial_threshold = 0;
            let parallel = build_exact(mesh, &config).unwrap();
            assert!(parallel == serial, "{threads} threads built another tree");
        }
    }
}

#[test]
fn edge_cases_and_errors() {
    // Empty mesh: the empty tree.
    let empty = Mesh::new(vec![], vec![]).unwrap();
    let tree = exact(&empty);
    tree.validate(&empty).unwrap();
    assert!(tree == KdTree::empty());
    assert!(tree.intersect(&Ray::new(Vec3::ZERO, Vec3::X)).is_none());
    // A bad configuration is an error, not a panic.
    let e = build_exact(&generate::cube(), &BuildConfig::default().with_bins(0)).unwrap_err();
    assert!(matches!(e, Error::Config { .. }), "{e}");
    // The memory budget is honoured.
    let config = BuildConfig::default().with_memory_budget(Some(1000));
    let e = build_exact(&generate::random_soup(1000, 1), &config).unwrap_err();
    assert!(matches!(e, Error::ResourceLimit { .. }), "{e}");
    // The depth cap holds.
    let mesh = generate::random_soup(5000, 3);
    for depth in [0, 1, 5] {
        let mut config = BuildConfig::default();
        config.max_depth = Some(depth);
        let tree = build_exact(&mesh, &config).unwrap();
        tree.validate(&mesh).unwrap();
        assert!(tree.stats().max_depth <= depth);
    }
    // Thousands of copies of one triangle make one leaf around it.
    let mesh = generate::coincident(3000);
    let tree = exact(&mesh);
    assert!(tree.stats().max_depth <= 8, "{:?}", tree.stats());
}

// ---------------------------------------------------------------------------
// SAH quality.

#[test]
fn sah_is_never_worse_than_the_fast_builder() {
    let fast = Builder::new(BuildConfig::default().with_threads(1));
    for name in SHARED_MESHES {
        let mesh = load_shared(name);
        let e = exact(&mesh).stats();
        let f = fast.build(&mesh).unwrap().stats();
        println!(
            "{name}: exact SAH {:.3}, fast SAH {:.3}, ratio {:.4}; refs/prim exact {:.3} fast {:.3}",
            e.sah_cost,
            f.sah_cost,
            f.sah_cost / e.sah_cost,
            e.refs_per_prim,
            f.refs_per_prim
        );
        assert!(
            e.sah_cost <= f.sah_cost,
            "{name}: exact SAH {} worse than fast {}",
            e.sah_cost,
            f.sah_cost
        );
    }
}

// ---------------------------------------------------------------------------
// Perfect splits.

/// Every leaf and its cell.
fn leaves(tree: &NodeTree) -> Vec<(Aabb, Vec<u32>)> {
    let mut out = vec![];
    let mut stack = vec![(0usize, tree.bounds())];
    while let Some((i, cell)) = stack.pop() {
        let n = tree.nodes()[i];
        if n.is_leaf() {
            out.push((cell, tree.leaf_prims(&n).to_vec()));
        } else {
            let (lo, hi) = cell.split(n.axis(), n.split_pos());
            stack.push((n.right_child() as usize, hi));
            stack.push((i + 1, lo));
        }
    }
    out
}

/// Exact separating-axis test of a triangle against a closed box in `f64`
/// (Akenine-Moller), with a tolerance `tol` on every axis.
fn triangle_overlaps_box(tri: &[Vec3; 3], cell: &Aabb, tol: f64) -> bool {
    let c = ((cell.min + cell.max) * 0.5).as_dvec3();
    let h = ((cell.max - cell.min) * 0.5).as_dvec3();
    let v = tri.map(|p| p.as_dvec3() - c);
    let e = [v[1] - v[0], v[2] - v[1], v[0] - v[2]];
    let units = [glam::DVec3::X, glam::DVec3::Y, glam::DVec3::Z];
    let mut axes = vec![units[0], units[1], units[2], e[0].cross(e[1])];
    for u in units {
        for edge in e {
            axes.push(u.cross(edge));
        }
    }
    axes.iter().all(|&l| {
        if l.length_squared() == 0.0 {
            return true;
        }
        let proj = v.map(|p| p.dot(l));
        let (lo, hi) = (
            proj[0].min(proj[1]).min(proj[2]),
            proj[0].max(proj[1]).max(proj[2]),
        );
        let r = h.x * l.x.abs() + h.y * l.y.abs() + h.z * l.z.abs();
        let slack = tol * l.length();
        lo <= r + slack && hi >= -r - slack
    })
}

#[test]
fn perfect_splits_reference_only_cells_the_triangle_crosses() {
    // A long thin triangle along the cube's diagonal, and small triangles
    // everywhere so the tree has many cells around it.
    let diagonal = [
        Vec3::new(0.0, 0.0, 0.02),
        Vec3::new(1.0, 1.0, 0.98),
        Vec3::new(0.97, 1.0, 1.0),
    ];
    let mut r = Rng::new(77);
    let mut tris = vec![diagonal];
    for _ in 0..4000 {
        let c = r.vec3();
        tris.push([c, c + r.direction() * 0.01, c + r.direction() * 0.01]);
    }
    let mesh = soup_mesh(&tris);
    let tree = exact(&mesh);
    tree.validate(&mesh).unwrap();
    let rays = generate::rays_at(mesh.bounds(), 5000, 3);
    assert_matches_brute_force("diagonal", &mesh, &tree, &rays);
    let all = leaves(tree.node_tree());
    let holding: Vec<&Aabb> = all
        .iter()
        .filter(|(_, p)| p.contains(&0))
        .map(|(c, _)| c)
        .collect();
    assert!(
        holding.len() > 20,
        "the diagonal should cross many leaves, got {}",
        holding.len()
    );
    for cell in &holding {
        assert!(
            triangle_overlaps_box(&diagonal, cell, 1e-9),
            "leaf {cell:?} references the diagonal but does not touch it"
        );
    }
    // Box clipping alone would have referenced it from many more leaves:
    // count the leaves whose cell overlaps its box but not the triangle.
    let fast = Builder::new(BuildConfig::default().with_threads(1))
        .build(&mesh)
        .unwrap();
    let fast_refs = leaves(fast.node_tree())
        .iter()
        .filter(|(_, p)| p.contains(&0))
        .count();
    let fast_missing = leaves(fast.node_tree())
        .iter()
        .filter(|(c, p)| p.contains(&0) && !triangle_overlaps_box(&diagonal, c, 1e-9))
        .count();
    println!(
        "diagonal: exact tree references it from {} leaves, all crossed; fast (box) tree from {fast_refs}, {fast_missing} not crossed",
        holding.len()
    );
}

#[test]
fn geometry_flat_on_the_scene_box_is_cut_into_a_thin_slab() {
    // A flat 16 x 16 grid of squares in z = 0, the top face of the scene box,
    // and a wall reaching down to z = -1 in one corner.
    let mut tris = vec![];
    let s = 1.0 / 16.0;
    for i in 0..16 {
        for j in 0..16 {
            let (x, y) = (i as f32 * s, j as f32 * s);
            let p = |u: f32, v: f32| Vec3::new(u, v, 0.0);
            tris.push([p(x, y), p(x + s, y), p(x + s, y + s)]);
            tris.push([p(x, y), p(x + s, y + s), p(x, y + s)]);
        }
    }
    let flat = tris.len() as u32;
    tris.push([
        Vec3::new(0.0, 0.05, -1.0),
        Vec3::new(0.1, 0.05, -1.0),
        Vec3::new(0.05, 0.05, 0.0),
    ]);
    let mesh = soup_mesh(&tris);
    let tree = exact(&mesh);
    tree.validate(&mesh).unwrap();
    let mut rays = generate::rays_at(mesh.bounds(), 5000, 5);
    rays.extend(standard_rays(&mesh, 64));
    assert_matches_brute_force("flat face", &mesh, &tree, &rays);
    // The flat triangles end up in cells one ulp thick, not in tall columns.
    let (mut thin, mut all) = (0, 0);
    for (cell, prims) in leaves(tree.node_tree()) {
        let n = prims.iter().filter(|&&p| p < flat).count();
        all += n;
        if cell.max.z - cell.min.z < 1e-6 {
            thin += n;
        }
    }
    assert!(
        thin * 10 >= all * 9,
        "only {thin} of {all} flat references lie in thin cells"
    );
    let fast = Builder::new(BuildConfig::default().with_threads(1))
        .build(&mesh)
        .unwrap();
    assert!(tree.stats().sah_cost < fast.stats().sah_cost);
}

/// A floor of `cells` x `cells` squares in the plane y = 0.
fn floor(cells: u32, half: f32) -> Mesh {
    let at = |i: u32, j: u32| j * (cells + 1) + i;
    let s = 2.0 * half / cells as f32;
    let positions = (0..=cells)
        .flat_map(|j| {
            (0..=cells).map(move |i| Vec3::new(i as f32 * s - half, 0.0, j as f32 * s - half))
        })
        .collect();
    let triangles = (0..cells)
        .flat_map(|j| (0..cells).map(move |i| (i, j)))
        .flat_map(|(i, j)| {
            [
                [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
            ]
        })
        .collect();
    Mesh::new(positions, triangles).unwrap()
}

#[test]
fn the_fast_builder_cuts_a_floor_off_the_objects_on_it() {
    // A floor on the cell's lower face under spheres: only the planes one
    // ulp inside the face separate the two (it was 6.8 times the exact
    // tree's SAH before the fast builder had them).
    let ball = generate::icosphere(4);
    for lift in [0.0, 0.5, 2.0] {
        let a = ball
            .transformed(0.8, Vec3::new(-1.0, 0.8 + lift, 0.0))
            .unwrap();
        let b = ball
            .transformed(0.5, Vec3::new(1.5, 0.5 + lift, 1.0))
            .unwrap();
        let mesh = Mesh::concat(&[&floor(64, 4.0), &a, &b]).unwrap();
        let exact_sah = exact(&mesh).stats().sah_cost;
        for config in [BuildConfig::fast(), BuildConfig::balanced()] {
            let tree = Builder::new(config.with_threads(2)).build(&mesh).unwrap();
            tree.validate(&mesh).unwrap();
            let ratio = tree.stats().sah_cost / exact_sah;
            assert!(
                ratio < 1.3,
                "lift {lift}: SAH {ratio:.2} x the exact tree's"
            );
            let rays = generate::rays_at(mesh.bounds(), 2000, 4);
            assert_matches_brute_force("floor under spheres", &mesh, &tree, &rays);
        }
    }
}
