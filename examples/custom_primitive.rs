//! A kd-tree over a user's own primitives, spheres, through the
//! `Primitives` trait: the builder needs only a count and a box for each,
//! and traversal calls back for the primitives of each leaf it visits.
//!
//! `cargo run --release --example custom_primitive`

use kdray::build::{BuildConfig, Builder, Primitives};
use kdray::{generate, Aabb, Hit, Ray, Vec3};

struct Spheres {
    centers: Vec<Vec3>,
    radii: Vec<f32>,
}

impl Primitives for Spheres {
    fn len(&self) -> usize {
        self.centers.len()
    }
    fn bounds(&self, i: usize) -> Aabb {
        let r = Vec3::splat(self.radii[i]);
        Aabb::new(self.centers[i] - r, self.centers[i] + r)
    }
}

impl Spheres {
    /// Nearest hit of sphere `i` in the ray's interval.
    fn hit(&self, i: u32, ray: &Ray) -> Option<Hit> {
        let oc = ray.origin - self.centers[i as usize];
        let (a, b) = (ray.dir.dot(ray.dir), oc.dot(ray.dir));
        let c = oc.dot(oc) - self.radii[i as usize].powi(2);
        let disc = b * b - a * c;
        if disc < 0.0 {
            return None;
        }
        let s = disc.sqrt();
        [(-b - s) / a, (-b + s) / a]
            .into_iter()
            .find(|&t| t > ray.t_min && t < ray.t_max)
            .map(|t| Hit {
                t,
                prim: i,
                u: 0.0,
                v: 0.0,
            })
    }
}

fn main() -> Result<(), kdray::Error> {
    let mut rng = generate::Rng::new(7);
    let spheres = Spheres {
        centers: (0..20_000).map(|_| rng.vec3() * 10.0).collect(),
        radii: (0..20_000).map(|_| rng.range(0.01, 0.1)).collect(),
    };
    let tree = Builder::new(BuildConfig::default()).build_prims(&spheres)?;
    tree.validate_with(spheres.len(), |i| spheres.bounds(i))?;
    println!("{} spheres: {} nodes", spheres.len(), tree.nodes().len());
    let mut agree = 0;
    let rays = generate::rays_at(Aabb::new(Vec3::ZERO, Vec3::splat(10.0)), 1000, 3);
    for ray in &rays {
        let via_tree = tree.intersect_with(ray, |i| spheres.hit(i, ray));
        // The same answer as a loop over every sphere (nearest, then lowest index).
        let brute = (0..spheres.len() as u32)
            .filter_map(|i| spheres.hit(i, ray))
            .reduce(|a, b| if b.is_before(&a) { b } else { a });
        agree += (via_tree == brute) as usize;
    }
    println!(
        "{agree} of {} rays agree with the loop over all spheres",
        rays.len()
    );
    assert_eq!(agree, rays.len());
    Ok(())
}
