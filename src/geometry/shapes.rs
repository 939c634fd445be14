//! Shapes the library makes itself (the built-in scene's figures) and that
//! the generators offer to everyone: the icosphere and 1-to-4 midpoint
//! subdivision.

use std::collections::HashMap;

use glam::Vec3;

use super::Mesh;

/// A closed icosphere of radius 1: 20 * 4^subdivisions triangles, vertices
/// welded, so every edge is shared by exactly two triangles.
pub(crate) fn icosphere(subdivisions: u32) -> Mesh {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut positions: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut triangles: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..subdivisions {
        let (p, t) = subdivide_once(&positions, &triangles);
        positions = p.into_iter().map(|v| v.normalize()).collect();
        triangles = t;
    }
    Mesh::new(positions, triangles).expect("generated geometry is finite")
}

/// One round of 1-to-4 midpoint subdivision with shared midpoints welded.
pub(crate) fn subdivide_once(
    positions: &[Vec3],
    triangles: &[[u32; 3]],
) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut positions = positions.to_vec();
    let mut mids: HashMap<(u32, u32), u32> = HashMap::with_capacity(triangles.len() * 3 / 2);
    let mut out = Vec::with_capacity(triangles.len() * 4);
    let mut mid = |a: u32, b: u32, positions: &mut Vec<Vec3>| {
        let key = (a.min(b), a.max(b));
        *mids.entry(key).or_insert_with(|| {
            positions.push((positions[a as usize] + positions[b as usize]) * 0.5);
            (positions.len() - 1) as u32
        })
    };
    for &[a, b, c] in triangles {
        let ab = mid(a, b, &mut positions);
        let bc = mid(b, c, &mut positions);
        let ca = mid(c, a, &mut positions);
        out.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    (positions, out)
}
