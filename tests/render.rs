//! The packet tracer and the renderer: packets equal single rays ray for ray,
//! textures show, counters see what a scene skips.

mod common;

use common::*;
use kdray::build::{BuildConfig, Builder};
use kdray::generate;
use kdray::kdtree::packet::{LaneMask, ALL_LANES, PACKET_LANES};
use kdray::render::Camera;
use kdray::{KdTree, Ray, Vec3};

/// Every ray in 4x4 blocks of the image (camera order), as the renderer
/// makes packets, and the rest in 16s: each lane's answer must be the
/// single ray's, bit for bit.
fn assert_packets_equal_single(
    what: &str,
    tree: &KdTree,
    packets: &[([Ray; PACKET_LANES], LaneMask)],
) {
    let mut bad = 0;
    let mut single = 0u32;
    let mut first = None;
    for (rays, mask) in packets {
        let hits = tree.intersect_packet(rays, *mask);
        let occ = tree.occluded_packet(rays, *mask);
        single += hits.single.count_ones();
        for i in 0..PACKET_LANES {
            let on = mask & (1 << i) != 0;
            let want = if on { tree.intersect(&rays[i]) } else { None };
            let want_occ = on && tree.occluded(&rays[i]);
            let got_occ = occ.occluded & (1 << i) != 0;
            if hits.hits[i] != want || got_occ != want_occ {
                bad += 1;
                first.get_or_insert_with(|| {
                    format!(
                        "{:?}: single {want:?} ({want_occ}), packet {:?} ({got_occ})",
                        rays[i], hits.hits[i]
                    )
                });
            }
        }
    }
    assert_eq!(
        bad,
        0,
        "{what}: {bad} lanes differ; first: {}",
        first.unwrap_or_default()
    );
    eprintln!(
        "{what}: {} packets, {single} lanes traced singly",
        packets.len()
    );
}

fn camera_packets(camera: &Camera) -> Vec<([Ray; PACKET_LANES], LaneMask)> {
    let mut out = Vec::new();
    for by in (0..camera.height).step_by(4) {
        for bx in (0..camera.width).step_by(4) {
            let mut rays = [Ray::new(Vec3::ZERO, Vec3::X); PACKET_LANES];
            let mut mask: LaneMask = 0;
            for i in 0..PACKET_LANES as u32 {
                let (x, y) = (bx + i % 4, by + i / 4);
                if x < camera.width && y < camera.height {
                    rays[i as usize] = camera.primary_ray(x, y);
                    mask |= 1 << i;
                }
            }
            out.push((rays, mask));
        }
    }
    out
}

fn chunk_packets(rays: &[Ray]) -> Vec<([Ray; PACKET_LANES], LaneMask)> {
    rays.chunks(PACKET_LANES)
        .map(|chunk| {
            let mut lanes = [Ray::new(Vec3::ZERO, Vec3::X); PACKET_LANES];
            lanes[..chunk.len()].copy_from_slice(chunk);
            let mask = if chunk.len() == PACKET_LANES {
                ALL_LANES
            } else {
                (1 << chunk.len()) - 1
            };
            (lanes, mask)
        })
        .collect()
}

#[test]
fn packets_equal_single_rays_on_shared_meshes() {
    for name in SHARED_MESHES {
        let mesh = load_shared(name);
        let tree = Builder::new(BuildConfig::default()).build(&mesh).unwrap();
        let camera = Camera::standard_view(mesh.bounds(), 256, 256);
        assert_packets_equal_single(name, &tree, &camera_packets(&camera));
        let rays = generate::rays_at(mesh.bounds(), 20_000, 17);
        assert_packets_equal_single(
            &format!("{name}, random rays"),
            &tree,
            &chunk_packets(&rays),
        );
    }
}
