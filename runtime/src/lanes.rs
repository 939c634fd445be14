//! Four-lane helpers the build passes need and the portable code does not
//! compile to one instruction (Rust's float-to-integer casts saturate, a
//! compare and a select a lane).

/// Each lane of `v` truncated toward zero, for lanes in `[0, 2^31)`: the
/// cast `x as u32` of each, in one SSE2 instruction on x86_64. A lane
/// outside that range (negative, NaN, too large) gives an unspecified
/// value, never undefined behaviour; the binning pass clamps its lanes
/// into range first.
///
/// ```
/// let bins = kdray_runtime::truncate4([0.0, 3.99, 31.5, 7.0]);
/// assert_eq!(bins, [0, 3, 31, 7]);
/// ```
#[inline(always)]
pub fn truncate4(v: [f32; 4]) -> [u32; 4] {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__m128, __m128i, _mm_cvttps_epi32};
        // SAFETY: `_mm_cvttps_epi32` needs SSE2, which every x86_64 CPU has
        // (it is in the target's baseline features), and it only computes
        // on its operand. The transmutes are between types of 16 bytes
        // whose every bit pattern is valid (four `f32` or `u32` lanes, an
        // SSE register).
        unsafe {
            let x: __m128 = std::mem::transmute::<[f32; 4], __m128>(v);
            std::mem::transmute::<__m128i, [u32; 4]>(_mm_cvttps_epi32(x))
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        v.map(|x| x as u32)
    }
}
