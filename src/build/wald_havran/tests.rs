//! The exact builder against an O(N^2) brute-force SAH builder with the
//! same rules, and the clipping of perfect splits.

use glam::Vec3;

use super::build_exact;
use super::clip_triangle;
use crate::build::split::{Best, Params, Split};
use crate::build::BuildConfig;
use crate::generate::{self, Rng};
use crate::geometry::{Aabb, Mesh};
use crate::kdtree::{Node, NodeTree};

/// The O(N^2) reference: per node, every candidate plane (every clipped box
/// bound on every axis, and the planes one ulp inside the cell's faces) is
/// counted against every primitive; same cost model,
/// leaf rules, perfect splits and tie order (axis x, y, z; lower positions
/// first; planar primitives left before right; strictly cheaper wins) as the
/// sweep.
struct BruteSah<'a> {
    params: Params,
    triangles: &'a [[Vec3; 3]],
    nodes: Vec<Node>,
    refs: Vec<u32>,
}

impl BruteSah<'_> {
    fn build(mesh: &Mesh, config: &BuildConfig) -> NodeTree {
        let triangles: Vec<[Vec3; 3]> = (0..mesh.len()).map(|i| mesh.triangle(i)).collect();
        let mut b = BruteSah {
            params: Params::new(config, mesh.len()),
            triangles: &triangles,
            nodes: vec![],
            refs: vec![],
        };
        let prims: Vec<(u32, Aabb)> = (0..mesh.len())
            .map(|i| (i as u32, mesh.triangle_bounds(i)))
            .collect();
        b.node(mesh.bounds(), prims, 0);
        // The builders mark empty children as they split; this one after.
        let mut tree = NodeTree::from_parts(b.nodes, b.refs, mesh.bounds(), mesh.len());
        tree.mark_empty_children();
        tree
    }

    fn node(&mut self, cell: Aabb, prims: Vec<(u32, Aabb)>, depth: usize) {
        let n = prims.len();
        let mut best = (Split::INVALID, true);
        let mut full = (Split::INVALID, true);
        if n > self.params.max_leaf_prims && depth < self.params.max_depth {
            let inv_area = 1.0 / cell.surface_area();
            for axis in 0..3 {
                let mut positions: Vec<f32> = prims
                    .iter()
                    .flat_map(|(_, b)| [b.min[axis] + 0.0, b.max[axis] + 0.0])
                    .collect();
                // The planes one ulp inside the cell's faces too.
                positions.extend([cell.min[axis].next_up(), cell.max[axis].next_down()]);
                positions.sort_by(f32::total_cmp);
                positions.dedup();
                for pos in positions {
                    let below = prims.iter().filter(|(_, b)| b.min[axis] < pos).count();
                    let planar = prims
                        .iter()
                        .filter(|(_, b)| b.min[axis] == pos && b.max[axis] == pos)
                        .count();
                    let right = prims.iter().filter(|(_, b)| b.max[axis] > pos).count();
                    let s = self.params.candidate(
                        &cell,
                        inv_area,
                        axis,
                        pos,
                        (below + planar) as f32,
                        right as f32,
                    );
                    if s.cost < best.0.cost {
                        best = (s, true);
                    }
                    if !s.empty && s.cost < full.0.cost {
                        full = (s, true);
                    }
                    if planar > 0 {
                        let s = self.params.candidate(
                            &cell,
                            inv_area,
                            axis,
                            pos,
                            below as f32,
                            (right + planar) as f32,
                        );
                        if s.cost < best.0.cost {
                            best = (s, false);
                        }
                        if !s.empty && s.cost < full.0.cost {
                            full = (s, false);
                        }
                    }
                }
            }
        }
        let chosen = Best::pick(&best.0, &full.0, &self.params, n);
        let (split, planar_left) = if chosen == Some(false) { full } else { best };
        if chosen.is_none() {
            let offset = self.refs.len() as u32;
            let mut ids: Vec<u32> = prims.iter().map(|&(p, _)| p).collect();
            ids.sort_unstable();
            self.refs.extend(&ids);
            self.nodes.push(Node::leaf(offset, n as u32));
            return;
        }
        let (axis, pos) = (split.axis, split.pos);
        let (lcell, rcell) = cell.split(axis, pos);
        let (mut left, mut right) = (vec![], vec![]);
        for &(p, b) in &prims {
            let (lo, hi) = (b.min[axis], b.max[axis]);
            let in_plane = lo == pos && hi == pos;
            if lo < pos && hi > pos {
                // Straddles: clip the triangle to each child.
                let tri = &self.triangles[p as usize];
                let lb = clip_triangle(tri, &lcell);
                if !lb.is_empty() {
                    left.push((p, lb));
                }
                let rb = clip_triangle(tri, &rcell);
                if !rb.is_empty() {
                    right.push((p, rb));
                }
            } else if lo < pos || (in_plane && planar_left) {
                left.push((p, b));
            } else {
                right.push((p, b));
            }
        }
        let me = self.nodes.len();
        self.nodes.push(Node::leaf(0, 0));
        self.node(lcell, left, depth + 1);
        self.nodes[me] = Node::inner(axis, pos, self.nodes.len() as u32);
        self.node(rcell, right, depth + 1);
    }
}

#[test]
fn sah_matches_the_brute_force_sah_builder() {
    let config = BuildConfig::default();
    let mut worst: f64 = 0.0;
    let (mut cases, mut same_tree) = (0, 0);
    for n in (1..=200).step_by(7).chain([200]) {
        for seed in 0..3u64 {
            let mesh = match seed {
                0 => generate::random_soup(n, 1000 + n as u64),
                1 => generate::grid_soup(n, 2000 + n as u64),
                _ => generate::zero_area_mix(n, 3000 + n as u64),
            };
            let tree = build_exact(&mesh, &config).unwrap();
            tree.validate(&mesh).unwrap();
            let reference = BruteSah::build(&mesh, &config);
            reference
                .validate_with(mesh.len(), |i| mesh.triangle_bounds(i))
                .unwrap();
            let cost = config.cost;
            let (e, b) = (
                tree.node_tree().stats(&cost).sah_cost,
                reference.stats(&cost).sah_cost,
            );
            let rel = (e - b).abs() / b.max(1e-12);
            worst = worst.max(rel);
            assert!(
                rel <= 0.01,
                "n {n} seed {seed}: sweep SAH {e}, brute force {b}"
            );
            cases += 1;
            same_tree += (tree.node_tree() == &reference) as usize;
        }
    }
    println!("{cases} soups: worst relative SAH difference {worst:e}; identical trees {same_tree}");
    assert_eq!(
        same_tree, cases,
        "the sweep should find the same plane as the brute force at every node"
    );
}

#[test]
fn clipped_boxes_hold_the_triangle_part_in_the_cell() {
    // The triangle x + y + z = 1.2 (x, y, z >= 0) crosses the cell
    // [0.3, 1]^3 in a small corner: x, y, z <= 0.6 there, while its box
    // clipped to the cell is the whole cell.
    let tri = [
        Vec3::new(1.2, 0.0, 0.0),
        Vec3::new(0.0, 1.2, 0.0),
        Vec3::new(0.0, 0.0, 1.2),
    ];
    let cell = Aabb::new(Vec3::splat(0.3), Vec3::splat(1.0));
    let b = clip_triangle(&tri, &cell);
    assert_eq!(b.min, Vec3::splat(0.3), "{b:?}");
    assert!(
        b.max.cmpge(Vec3::splat(0.6)).all() && b.max.cmplt(Vec3::splat(0.6 + 1e-6)).all(),
        "{b:?}"
    );
    let mut r = Rng::new(4);
    for _ in 0..10_000 {
        let (mut u, mut v) = (r.f32(), r.f32());
        if u + v > 1.0 {
            (u, v) = (1.0 - u, 1.0 - v);
        }
        let p = tri[0] + (tri[1] - tri[0]) * u + (tri[2] - tri[0]) * v;
        if cell.contains(p) {
            assert!(
                b.grow(p) == b || (b.grow(p).extent() - b.extent()).max_element() < 1e-6,
                "{p} outside {b:?}"
            );
        }
    }
}
