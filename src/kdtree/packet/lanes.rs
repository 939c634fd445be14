//! Work on all lanes at once: lane masks and the triangle test.

use glam::Vec3;

use super::setup::Packet;
use super::walk::Best;
use super::{for_each_lane, Lanes, N};
use crate::geometry::{axes4, intersect_triangle, lane_edges, LaneEdges, TriangleHit};
use crate::kdtree::KdTree;

/// The bit mask of the lanes where `f(lane)` holds.
#[inline(always)]
pub(super) fn mask_where(f: impl Fn(usize) -> bool) -> u32 {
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
pub(super) fn mask_le(a: &Lanes, b: &Lanes) -> u32 {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_cmple_ps, _mm_loadu_ps, _mm_movemask_ps};
        let mut m = 0u32;
        for (k, (a, b)) in a.chunks_exact(4).zip(b.chunks_exact(4)).enumerate() {
            // SAFETY: SSE is part of the x86-64 baseline, so every CPU this
            // code runs on has it; each load reads four `f32`s from a chunk
            // of exactly four (`chunks_exact`), unaligned loads allowed.
            m |= unsafe {
                let va = _mm_loadu_ps(a.as_ptr());
                let vb = _mm_loadu_ps(b.as_ptr());
                _mm_movemask_ps(_mm_cmple_ps(va, vb)) as u32
            } << (4 * k);
        }
        m
    }
    #[cfg(not(target_arch = "x86_64"))]
    mask_where(|i| a[i] <= b[i])
}

/// The bit mask of the lanes that are true: `mask_where` as one byte
/// compare and gather (see [`mask_le`]).
#[inline(always)]
pub(super) fn mask_of(b: &[bool; N]) -> u32 {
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

impl KdTree {
    /// Tests triangle `prim` against the lanes of `m` and keeps each lane's
    /// nearest hit (ties to the smaller index, as `Hit::is_before`).
    #[inline(always)]
    pub(super) fn closest_in_triangle(&self, p: &Packet, prim: u32, m: u32, best: &mut Best) {
        let Some(lanes) = p.triangle_lanes(self.triangles[prim as usize], m) else {
            return;
        };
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
            let [a, b, c] = self.triangles[prim as usize];
            let (t_min, t_max) = (p.t_min[i], p.t_max[i]);
            if let Some(h) = intersect_triangle(&p.shear(i), a, b, c, t_min, t_max) {
                best.keep_closer(p, i, prim, h);
            }
        });
    }

    /// The lanes of `m` that hit triangle `prim` anywhere in their interval.
    #[inline(always)]
    pub(super) fn any_in_triangle(&self, p: &Packet, prim: u32, m: u32) -> u32 {
        let Some(lanes) = p.triangle_lanes(self.triangles[prim as usize], m) else {
            return 0;
        };
        let mut hit = m & lanes.hit;
        for_each_lane(m & lanes.exact, |i| {
            let [a, b, c] = self.triangles[prim as usize];
            let (t_min, t_max) = (p.t_min[i], p.t_max[i]);
            if intersect_triangle(&p.shear(i), a, b, c, t_min, t_max).is_some() {
                hit |= 1 << i;
            }
        });
        hit
    }
}

/// The watertight test of one triangle on all lanes.
#[repr(C, align(32))]
pub(super) struct TriangleLanes {
    pub(super) t: Lanes,
    pub(super) u: Lanes,
    pub(super) v: Lanes,
    /// Lanes with a hit in `(t_min, t_max)` decided in `f32`.
    pub(super) hit: u32,
    /// Lanes the `f32` test cannot decide: to redo in scalar code
    /// (`hit` is clear for them).
    pub(super) exact: u32,
}

impl Packet {
    /// The watertight test (`intersect_triangle`) of one triangle on every
    /// lane, in the same operations and order as the scalar test; `None`
    /// when no lane of `m` may hit (every lane a certain miss, the common
    /// case: then no distance is measured and no result is filled in).
    ///
    /// When the lanes of `m` all lie in one half of the packet, only that
    /// half is tested (one 8-wide pass with AVX2, not two): on the standard
    /// view that holds for 29% of the bunny's triangle tests and 46% of
    /// bunny-1M's. The other half's results stay clear, and callers read
    /// them through `m`.
    #[inline(always)]
    pub(super) fn triangle_lanes(&self, tri: [Vec3; 3], m: u32) -> Option<TriangleLanes> {
        const LOW: u32 = (1 << (N / 2)) - 1;
        if m & !LOW == 0 {
            self.triangle_lanes_in::<0, { N / 2 }>(tri, m)
        } else if m & LOW == 0 {
            self.triangle_lanes_in::<{ N / 2 }, N>(tri, m)
        } else {
            self.triangle_lanes_in::<0, N>(tri, m)
        }
    }

    /// [`Packet::triangle_lanes`] on lanes `LO..HI` only.
    #[inline(always)]
    fn triangle_lanes_in<const LO: usize, const HI: usize>(
        &self,
        [p0, p1, p2]: [Vec3; 3],
        m: u32,
    ) -> Option<TriangleLanes> {
        // Indexed loads (`& 3` is a no-op that drops the bounds check; see
        // `axes4`), not `Vec3`'s index, a branch on the axis.
        let [kx, ky, kz] = self.k.map(|k| k & 3);
        let [p0, p1, p2] = [p0, p1, p2].map(axes4);
        let (p0x, p0y, p0z) = (p0[kx], p0[ky], p0[kz]);
        let (p1x, p1y, p1z) = (p1[kx], p1[ky], p1[kz]);
        let (p2x, p2y, p2z) = (p2[kx], p2[ky], p2[kz]);
        let [ox, oy, oz] = &self.org_k;
        let abc = |i: usize| {
            [
                [p0x - ox[i], p0y - oy[i], p0z - oz[i]],
                [p1x - ox[i], p1y - oy[i], p1z - oz[i]],
                [p2x - ox[i], p2y - oy[i], p2z - oz[i]],
            ]
        };
        // The edge functions first: when no lane of `m` may hit, the
        // distances are not measured.
        // (The relative vertices are recomputed below rather than kept:
        // nine subtractions a lane against 36 floats stored and loaded.
        // Filling the arrays with `array::from_fn` measured slower.)
        let mut edges = [LaneEdges::NONE; N];
        let mut may_hit = [false; N];
        for i in LO..HI {
            edges[i] = lane_edges(self.sx[i], self.sy[i], &abc(i));
            may_hit[i] = edges[i].may_hit();
        }
        if m & mask_of(&may_hit) == 0 {
            return None;
        }
        let mut out = TriangleLanes {
            hit: 0,
            exact: 0,
            t: [0.0; N],
            u: [0.0; N],
            v: [0.0; N],
        };
        let mut hit = [false; N];
        let mut exact = [false; N];
        for i in LO..HI {
            let h = edges[i].finish(self.sz[i], &abc(i), self.t_min[i], self.t_max[i]);
            (out.t[i], out.u[i], out.v[i]) = (h.t, h.u, h.v);
            (hit[i], exact[i]) = (h.hit, h.exact);
        }
        out.hit = mask_of(&hit);
        out.exact = mask_of(&exact);
        Some(out)
    }
}
