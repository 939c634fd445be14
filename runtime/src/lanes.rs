//! Four-lane helpers the build passes need and the portable code does not
//! compile to one instruction (Rust's float-to-integer casts saturate, a
//! compare and a select a lane).

/// The lower and upper corner of a triangle's box, each lane the least
/// (greatest) of the three corners' coordinates on its axis; the fourth
/// lane holds no coordinate (`Vec3A` ignores it). Lane by lane the values
/// of `Vec3::min` and `Vec3::max` for finite corners (for a NaN
/// coordinate the lane is one of the operands; the mesh types reject
/// non-finite vertices). On x86_64 the corners are three 16-byte loads
/// inside the triangle's 36 bytes (the last from its byte 20, shuffled
/// down), where widening each `Vec3` takes a shuffle or two.
///
/// ```
/// use glam::Vec3;
/// let t = [Vec3::new(1.0, 5.0, -2.0), Vec3::new(0.0, 6.0, 3.0), Vec3::new(2.0, 4.0, 1.0)];
/// let (lo, hi) = kdray_runtime::triangle_bounds(&t);
/// assert_eq!((Vec3::from(lo), Vec3::from(hi)), (Vec3::new(0.0, 4.0, -2.0), Vec3::new(2.0, 6.0, 3.0)));
/// ```
#[inline(always)]
pub fn triangle_bounds(t: &[glam::Vec3; 3]) -> (glam::Vec3A, glam::Vec3A) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{__m128, _mm_loadu_ps, _mm_max_ps, _mm_min_ps, _mm_shuffle_ps};
        const { assert!(std::mem::size_of::<[glam::Vec3; 3]>() == 36) };
        let p = t.as_ptr().cast::<f32>();
        // SAFETY: `glam::Vec3` is `repr(C)` with three `f32` fields, and
        // arrays have no padding (the size is checked above), so `t` is 9
        // contiguous `f32` and the loads of floats 0..4, 3..7 and 5..9 stay
        // inside it; unaligned loads need no alignment, and SSE2 is in the
        // x86_64 baseline. `Vec3A` is an SSE register on x86_64, so the
        // transmutes are between 16-byte types whose every bit pattern is
        // valid.
        unsafe {
            let a = _mm_loadu_ps(p);
            let b = _mm_loadu_ps(p.add(3));
            let c = _mm_loadu_ps(p.add(5));
            // Floats 6, 7, 8 (the last corner) into lanes 0, 1, 2.
            let c = _mm_shuffle_ps::<0b11_11_10_01>(c, c);
            let lo = _mm_min_ps(_mm_min_ps(a, b), c);
            let hi = _mm_max_ps(_mm_max_ps(a, b), c);
            (
                std::mem::transmute::<__m128, glam::Vec3A>(lo),
                std::mem::transmute::<__m128, glam::Vec3A>(hi),
            )
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let [a, b, c] = t.map(glam::Vec3A::from);
        (a.min(b).min(c), a.max(b).max(c))
    }
}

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

/// One value in eight lanes, laid out as an AVX register is (32-byte
/// aligned): a threshold [`count_sides`] compares eight planes with at once
/// (or four, reading its first half, with SSE2).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(32))]
pub struct Splat8(pub [f32; 8]);

impl Splat8 {
    /// `x` in every lane.
    #[inline(always)]
    pub fn new(x: f32) -> Splat8 {
        Splat8([x; 8])
    }
}

/// For each plane `p` of `planes` (a whole number of eights), over the
/// pairs of `from` and `below` (as far as the shorter goes): how many
/// `from` values it reaches (`p >= from`), into `reached`, and how many
/// `below` values lie above it (`p < below`), into `above`, each count as
/// an `f32` (exact below 2^24). `reached` and `above` are at least as long
/// as `planes`. No value may be NaN.
///
/// Eight planes a compare with AVX2 where the CPU has it (found at run
/// time), four with SSE2 otherwise; each compare reads its threshold from
/// memory and counts by an integer subtract of its all-ones mask, where a
/// portable count takes a compare, a select and a float add on a chain of
/// float adds.
///
/// ```
/// use kdray_runtime::{count_sides, Splat8};
/// let planes = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
/// let (from, below) = ([Splat8::new(1.0), Splat8::new(2.0)], [Splat8::new(3.0), Splat8::new(6.5)]);
/// let (mut reached, mut above) = ([0.0; 8], [0.0; 8]);
/// kdray_runtime::count_sides(&planes, &from, &below, &mut reached, &mut above);
/// assert_eq!(reached, [0.0, 1.0, 2.0, 2.0, 2.0, 2.0, 2.0, 2.0]);
/// assert_eq!(above, [2.0, 2.0, 2.0, 1.0, 1.0, 1.0, 1.0, 0.0]);
/// ```
///
/// # Panics
///
/// If `planes.len()` is not a multiple of 8, or `reached` or `above` is
/// shorter.
#[inline]
pub fn count_sides(
    planes: &[f32],
    from: &[Splat8],
    below: &[Splat8],
    reached: &mut [f32],
    above: &mut [f32],
) {
    assert!(planes.len().is_multiple_of(8));
    let (reached, above) = (&mut reached[..planes.len()], &mut above[..planes.len()]);
    let pairs = from.len().min(below.len());
    let (from, below) = (&from[..pairs], &below[..pairs]);
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (just detected), the one feature
            // `count_sides_avx2` is compiled for.
            unsafe { count_sides_avx2(planes, from, below, reached, above) };
        } else {
            count_sides_sse2(planes, from, below, reached, above);
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    count_sides_portable(planes, from, below, reached, above);
}

/// Call `count` on each pair of `from` and `below` (of one length), four
/// pairs a turn: a quarter of the loop's branches (its exit, at a count
/// that changes from call to call, is mispredicted).
#[inline(always)]
pub(crate) fn for_pairs(
    from: &[Splat8],
    below: &[Splat8],
    mut count: impl FnMut(&Splat8, &Splat8),
) {
    let (from4, below4) = (from.chunks_exact(4), below.chunks_exact(4));
    let (from_rest, below_rest) = (from4.remainder(), below4.remainder());
    for (f, b) in from4.zip(below4) {
        for k in 0..4 {
            count(&f[k], &b[k]);
        }
    }
    for (f, b) in from_rest.iter().zip(below_rest) {
        count(f, b);
    }
}

/// [`count_sides`] plane by plane: the reference, and the count where
/// there is no SSE2.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
fn count_sides_portable(
    planes: &[f32],
    from: &[Splat8],
    below: &[Splat8],
    reached: &mut [f32],
    above: &mut [f32],
) {
    for ((&p, r), a) in planes.iter().zip(reached).zip(above) {
        let (mut left, mut right) = (0u32, 0u32);
        for_pairs(from, below, |f, b| {
            left += u32::from(p >= f.0[0]);
            right += u32::from(p < b.0[0]);
        });
        (*r, *a) = (left as f32, right as f32);
    }
}

/// [`count_sides`] with SSE2: four planes a compare, against the first
/// half of each threshold.
#[cfg(target_arch = "x86_64")]
fn count_sides_sse2(
    planes: &[f32],
    from: &[Splat8],
    below: &[Splat8],
    reached: &mut [f32],
    above: &mut [f32],
) {
    use std::arch::x86_64::{
        __m128, __m128i, _mm_castps_si128, _mm_cmplt_ps, _mm_cmpnlt_ps, _mm_cvtepi32_ps,
        _mm_setzero_si128, _mm_sub_epi32,
    };
    let four = |v: &[f32]| -> __m128 {
        let v: [f32; 4] = v[..4].try_into().expect("four lanes");
        // SAFETY: a transmute between types of 16 bytes whose every bit
        // pattern is valid (four `f32` lanes, an SSE register).
        unsafe { std::mem::transmute::<[f32; 4], __m128>(v) }
    };
    for ((p, r), a) in planes
        .chunks_exact(4)
        .zip(reached.chunks_exact_mut(4))
        .zip(above.chunks_exact_mut(4))
    {
        let p = four(p);
        // SAFETY: the intrinsics need SSE2, which every x86_64 CPU has (it
        // is in the target's baseline features), and they only compute on
        // their operands; the transmute is between types of 16 bytes whose
        // every bit pattern is valid.
        unsafe {
            let (mut left, mut right) = (_mm_setzero_si128(), _mm_setzero_si128());
            for_pairs(from, below, |f, b| {
                // A true lane is all ones, -1: subtracting it counts it.
                // `!(p < f)` is `p >= f` without NaN, and reads `f` from
                // memory.
                let reaches = _mm_cmpnlt_ps(p, four(&f.0));
                let under = _mm_cmplt_ps(p, four(&b.0));
                left = _mm_sub_epi32(left, _mm_castps_si128(reaches));
                right = _mm_sub_epi32(right, _mm_castps_si128(under));
            });
            let floats = |c: __m128i| std::mem::transmute::<__m128, [f32; 4]>(_mm_cvtepi32_ps(c));
            r.copy_from_slice(&floats(left));
            a.copy_from_slice(&floats(right));
        }
    }
}

/// [`count_sides`] with AVX2: eight planes a compare.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn count_sides_avx2(
    planes: &[f32],
    from: &[Splat8],
    below: &[Splat8],
    reached: &mut [f32],
    above: &mut [f32],
) {
    use std::arch::x86_64::{
        __m256, __m256i, _mm256_castps_si256, _mm256_cmp_ps, _mm256_cvtepi32_ps,
        _mm256_setzero_si256, _mm256_sub_epi32, _CMP_GE_OQ, _CMP_LT_OQ,
    };
    let lanes = |v: &[f32]| {
        let v: [f32; 8] = v.try_into().expect("eight lanes");
        // SAFETY: a transmute between types of 32 bytes whose every bit
        // pattern is valid (eight `f32` lanes, an AVX register).
        unsafe { std::mem::transmute::<[f32; 8], __m256>(v) }
    };
    // SAFETY: as above; `Splat8` is `repr(C)` over `[f32; 8]`.
    let splat = |s: &Splat8| unsafe { std::mem::transmute::<Splat8, __m256>(*s) };
    // SAFETY: as above.
    let floats =
        |c: __m256i| unsafe { std::mem::transmute::<__m256, [f32; 8]>(_mm256_cvtepi32_ps(c)) };
    for ((p, r), a) in planes
        .chunks_exact(8)
        .zip(reached.chunks_exact_mut(8))
        .zip(above.chunks_exact_mut(8))
    {
        let p = lanes(p);
        let (mut left, mut right) = (_mm256_setzero_si256(), _mm256_setzero_si256());
        for_pairs(from, below, |f, b| {
            // A true lane is all ones, -1: subtracting it counts it.
            let reaches = _mm256_cmp_ps::<_CMP_GE_OQ>(p, splat(f));
            let under = _mm256_cmp_ps::<_CMP_LT_OQ>(p, splat(b));
            left = _mm256_sub_epi32(left, _mm256_castps_si256(reaches));
            right = _mm256_sub_epi32(right, _mm256_castps_si256(under));
        });
        r.copy_from_slice(&floats(left));
        a.copy_from_slice(&floats(right));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A triangle's box is the corners' least and greatest coordinates,
    /// axis by axis, whichever corner holds them (the loads reach each
    /// float of the 36 bytes and no other).
    #[test]
    fn triangle_bounds_are_the_corners_bounds() {
        use glam::Vec3;
        let vals = [-3.0f32, 0.0, 1.5, 2.0e30, -7.0e-40];
        for k in 0..vals.len().pow(3) * 9 {
            let mut v = [0.0f32; 9];
            for (i, x) in v.iter_mut().enumerate() {
                *x = vals[(k / (i + 1) + i * 7 + k % (i + 2)) % vals.len()];
            }
            let t = [
                Vec3::new(v[0], v[1], v[2]),
                Vec3::new(v[3], v[4], v[5]),
                Vec3::new(v[6], v[7], v[8]),
            ];
            let (lo, hi) = triangle_bounds(&t);
            assert_eq!(Vec3::from(lo), t[0].min(t[1]).min(t[2]), "{t:?}");
            assert_eq!(Vec3::from(hi), t[0].max(t[1]).max(t[2]), "{t:?}");
        }
    }

    /// The count of [`count_sides`] (with AVX2 where there is some) and
    /// the SSE2 count are the count plane by plane: on thresholds equal to
    /// the planes, one float off, infinite, and of every sign.
    #[test]
    fn side_counts_are_plane_by_plane_counts() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            // A few values only, so that equal lanes are common.
            [-2.0, -0.0, 0.0, 1.0, 1.0f32.next_up(), 3.5, f32::INFINITY][(seed % 7) as usize]
        };
        for n in [0, 1, 3, 5, 31, 64, 65, 130] {
            let planes: Vec<f32> = (0..8 * (1 + n % 5)).map(|_| next()).collect();
            let from: Vec<Splat8> = (0..n).map(|_| Splat8::new(next())).collect();
            let below: Vec<Splat8> = (0..n + 2).map(|_| Splat8::new(next())).collect();
            let want = |cmp: fn(f32, f32) -> bool, t: &[Splat8]| -> Vec<f32> {
                planes
                    .iter()
                    .map(|&p| t[..n].iter().filter(|s| cmp(p, s.0[0])).count() as f32)
                    .collect()
            };
            let (reached_want, above_want) =
                (want(|p, f| p >= f, &from), want(|p, b| p < b, &below));
            let (mut reached, mut above) = (vec![9.0; planes.len()], vec![9.0; planes.len()]);
            count_sides(&planes, &from, &below, &mut reached, &mut above);
            assert_eq!((&reached, &above), (&reached_want, &above_want), "{n}");
            count_sides_portable(&planes, &from[..n], &below[..n], &mut reached, &mut above);
            assert_eq!(
                (&reached, &above),
                (&reached_want, &above_want),
                "{n} portable"
            );
            #[cfg(target_arch = "x86_64")]
            {
                count_sides_sse2(&planes, &from[..n], &below[..n], &mut reached, &mut above);
                assert_eq!((&reached, &above), (&reached_want, &above_want), "{n} SSE2");
            }
        }
    }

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
