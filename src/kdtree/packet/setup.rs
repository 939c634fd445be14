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
    /// Each lane's ray as traced (`Ray::canonical`): its direction, by
    /// world axis (the origin and interval are above), and its factor to
    /// the original ray's parameters; a placeholder ray for lanes that are
    /// not traceable.
    pub(super) dir: [Lanes; 3],
    pub(super) to_original: [f64; N],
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
        // Each lane's ray as single rays trace it (`Ray::canonical`), as
        // lanes: all lanes at once in the common case (`CanonicalRay::fast`,
        // the same bits), the rest one by one; a placeholder ray for lanes
        // that are not traceable (in no packet).
        let placeholder = CanonicalRay::PLACEHOLDER.ray;
        let mut fast = [false; N];
        for i in 0..N {
            let r = &rays[i];
            let (d, t_min, t_max, f, ok) = CanonicalRay::fast(r);
            let ok = ok & (mask & (1 << i) != 0);
            let fast_ray = Ray::with_interval(r.origin, Vec3::from_array(d), t_min, t_max);
            let (ray, f) = if ok {
                (fast_ray, f)
            } else {
                (placeholder, 1.0)
            };
            p.set_lane(i, &ray, f);
            fast[i] = ok;
        }
        let fast = mask_of(&fast);
        let mut traceable = fast;
        for_each_lane(mask as u32 & !fast, |i| {
            if let Some(c) = rays[i].canonical() {
                p.set_lane(i, &c.ray, c.original_factor());
                traceable |= 1 << i;
            }
        });
        let dir = &p.dir;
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
        self.prepare_packet(p, members, best);
        (true, single)
    }

    /// The packet of the lanes in `members`, which share `key`: each lane
    /// prepared with the single-ray traversal's operations (`prepare` in
    /// traverse.rs, `Aabb::ray_slabs`, `RayShear::new`).
    #[inline(always)]
    pub(super) fn prepare_packet(&self, p: &mut Packet, members: u32, key: u32) {
        let kz = (key >> 3) as usize;
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        // `RayShear::new` keeps the winding when z points backwards.
        if key & (1 << kz) == 0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let (org, dir, t_min, t_max) = (&p.org, &p.dir, &p.t_min, &p.t_max);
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
        dir: [[0.0; N]; 3],
        to_original: [0.0; N],
        mask: 0,
        k: [0; 3],
        positive: [false; 3],
    };

    /// Lane `i` holds `ray`, a canonical ray of factor `to_original`.
    #[inline(always)]
    fn set_lane(&mut self, i: usize, ray: &Ray, to_original: f64) {
        let (o, d) = (ray.origin.to_array(), ray.dir.to_array());
        for a in 0..3 {
            self.org[a][i] = o[a];
            self.dir[a][i] = d[a];
        }
        (self.t_min[i], self.t_max[i]) = (ray.t_min, ray.t_max);
        self.to_original[i] = to_original;
    }

    /// Lane `i`'s origin.
    #[inline(always)]
    pub(super) fn origin(&self, i: usize) -> Vec3 {
        Vec3::new(self.org[0][i], self.org[1][i], self.org[2][i])
    }

    /// Lane `i`'s ray as traced (`Ray::canonical`), put together again.
    #[inline(always)]
    pub(super) fn canonical(&self, i: usize) -> CanonicalRay {
        let dir = Vec3::new(self.dir[0][i], self.dir[1][i], self.dir[2][i]);
        let ray = Ray::with_interval(self.origin(i), dir, self.t_min[i], self.t_max[i]);
        CanonicalRay::from_parts(ray, self.to_original[i])
    }

    /// The shear of lane `i`, as `RayShear::new` makes it (the packet
    /// computed the same values with the same operations).
    #[inline(always)]
    pub(super) fn shear(&self, i: usize) -> RayShear {
        RayShear {
            origin: self.origin(i),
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
        let origin = self.origin(i);
        let [x, y, z] = [0, 1, 2].map(|a| self.inv[a][i]);
        let [tx, ty, tz] = [0, 1, 2].map(|a| self.tol[a][i]);
        let [dx, dy, dz] = [0, 1, 2].map(|a| self.dir[a][i]);
        let prepared = Prepared {
            origin: axes4(origin),
            dir: [dx, dy, dz, 0.0],
            inv: [x, y, z, 0.0],
            tol: [tx, ty, tz, 0.0],
            slack: position_slack(bounds, origin),
        };
        let entry = traverse::Entry {
            node: from.node,
            t0: from.t0[i],
            t1: from.t1[i],
        };
        (prepared, entry)
    }
}
