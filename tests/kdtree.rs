//! The fast builder on one worker: validator and brute-force equality on the
//! shared meshes and on generated hostile scenes.

mod common;

use common::*;
use kdray::build::{BuildConfig, Builder};
use kdray::generate;
use kdray::{Mesh, Ray, Vec3};

fn serial() -> Builder {
    Builder::new(BuildConfig::default().with_threads(1))
}

fn check(what: &str, mesh: &Mesh, rays: &[Ray]) {
    let tree = serial().build(mesh).unwrap();
    tree.validate(mesh)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    assert_matches_brute_force(what, mesh, &tree, rays);
}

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
    let scenes: Vec<(&str, Mesh)> = vec![
        ("soup", generate::random_soup(3000, 1)),
        ("icosphere", generate::icosphere(4)),
        ("axis grid", generate::axis_grid(8)),
        ("coincident", generate::coincident(1000)),
        ("zero area", generate::zero_area_mix(2000, 2)),
        ("needles", generate::needles(1000, 3)),
        ("planar", generate::planar_soup(2000, 4)),
        ("cube", generate::cube()),
    ];
    for (what, mesh) in &scenes {
        let mut rays = generate::rays_at(mesh.bounds(), 5000, 11);
        rays.extend(standard_rays(mesh, 64));
        check(what, mesh, &rays);
    }
}

#[test]
fn closed_sphere_is_watertight_through_vertices_and_edges() {
    let mesh = generate::icosphere(3);
    let tree = serial().build(&mesh).unwrap();
    let mut targets: Vec<Vec3> = mesh.positions().to_vec();
    for t in mesh.triangles() {
        for k in 0..3 {
            let (a, b) = (
                mesh.positions()[t[k] as usize],
                mesh.positions()[t[(k + 1) % 3] as usize],
            );
            targets.push((a + b) * 0.5);
        }
    }
    // From outside, within about 30 degrees of the outward normal, so the ray
    // crosses the surface at the target instead of grazing a convex vertex.
    let mut rng = generate::Rng::new(5);
    for p in targets {
        let normal = p.normalize();
        let origin = p + (normal + rng.direction() * 0.5).normalize() * rng.range(0.5, 5.0);
        let ray = Ray::new(origin, p - origin);
        assert!(
            tree.intersect(&ray).is_some(),
            "ray through {p} slipped through"
        );
    }
}

#[test]
fn bad_input_is_an_error() {
    assert!(Mesh::new(vec![Vec3::new(f32::NAN, 0.0, 0.0); 3], vec![[0, 1, 2]]).is_err());
    assert!(Mesh::new(vec![Vec3::ZERO; 3], vec![[0, 1, 3]]).is_err());
    let empty = Mesh::new(vec![], vec![]).unwrap();
    let tree = serial().build(&empty).unwrap();
    tree.validate(&empty).unwrap();
    assert!(tree.intersect(&Ray::new(Vec3::ZERO, Vec3::X)).is_none());
}

#[test]
fn protocol_subdivision_gives_the_protocol_counts() {
    let bunny = load_shared("stanford-bunny.obj");
    assert_eq!(bunny.len(), 69_451);
    let big = generate::subdivide_midpoint(&bunny, 2);
    assert_eq!(big.len(), 1_111_216);
    // Shared midpoints are welded: a closed sphere stays closed, V - E + F = 2.
    let sphere = generate::subdivide_midpoint(&generate::icosphere(1), 2);
    let (v, f) = (sphere.positions().len() as i64, sphere.len() as i64);
    assert_eq!(v - 3 * f / 2 + f, 2);
}

#[test]
fn empty_child_bits_mark_exactly_the_empty_leaves_and_only_speed_up() {
    use kdray::kdtree::{brute_force_intersect_triangles, NodeTree};
    let mesh = load_shared("stanford-bunny.obj");
    let tree = serial().build(&mesh).unwrap();
    let topo = tree.node_tree();
    let nodes = topo.nodes();
    // The builder marks every child that is an empty leaf, and no other.
    let mut marked = 0;
    for (i, n) in nodes.iter().enumerate().filter(|(_, n)| !n.is_leaf()) {
        let children = [nodes[i + 1], nodes[n.right_child() as usize]];
        assert_eq!(
            n.empty_children(),
            children.map(|c| c.is_empty_leaf()),
            "node {i}"
        );
        marked += n.empty_children().iter().filter(|&&e| e).count();
    }
    assert!(marked > 1000, "only {marked} empty children marked");
    let bounds = |i: usize| kdray::Aabb::from_points(&mesh.triangle(i));
    // A mark on a child that is not an empty leaf is an invalid tree.
    let mut wrong = nodes.to_vec();
    let (i, n) = nodes
        .iter()
        .enumerate()
        .find(|(i, n)| !n.is_leaf() && !nodes[i + 1].is_empty_leaf())
        .unwrap();
    wrong[i] = n.with_empty_children([true, n.empty_children()[1]]);
    let wrong = NodeTree::from_parts(
        wrong,
        topo.prim_indices().to_vec(),
        topo.bounds(),
        mesh.len(),
    );
    assert!(wrong.validate_with(mesh.len(), bounds).is_err());
    // Without the marks the tree is valid and answers the same: they are a
    // hint that spares traversal the empty leaves, nothing more.
    let unmarked: Vec<_> = nodes
        .iter()
        .map(|n| {
            if n.is_leaf() {
                *n
            } else {
                n.with_empty_children([false, false])
            }
        })
        .collect();
    let mut plain = NodeTree::from_parts(
        unmarked,
        topo.prim_indices().to_vec(),
        topo.bounds(),
        mesh.len(),
    );
    plain.validate_with(mesh.len(), bounds).unwrap();
    let mut rays = standard_rays(&mesh, 64);
    rays.extend(generate::rays_at(mesh.bounds(), 2_000, 11));
    for ray in &rays {
        // One triangle's hit, as the tree's own test gives it.
        let test = |prim: u32| {
            brute_force_intersect_triangles(
                std::iter::once((prim, mesh.triangle(prim as usize))),
                ray,
            )
        };
        assert_eq!(
            plain.intersect_with(ray, test),
            tree.intersect(ray),
            "{ray:?}"
        );
    }
    // Marking it again gives the builder's nodes back.
    plain.mark_empty_children();
    assert_eq!(plain.nodes(), nodes);
}
