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

/// Encoding table: `THRESHOLDS[i]` is the linear value where the encoded
/// code goes from `i` to `i + 1` (the decoded midpoint of the two codes).
fn encode_thresholds() -> &'static [f32; 255] {
    static TABLE: OnceLock<[f32; 255]> = OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| srgb_to_linear((i as f32 + 0.5) / 255.0)))
}

/// Buckets of the encoding's first guess: `[0, 1]` cut into this many.
const BUCKETS: usize = 4096;

/// The code of the start of each bucket (and of 1.0, last).
fn bucket_codes() -> &'static [u8; BUCKETS + 1] {
    static TABLE: OnceLock<[u8; BUCKETS + 1]> = OnceLock::new();
    TABLE.get_or_init(|| {
        let thresholds = encode_thresholds();
        std::array::from_fn(|k| {
            let x = k as f32 / BUCKETS as f32;
            thresholds.partition_point(|&t| t < x) as u8
        })
    })
}

/// Linear light to the nearest 8-bit sRGB code, clamping to `[0, 1]` (NaN
/// gives 0). Exact (the code whose interval holds the value, by the code
/// boundaries), and without `powf`: a table gives the code at the start of
/// the value's bucket, and a step or two over the boundaries finishes.
#[inline]
pub fn linear_to_srgb8(linear: f32) -> u8 {
    if linear.is_nan() || linear <= 0.0 {
        return 0;
    }
    if linear >= 1.0 {
        return 255;
    }
    let thresholds = encode_thresholds();
    let bucket = ((linear * BUCKETS as f32) as usize).min(BUCKETS - 1);
    let mut code = bucket_codes()[bucket] as usize;
    // The bucket starts at or below `linear`, so its code is at most the
    // answer; walk up over the boundaries below `linear`.
    while code < 255 && thresholds[code] < linear {
        code += 1;
    }
    code as u8
}

/// A linear RGB colour to 8-bit sRGB.
#[inline]
pub fn encode_rgb8(linear: Vec3) -> [u8; 3] {
    [
        linear_to_srgb8(linear.x),
        linear_to_srgb8(linear.y),
        linear_to_srgb8(linear.z),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let thresholds = encode_thresholds();
        for i in 0..=100_000 {
            let x = i as f32 / 100_000.0;
            let want = thresholds.partition_point(|&t| t < x) as u8;
            assert_eq!(linear_to_srgb8(x), want, "{x}");
        }
    }
}
