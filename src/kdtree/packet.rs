//! 4x4 ray packets: closest-hit and any-hit traversal of 16 rays together.
//!
//! A packet keeps its rays as structure-of-arrays lanes (`[f32; 16]` per
//! component) and walks the tree once for all of them, with a bit mask of
//! the lanes still active in each subtree and one shared stack of postponed
//! far children (Wald, Slusallek, Benthin, Wagner: "Interactive Rendering
//! with Coherent Ray Tracing", 2001, section 3).
//!
//! # Vectorisation
//!
//! Every per-lane loop runs over a fixed 16 lanes with no data-dependent
//! branch (comparisons are combined with `&` and `|`, not `&&` and `||`), so
//! the compiler turns it into SIMD code: four 4-wide SSE2 vectors in the
//! portable build. The same code is compiled a second time inside
//! `#[target_feature(enable = "avx2")]` functions, picked at run time when
//! the CPU has AVX2 (two 8-wide vectors); see [`packet_kernel`]. Neither
//! contracts multiplies and adds into FMAs, so both give the scalar
//! results bit for bit.
//!
//! # Same answers as single rays
//!
//! [`KdTree::intersect_packet`] returns, lane for lane, exactly what
//! [`KdTree::intersect`] returns (same triangle, same bits of `t`, `u` and
//! `v`), and [`KdTree::occluded_packet`] what [`KdTree::occluded`] returns.
//! That holds because each lane does the single-ray traversal's arithmetic
//! on the same values in the same order:
//! - each lane traces its ray's canonical form (`Ray::canonical`), as the
//!   single ray does, and converts hits back with the same function;
//! - the root interval, the crossing tolerance and every plane crossing are
//!   computed with the same operations; child intervals are narrowed by a
//!   select that differs from `f32::min`/`max` only in the sign of a zero,
//!   which no comparison sees (see `narrow_t0`), and a NaN crossing keeps
//!   the whole interval, as in single-ray traversal;
//! - a lane visits a child exactly when the single ray would, and in the
//!   same front-to-back order: the packet's lanes share the sign of every
//!   direction component, so "near" is the same child for all of them;
//! - a lane is culled at a node when its `t0` exceeds the cull bound of its
//!   own best hit (`CanonicalRay::last_at_most`), the single ray's rule, and
//!   since a lane only tests triangles in the cells it visits, its best hit
//!   at each node is the single ray's;
//! - the triangle test is the watertight test of
//!   [`intersect_triangle`] on all lanes at once (the lanes share its axis
//!   permutation, and the same lane arithmetic, `intersect_lane`); a lane
//!   that the `f32` test cannot decide is redone by the scalar test, which
//!   then decides in `f64`.
//!
//! # Divergent lanes
//!
//! Lanes fall back to single-ray traversal in two places:
//! - at the start, lanes whose direction has a different sign pattern or a
//!   different dominant axis from the packet's majority, or a zero
//!   component (a ray parallel to a split plane takes a different path
//!   through a node), are traced as single rays; so is the whole packet when
//!   fewer than four lanes agree. Camera rays in a 4x4 block almost always
//!   agree; reflection rays off curved surfaces often do not;
//! - during traversal, when one lane is left alone in a subtree, it
//!   finishes that subtree as a single ray: the single-ray traversal
//!   itself (traverse.rs), started at that node with the lane's interval
//!   there, so the answer is unchanged; the packet goes on with the rest
//!   of its stack.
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

// Unsafe here: the AVX2 variants are `unsafe fn`s (target features), and
// the packet stack reads only slots it wrote (`Stack::pop`).
#![allow(unsafe_code)]
// Lane loops index several arrays by lane: that is the structure-of-arrays
// form the vectoriser wants.
#![allow(clippy::needless_range_loop)]

use std::mem::MaybeUninit;

use glam::Vec3;

use super::original_hit;
use super::traverse::{self, axis_tolerance, crossing_tolerance, lanes, position_slack, Prepared};
use super::{KdTree, MAX_DEPTH};
use crate::geometry::{
    intersect_lane, intersect_triangle, Aabb, CanonicalRay, Hit, Ray, RayShear, TriangleHit,
};

/// Rays in a packet: a 4x4 block.
pub const PACKET_LANES: usize = 16;

/// One bit per lane of a packet; bit `i` is lane `i`.
pub type LaneMask = u16;

/// Every lane of a packet.
pub const ALL_LANES: LaneMask = LaneMask::MAX;

/// The fewest agreeing lanes for which a packet traversal is worth it; with
/// fewer, every lane is traced as a single ray.
pub(crate) const MIN_PACKET_LANES: u32 = 4;

/// A packet whose active lanes in a subtree are this few hands them to
/// single-ray traversal of that subtree: a 16-wide step for one lane costs
/// more than a scalar one (measured: with two lanes it is a wash).
pub(crate) const DIVERGED_LANES: u32 = 1;

const N: usize = PACKET_LANES;

/// One `f32` per lane.
type Lanes = [f32; N];

/// The instruction set the packet kernels run with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PacketKernel {
    /// The portable build (SSE2 on x86-64): 16 lanes in four 4-wide vectors.
    Portable,
    /// AVX2, chosen at run time when the CPU has it: two 8-wide vectors.
    Avx2,
}

/// The kernel that [`KdTree::intersect_packet`] and
/// [`KdTree::occluded_packet`] use: AVX2 when the CPU has it, unless the
/// environment variable `KDRAY_PACKET_KERNEL` is `portable` (read once).
/// Both kernels give the same answers, bit for bit.
pub fn packet_kernel() -> PacketKernel {
    static KERNEL: std::sync::OnceLock<PacketKernel> = std::sync::OnceLock::new();
    *KERNEL.get_or_init(|| {
        let forced_portable = std::env::var("KDRAY_PACKET_KERNEL").is_ok_and(|v| v == "portable");
        if !forced_portable && avx2_available() {
            PacketKernel::Avx2
        } else {
            PacketKernel::Portable
        }
    })
}

/// Whether this CPU runs the AVX2 kernels (the standard library caches
/// the answer).
#[inline]
fn avx2_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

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
/// inner loops read, as lanes (32-byte aligned, for whole-vector loads).
#[repr(C, align(32))]
struct Packet {
    /// Root interval of each lane.
    t0: Lanes,
    t1: Lanes,
    /// Origin and inverse direction, by world axis.
    org: [Lanes; 3],
    inv: [Lanes; 3],
    /// Crossing tolerance of each lane, by world axis (see
    /// `traverse::axis_tolerance`).
    tol: [Lanes; 3],
    t_min: Lanes,
    t_max: Lanes,
    /// Origin in the shear's axis order (`kx`, `ky`, `kz`).
    org_k: [Lanes; 3],
    /// Shear constants of the watertight test.
    sx: Lanes,
    sy: Lanes,
    sz: Lanes,
    /// Each lane's ray as traced (`Ray::canonical`); a placeholder for
    /// lanes that are not traceable.
    rays: [CanonicalRay; N],
    /// The lanes in the packet with a non-empty root interval.
    mask: u32,
    /// The shared axis permutation of the watertight test.
    k: [usize; 3],
    /// Whether the direction is positive on each axis (then the left child
    /// is the near one), shared by all lanes.
    positive: [bool; 3],
}

/// A postponed subtree: its lanes' intervals, its node and its lanes.
#[derive(Clone, Copy)]
#[repr(C, align(32))]
struct Entry {
    t0: Lanes,
    t1: Lanes,
    node: u32,
    mask: u32,
}

/// The packet's one stack of postponed subtrees. Its slots stay
/// uninitialised until pushed: zeroing 9 KiB per packet was a measurable
/// share of a frame.
struct Stack {
    entries: [MaybeUninit<Entry>; MAX_DEPTH + 1],
    len: usize,
}

impl Stack {
    #[inline(always)]
    fn new() -> Stack {
        Stack {
            entries: [const { MaybeUninit::uninit() }; MAX_DEPTH + 1],
            len: 0,
        }
    }

    /// Postpones `entry` (panics past `MAX_DEPTH + 1` entries, as the
    /// single-ray stack does; the validator bounds tree depth).
    #[inline(always)]
    fn push(&mut self, entry: Entry) {
        self.entries[self.len].write(entry);
        self.len += 1;
    }

    /// The most recently postponed entry.
    #[inline(always)]
    fn pop(&mut self) -> Option<Entry> {
        self.len = self.len.checked_sub(1)?;
        // SAFETY: every slot below the old `len` was written by `push`
        // (which writes slot `len`, then increments it) and has not been
        // popped since; `Entry` is `Copy`, so reading it out is a copy.
        Some(unsafe { self.entries[self.len].assume_init_read() })
    }
}

/// The best hit of every lane so far (`prim == u32::MAX`: none yet), `t`
/// in the original ray's units, and the canonical parameter beyond which
/// nothing beats it (`CanonicalRay::last_at_most`), which culls lanes.
#[repr(C, align(32))]
struct Best {
    t: Lanes,
    cull: Lanes,
    prim: [u32; N],
    u: Lanes,
    v: Lanes,
}

impl Best {
    /// Keeps triangle `prim`'s hit `h` of lane `i` (canonical units) when it
    /// comes before the lane's best, as `Hit::is_before` orders them.
    #[inline(always)]
    fn keep_closer(&mut self, p: &Packet, i: usize, prim: u32, h: TriangleHit) {
        let ray = &p.rays[i];
        let h = original_hit(ray, prim, h);
        let current = Hit {
            t: self.t[i],
            prim: self.prim[i],
            u: self.u[i],
            v: self.v[i],
        };
        if self.prim[i] == u32::MAX || h.is_before(&current) {
            (self.t[i], self.prim[i], self.u[i], self.v[i]) = (h.t, prim, h.u, h.v);
            self.cull[i] = ray.last_at_most(h.t);
        }
    }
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

/// The bit mask of the lanes where `a <= b` (clear where either is NaN, as
/// `<=` is): `mask_where` with the comparison written as four SSE compares
/// and sign-bit gathers, which the compiler does not find on its own (it
/// builds the mask lane by lane).
#[inline(always)]
fn mask_le(a: &Lanes, b: &Lanes) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cmple_ps, _mm_movemask_ps, _mm_setr_ps};
        let mut m = 0u32;
        for k in (0..N).step_by(4) {
            // SAFETY: SSE is part of the x86-64 baseline, so every CPU this
            // code runs on has it; the intrinsics compute on values only
            // (no memory is read but the arrays, through safe indexing).
            m |= unsafe {
                let va = _mm_setr_ps(a[k], a[k + 1], a[k + 2], a[k + 3]);
                let vb = _mm_setr_ps(b[k], b[k + 1], b[k + 2], b[k + 3]);
                _mm_movemask_ps(_mm_cmple_ps(va, vb)) as u32
            } << k;
        }
        m
    }
    #[cfg(not(target_arch = "x86_64"))]
    mask_where(|i| a[i] <= b[i])
}

/// The bit mask of the lanes that are true: `mask_where` as one byte
/// compare and gather (see [`mask_le`]).
#[inline(always)]
fn mask_of(b: &[bool; N]) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{
            _mm_cmpgt_epi8, _mm_movemask_epi8, _mm_setr_epi8, _mm_setzero_si128,
        };
        let b = b.map(i8::from);
        // SAFETY: SSE2 is part of the x86-64 baseline (see `mask_le`); the
        // intrinsics compute on values only.
        unsafe {
            let v = _mm_setr_epi8(
                b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7], b[8], b[9], b[10], b[11], b[12],
                b[13], b[14], b[15],
            );
            _mm_movemask_epi8(_mm_cmpgt_epi8(v, _mm_setzero_si128())) as u32
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    mask_where(|i| b[i])
}

/// `t0.max(lo)`, as the single-ray traversal narrows an interval, for a `t0`
/// that is never NaN: `lo` when it is larger, else `t0` (NaN `lo` included).
/// The two can differ only in the sign of a zero, and interval bounds are
/// only ever compared, never multiplied, so no lane's path changes; the
/// select compiles to one `maxps`, where `f32::max` needs a NaN fix-up.
#[inline(always)]
fn narrow_t0(t0: f32, lo: f32) -> f32 {
    if lo > t0 {
        lo
    } else {
        t0
    }
}

/// `t1.min(hi)` for a `t1` that is never NaN; see [`narrow_t0`].
#[inline(always)]
fn narrow_t1(t1: f32, hi: f32) -> f32 {
    if hi < t1 {
        hi
    } else {
        t1
    }
}

/// Calls `f` for every lane set in `m`, lowest first.
#[inline(always)]
pub(crate) fn for_each_lane(m: impl Into<u32>, mut f: impl FnMut(usize)) {
    let mut m = m.into();
    while m != 0 {
        f(m.trailing_zeros() as usize);
        m &= m - 1;
    }
}

impl KdTree {
    /// The closest hits of up to 16 rays (the lanes set in `mask`), traced
    /// together: for every lane, exactly what [`KdTree::intersect`] returns
    /// for that ray. Lanes not in `mask` get `None`.
    pub fn intersect_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketHits {
        self.intersect_packet_with(packet_kernel(), rays, mask)
    }

    /// [`intersect_packet`](Self::intersect_packet) with a chosen kernel
    /// (for tests); AVX2 on a CPU without it runs the portable kernel.
    pub(crate) fn intersect_packet_with(
        &self,
        kernel: PacketKernel,
        rays: &[Ray; PACKET_LANES],
        mask: LaneMask,
    ) -> PacketHits {
        #[cfg(target_arch = "x86_64")]
        if kernel == PacketKernel::Avx2 && avx2_available() {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.intersect_packet_avx2(rays, mask) };
        }
        let _ = kernel;
        self.intersect_packet_in(rays, mask)
    }

    /// Whether each of up to 16 rays (the lanes set in `mask`) hits
    /// anything, traced together: for every lane, exactly what
    /// [`KdTree::occluded`] returns for that ray. Lanes not in `mask` are not
    /// occluded.
    pub fn occluded_packet(&self, rays: &[Ray; PACKET_LANES], mask: LaneMask) -> PacketOcclusion {
        self.occluded_packet_with(packet_kernel(), rays, mask)
    }

    /// [`occluded_packet`](Self::occluded_packet) with a chosen kernel (for
    /// tests); AVX2 on a CPU without it runs the portable kernel.
    pub(crate) fn occluded_packet_with(
        &self,
        kernel: PacketKernel,
        rays: &[Ray; PACKET_LANES],
        mask: LaneMask,
    ) -> PacketOcclusion {
        #[cfg(target_arch = "x86_64")]
        if kernel == PacketKernel::Avx2 && avx2_available() {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.occluded_packet_avx2(rays, mask) };
        }
        let _ = kernel;
        self.occluded_packet_in(rays, mask)
    }

    /// [`intersect_packet`](Self::intersect_packet) compiled for AVX2.
    ///
    /// # Safety
    ///
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn intersect_packet_avx2(&self, rays: &[Ray; N], mask: LaneMask) -> PacketHits {
        self.intersect_packet_in(rays, mask)
    }

    /// [`occluded_packet`](Self::occluded_packet) compiled for AVX2.
    ///
    /// # Safety
    ///
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn occluded_packet_avx2(&self, rays: &[Ray; N], mask: LaneMask) -> PacketOcclusion {
        self.occluded_packet_in(rays, mask)
    }

    /// The closest-hit kernel, inlined into each instruction-set variant.
    #[inline(always)]
    fn intersect_packet_in(&self, rays: &[Ray; N], mask: LaneMask) -> PacketHits {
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

    /// The any-hit kernel, inlined into each instruction-set variant.
    #[inline(always)]
    fn occluded_packet_in(&self, rays: &[Ray; N], mask: LaneMask) -> PacketOcclusion {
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
    /// lanes to trace singly. Untraceable rays, and packet lanes that miss
    /// the scene box, are in neither: they miss, as single rays would.
    #[inline(always)]
    fn split_packet(&self, rays: &[Ray; N], mask: LaneMask) -> (Option<Packet>, LaneMask) {
        if self.topo.prim_count == 0 {
            return (None, 0);
        }
        // Each lane's ray as single rays trace it (`Ray::canonical`; `None`
        // for untraceable rays), then as lanes.
        let mut canonical = [CanonicalRay::PLACEHOLDER; N];
        let mut traceable = 0u32;
        for_each_lane(mask as u32, |i| {
            if let Some(c) = rays[i].canonical() {
                canonical[i] = c;
                traceable |= 1 << i;
            }
        });
        let mut org = [[0.0f32; N]; 3];
        let mut dir = [[0.0f32; N]; 3];
        let mut t_min = [0.0f32; N];
        let mut t_max = [0.0f32; N];
        for (i, c) in canonical.iter().enumerate() {
            for a in 0..3 {
                org[a][i] = c.ray.origin[a];
                dir[a][i] = c.ray.dir[a];
            }
            t_min[i] = c.ray.t_min;
            t_max[i] = c.ray.t_max;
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
        // The most common key among the traceable lanes.
        let mut counts = [0u32; 24];
        for_each_lane(traceable, |i| {
            if let Some(c) = counts.get_mut(key[i] as usize) {
                *c += 1;
            }
        });
        let (best, count) =
            counts.iter().enumerate().fold(
                (0, 0),
                |(bk, bc), (k, &c)| if c > bc { (k as u32, c) } else { (bk, bc) },
            );
        if count < MIN_PACKET_LANES {
            return (None, traceable as LaneMask);
        }
        let members = traceable & mask_where(|i| key[i] == best);
        let single = (traceable & !members) as LaneMask;
        let packet = self.prepare_packet(canonical, members, best, &org, &dir, &t_min, &t_max);
        (Some(packet), single)
    }

    /// The packet of the lanes in `members`, which share `key`: each lane
    /// prepared with the single-ray traversal's operations (`prepare` in
    /// traverse.rs, `Aabb::ray_slabs`, `RayShear::new`).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn prepare_packet(
        &self,
        rays: [CanonicalRay; N],
        members: u32,
        key: u32,
        org: &[Lanes; 3],
        dir: &[Lanes; 3],
        t_min: &Lanes,
        t_max: &Lanes,
    ) -> Packet {
        let kz = (key >> 3) as usize;
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        // `RayShear::new` keeps the winding when z points backwards.
        if key & (1 << kz) == 0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        let mut p = Packet {
            t0: [0.0; N],
            t1: [0.0; N],
            org: *org,
            inv: [[0.0; N]; 3],
            tol: [[0.0; N]; 3],
            t_min: *t_min,
            t_max: *t_max,
            org_k: [org[kx], org[ky], org[kz]],
            sx: [0.0; N],
            sy: [0.0; N],
            sz: [0.0; N],
            rays,
            mask: 0,
            k: [kx, ky, kz],
            positive: [key & 1 != 0, key & 2 != 0, key & 4 != 0],
        };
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
        p
    }

    /// Closest-hit traversal of a packet, writing the hits of its lanes.
    #[inline(always)]
    fn intersect_lanes(&self, p: &Packet, hits: &mut [Option<Hit>; N]) {
        let mut best = Best {
            t: [f32::INFINITY; N],
            cull: [f32::INFINITY; N],
            prim: [u32::MAX; N],
            u: [0.0; N],
            v: [0.0; N],
        };
        let nodes = &self.topo.nodes;
        let mut stack = Stack::new();
        let mut cur = Entry {
            node: 0,
            mask: p.mask,
            t0: p.t0,
            t1: p.t1,
        };
        loop {
            // Cull the lanes whose interval starts beyond their best hit.
            let m = cur.mask & mask_le(&cur.t0, &best.cull);
            if m != 0 && m.count_ones() <= DIVERGED_LANES {
                // Too few lanes left for the packet to pay: each goes on alone.
                for_each_lane(m, |i| self.lane_closest(p, i, &cur, &mut best));
            } else if m != 0 {
                let n = nodes[cur.node as usize];
                if !n.is_leaf() {
                    if let Some(far) = p.step(&mut cur, m, n.axis(), n.split_pos(), n.right_child())
                    {
                        stack.push(far);
                    }
                    continue;
                }
                for &prim in self.topo.leaf_prims(&n) {
                    self.closest_in_triangle(p, prim, m, &mut best);
                }
            }
            match stack.pop() {
                Some(next) => cur = next,
                None => break,
            }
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
    #[inline(always)]
    fn occluded_lanes(&self, p: &Packet) -> u32 {
        let nodes = &self.topo.nodes;
        let mut stack = Stack::new();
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
            if m != 0 && m.count_ones() <= DIVERGED_LANES {
                // Too few lanes left for the packet to pay: each goes on alone.
                for_each_lane(m, |i| {
                    occluded |= (self.lane_occluded(p, i, &cur) as u32) << i
                });
                if occluded == p.mask {
                    break;
                }
            } else if m != 0 {
                let n = nodes[cur.node as usize];
                if !n.is_leaf() {
                    if let Some(far) = p.step(&mut cur, m, n.axis(), n.split_pos(), n.right_child())
                    {
                        stack.push(far);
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
            match stack.pop() {
                Some(next) => cur = next,
                None => break,
            }
        }
        occluded
    }

    /// Closest-hit traversal of the subtree of `from` by lane `i` alone:
    /// the single-ray traversal itself (`NodeTree::closest_from`) from
    /// that node and the lane's interval there, keeping the lane's best
    /// hit. So the lane visits the subtree's cells in the order and with
    /// the intervals the single ray would, and the answer stays its own.
    #[inline(always)]
    fn lane_closest(&self, p: &Packet, i: usize, from: &Entry, best: &mut Best) {
        let ray = &p.rays[i].ray;
        let shear = p.shear(i);
        let (prepared, from) = p.lane(i, from, &self.topo.bounds);
        let mut cull = best.cull[i];
        self.topo
            .closest_from(&prepared, from, &mut cull, |prim, cull| {
                let [a, b, c] = self.triangles[prim as usize];
                if let Some(h) = intersect_triangle(&shear, a, b, c, ray.t_min, ray.t_max) {
                    best.keep_closer(p, i, prim, h);
                    *cull = best.cull[i];
                }
            });
    }

    /// Any-hit traversal of the subtree of `from` by lane `i` alone: the
    /// single-ray `NodeTree::occluded_from` from that node.
    #[inline(always)]
    fn lane_occluded(&self, p: &Packet, i: usize, from: &Entry) -> bool {
        let ray = &p.rays[i].ray;
        let shear = p.shear(i);
        let (prepared, from) = p.lane(i, from, &self.topo.bounds);
        self.topo.occluded_from(&prepared, from, |prim| {
            let [a, b, c] = self.triangles[prim as usize];
            intersect_triangle(&shear, a, b, c, ray.t_min, ray.t_max).is_some()
        })
    }

    /// Tests triangle `prim` against the lanes of `m` and keeps each lane's
    /// nearest hit (ties to the smaller index, as `Hit::is_before`).
    #[inline(always)]
    fn closest_in_triangle(&self, p: &Packet, prim: u32, m: u32, best: &mut Best) {
        let lanes = p.triangle_lanes(self.triangles[prim as usize]);
        for_each_lane(m & lanes.hit, |i| {
            let h = TriangleHit {
                t: lanes.t[i],
                u: lanes.u[i],
                v: lanes.v[i],
            };
            best.keep_closer(p, i, prim, h);
        });
        // Lanes the f32 test cannot decide: the scalar test decides in f64.
        for_each_lane(m & lanes.exact, |i| {
            let ray = &p.rays[i].ray;
            let [a, b, c] = self.triangles[prim as usize];
            if let Some(h) = intersect_triangle(&p.shear(i), a, b, c, ray.t_min, ray.t_max) {
                best.keep_closer(p, i, prim, h);
            }
        });
    }

    /// The lanes of `m` that hit triangle `prim` anywhere in their interval.
    #[inline(always)]
    fn any_in_triangle(&self, p: &Packet, prim: u32, m: u32) -> u32 {
        let lanes = p.triangle_lanes(self.triangles[prim as usize]);
        let mut hit = m & lanes.hit;
        for_each_lane(m & lanes.exact, |i| {
            let ray = &p.rays[i].ray;
            let [a, b, c] = self.triangles[prim as usize];
            if intersect_triangle(&p.shear(i), a, b, c, ray.t_min, ray.t_max).is_some() {
                hit |= 1 << i;
            }
        });
        hit
    }
}

/// The watertight test of one triangle on all lanes.
#[repr(C, align(32))]
struct TriangleLanes {
    t: Lanes,
    u: Lanes,
    v: Lanes,
    /// Lanes with a hit in `(t_min, t_max)` decided in `f32`.
    hit: u32,
    /// Lanes the `f32` test cannot decide: to redo in scalar code
    /// (`hit` is clear for them).
    exact: u32,
}

impl Packet {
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
        let (org, inv, tol) = (&self.org[axis], &self.inv[axis], &self.tol[axis]);
        // The crossing of each lane, widened by its tolerance; the same
        // operations as the single-ray `Prepared::step`.
        let mut hi = [0.0f32; N];
        let mut lo = [0.0f32; N];
        for i in 0..N {
            let tp = (split - org[i]) * inv[i];
            hi[i] = tp + tol[i];
            lo[i] = tp - tol[i];
        }
        let enter_near = mask_le(&cur.t0, &hi);
        let enter_far = mask_le(&lo, &cur.t1);
        // Neither holds only through NaN, and then both children are
        // visited over the whole interval: the narrowing below keeps the
        // interval when the bound is NaN.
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
                    far_entry.t0[i] = narrow_t0(cur.t0[i], lo[i]);
                    cur.t1[i] = narrow_t1(cur.t1[i], hi[i]);
                }
                cur.node = near;
                cur.mask = near_mask;
                Some(far_entry)
            }
            (true, false) => {
                for i in 0..N {
                    cur.t1[i] = narrow_t1(cur.t1[i], hi[i]);
                }
                cur.node = near;
                cur.mask = near_mask;
                None
            }
            (false, true) => {
                for i in 0..N {
                    cur.t0[i] = narrow_t0(cur.t0[i], lo[i]);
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

    /// The shear of lane `i`, as `RayShear::new` makes it (the packet
    /// computed the same values with the same operations).
    #[inline(always)]
    fn shear(&self, i: usize) -> RayShear {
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
    fn lane(&self, i: usize, from: &Entry, bounds: &Aabb) -> (Prepared, traverse::Entry) {
        let ray = &self.rays[i].ray;
        let [x, y, z] = [0, 1, 2].map(|a| self.inv[a][i]);
        let [tx, ty, tz] = [0, 1, 2].map(|a| self.tol[a][i]);
        let prepared = Prepared {
            origin: lanes(ray.origin),
            dir: lanes(ray.dir),
            inv: [x, y, z, 0.0],
            t0: self.t0[i],
            t1: self.t1[i],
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

    /// The watertight test (`intersect_triangle`) of one triangle on every
    /// lane, in the same operations and order as the scalar test.
    #[inline(always)]
    fn triangle_lanes(&self, [p0, p1, p2]: [Vec3; 3]) -> TriangleLanes {
        // Indexed loads from arrays of four (`& 3` is a no-op that drops the
        // bounds check), not `Vec3`'s index, a branch on the axis.
        let [kx, ky, kz] = self.k.map(|k| k & 3);
        let [p0, p1, p2] = [p0, p1, p2].map(|p| [p.x, p.y, p.z, 0.0]);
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
            let abc = [
                [p0x - ox[i], p0y - oy[i], p0z - oz[i]],
                [p1x - ox[i], p1y - oy[i], p1z - oz[i]],
                [p2x - ox[i], p2y - oy[i], p2z - oz[i]],
            ];
            let h = intersect_lane(
                self.sx[i],
                self.sy[i],
                self.sz[i],
                &abc,
                self.t_min[i],
                self.t_max[i],
            );
            (out.t[i], out.u[i], out.v[i]) = (h.t, h.u, h.v);
            (hit[i], exact[i]) = (h.hit, h.exact);
        }
        out.hit = mask_of(&hit);
        out.exact = mask_of(&exact);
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
