//! The brute-force reference every library's hits are checked against.

use kdray::kdtree::BruteForce;
use kdray::{Aabb, Mesh, Ray, Vec3};

use crate::accel::{Accel, PrimHit};

/// The brute-force reference, made fast enough for a million rays without
/// changing a single answer: the triangles are cut into spatially compact
/// clusters (median splits of the centroids), each packed into its own
/// [`BruteForce`] in mesh order; a ray runs the exact loop over every
/// cluster whose (slightly grown) box it crosses, nearest box first, until
/// the next box starts beyond the best hit. Ties go to the smaller mesh
/// index, as in `BruteForce`. [`Reference::assert_exact`] checks it against
/// one `BruteForce` over the whole mesh before it is used.
pub(crate) struct Reference {
    clusters: Vec<Cluster>,
}

struct Cluster {
    bounds: Aabb,
    brute: BruteForce,
    /// Mesh index of each of the cluster's triangles, ascending.
    prims: Vec<u32>,
}

/// Triangles per reference cluster, at most.
const CLUSTER_PRIMS: usize = 256;

impl Reference {
    pub(crate) fn new(mesh: &Mesh) -> Reference {
        let pad = Vec3::splat(1e-4 * mesh.bounds().extent().length().max(1e-30));
        let centroid = |i: u32| {
            let [a, b, c] = mesh.triangle(i as usize);
            (a + b + c) / 3.0
        };
        let mut order: Vec<u32> = (0..mesh.len() as u32).collect();
        // Cut the index list in halves at the median centroid of the
        // longest axis until every piece is small.
        let mut pieces = vec![&mut order[..]];
        let mut clusters = Vec::new();
        while let Some(piece) = pieces.pop() {
            if piece.len() <= CLUSTER_PRIMS {
                let mut prims = piece.to_vec();
                prims.sort_unstable();
                let triangles: Vec<[Vec3; 3]> =
                    prims.iter().map(|&i| mesh.triangle(i as usize)).collect();
                let bounds = Aabb::from_points(triangles.as_flattened());
                clusters.push(Cluster {
                    bounds: Aabb::new(bounds.min - pad, bounds.max + pad),
                    brute: BruteForce::from_triangles(triangles),
                    prims,
                });
                continue;
            }
            let boxed = piece.iter().fold(Aabb::EMPTY, |b, &i| b.grow(centroid(i)));
            let axis = boxed.longest_axis();
            let mid = piece.len() / 2;
            piece.select_nth_unstable_by(mid, |&a, &b| {
                centroid(a)[axis].total_cmp(&centroid(b)[axis])
            });
            let (left, right) = piece.split_at_mut(mid);
            pieces.push(left);
            pieces.push(right);
        }
        Reference { clusters }
    }

    /// Panics unless the clustered loop gives exactly the answers of one
    /// `BruteForce` over the whole mesh on `rays`.
    pub(crate) fn assert_exact(&self, mesh: &Mesh, rays: &[Ray]) {
        let whole = BruteForce::new(mesh);
        for ray in rays {
            let expected = whole.intersect(ray).map(|h| PrimHit {
                prim: h.prim,
                t: h.t,
            });
            assert_eq!(
                self.intersect(ray),
                expected,
                "reference differs on {ray:?}"
            );
        }
    }
}

impl Accel for Reference {
    fn intersect(&self, ray: &Ray) -> Option<PrimHit> {
        let inv_dir = ray.dir.recip();
        let mut crossed: Vec<(f32, usize)> = self
            .clusters
            .iter()
            .enumerate()
            .filter_map(|(i, c)| {
                let (t0, t1) = c.bounds.ray_interval(ray.origin, inv_dir)?;
                (t1 >= ray.t_min && t0 <= ray.t_max).then_some((t0, i))
            })
            .collect();
        crossed.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let mut best: Option<PrimHit> = None;
        for (t0, i) in crossed {
            if best.is_some_and(|b| t0 > b.t) {
                break;
            }
            let c = &self.clusters[i];
            if let Some(h) = c.brute.intersect(ray) {
                let hit = PrimHit {
                    prim: c.prims[h.prim as usize],
                    t: h.t,
                };
                if best.is_none_or(|b| hit.t < b.t || (hit.t == b.t && hit.prim < b.prim)) {
                    best = Some(hit);
                }
            }
        }
        best
    }
    fn occluded(&self, ray: &Ray) -> bool {
        self.intersect(ray).is_some()
    }
}
