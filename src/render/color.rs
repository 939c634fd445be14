//! sRGB transfer functions: linear light in, 8-bit sRGB out, and back.
//!
//! Shading happens in linear light; textures are decoded from sRGB when
//! they are loaded (the decoding lives with [`Texture`]) and frames are
//! encoded to sRGB when they are stored.
//!
//! ```
//! use kdray::render::color::{linear_to_srgb8, srgb8_to_linear};
//! for code in [0, 1, 128, 255] {
//!     assert_eq!(linear_to_srgb8(srgb8_to_linear(code)), code);
//! }
//! ```

use std::sync::OnceLock;

use glam::Vec3;

pub use crate::scene::texture::{srgb8_to_linear, srgb_to_linear};
#[cfg(doc)]
use crate::scene::Texture;

/// Linear light in `[0, 1]` to an encoded sRGB value in `[0, 1]`.
#[inline]
pub fn linear_to_srgb(linear: f32) -> f32 {
    if linear <= 0.003_130_8 {
        linear * 12.92
    } else {
        1.055 * linear.powf(1.0 / 2.4) - 0.055
    }
}

/// The tables of the 8-bit encoding.
struct Encoder {
    /// `thresholds[i]` is the linear value where the encoded code goes from
    /// `i` to `i + 1` (the decoded midpoint of the two codes).
    thresholds: [f32; 255],
    /// The code of the start of each bucket (and of 1.0, last).
    codes: [u8; BUCKETS + 1],
}

/// Buckets of the encoding's first guess: `[0, 1]` cut into this many,
/// each narrower than the closest two thresholds (`1 / 255 / 12.92`, on
/// the curve's linear start; the gaps widen from there), so a bucket holds
/// at most one threshold.
const BUCKETS: usize = 4096;

fn encoder() -> &'static Encoder {
    static TABLES: OnceLock<Encoder> = OnceLock::new();
    TABLES.get_or_init(|| {
        let thresholds: [f32; 255] =
            std::array::from_fn(|i| srgb_to_linear((i as f32 + 0.5) / 255.0));
        let codes = std::array::from_fn(|k| {
            let x = k as f32 / BUCKETS as f32;
            thresholds.partition_point(|&t| t < x) as u8
        });
        Encoder { thresholds, codes }
    })
}

impl Encoder {
    /// See [`linear_to_srgb8`].
    #[inline(always)]
    fn encode(&self, linear: f32) -> u8 {
        if linear.is_nan() || linear <= 0.0 {
            return 0;
        }
        if linear >= 1.0 {
            return 255;
        }
        // `linear * BUCKETS` is exact (a power of two), so this is the
        // bucket that holds `linear`.
        let bucket = ((linear * BUCKETS as f32) as usize).min(BUCKETS - 1);
        let code = self.codes[bucket] as usize;
        // The bucket starts at or below `linear`, so its code is at most the
        // answer, and one more when the bucket's one threshold (if any) is
        // below `linear`.
        let up = code < 255 && self.thresholds[code] < linear;
        (code + up as usize) as u8
    }
}

/// Linear light to the nearest 8-bit sRGB code, clamping to `[0, 1]` (NaN
/// gives 0). Exact (the code whose interval holds the value, by the code
/// boundaries), and without `powf`: a table gives the code at the start of
/// the value's bucket, and one comparison with the next boundary finishes.
#[inline]
pub fn linear_to_srgb8(linear: f32) -> u8 {
    encoder().encode(linear)
}

/// A linear colour to 8-bit sRGB, channel by channel ([`linear_to_srgb8`]).
#[inline]
pub fn encode_rgb8(linear: Vec3) -> [u8; 3] {
    let e = encoder();
    [e.encode(linear.x), e.encode(linear.y), e.encode(linear.z)]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one comparison after the table is the full search: every bucket
    /// holds at most one threshold, and the code is the number of
    /// thresholds below the value, at and around every threshold and at
    /// every 997th float in `(0, 1)`.
    #[test]
    fn one_step_after_the_table_is_exact() {
        let e = encoder();
        for k in 0..BUCKETS {
            let (lo, hi) = (k as f32 / BUCKETS as f32, (k + 1) as f32 / BUCKETS as f32);
            let inside = e.thresholds.iter().filter(|&&t| lo <= t && t < hi).count();
            assert!(inside <= 1, "bucket {k} holds {inside} thresholds");
        }
        let search = |x: f32| e.thresholds.partition_point(|&t| t < x) as u8;
        let mut values: Vec<f32> = e
            .thresholds
            .iter()
            .flat_map(|&t| [t.next_down(), t, t.next_up()])
            .collect();
        values.extend((1..1.0f32.to_bits()).step_by(997).map(f32::from_bits));
        for x in values {
            assert_eq!(e.encode(x), search(x), "{x}");
        }
    }

    #[test]
    fn table_encoding_matches_the_formula() {
        for i in 0..=4096 {
            let x = i as f32 / 4096.0;
            let want = (linear_to_srgb(x) * 255.0).round() as i32;
            let got = linear_to_srgb8(x) as i32;
            assert!((want - got).abs() <= 1, "{x}: {want} vs {got}");
        }
        assert_eq!(linear_to_srgb8(-1.0), 0);
        assert_eq!(linear_to_srgb8(f32::NAN), 0);
        assert_eq!(linear_to_srgb8(2.0), 255);
        for code in 0..=255u8 {
            assert_eq!(linear_to_srgb8(srgb8_to_linear(code)), code);
        }
        // The fast path agrees with a search over all code boundaries.
        let thresholds = &encoder().thresholds;
        for i in 0..=100_000 {
            let x = i as f32 / 100_000.0;
            let want = thresholds.partition_point(|&t| t < x) as u8;
            assert_eq!(linear_to_srgb8(x), want, "{x}");
        }
    }
}
