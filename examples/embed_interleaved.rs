//! kdray inside an engine's frame loop: the engine owns an interleaved
//! vertex buffer (position, normal, texture coordinates: eight floats a
//! vertex) and a 16-bit index buffer, and animates the positions in place.
//! The mesh reads the topology once; each frame it takes the new positions
//! straight from the buffer and the tree is rebuilt from scratch, with no
//! heap allocation after the first few frames (a counting allocator shows
//! it).
//!
//! `cargo run --release --example embed_interleaved --no-default-features`

use kdray::build::{BuildConfig, Builder};
use kdray::geometry::{Indices, Strided};
use kdray::runtime::CountingAllocator;
use kdray::{KdTree, Mesh, Ray};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator::new();

/// Floats a vertex: position, normal, texture coordinates.
const STRIDE: usize = 8;
/// Quads a side of the engine's water surface.
const SIDE: usize = 120;
/// Frames after which a frame must not allocate.
const WARM_UP: usize = 4;

/// The engine's surface at rest: an interleaved vertex buffer and its
/// triangles as 16-bit indices.
fn water() -> (Vec<f32>, Vec<u16>) {
    let mut vertices = Vec::with_capacity((SIDE + 1) * (SIDE + 1) * STRIDE);
    for j in 0..=SIDE {
        for i in 0..=SIDE {
            let (u, v) = (i as f32 / SIDE as f32, j as f32 / SIDE as f32);
            vertices.extend([u, 0.0, v, 0.0, 1.0, 0.0, u, v]);
        }
    }
    let mut indices = Vec::with_capacity(SIDE * SIDE * 6);
    let at = |i: usize, j: usize| (j * (SIDE + 1) + i) as u16;
    for j in 0..SIDE {
        for i in 0..SIDE {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            indices.extend([a, b, c, a, c, d]);
        }
    }
    (vertices, indices)
}

/// The engine's animation: waves over the surface at `time`, written into
/// the positions of the buffer (normals and texture coordinates untouched).
fn animate(vertices: &mut [f32], time: f32) {
    for v in vertices.chunks_exact_mut(STRIDE) {
        let (x, z) = (v[0], v[2]);
        v[1] = 0.05 * (12.0 * x + 3.0 * time).sin() * (9.0 * z - 2.0 * time).cos();
    }
}

fn main() -> Result<(), kdray::Error> {
    let (mut vertices, indices) = water();
    let count = vertices.len() / STRIDE;
    // Read once: the topology and the first positions.
    let mut mesh = Mesh::from_buffers(
        &Strided::floats(&vertices, 0, STRIDE, count)?,
        Indices::FlatU16(&indices),
    )?;
    let builder = Builder::new(BuildConfig::default());
    let mut tree = KdTree::empty();
    let ray = Ray::new([0.5, 1.0, 0.5], [0.0, -1.0, 0.0]);
    let mut late_allocations = 0;
    for frame in 0..12 {
        let allocations = ALLOC.allocations_during(|| {
            animate(&mut vertices, frame as f32 * 0.1);
            let positions = Strided::floats(&vertices, 0, STRIDE, count).expect("fits");
            mesh.set_positions_from(&positions).expect("finite");
            builder.rebuild(&mesh, &mut tree).expect("builds");
        });
        let hit = tree.intersect(&ray).expect("the ray falls on the water");
        println!(
            "frame {frame:2}: {} triangles, the ray meets the water at height {:+.4}, {allocations} heap allocations",
            mesh.len(),
            ray.at(hit.t).y
        );
        if frame >= WARM_UP {
            late_allocations += allocations;
        }
    }
    tree.validate(&mesh)?;
    if late_allocations > 0 {
        return Err(kdray::Error::Geometry(format!(
            "{late_allocations} heap allocations after frame {WARM_UP}"
        )));
    }
    println!("no heap allocation after frame {WARM_UP}");
    Ok(())
}
