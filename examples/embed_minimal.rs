//! kdray as a dependency-light builder (`default-features = false`): make a
//! mesh in code, build a tree, trace a few rays, print the hits.
//!
//! `cargo run --release --example embed_minimal --no-default-features`

use kdray::build::{BuildConfig, Builder};
use kdray::{generate, Mesh, Ray, Vec3};

fn main() -> Result<(), kdray::Error> {
    // A 64 x 64 height field: 8,192 triangles made in code.
    let n = 64u32;
    let mut positions = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, z) = (i as f32 / n as f32, j as f32 / n as f32);
            positions.push(Vec3::new(x, 0.1 * (6.0 * x).sin() * (6.0 * z).cos(), z));
        }
    }
    let mut triangles = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let v = j * (n + 1) + i;
            triangles.push([v, v + 1, v + n + 2]);
            triangles.push([v, v + n + 2, v + n + 1]);
        }
    }
    let mesh = Mesh::new(positions, triangles)?;
    let builder = Builder::new(BuildConfig::default());
    let tree = builder.build(&mesh)?;
    tree.validate(&mesh)?;
    let stats = tree.stats();
    println!(
        "{} triangles: {} nodes, depth {}, SAH cost {:.2}",
        mesh.len(),
        stats.nodes,
        stats.max_depth,
        stats.sah_cost
    );
    let mut rng = generate::Rng::new(1);
    for _ in 0..5 {
        let origin = Vec3::new(rng.f32(), 1.0, rng.f32());
        let ray = Ray::new(origin, Vec3::new(0.1, -1.0, 0.05));
        match tree.intersect(&ray) {
            Some(hit) => println!(
                "ray from {origin:.3}: triangle {} at t = {:.4}",
                hit.prim, hit.t
            ),
            None => println!("ray from {origin:.3}: no hit"),
        }
    }
    Ok(())
}
