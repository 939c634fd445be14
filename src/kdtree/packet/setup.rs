//! Setting a packet up: which lanes traverse together, and each lane's ray
//! prepared as the single-ray traversal prepares it.

use glam::Vec3;

use super::lanes::{mask_of, mask_where};
use super::walk::Entry;
use super::{for_each_lane, LaneMask, Lanes, MIN_PACKET_LANES, N};
use crate::geometry::{axes4, Aabb, CanonicalRay, Ray, RayShear};
use crate::kdtree::traverse::{self, axis_tolerance, crossing_tolerance, position_slack, Prepared};
use crate::kdtree::KdTree;

/// The lanes of a packet that traverse together, prepared: everything the
/// inner loops read, as lanes (32-byte aligned, for whole-vector loads).
#[repr(C, align(32))]
pub(super) struct Packet {
    /// Root interval of each lane.
    pub(super) t0: Lanes,
    pub(super) t1: Lanes,
    /// Origin and inverse direction, by world axis.
    pub(super) org: [Lanes; 3],
    pub(super) inv: [Lanes; 3],
    /// Crossing tolerance of each lane, by world axis (see
    /// `traverse::axis_tolerance`).
    pub(super) tol: [Lanes; 3],
    pub(super) t_min: Lanes,
    pub(super) t_max: Lanes,
    /// Origin in the shear's axis order (`kx`, `ky`, `kz`).
    pub(super) org_k: [Lanes; 3],
    /// Shear constants of the watertight test.
    pub(super) sx: Lanes,
    pub(super) sy: Lanes,
    pub(super) sz: Lanes,
    /// Each lane's ray as traced (`Ray::canonical`); a placeholder for
    /// lanes that are not traceable.
    pub(super) rays: [CanonicalRay; N],
    /// The lanes in the packet with a non-empty root interval.
    pub(super) mask: u32,
    /// The shared axis permutation of the watertight test.
    pub(super) k: [usize; 3],
    /// Whether the direction is positive on each axis (then the left child
    /// is the near one), shared by all lanes.
    pub(super) positive: [bool; 3],
}

impl KdTree {
    /// Splits the lanes of `mask` into a packet of agreeing lanes, formed
    /// in `p` (a [`Packet::EMPTY`]; formed where it is used, as a returned
    /// packet, 2 KiB, was copied several times), and the lanes to trace
    /// singly; the flag says whether `p` holds a packet. Untraceable rays,
    /// and packet lanes that miss the scene box, are in neither: they miss,
    /// as single rays would.
    #[inline(always)]
    pub(super) fn split_packet(
        &self,
        rays: &[Ray; N],
        mask: LaneMask,
        p: &mut Packet,
    ) -> (bool, LaneMask) {
        if self.topo.prim_count == 0 {
            return (false, 0);
        }
        // Each lane's ray as single rays trace it (`Ray::canonical`; the
        // placeholder for untraceable rays), then as lanes: all lanes at
        // once in the common case (`CanonicalRay::fast`, the same bits), the
        // rest one by one.
        let mut fast = [false; N];
        let mut exponent = [0i32; N];
        let (mut dir_c, mut t_min_c, mut t_max_c) = ([[0.0f32; 3]; N], [0.0f32; N], [0.0f32; N]);
        for i in 0..N {
            let r = &rays[i];
            let (d, lo, hi, e, ok) =
                CanonicalRay::fast(r.origin.to_array(), r.dir.to_array(), r.t_min, r.t_max);
            (dir_c[i], t_min_c[i], t_max_c[i], exponent[i], fast[i]) = (d, lo, hi, e, ok);
        }
        let fast = mask as u32 & mask_of(&fast);
        let mut traceable = fast;
        for_each_lane(fast, |i| {
            p.rays[i] = CanonicalRay::from_fast(
                rays[i].origin,
                dir_c[i],
                t_min_c[i],
                t_max_c[i],
                exponent[i],
            );
        });
        for_each_lane(mask as u32 & !fast, |i| {
            if let Some(c) = rays[i].canonical() {
                p.rays[i] = c;
                traceable |= 1 << i;
            }
        });
        let mut dir = [[0.0f32; N]; 3];
        for (i, c) in p.rays.iter().enumerate() {
            for a in 0..3 {
                p.org[a][i] = c.ray.origin[a];
                dir[a][i] = c.ray.dir[a];
            }
            p.t_min[i] = c.ray.t_min;
            p.t_max[i] = c.ray.t_max;
        }
        // Each lane's key: the sign pattern of its direction and the
        // dominant axis of its shear (`RayShear::new`'s choice, ties
        // included), or none when a component is zero.
        let mut key = [u32::MAX; N];
        for i in 0..N {
            let (x, y, z) = (dir[0][i], dir[1][i], dir[2][i]);
            let (ax, ay, az) = (x.abs(), y.abs(), z.abs());
            let kz = if (ax >= ay) & (ax >= az) {
                0
            } else if ay >= az {
                1
            } else {
                2
            };
            let signs = (x > 0.0) as u32 | ((y > 0.0) as u32) << 1 | ((z > 0.0) as u32) << 2;
            let nonzero = (x != 0.0) & (y != 0.0) & (z != 0.0);
            key[i] = if nonzero { signs | kz << 3 } else { u32::MAX };
        }
        // The most common key among the traceable lanes (ties to the
        // smaller key); at once when they all share one, as camera rays do.
        let first = key[(traceable.trailing_zeros() as usize).min(N - 1)];
        let (best, count) =
            if traceable != 0
                && first != u32::MAX
                && traceable & !mask_where(|i| key[i] == first) == 0
            {
                (first, traceable.count_ones())
            } else {
                let mut counts = [0u32; 24];
                for_each_lane(traceable, |i| {
                    if let Some(c) = counts.get_mut(key[i] as usize) {
                        *c += 1;
                    }
                });
                counts.iter().enumerate().fold((0, 0), |(bk, bc), (k, &c)| {
                    if c > bc {
                        (k as u32, c)
                    } else {
                        (bk, bc)
                    }
                })
            };
        if count < MIN_PACKET_LANES {
            return (false, traceable as LaneMask);
        }
        let members = traceable & mask_where(|i| key[i] == best);
        let single = (traceable & !members) as LaneMask;
        self.prepare_packet(p, members, best, &dir);
        (true, single)
    }

    /// The packet of the lanes in `members`, which share `key`: each lane
    /// prepared with the single-ray traversal's operations (`prepare` in
    /// traverse.rs, `Aabb::ray_slabs`, `RayShear::new`).
    #[inline(always)]
    pub(super) fn prepare_packet(&self, p: &mut Packet, members: u32, key: u32, dir: &[Lanes; 3]) {
        let kz = (key >> 3) as usize;
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        // `RayShear::new` keeps the winding when z points backwards.
        if key & (1 << kz) == 0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let (org, t_min, t_max) = (&p.org, &p.t_min, &p.t_max);
        p.org_k = [org[kx], org[ky], org[kz]];
        p.k = [kx, ky, kz];
        p.positive = [key & 1 != 0, key & 2 != 0, key & 4 != 0];
        let (lo, hi) = (self.topo.bounds.min, self.topo.bounds.max);
        let mut hit_box = [false; N];
        for i in 0..N {
            // `Aabb::ray_slabs` on the box grown by the planes' slack:
            // slabs of every axis; an infinite inverse (a direction
            // component too small to invert) is a slab test.
            let origin = Vec3::new(org[0][i], org[1][i], org[2][i]);
            let slack = position_slack(&self.topo.bounds, origin);
            let (lo, hi) = (lo - Vec3::splat(slack), hi + Vec3::splat(slack));
            let mut t0 = f32::NEG_INFINITY;
            let mut t1 = f32::INFINITY;
            let mut outside = false;
            for a in 0..3 {
                let (o, inv) = (org[a][i], 1.0 / dir[a][i]);
                p.inv[a][i] = inv;
                let infinite = inv.abs() == f32::INFINITY;
                let ta = (lo[a] - o) * inv;
                let tb = (hi[a] - o) * inv;
                #[allow(clippy::eq_op)]
                let nan = (ta != ta) | (tb != tb);
                outside |= if infinite {
                    !((o >= lo[a]) & (o <= hi[a]))
                } else {
                    nan
                };
                t0 = if infinite { t0 } else { t0.max(ta.min(tb)) };
                t1 = if infinite { t1 } else { t1.min(ta.max(tb)) };
            }
            // The crossing tolerance and the ray's own interval.
            let tol = crossing_tolerance(t0, t1);
            let (t0, t1) = ((t0 - tol).max(t_min[i]), (t1 + tol).min(t_max[i]));
            hit_box[i] = !outside & (t0 <= t1);
            p.t0[i] = t0;
            p.t1[i] = t1;
            for a in 0..3 {
                p.tol[a][i] = axis_tolerance(tol, slack, p.inv[a][i]);
            }
            // The shear of the watertight test.
            p.sx[i] = dir[kx][i] / dir[kz][i];
            p.sy[i] = dir[ky][i] / dir[kz][i];
            p.sz[i] = 1.0 / dir[kz][i];
        }
        p.mask = members & mask_of(&hit_box);
    }
}

impl Packet {
    /// A packet of no lanes, for [`KdTree::split_packet`] to form.
    pub(super) const EMPTY: Packet = Packet {
        t0: [0.0; N],
        t1: [0.0; N],
        org: [[0.0; N]; 3],
        inv: [[0.0; N]; 3],
        tol: [[0.0; N]; 3],
        t_min: [0.0; N],
        t_max: [0.0; N],
        org_k: [[0.0; N]; 3],
        sx: [0.0; N],
        sy: [0.0; N],
        sz: [0.0; N],
        rays: [CanonicalRay::PLACEHOLDER; N],
        mask: 0,
        k: [0, 1, 2],
        positive: [false; 3],
    };

    /// The shear of lane `i`, as `RayShear::new` makes it (the packet
    /// computed the same values with the same operations).
    #[inline(always)]
    pub(super) fn shear(&self, i: usize) -> RayShear {
        RayShear {
            origin: self.rays[i].ray.origin,
            kx: self.k[0],
            ky: self.k[1],
            kz: self.k[2],
            sx: self.sx[i],
            sy: self.sy[i],
            sz: self.sz[i],
        }
    }

    /// Lane `i` as the single-ray traversal prepares its ray (`prepare` in
    /// traverse.rs: the same values, computed by the same operations), and
    /// the subtree `from` as that lane enters it.
    #[inline(always)]
    pub(super) fn lane(
        &self,
        i: usize,
        from: &Entry,
        bounds: &Aabb,
    ) -> (Prepared, traverse::Entry) {
        let ray = &self.rays[i].ray;
        let [x, y, z] = [0, 1, 2].map(|a| self.inv[a][i]);
        let [tx, ty, tz] = [0, 1, 2].map(|a| self.tol[a][i]);
        let prepared = Prepared {
            origin: axes4(ray.origin),
            dir: axes4(ray.dir),
            inv: [x, y, z, 0.0],
            tol: [tx, ty, tz, 0.0],
            slack: position_slack(bounds, ray.origin),
        };
        let entry = traverse::Entry {
            node: from.node,
            t0: from.t0[i],
            t1: from.t1[i],
        };
        (prepared, entry)
    }
}
