//! Diffuse textures: linear RGB texels, bilinear lookup with wrap-around,
//! and the sRGB decoding that turns an image's codes into linear light.

use std::sync::OnceLock;

use glam::{Vec2, Vec3};

use crate::Error;

/// The sRGB electro-optical transfer function: an encoded value in `[0, 1]`
/// to linear light.
#[inline]
pub fn srgb_to_linear(encoded: f32) -> f32 {
    if encoded <= 0.04045 {
        encoded / 12.92
    } else {
        ((encoded + 0.055) / 1.055).powf(2.4)
    }
}

/// Decoding table: the linear value of each 8-bit sRGB code.
fn decode_table() -> &'static [f32; 256] {
    static TABLE: OnceLock<[f32; 256]> = OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

/// An 8-bit sRGB code to linear light (by table).
#[inline]
pub fn srgb8_to_linear(code: u8) -> f32 {
    decode_table()[code as usize]
}

/// An RGB texture in linear light, rows from the top of the image down.
/// Texture coordinates follow the OBJ convention: `(0, 0)` is the
/// bottom-left corner, `(1, 1)` the top-right, and coordinates outside
/// `[0, 1]` wrap around (the texture repeats).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: u32,
    height: u32,
    texels: Vec<Vec3>,
}

impl Texture {
    /// A texture from linear texels, row by row from the top.
    pub fn from_linear(width: u32, height: u32, texels: Vec<Vec3>) -> Result<Texture, Error> {
        if width == 0 || height == 0 || texels.len() != width as usize * height as usize {
            return Err(Error::Geometry(format!(
                "a {width} x {height} texture needs {} texels, got {}",
                width as usize * height as usize,
                texels.len()
            )));
        }
        Ok(Texture {
            width,
            height,
            texels,
        })
    }

    /// A texture from 8-bit sRGB pixels (`3 * width * height` bytes, RGB,
    /// row by row from the top), decoded to linear light.
    pub fn from_srgb8(width: u32, height: u32, rgb: &[u8]) -> Result<Texture, Error> {
        if rgb.len() != 3 * width as usize * height as usize {
            return Err(Error::Geometry(format!(
                "a {width} x {height} RGB texture needs {} bytes, got {}",
                3 * width as usize * height as usize,
                rgb.len()
            )));
        }
        let texels = rgb
            .chunks_exact(3)
            .map(|p| {
                Vec3::new(
                    srgb8_to_linear(p[0]),
                    srgb8_to_linear(p[1]),
                    srgb8_to_linear(p[2]),
                )
            })
            .collect();
        Texture::from_linear(width, height, texels)
    }

    /// Decode an image file (PNG) into a texture.
    #[cfg(feature = "render")]
    pub fn load(path: impl AsRef<std::path::Path>) -> Result<Texture, Error> {
        let path = path.as_ref();
        let io = |source| Error::Io {
            path: path.to_path_buf(),
            source,
        };
        let reader = image::ImageReader::open(path)
            .map_err(io)?
            .with_guessed_format()
            .map_err(io)?;
        let decoded = reader.decode().map_err(|e| match e {
            image::ImageError::IoError(source) => io(source),
            other => Error::Parse {
                path: path.to_path_buf(),
                line: None,
                message: other.to_string(),
            },
        })?;
        let rgb = decoded.to_rgb8();
        Texture::from_srgb8(rgb.width(), rgb.height(), rgb.as_raw())
    }

    /// Width in texels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in texels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The texel at column `x`, row `y` (from the top).
    #[inline]
    pub fn texel(&self, x: u32, y: u32) -> Vec3 {
        self.texels[y as usize * self.width as usize + x as usize]
    }

    /// Bilinear lookup at texture coordinates `uv`, wrapping around at the
    /// edges. Texel centres sit at half-integer positions; a non-finite
    /// coordinate gives the first texel.
    #[inline]
    pub fn sample(&self, uv: Vec2) -> Vec3 {
        if !uv.is_finite() {
            return self.texels[0];
        }
        let (w, h) = (self.width as f32, self.height as f32);
        // Image space: x right, y down, in texels, wrapped to one period.
        let x = (uv.x - uv.x.floor()) * w - 0.5;
        let y = (1.0 - (uv.y - uv.y.floor())) * h - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let wrap = |i: f32, n: u32| (i as i64).rem_euclid(n as i64) as u32;
        let (xa, xb) = (wrap(x0, self.width), wrap(x0 + 1.0, self.width));
        let (ya, yb) = (wrap(y0, self.height), wrap(y0 + 1.0, self.height));
        let top = self.texel(xa, ya).lerp(self.texel(xb, ya), fx);
        let bottom = self.texel(xa, yb).lerp(self.texel(xb, yb), fx);
        top.lerp(bottom, fy)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_wraps() {
        // 2 x 1: black, white.
        let t = Texture::from_linear(2, 1, vec![Vec3::ZERO, Vec3::ONE]).unwrap();
        // At texel centres.
        assert_eq!(t.sample(Vec2::new(0.25, 0.5)), Vec3::ZERO);
        assert_eq!(t.sample(Vec2::new(0.75, 0.5)), Vec3::ONE);
        // Half way between them, and across the wrap-around seam.
        assert_eq!(t.sample(Vec2::new(0.5, 0.5)), Vec3::splat(0.5));
        assert_eq!(t.sample(Vec2::new(0.0, 0.5)), Vec3::splat(0.5));
        assert_eq!(t.sample(Vec2::new(1.25, -3.5)), Vec3::ZERO);
        assert_eq!(t.sample(Vec2::new(f32::NAN, 0.0)), Vec3::ZERO);
        assert!(Texture::from_linear(2, 2, vec![Vec3::ZERO]).is_err());
    }
}
