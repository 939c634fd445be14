//! 4x4 ray packets: closest-hit and any-hit traversal of 16 rays together.
//!
//! A packet keeps its rays as structure-of-arrays lanes (`[f32; 16]` per
//! component) and walks the tree once for all of them, with a bit mask of
//! the lanes still active in each subtree and one shared stack of postponed
//! far children (Wald, Slusallek, Benthin, Wagner: "Interactive Rendering
//! with Coherent Ray Tracing", 2001, section 3). Every per-lane loop is over
//! a fixed 16 lanes with no data-dependent control flow, so the compiler
//! turns it into SIMD code (SSE2 on a plain x86-64 build).
//!
//! # Same answers as single rays
//!
//! [`KdTree::intersect_packet`] returns, lane for lane, exactly what
//! [`KdTree::intersect`] returns (same triangle, same bits of `t`, `u` and
//! `v`), and [`KdTree::occluded_packet`] what [`KdTree::occluded`] returns.
//! That holds because each lane does the single-ray traversal's arithmetic
//! on the same values in the same order:
//! - the root interval, the crossing tolerance and every child interval are
//!   computed with the same operations (`f32::min`/`max` included, so NaN
//!   crossings give the whole interval, as in single-ray traversal);
//! - a lane visits a child exactly when the single ray would, and in the
//!   same front-to-back order: the packet's lanes share the sign of every
//!   direction component, so "near" is the same child for all of them;
//! - a lane is culled at a node when its `t0` exceeds its own best hit, the
//!   single ray's rule, and since a lane only tests triangles in the cells it
//!   visits, its best hit at each node is the single ray's;
//! - the triangle test is the watertight test of
//!   [`intersect_triangle`] on all lanes at once (the lanes share its axis
//!   permutation); a lane whose 2D edge functions come out exactly zero is
//!   redone by the scalar test, which then decides in `f64`.
//!
//! # Divergent lanes
//!
//! Lanes whose direction has a different sign pattern or a different
//! dominant axis from the packet's majority, or a zero component (a ray
//! parallel to a split plane takes a different path through a node), are
//! traced as single rays. So is the whole packet when fewer than
//! [`MIN_PACKET_LANES`] lanes agree. Camera rays in a 4x4 block almost
//! always agree; reflection rays off curved surfaces often do not.
//!
//! ```
//! use kdray::build::{Builder, BuildConfig};
//! use kdray::kdtree::packet::{ALL_LANES, PACKET_LANES};
//! use kdray::{Mesh, Ray, Vec3};
//! let mesh = Mesh::new(vec![Vec3::ZERO, Vec3::X, Vec3::Y], vec![[0, 1, 2]]).unwrap();
//! let tree = Builder::new(BuildConfig::default()).build(&mesh).unwrap();
//! let rays: [Ray; PACKET_LANES] = std::array::from_fn(|i| {
//!     let (x, y) = ((i % 4) as f32 * 0.2 + 0.05, (i / 4) as f32 * 0.2 + 0.05);
//!     Ray::new(Vec3::new(x, y, 1.0), Vec3::new(0.01, 0.02, -1.0))
//! });
//! let packet = tree.intersect_packet(&rays, ALL_LANES);
//! for (ray, hit) in rays.iter().zip(packet.hits) {
//!     assert_eq!(hit, tree.intersect(ray));
//! }
//! ```

use glam::Vec3;

use super::{KdTree, MAX_DEPTH};
use crate::geometry::{intersect_triangle, Hit, Ray, RayShear};

/// Rays in a packet: a 4x4 block.
pub const PACKET_LANES: usize = 16;

/// One bit per lane of a packet; bit `i` is lane `i`.
pub type LaneMask = u16;

/// Every lane of a packet.
pub const ALL_LANES: LaneMask = LaneMask::MAX;

/// The fewest agreeing lanes for which a packet traversal is worth it; with
/// fewer, every lane is traced as a single ray.
pub const MIN_PACKET_LANES: u32 = 4;

/// The relative widening of plane crossings: must be the single-ray
/// traversal's (`traverse.rs`), or the lanes would visit other cells.
const TOL_REL: f32 = 1e-5;

const N: usize = PACKET_LANES;

/// One `f32` per lane.
type Lanes = [f32; N];

/// The closest hits of a packet's lanes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PacketHits {
    /// The closest hit of each lane (`None` for misses and for lanes not
    /// asked for).
    pub hits: [Option<Hit>; PACKET_LANES],
    /// The lanes that were traced as single rays (see the module docs).
    pub single: LaneMask,
}

/// The any-hit answers of a packet's lanes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PacketOcclusion {
    /// The lanes whose ray hits something.
    pub occluded: LaneMask,
    /// The lanes that were traced as single rays (see the module docs).
    pub single: LaneMask,
}

/// The lanes of a packet that traverse together, prepared: everything the
/// inner loops read, as lanes.
struct Packet<'a> {
    rays: &'a [Ray; N],
    /// The lanes in the packet with a non-empty root interval.
    mask: u32,
    /// Root interval of each lane.
    t0: Lanes,
    t1: Lanes,
    /// Origin and inverse direction, by world axis.
    org: [Lanes; 3],
    inv: [Lanes; 3],
    /// Crossing tolerance of each lane.
    tol: Lanes,
    t_min: Lanes,
    t_max: Lanes,
    /// Origin in the shear's axis order (`kx`, `ky`, `kz`).
    org_k: [Lanes; 3],
    /// Shear constants of the watertight test.
    sx: Lanes,
    sy: Lanes,
    sz: Lanes,
    /// The shared axis permutation of the watertight test.
    k: [usize; 3],
    /// Whether the direction is positive on each axis (then the left child
    /// is the near one), shared by all lanes.
    positive: [bool; 3],
}

/// A postponed subtree: its node, its lanes and their intervals.
#[derive(Clone, Copy)]
struct Entry {
    node: u32,
    mask: u32,
    t0: Lanes,
    t1: Lanes,
}

const EMPTY_ENTRY: Entry = Entry {
    node: 0,
    mask: 0,
    t0: [0.0; N],
    t1: [0.0; N],
};

/// The best hit of every lane so far (`prim == u32::MAX`: none yet).
struct Best {
    t: Lanes,
    prim: [u32; N],
    u: Lanes,
    v: Lanes,
}

/// The bit mask of the lanes where `f(lane)` holds.
#[inline(always)]
fn mask_where(f: impl Fn(usize) -> bool) -> u32 {
    let mut m = 0u32;
    for i in 0..N {
        m |= (f(i) as u32) << i;
    }
    m
}

/// Calls `f` for every lane set in `m`, lowest first.
#[inline(always)]
fn for_each_lane(mut m: u32, mut f: impl FnMut(usize)) {
    while m != 0 {
        f(m.trailing_zeros() as usize);
        m &= m - 1;
    }
}

/// How a lane may join a packet: by its direction's sign pattern and the
/// dominant axis of its shear; `None` when it must go alone.
fn lane_key(ray: &Ray) -> Option<usize> {
    let d = ray.dir;
    if d.x == 0.0 || d.y == 0.0 || d.z == 0.0 {
        return None;
    }
    let signs = (d.x > 0.0) as usize | ((d.y > 0.0) as usize) << 1 | ((d.z > 0.0) as usize) << 2;
    Some(signs | RayShear::new(ray).kz << 3)
}

impl KdTree {
    /// The closest hits of up to 16 rays (the lanes set in `mask`), traced
    /// together: for every lane, exactly what [`KdTree::intersect`] returns
    /// for that ray. Lanes not in `mask` get `None`.
    pub fn intersect_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketHits {
        let mut out = PacketHits {
            hits: [None; N],
            single: 0,
        };
        let (packet, single) = self.split_packet(rays, mask);
        out.single = single;
        for_each_lane(single as u32, |i| out.hits[i] = self.intersect(&rays[i]));
        if let Some(p) = packet {
            self.intersect_lanes(&p, &mut out.hits);
        }
        out
    }

    /// Whether each of up to 16 rays (the lanes set in `mask`) hits
    /// anything, traced together: for every lane, exactly what
    /// [`KdTree::occluded`] returns for that ray. Lanes not in `mask` are not
    /// occluded.
    pub fn occluded_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketOcclusion {
        let (packet, single) = self.split_packet(rays, mask);
        let mut occluded = 0u32;
        for_each_lane(single as u32, |i| {
            occluded |= (self.occluded(&rays[i]) as u32) << i;
        });
        if let Some(p) = packet {
            occluded |= self.occluded_lanes(&p);
        }
        PacketOcclusion {
            occluded: occluded as LaneMask,
            single,
        }
    }

    /// Splits the lanes of `mask` into a packet of agreeing lanes and the
    /// lanes to trace singly. Untraceable rays are in neither: they miss.
    fn split_packet<'a>(
        &self,
        rays: &'a [Ray; N],
        mask: LaneMask,
    ) -> (Option<Packet<'a>>, LaneMask) {
        let mask = mask as u32;
        if self.topo.prim_count == 0 {
            return (None, 0);
        }
        let traceable = mask & mask_where(|i| rays[i].is_traceable());
        // The most common key among the traceable lanes.
        let mut keys = [usize::MAX; N];
        let mut counts = [0u32; 24];
        for_each_lane(traceable, |i| {
            if let Some(k) = lane_key(&rays[i]) {
                keys[i] = k;
                counts[k] += 1;
            }
        });
        let (best, count) =
            counts.iter().enumerate().fold(
                (0, 0),
                |(bk, bc), (k, &c)| if c > bc { (k, c) } else { (bk, bc) },
            );
        if count < MIN_PACKET_LANES {
            return (None, traceable as LaneMask);
        }
        let members = traceable & mask_where(|i| keys[i] == best);
        let single = traceable & !members;
        (Some(self.prepare_packet(rays, members)), single as LaneMask)
    }

    /// The packet of the lanes in `members`, which share their key: each
    /// lane prepared exactly as the single-ray traversal prepares its ray.
    fn prepare_packet<'a>(&self, rays: &'a [Ray; N], members: u32) -> Packet<'a> {
        let lead = &rays[members.trailing_zeros() as usize];
        let lead_shear = RayShear::new(lead);
        let mut p = Packet {
            rays,
            mask: 0,
            t0: [0.0; N],
            t1: [0.0; N],
            org: [[0.0; N]; 3],
            inv: [[0.0; N]; 3],
            tol: [0.0; N],
            t_min: [0.0; N],
            t_max: [0.0; N],
            org_k: [[0.0; N]; 3],
            sx: [0.0; N],
            sy: [0.0; N],
            sz: [0.0; N],
            k: [lead_shear.kx, lead_shear.ky, lead_shear.kz],
            positive: [lead.dir.x > 0.0, lead.dir.y > 0.0, lead.dir.z > 0.0],
        };
        let bounds = self.topo.bounds;
        for_each_lane(members, |i| {
            let ray = &rays[i];
            let shear = RayShear::new(ray);
            debug_assert_eq!(
                [shear.kx, shear.ky, shear.kz],
                p.k,
                "a packet's lanes share the shear's axis order"
            );
            // As `NodeTree::prepare` in traverse.rs.
            let inv = ray.dir.recip();
            let Some((t0, t1)) = bounds.ray_interval(ray.origin, inv) else {
                return;
            };
            let tol = TOL_REL * t0.abs().max(t1.abs());
            let (t0, t1) = ((t0 - tol).max(ray.t_min), (t1 + tol).min(ray.t_max));
            if !(t0 <= t1) {
                return;
            }
            p.mask |= 1 << i;
            p.t0[i] = t0;
            p.t1[i] = t1;
            for a in 0..3 {
                p.org[a][i] = ray.origin[a];
                p.inv[a][i] = inv[a];
                p.org_k[a][i] = ray.origin[p.k[a]];
            }
            p.tol[i] = tol;
            p.t_min[i] = ray.t_min;
            p.t_max[i] = ray.t_max;
            p.sx[i] = shear.sx;
            p.sy[i] = shear.sy;
            p.sz[i] = shear.sz;
        });
        p
    }

    /// Closest-hit traversal of a packet, writing the hits of its lanes.
    fn intersect_lanes(&self, p: &Packet<'_>, hits: &mut [Option<Hit>; N]) {
        let mut best = Best {
            t: [f32::INFINITY; N],
            prim: [u32::MAX; N],
            u: [0.0; N],
            v: [0.0; N],
        };
        let nodes = &self.topo.nodes;
        let mut stack = [EMPTY_ENTRY; MAX_DEPTH + 1];
        let mut sp = 0usize;
        let mut cur = Entry {
            node: 0,
            mask: p.mask,
            t0: p.t0,
            t1: p.t1,
        };
        loop {
            // Cull the lanes whose interval starts beyond their best hit.
            let m = cur.mask & mask_where(|i| cur.t0[i] <= best.t[i]);
            if m != 0 {
                let n = nodes[cur.node as usize];
                if !n.is_leaf() {
                    if let Some(far) = p.step(&mut cur, m, n.axis(), n.split_pos(), n.right_child())
                    {
                        stack[sp] = far;
                        sp += 1;
                    }
                    continue;
                }
                for &prim in self.topo.leaf_prims(&n) {
                    self.closest_in_triangle(p, prim, m, &mut best);
                }
            }
            if sp == 0 {
                break;
            }
            sp -= 1;
            cur = stack[sp];
        }
        for_each_lane(p.mask, |i| {
            if best.prim[i] != u32::MAX {
                hits[i] = Some(Hit {
                    t: best.t[i],
                    prim: best.prim[i],
                    u: best.u[i],
                    v: best.v[i],
                });
            }
        });
    }

    /// Any-hit traversal of a packet: the mask of its occluded lanes.
    fn occluded_lanes(&self, p: &Packet<'_>) -> u32 {
        let nodes = &self.topo.nodes;
        let mut stack = [EMPTY_ENTRY; MAX_DEPTH + 1];
        let mut sp = 0usize;
        let mut occluded = 0u32;
        let mut cur = Entry {
            node: 0,
            mask: p.mask,
            t0: p.t0,
            t1: p.t1,
        };
        loop {
            // A lane that has hit something is done.
            let m = cur.mask & !occluded;
            if m != 0 {
                let n = nodes[cur.node as usize];
                if !n.is_leaf() {
                    if let Some(far) = p.step(&mut cur, m, n.axis(), n.split_pos(), n.right_child())
                    {
                        stack[sp] = far;
                        sp += 1;
                    }
                    continue;
                }
                for &prim in self.topo.leaf_prims(&n) {
                    occluded |= self.any_in_triangle(p, prim, m & !occluded);
                    if m & !occluded == 0 {
                        break;
                    }
                }
                if occluded == p.mask {
                    break;
                }
            }
            if sp == 0 {
                break;
            }
            sp -= 1;
            cur = stack[sp];
        }
        occluded
    }

    /// Tests triangle `prim` against the lanes of `m` and keeps each lane's
    /// nearest hit (ties to the smaller index, as `Hit::is_before`).
    #[inline(always)]
    fn closest_in_triangle(&self, p: &Packet<'_>, prim: u32, m: u32, best: &mut Best) {
        let lanes = p.triangle_lanes(self.triangles[prim as usize]);
        let hit = m & lanes.hit;
        if hit != 0 {
            let better = hit
                & mask_where(|i| {
                    lanes.t[i] < best.t[i] || (lanes.t[i] == best.t[i] && prim < best.prim[i])
                });
            if better != 0 {
                for i in 0..N {
                    let take = better & (1 << i) != 0;
                    best.t[i] = if take { lanes.t[i] } else { best.t[i] };
                    best.u[i] = if take { lanes.u[i] } else { best.u[i] };
                    best.v[i] = if take { lanes.v[i] } else { best.v[i] };
                    best.prim[i] = if take { prim } else { best.prim[i] };
                }
            }
        }
        // Edge functions exactly zero: the scalar test decides in f64.
        for_each_lane(m & lanes.exact, |i| {
            let ray = &p.rays[i];
            let [a, b, c] = self.triangles[prim as usize];
            if let Some(h) = intersect_triangle(&RayShear::new(ray), a, b, c, ray.t_min, ray.t_max)
            {
                let h = Hit {
                    t: h.t,
                    prim,
                    u: h.u,
                    v: h.v,
                };
                let current = Hit {
                    t: best.t[i],
                    prim: best.prim[i],
                    u: best.u[i],
                    v: best.v[i],
                };
                if best.prim[i] == u32::MAX || h.is_before(&current) {
                    best.t[i] = h.t;
                    best.prim[i] = prim;
                    best.u[i] = h.u;
                    best.v[i] = h.v;
                }
            }
        });
    }

    /// The lanes of `m` that hit triangle `prim` anywhere in their interval.
    #[inline(always)]
    fn any_in_triangle(&self, p: &Packet<'_>, prim: u32, m: u32) -> u32 {
        let lanes = p.triangle_lanes(self.triangles[prim as usize]);
        let mut hit = m & lanes.hit;
        for_each_lane(m & lanes.exact, |i| {
            let ray = &p.rays[i];
            let [a, b, c] = self.triangles[prim as usize];
            if intersect_triangle(&RayShear::new(ray), a, b, c, ray.t_min, ray.t_max).is_some() {
                hit |= 1 << i;
            }
        });
        hit
    }
}

/// The watertight test of one triangle on all lanes.
struct TriangleLanes {
    /// Lanes with a hit in `(t_min, t_max)` decided in `f32`.
    hit: u32,
    /// Lanes with an edge function exactly zero: to redo in scalar code
    /// (`hit` is clear for them).
    exact: u32,
    t: Lanes,
    u: Lanes,
    v: Lanes,
}

impl Packet<'_> {
    /// One inner node: narrows `cur` to the near child's lanes and
    /// intervals (or to the far child's when no lane enters the near one),
    /// and returns the far child to postpone, if any lane enters both.
    /// `m` is the lanes of `cur` still active.
    #[inline(always)]
    fn step(&self, cur: &mut Entry, m: u32, axis: usize, split: f32, right: u32) -> Option<Entry> {
        let (left, right) = (cur.node + 1, right);
        let (near, far) = if self.positive[axis] {
            (left, right)
        } else {
            (right, left)
        };
        let (org, inv) = (&self.org[axis], &self.inv[axis]);
        // The crossing of each lane, widened by its tolerance; the same
        // operations as the single-ray `Prepared::step`.
        let mut hi = [0.0f32; N];
        let mut lo = [0.0f32; N];
        for i in 0..N {
            let tp = (split - org[i]) * inv[i];
            hi[i] = tp + self.tol[i];
            lo[i] = tp - self.tol[i];
        }
        let enter_near = mask_where(|i| cur.t0[i] <= hi[i]);
        let enter_far = mask_where(|i| lo[i] <= cur.t1[i]);
        // Neither holds only through NaN, and then both children are
        // visited over the whole interval: `min`/`max` with a NaN bound give
        // just that below.
        let neither = !(enter_near | enter_far);
        let near_mask = m & (enter_near | neither);
        let far_mask = m & (enter_far | neither);
        match (near_mask != 0, far_mask != 0) {
            (true, true) => {
                let mut far_entry = Entry {
                    node: far,
                    mask: far_mask,
                    t0: cur.t0,
                    t1: cur.t1,
                };
                for i in 0..N {
                    far_entry.t0[i] = cur.t0[i].max(lo[i]);
                    cur.t1[i] = cur.t1[i].min(hi[i]);
                }
                cur.node = near;
                cur.mask = near_mask;
                Some(far_entry)
            }
            (true, false) => {
                for i in 0..N {
                    cur.t1[i] = cur.t1[i].min(hi[i]);
                }
                cur.node = near;
                cur.mask = near_mask;
                None
            }
            (false, true) => {
                for i in 0..N {
                    cur.t0[i] = cur.t0[i].max(lo[i]);
                }
                cur.node = far;
                cur.mask = far_mask;
                None
            }
            (false, false) => {
                cur.mask = 0;
                None
            }
        }
    }

    /// The watertight test (`intersect_triangle`) of one triangle on every
    /// lane, in the same operations and order as the scalar test.
    #[inline(always)]
    fn triangle_lanes(&self, [p0, p1, p2]: [Vec3; 3]) -> TriangleLanes {
        let [kx, ky, kz] = self.k;
        let (p0x, p0y, p0z) = (p0[kx], p0[ky], p0[kz]);
        let (p1x, p1y, p1z) = (p1[kx], p1[ky], p1[kz]);
        let (p2x, p2y, p2z) = (p2[kx], p2[ky], p2[kz]);
        let [ox, oy, oz] = &self.org_k;
        let mut out = TriangleLanes {
            hit: 0,
            exact: 0,
            t: [0.0; N],
            u: [0.0; N],
            v: [0.0; N],
        };
        let mut hit = [false; N];
        let mut exact = [false; N];
        for i in 0..N {
            // Vertices relative to the origin, sheared and scaled.
            let (az, bz, cz) = (p0z - oz[i], p1z - oz[i], p2z - oz[i]);
            let ax = (p0x - ox[i]) - self.sx[i] * az;
            let ay = (p0y - oy[i]) - self.sy[i] * az;
            let bx = (p1x - ox[i]) - self.sx[i] * bz;
            let by = (p1y - oy[i]) - self.sy[i] * bz;
            let cx = (p2x - ox[i]) - self.sx[i] * cz;
            let cy = (p2y - oy[i]) - self.sy[i] * cz;
            // Scaled barycentrics.
            let u = cx * by - cy * bx;
            let v = ax * cy - ay * cx;
            let w = bx * ay - by * ax;
            exact[i] = u == 0.0 || v == 0.0 || w == 0.0;
            let outside = (u < 0.0 || v < 0.0 || w < 0.0) && (u > 0.0 || v > 0.0 || w > 0.0);
            let det = u + v + w;
            let t_scaled = u * (self.sz[i] * az) + v * (self.sz[i] * bz) + w * (self.sz[i] * cz);
            let rcp = 1.0 / det;
            let t = t_scaled * rcp;
            hit[i] = !exact[i]
                && !outside
                && det != 0.0
                && !det.is_nan()
                && t > self.t_min[i]
                && t < self.t_max[i];
            out.t[i] = t;
            out.u[i] = v * rcp;
            out.v[i] = w * rcp;
        }
        out.hit = mask_where(|i| hit[i]);
        out.exact = mask_where(|i| exact[i]);
        out
    }
}

#[cfg(test)]
mod tests {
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
        for (lanes, mask) in packets(rays) {
            let hits = tree.intersect_packet(&lanes, mask);
            let occ = tree.occluded_packet(&lanes, mask);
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
        for mesh in &scenes {
            let b = mesh.bounds();
            let mut rays = generate::rays_at(b, 2000, 3);
            // Coherent rays, some exactly along the grid's planes and axes.
            let c = crate::render::Camera::standard_view(b, 32, 32);
            rays.extend(c.rays());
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
}
