//! The `mint` feature: points, directions and placements of any math
//! library that speaks mint (here mint's own types, which glam, nalgebra and
//! cgmath convert to and from) build and trace as glam's do.
#![cfg(feature = "mint")]

use kdray::build::{BuildConfig, Builder};
use kdray::geometry::{Indices, Transform};
use kdray::scene::instance::Instances;
use kdray::{generate, Mesh, Ray, Vec3};

fn point(p: Vec3) -> mint::Point3<f32> {
    p.into()
}

#[test]
fn mint_points_rays_and_matrices_give_glams_answers() {
    let sphere = generate::icosphere(2);
    let points: Vec<mint::Point3<f32>> = sphere.positions().iter().map(|&p| point(p)).collect();
    let mesh = Mesh::from_buffers(&points[..], Indices::Triangles(sphere.triangles())).unwrap();
    assert_eq!(mesh, sphere);
    let tree = Builder::new(BuildConfig::default().with_threads(1))
        .build(&mesh)
        .unwrap();
    let origin = Vec3::new(0.2, 0.3, 4.0);
    let dir = Vec3::new(-0.05, 0.02, -1.0);
    let glam_ray = Ray::new(origin, dir);
    let mint_ray = Ray::new(point(origin), mint::Vector3::from(dir));
    assert_eq!(glam_ray, mint_ray);
    assert!(tree.intersect(&mint_ray).is_some());
    // Instances placed by mint matrices, as by glam's.
    let a = glam::Affine3A::from_translation(Vec3::new(3.0, 0.0, 0.0));
    let m: mint::ColumnMatrix4<f32> = glam::Mat4::from(a).into();
    assert_eq!(m.to_affine(), a);
    let builder = || Builder::new(BuildConfig::default().with_threads(1));
    let by_glam = Instances::new(builder(), vec![tree.clone()], &[0], &[a]).unwrap();
    let by_mint = Instances::new(builder(), vec![tree], &[0], &[m]).unwrap();
    let ray = Ray::new(point(Vec3::new(3.1, 0.2, 5.0)), [0.0, 0.0, -1.0]);
    assert_eq!(by_glam.intersect(&ray), by_mint.intersect(&ray));
    assert!(by_mint.intersect(&ray).is_some());
}
