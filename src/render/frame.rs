//! A rendered frame: 8-bit sRGB pixels, the frame's ray counts and time.

use std::time::Duration;

/// How many rays of each kind a frame traced, and how much other work it
/// did: what tests look at to see that a scene's unneeded work was skipped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RayCounts {
    /// Camera rays (one per pixel).
    pub primary: u64,
    /// Rays from hit points toward lights.
    pub shadow: u64,
    /// Mirror reflection rays.
    pub reflection: u64,
    /// Bilinear texture lookups.
    pub texture_lookups: u64,
    /// Rays of packets that were traced alone because their direction
    /// disagreed with the rest of the packet (0 with single-ray tracing).
    pub single_lanes: u64,
}

impl RayCounts {
    /// All rays traced: primary, shadow and reflection.
    pub fn rays(&self) -> u64 {
        self.primary + self.shadow + self.reflection
    }
}

impl std::ops::AddAssign for RayCounts {
    fn add_assign(&mut self, o: RayCounts) {
        self.primary += o.primary;
        self.shadow += o.shadow;
        self.reflection += o.reflection;
        self.texture_lookups += o.texture_lookups;
        self.single_lanes += o.single_lanes;
    }
}

/// A rendered image in 8-bit sRGB, rows from the top, with what it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) pixels: Vec<[u8; 3]>,
    /// The rays and lookups of this frame.
    pub counts: RayCounts,
    /// Wall-clock time of the render (tiles only, not the tree build).
    pub render_time: Duration,
}

impl Frame {
    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The pixels, row by row from the top.
    pub fn pixels(&self) -> &[[u8; 3]] {
        &self.pixels
    }

    /// The pixel at column `x`, row `y` (from the top).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 3] {
        self.pixels[y as usize * self.width as usize + x as usize]
    }

    /// The pixels as packed RGB bytes.
    pub fn to_rgb_bytes(&self) -> Vec<u8> {
        self.pixels.iter().flatten().copied().collect()
    }

    /// Rays per second over the render, in millions.
    pub fn mrays_per_second(&self) -> f64 {
        self.counts.rays() as f64 / self.render_time.as_secs_f64().max(1e-9) / 1e6
    }

    /// Write the frame as a PNG file.
    #[cfg(feature = "render")]
    pub fn save_png(&self, path: impl AsRef<std::path::Path>) -> Result<(), crate::Error> {
        use image::ImageEncoder;
        let path = path.as_ref();
        let io = |source| crate::Error::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = std::fs::File::create(path).map_err(io)?;
        let mut out = std::io::BufWriter::new(file);
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(
                &self.to_rgb_bytes(),
                self.width,
                self.height,
                image::ExtendedColorType::Rgb8,
            )
            .map_err(|e| match e {
                image::ImageError::IoError(source) => io(source),
                other => io(std::io::Error::other(other.to_string())),
            })?;
        std::io::Write::flush(&mut out).map_err(io)
    }
}
