//! kdray's adapter: its fast builder on the tracing pool, and `KdTree` as an
//! [`Accel`].

use std::sync::Arc;

use kdray::build::{BuildConfig, Builder};
use kdray::runtime::WorkerPool;
use kdray::{KdTree, Mesh, Ray};

use crate::accel::{Accel, Library, PrimHit};

/// kdray's fast builder on the tracing pool.
pub(crate) struct KdrayLib {
    builder: Builder,
}

impl KdrayLib {
    pub(crate) fn new(pool: &Arc<WorkerPool>) -> KdrayLib {
        let config = BuildConfig::default().with_threads(pool.threads());
        KdrayLib {
            builder: Builder::with_pool(config, Arc::clone(pool)),
        }
    }
}

impl Library for KdrayLib {
    type Accel = KdTree;
    fn label(&self) -> String {
        "kdray (fast preset)".to_string()
    }
    fn build(&mut self, mesh: &Mesh, _threads: usize) -> KdTree {
        self.builder.build(mesh).expect("kdray builds the mesh")
    }
}

impl Accel for KdTree {
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        KdTree::intersect(self, ray).map(|h| PrimHit {
            prim: h.prim,
            t: h.t,
        })
    }
    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        KdTree::occluded(self, ray)
    }
}
