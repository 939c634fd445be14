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

/// [`truncate4`] with each lane then multiplied by `2^SHIFT` (shifted left,
/// wrapping), in two SSE2 instructions on x86_64: the index of the first of
/// `2^SHIFT` counters a lane's bin has, say. The same lanes as
/// `truncate4(v).map(|x| x << SHIFT)`.
///
/// ```
/// let slots = kdray_runtime::truncate4_shl::<3>([0.0, 3.99, 31.5, 7.0]);
/// assert_eq!(slots, [0, 24, 248, 56]);
/// ```
#[inline(always)]
pub fn truncate4_shl<const SHIFT: i32>(v: [f32; 4]) -> [u32; 4] {
    const { assert!(0 <= SHIFT && SHIFT < 32) };
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__m128, __m128i, _mm_cvttps_epi32, _mm_slli_epi32};
        // SAFETY: as in `truncate4`: SSE2 is in the x86_64 baseline, the
        // intrinsics only compute on their operands, and the transmutes are
        // between 16-byte types whose every bit pattern is valid.
        unsafe {
            let x: __m128 = std::mem::transmute::<[f32; 4], __m128>(v);
            let t = _mm_slli_epi32::<SHIFT>(_mm_cvttps_epi32(x));
            std::mem::transmute::<__m128i, [u32; 4]>(t)
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        truncate4(v).map(|x| x << SHIFT)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shifted truncation is the truncation, shifted: on whole and
    /// fractional lanes across the range the binning passes use.
    #[test]
    fn shifted_truncation_is_truncation_shifted() {
        for i in 0..4096u32 {
            let v = [
                i as f32 * 0.37,
                i as f32,
                (i % 33) as f32 + 0.999,
                4095.5 - i as f32,
            ];
            let want = truncate4(v);
            assert_eq!(truncate4_shl::<0>(v), want);
            assert_eq!(truncate4_shl::<3>(v), want.map(|x| x << 3));
            assert_eq!(truncate4_shl::<5>(v), want.map(|x| x << 5));
            assert_eq!(want, v.map(|x| x as u32));
        }
    }
}
