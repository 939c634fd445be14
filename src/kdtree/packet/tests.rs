//! Packets against single rays.

use glam::Vec3;

use super::*;
use crate::build::{BuildConfig, Builder};
use crate::generate;

fn packets(rays: &[Ray]) -> impl Iterator<Item = ([Ray; N], LaneMask)> + '_ {
    rays.chunks(N).map(|chunk| {
        let mut lanes = [Ray::new(Vec3::ZERO, Vec3::X); N];
        lanes[..chunk.len()].copy_from_slice(chunk);
        let mask = if chunk.len() == N {
            ALL_LANES
        } else {
            (1 << chunk.len()) - 1
        };
        (lanes, mask)
    })
}

fn check(mesh: &crate::Mesh, rays: &[Ray]) {
    let tree = Builder::new(BuildConfig::default().with_threads(1))
        .build(mesh)
        .unwrap();
    // Each packet also with only one half of its lanes active, and with
    // lanes of both halves: the triangle test works on the active half alone.
    let halves = |mask: LaneMask| [mask, mask & 0x00ff, mask & 0xff00, mask & 0x5a5a];
    for (lanes, mask) in packets(rays).flat_map(|(l, m)| halves(m).map(|m| (l, m))) {
        let hits = tree.intersect_packet(&lanes, mask);
        let occ = tree.occluded_packet(&lanes, mask);
        // The portable kernel answers as the one picked at run time.
        let portable = PacketKernel::Portable;
        let same = |a: &Option<Hit>, b: &Option<Hit>| match (a, b) {
            (Some(a), Some(b)) => {
                (a.prim, a.t.to_bits(), a.u.to_bits(), a.v.to_bits())
                    == (b.prim, b.t.to_bits(), b.u.to_bits(), b.v.to_bits())
            }
            (a, b) => a.is_none() && b.is_none(),
        };
        let p = tree.intersect_packet_with(portable, &lanes, mask);
        assert!(hits.hits.iter().zip(&p.hits).all(|(a, b)| same(a, b)));
        assert_eq!(occ, tree.occluded_packet_with(portable, &lanes, mask));
        for i in 0..N {
            let (want, want_occ) = if mask & (1 << i) != 0 {
                (tree.intersect(&lanes[i]), tree.occluded(&lanes[i]))
            } else {
                (None, false)
            };
            assert_eq!(hits.hits[i], want, "lane {i} of {lanes:?}");
            assert_eq!(
                occ.occluded & (1 << i) != 0,
                want_occ,
                "lane {i} of {lanes:?}"
            );
        }
    }
}

#[test]
fn packets_equal_single_rays_on_hostile_scenes() {
    let scenes = [
        generate::axis_grid(6),
        generate::coincident(200),
        generate::zero_area_mix(500, 2),
        generate::cube(),
        generate::icosphere(2),
    ];
    // A real mesh too, where the shared data is at hand.
    #[cfg(feature = "obj")]
    let scenes: Vec<_> = scenes
        .into_iter()
        .chain(crate::scene::obj::load_mesh("../shared/data/spot/spot.obj").ok())
        .collect();
    for mesh in &scenes {
        let b = mesh.bounds();
        let mut rays = generate::rays_at(b, 2000, 3);
        // Coherent rays, some exactly along the grid's planes and axes.
        let c = crate::render::Camera::standard_view(b, 32, 32);
        rays.extend(c.rays());
        // Lanes that the branch-free canonical form does not take (huge and
        // tiny directions, a negative zero or a denormal `t_min`) between
        // lanes that it does, in the same packets: the two ways of forming
        // a lane's ray must agree.
        rays.extend(c.rays().enumerate().map(|(k, mut r)| {
            match k % 5 {
                0 => r.dir *= 2f32.powi(110),
                1 => r.dir *= 2f32.powi(-110),
                2 => r.t_min = -0.0,
                3 => r.t_min = 1e-40,
                _ => {}
            }
            r
        }));
        for i in 0..64 {
            let o = b.min + b.extent() * (i as f32 / 63.0);
            rays.push(Ray::new(o - Vec3::Z, Vec3::Z));
            rays.push(Ray::new(o - Vec3::X, Vec3::new(1.0, 0.0, 1e-3 * i as f32)));
            rays.push(Ray::with_interval(o, Vec3::new(0.3, -0.2, 0.9), 0.1, 0.5));
        }
        check(mesh, &rays);
    }
}

#[test]
fn masked_untraceable_and_empty() {
    let mesh = generate::icosphere(1);
    let tree = Builder::new(BuildConfig::default()).build(&mesh).unwrap();
    let mut rays = [Ray::new(Vec3::new(0.0, 0.0, 3.0), Vec3::new(0.01, 0.02, -1.0)); N];
    rays[1].dir = Vec3::ZERO;
    rays[2].origin.x = f32::NAN;
    rays[3].t_max = -1.0;
    let hits = tree.intersect_packet(&rays, ALL_LANES & !(1 << 4));
    assert!(hits.hits[1].is_none() && hits.hits[2].is_none() && hits.hits[3].is_none());
    assert!(hits.hits[4].is_none() && hits.hits[0].is_some() && hits.hits[15].is_some());
    assert_eq!(hits.single, 0);
    let empty = KdTree::empty();
    assert_eq!(empty.intersect_packet(&rays, ALL_LANES).hits, [None; N]);
    assert_eq!(empty.occluded_packet(&rays, ALL_LANES).occluded, 0);
}
