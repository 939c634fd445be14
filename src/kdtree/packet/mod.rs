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
//!   single ray does, and converts hits back with the same function (the
//!   packet forms its lanes' canonical rays all at once where the
//!   branch-free `CanonicalRay::fast` applies, the same bits);
//! - the root interval, the crossing tolerance and every plane crossing are
//!   computed with the same operations; child intervals are narrowed by
//!   the same selects (`narrow_t0` and `narrow_t1` in traverse.rs), and a
//!   NaN crossing keeps the whole interval, as in single-ray traversal;
//! - a lane visits a child exactly when the single ray would, and in the
//!   same front-to-back order: the packet's lanes share the sign of every
//!   direction component, so "near" is the same child for all of them;
//! - a lane is culled at a node when its `t0` exceeds the cull bound of its
//!   own best hit (`CanonicalRay::last_at_most`), the single ray's rule, and
//!   since a lane only tests triangles in the cells it visits, its best hit
//!   at each node is the single ray's;
//! - the triangle test is the watertight test of
//!   [`intersect_triangle`](crate::geometry::intersect_triangle) on all lanes at once (the lanes share its axis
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
//! # Layout
//!
//! This file holds the entry points and the kernel choice; `setup.rs`
//! forms a packet (which lanes agree, each lane's ray prepared),
//! `walk.rs` walks the tree (the stack, the step of an inner node for all
//! lanes, the hand-off of a lone lane), and `lanes.rs` works on all lanes
//! at once (lane masks, the triangle test).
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

// Unsafe here: the AVX2 variants are `unsafe fn`s (target features), the
// packet stack reads only slots it wrote (`Stack::pop`, walk.rs), and the
// lane masks call SSE intrinsics (lanes.rs).
#![allow(unsafe_code)]
// Lane loops index several arrays by lane: that is the structure-of-arrays
// form the vectoriser wants.
#![allow(clippy::needless_range_loop)]

use super::KdTree;
use crate::geometry::{Hit, Ray};
use setup::Packet;

mod lanes;
mod setup;
#[cfg(test)]
mod tests;
mod walk;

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
        let mut p = Packet::EMPTY;
        let (packed, single) = self.split_packet(rays, mask, &mut p);
        out.single = single;
        for_each_lane(single as u32, |i| out.hits[i] = self.intersect(&rays[i]));
        if packed {
            self.intersect_lanes(&p, &mut out.hits);
        }
        out
    }

    /// The any-hit kernel, inlined into each instruction-set variant.
    #[inline(always)]
    fn occluded_packet_in(&self, rays: &[Ray; N], mask: LaneMask) -> PacketOcclusion {
        let mut p = Packet::EMPTY;
        let (packed, single) = self.split_packet(rays, mask, &mut p);
        let mut occluded = 0u32;
        for_each_lane(single as u32, |i| {
            occluded |= (self.occluded(&rays[i]) as u32) << i;
        });
        if packed {
            occluded |= self.occluded_lanes(&p);
        }
        PacketOcclusion {
            occluded: occluded as LaneMask,
            single,
        }
    }
}
