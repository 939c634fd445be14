//! What the renderer traces: anything that answers closest-hit and any-hit
//! queries over numbered primitives. A [`KdTree`] is one; [`Layers`] puts
//! several of them side by side (a static tree built once and a dynamic one
//! rebuilt every frame, paper section 5), numbering their primitives one
//! after the other as a merged mesh would.

use super::packet::{for_each_lane, LaneMask, PacketHits, PacketOcclusion, PACKET_LANES};
use super::KdTree;
use crate::geometry::{Aabb, Hit, Ray};
use glam::Vec3;

/// Closest-hit and any-hit queries over primitives `0..prim_count()`.
///
/// The packet forms must give, lane for lane, what the single-ray forms
/// give; their default implementations trace the lanes one by one.
pub trait Traceable: Sync {
    /// How many primitives there are (the scene rendered must have as many
    /// triangles, in the same order).
    fn prim_count(&self) -> usize;

    /// A box around every primitive (empty when there is none).
    fn bounds(&self) -> Aabb;

    /// The closest hit of `ray`: nearest, ties to the smaller index.
    fn intersect(&self, ray: &Ray) -> Option<Hit>;

    /// True when `ray` hits anything.
    fn occluded(&self, ray: &Ray) -> bool;

    /// The closest hits of the lanes of `mask`.
    fn intersect_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketHits {
        let mut hits = [None; PACKET_LANES];
        for_each_lane(mask, |i| hits[i] = self.intersect(&rays[i]));
        PacketHits { hits, single: mask }
    }

    /// The lanes of `mask` whose ray hits anything.
    fn occluded_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketOcclusion {
        let mut occluded = 0;
        for_each_lane(mask, |i| {
            occluded |= LaneMask::from(self.occluded(&rays[i])) << i
        });
        PacketOcclusion {
            occluded,
            single: mask,
        }
    }

    /// The corners of primitive `prim` as traced, where they are at hand
    /// (a mesh tree's copy of its triangles, which its last queries have
    /// just read): the renderer shades a hit from them instead of reading
    /// the scene's mesh again. `None` (the default) where there is no such
    /// copy.
    fn traced_triangle(&self, prim: u32) -> Option<[Vec3; 3]> {
        let _ = prim;
        None
    }
}

impl Traceable for KdTree {
    fn prim_count(&self) -> usize {
        self.triangles().len()
    }
    fn bounds(&self) -> Aabb {
        KdTree::bounds(self)
    }
    #[inline]
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        KdTree::intersect(self, ray)
    }
    #[inline]
    fn occluded(&self, ray: &Ray) -> bool {
        KdTree::occluded(self, ray)
    }
    #[inline]
    fn intersect_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketHits {
        KdTree::intersect_packet(self, rays, mask)
    }
    #[inline]
    fn occluded_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketOcclusion {
        KdTree::occluded_packet(self, rays, mask)
    }
    #[inline]
    fn traced_triangle(&self, prim: u32) -> Option<[Vec3; 3]> {
        self.triangles().get(prim as usize).copied()
    }
}

/// `N` traceables traced as one: layer `k`'s primitive `i` is primitive
/// `offset(k) + i`, where `offset(k)` counts the primitives of the layers
/// before it, as in the mesh that merges the layers in order. The nearest
/// hit of all layers wins, ties going to the smaller merged index; so when
/// every layer answers exactly as a brute-force loop over its triangles
/// does, the layers answer exactly as a loop over the merged mesh does.
///
/// ```
/// use kdray::build::{build_exact, Builder, BuildConfig};
/// use kdray::generate::icosphere;
/// use kdray::kdtree::{Layers, Traceable};
/// use kdray::{Mesh, Ray, Vec3};
/// let fixed = icosphere(2).transformed(1.0, Vec3::new(-2.0, 0.0, 0.0))?;
/// let moving = icosphere(2).transformed(1.0, Vec3::new(2.0, 0.0, 0.0))?;
/// let static_tree = build_exact(&fixed, &BuildConfig::default())?;
/// let dynamic_tree = Builder::new(BuildConfig::default()).build(&moving)?;
/// let both = Layers::new([&static_tree, &dynamic_tree]);
/// let ray = Ray::new(Vec3::new(10.0, 0.1, 0.0), -Vec3::X);
/// let hit = both.intersect(&ray).unwrap();
/// // The moving sphere, numbered after the fixed one's triangles.
/// assert!(hit.prim as usize >= fixed.len());
/// let all = Mesh::concat(&[&fixed, &moving])?;
/// assert_eq!(Some(hit), kdray::kdtree::brute_force_intersect(&all, &ray));
/// # Ok::<(), kdray::Error>(())
/// ```
pub struct Layers<'a, const N: usize> {
    layers: [&'a dyn Traceable; N],
    offsets: [u32; N],
    count: usize,
    bounds: Aabb,
}

impl<'a, const N: usize> Layers<'a, N> {
    /// The layers, in the order of their primitive numbers.
    pub fn new(layers: [&'a dyn Traceable; N]) -> Layers<'a, N> {
        let mut offsets = [0u32; N];
        let mut count = 0usize;
        let mut bounds = Aabb::EMPTY;
        for (layer, offset) in layers.iter().zip(&mut offsets) {
            // Every layer's count fits a u32 (a mesh holds fewer), and so
            // does the total of the meshes a renderer can hold in memory;
            // saturate rather than wrap if it ever does not.
            *offset = u32::try_from(count).unwrap_or(u32::MAX);
            count += layer.prim_count();
            bounds = bounds.union(layer.bounds());
        }
        Layers {
            layers,
            offsets,
            count,
            bounds,
        }
    }

    /// Layer `k`'s hit renumbered into the merged numbering.
    #[inline]
    fn shift(&self, k: usize, hit: Hit) -> Hit {
        Hit {
            prim: hit.prim + self.offsets[k],
            ..hit
        }
    }
}

impl<const N: usize> Traceable for Layers<'_, N> {
    fn prim_count(&self) -> usize {
        self.count
    }

    fn bounds(&self) -> Aabb {
        self.bounds
    }

    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        for (k, layer) in self.layers.iter().enumerate() {
            if let Some(h) = layer.intersect(ray) {
                let h = self.shift(k, h);
                if best.is_none_or(|b| h.is_before(&b)) {
                    best = Some(h);
                }
            }
        }
        best
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.layers.iter().any(|layer| layer.occluded(ray))
    }

    fn intersect_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketHits {
        let mut out = PacketHits {
            hits: [None; PACKET_LANES],
            single: 0,
        };
        for (k, layer) in self.layers.iter().enumerate() {
            let p = layer.intersect_packet(rays, mask);
            out.single |= p.single;
            for_each_lane(mask, |i| {
                if let Some(h) = p.hits[i] {
                    let h = self.shift(k, h);
                    if out.hits[i].is_none_or(|b| h.is_before(&b)) {
                        out.hits[i] = Some(h);
                    }
                }
            });
        }
        out
    }

    fn occluded_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketOcclusion {
        let mut out = PacketOcclusion {
            occluded: 0,
            single: 0,
        };
        // Later layers only trace the lanes that are still open.
        for layer in &self.layers {
            let open = mask & !out.occluded;
            if open == 0 {
                break;
            }
            let p = layer.occluded_packet(rays, open);
            out.occluded |= p.occluded & open;
            out.single |= p.single;
        }
        out
    }

    fn traced_triangle(&self, prim: u32) -> Option<[Vec3; 3]> {
        // The last layer that starts at or before `prim` holds it.
        let k = self.offsets.iter().rposition(|&o| o <= prim)?;
        self.layers[k].traced_triangle(prim - self.offsets[k])
    }
}
