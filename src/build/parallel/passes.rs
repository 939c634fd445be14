//! The data-parallel passes of a build: every primitive's box and the
//! scene box, and the copy of a mesh's triangles with their scene box, in
//! chunks the workers take in turn.

use kdray_runtime::WorkerPool;
use parking_lot::Mutex;

use crate::build::copy_triangles;
use crate::build::prims::{PrimBox, PrimBoxes};
use crate::geometry::{Aabb, Mesh};

/// Fill `boxes` from `bounds(i)` for `n` primitives in parallel, workers
/// taking chunks in turn; returns the scene box.
pub(crate) fn parallel_bounds(
    pool: &WorkerPool,
    n: usize,
    bounds: impl Fn(usize) -> Aabb + Sync,
    boxes: &mut PrimBoxes,
) -> Aabb {
    boxes.resize(n);
    let chunks = Mutex::new(boxes.as_mut_slice().chunks_mut(CHUNK).enumerate());
    let scene = Mutex::new(Aabb::EMPTY);
    pool.broadcast(|_| {
        let mut local = Aabb::EMPTY;
        // Take chunks until none is left: each is written by one worker.
        // The lock is let go before the chunk is filled (a guard in the
        // `while let` itself would be held through the loop's body, and
        // the workers would fill their chunks one at a time).
        loop {
            let next = chunks.lock().next();
            let Some((c, chunk)) = next else { break };
            for (k, slot) in chunk.iter_mut().enumerate() {
                let b = bounds(c * CHUNK + k);
                *slot = PrimBox::from(b);
                if !b.is_empty() {
                    local = local.union(b);
                }
            }
        }
        let mut s = scene.lock();
        *s = s.union(local);
    });
    scene.into_inner()
}

/// Copy the mesh's triangles into `out` in parallel; returns their scene
/// box ([`copy_triangles`] on each chunk, the chunks' boxes joined).
pub(crate) fn parallel_triangles(
    pool: &WorkerPool,
    mesh: &Mesh,
    out: &mut Vec<[glam::Vec3; 3]>,
) -> Aabb {
    out.resize(mesh.len(), [glam::Vec3::ZERO; 3]);
    let scene = Mutex::new(Aabb::EMPTY);
    pool.for_each_chunk_mut(out, CHUNK, |first, tris| {
        let b = copy_triangles(mesh, first, tris);
        let mut s = scene.lock();
        *s = s.union(b);
    });
    scene.into_inner()
}

/// Primitives per chunk of the parallel passes.
pub(super) const CHUNK: usize = 8192;
