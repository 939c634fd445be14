//! The `obvhs` 0.4 adapter: a CWBVH from one of its presets, over
//! `RtTriangle`s in `primitive_indices` order.

use std::time::Duration;

use kdray::{Mesh, Ray};

use crate::accel::{Accel, Library, PrimHit};

/// The `obvhs` crate with one of its presets.
pub(crate) struct ObvhsLib {
    pub(crate) preset: &'static str,
    pub(crate) params: obvhs::BvhBuildParams,
}

/// A built CWBVH and its triangles in `primitive_indices` order.
pub(crate) struct ObvhsScene {
    bvh: obvhs::cwbvh::CwBvh,
    tris: Vec<obvhs::rt_triangle::RtTriangle>,
}

impl Library for ObvhsLib {
    type Accel = ObvhsScene;
    fn label(&self) -> String {
        format!("obvhs 0.4 (CWBVH, {}, 1 thread)", self.preset)
    }
    fn build(&mut self, mesh: &Mesh, _threads: usize) -> ObvhsScene {
        let tris: Vec<obvhs::triangle::Triangle> = (0..mesh.len())
            .map(|i| {
                let [a, b, c] = mesh.triangle(i);
                obvhs::triangle::Triangle {
                    v0: a.to_array().into(),
                    v1: b.to_array().into(),
                    v2: c.to_array().into(),
                }
            })
            .collect();
        let bvh = obvhs::cwbvh::builder::build_cwbvh_from_tris(
            &tris,
            self.params,
            &mut Duration::default(),
        );
        let tris = bvh
            .primitive_indices
            .iter()
            .map(|&i| obvhs::rt_triangle::RtTriangle::from(&tris[i as usize]))
            .collect();
        ObvhsScene { bvh, tris }
    }
}

impl ObvhsScene {
    #[inline]
    fn ray(ray: &Ray) -> obvhs::ray::Ray {
        obvhs::ray::Ray::new(
            ray.origin.to_array().into(),
            ray.dir.to_array().into(),
            ray.t_min,
            ray.t_max,
        )
    }
}

impl Accel for ObvhsScene {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        let mut hit = obvhs::ray::RayHit::none();
        let found = self
            .bvh
            .ray_traverse(Self::ray(ray), &mut hit, |r, id| self.tris[id].intersect(r));
        found.then(|| PrimHit {
            prim: self.bvh.primitive_indices[hit.primitive_id as usize],
            t: hit.t,
        })
    }

    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        !self
            .bvh
            .ray_traverse_miss(Self::ray(ray), |r, id| self.tris[id].intersect(r))
    }
}
