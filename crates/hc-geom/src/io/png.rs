//! PNG images (masks, displacement maps) through the `image` crate, with decoder limits.

use std::path::Path;

use image::codecs::png::PngEncoder;
use image::{DynamicImage, ExtendedColorType, ImageEncoder, ImageFormat, ImageReader, Limits};

use crate::error::{GeomError, Result};

/// Largest width or height [`read_png`] accepts.
pub const MAX_PNG_SIDE: u32 = 16384;
/// Largest decoded size (bytes) [`read_png`] accepts: a guard against decompression bombs.
pub const MAX_PNG_BYTES: u64 = 1 << 30;

/// A decoded image: `height` rows of `width` pixels of `channels` interleaved samples
/// (1 gray, 2 gray+alpha, 3 RGB, 4 RGBA), row 0 at the top. Samples are stored as u16 at
/// their file depth: `0..=255` for 8-bit, `0..=65535` for 16-bit.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub channels: u8,
    /// 8 or 16.
    pub bit_depth: u8,
    /// `[height][width][channels]`, row-major.
    pub data: Vec<u16>,
}

impl Image {
    /// An image, validated: non-zero size, 1–4 channels, depth 8 or 16, `data` of length
    /// `width·height·channels` with every sample below `2^bit_depth`.
    pub fn new(
        width: u32,
        height: u32,
        channels: u8,
        bit_depth: u8,
        data: Vec<u16>,
    ) -> Result<Image> {
        let image = Image {
            width,
            height,
            channels,
            bit_depth,
            data,
        };
        image.validate().map_err(GeomError::InvalidArgument)?;
        Ok(image)
    }

    fn validate(&self) -> std::result::Result<(), String> {
        if self.width == 0 || self.height == 0 {
            return Err(format!(
                "image size {}x{} is empty",
                self.width, self.height
            ));
        }
        if !(1..=4).contains(&self.channels) {
            return Err(format!("{} channels; expected 1 to 4", self.channels));
        }
        if self.bit_depth != 8 && self.bit_depth != 16 {
            return Err(format!("bit depth {}; expected 8 or 16", self.bit_depth));
        }
        let n = self.width as u64 * self.height as u64 * self.channels as u64;
        if self.data.len() as u64 != n {
            return Err(format!(
                "{}x{}x{} image needs {n} samples, has {}",
                self.width,
                self.height,
                self.channels,
                self.data.len()
            ));
        }
        if self.bit_depth == 8
            && let Some(i) = self.data.iter().position(|&s| s > 255)
        {
            return Err(format!(
                "8-bit image has sample {i} = {} > 255",
                self.data[i]
            ));
        }
        Ok(())
    }

    /// Largest sample value, `2^bit_depth − 1`.
    pub fn max_value(&self) -> u16 {
        if self.bit_depth == 16 { u16::MAX } else { 255 }
    }

    /// Sample `(x, y, c)` (column, row from the top, channel) scaled to `[0, 1]`
    /// (`s / max_value`); `None` out of bounds.
    pub fn sample_f32(&self, x: u32, y: u32, c: u8) -> Option<f32> {
        if x >= self.width || y >= self.height || c >= self.channels {
            return None;
        }
        let i = (y as usize * self.width as usize + x as usize) * self.channels as usize;
        Some(*self.data.get(i + c as usize)? as f32 / self.max_value() as f32)
    }

    /// Channel `c` of every pixel scaled to `[0, 1]`, `[height][width]` row-major.
    pub fn channel_f32(&self, c: u8) -> Result<Vec<f32>> {
        if c >= self.channels {
            return Err(GeomError::InvalidArgument(format!(
                "channel {c} of a {}-channel image",
                self.channels
            )));
        }
        let max = self.max_value() as f32;
        Ok(self
            .data
            .iter()
            .skip(c as usize)
            .step_by(self.channels as usize)
            .map(|&s| s as f32 / max)
            .collect())
    }
}

/// Read a PNG of any colour type: palette and sub-byte grey are expanded to 8-bit, 16-bit
/// files stay 16-bit. Sizes over [`MAX_PNG_SIDE`] or decoded data over [`MAX_PNG_BYTES`]
/// are refused before decoding.
pub fn read_png(path: impl AsRef<Path>) -> Result<Image> {
    let path = path.as_ref();
    let file = std::fs::File::open(path).map_err(|e| GeomError::io(path, e))?;
    let mut reader = ImageReader::with_format(std::io::BufReader::new(file), ImageFormat::Png);
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_PNG_SIDE);
    limits.max_image_height = Some(MAX_PNG_SIDE);
    limits.max_alloc = Some(MAX_PNG_BYTES);
    reader.limits(limits);
    let img = reader
        .decode()
        .map_err(|e| GeomError::format(path, format!("cannot decode PNG: {e}")))?;
    let (width, height) = (img.width(), img.height());
    let widen = |v: Vec<u8>| v.into_iter().map(u16::from).collect::<Vec<u16>>();
    let (channels, bit_depth, data) = match img {
        DynamicImage::ImageLuma8(b) => (1, 8, widen(b.into_raw())),
        DynamicImage::ImageLumaA8(b) => (2, 8, widen(b.into_raw())),
        DynamicImage::ImageRgb8(b) => (3, 8, widen(b.into_raw())),
        DynamicImage::ImageRgba8(b) => (4, 8, widen(b.into_raw())),
        DynamicImage::ImageLuma16(b) => (1, 16, b.into_raw()),
        DynamicImage::ImageLumaA16(b) => (2, 16, b.into_raw()),
        DynamicImage::ImageRgb16(b) => (3, 16, b.into_raw()),
        DynamicImage::ImageRgba16(b) => (4, 16, b.into_raw()),
        other => {
            return Err(GeomError::format(
                path,
                format!("unsupported PNG colour type {:?}", other.color()),
            ));
        }
    };
    Image::new(width, height, channels, bit_depth, data).map_err(|e| e.in_file(path))
}

/// Write `image` as PNG (8 or 16 bit, 1–4 channels). Atomic.
pub fn write_png(path: impl AsRef<Path>, image: &Image) -> Result<()> {
    let path = path.as_ref();
    image
        .validate()
        .map_err(|r| GeomError::InvalidArgument(format!("{}: {r}", path.display())))?;
    use ExtendedColorType::*;
    let color = match (image.channels, image.bit_depth) {
        (1, 8) => L8,
        (2, 8) => La8,
        (3, 8) => Rgb8,
        (4, 8) => Rgba8,
        (1, _) => L16,
        (2, _) => La16,
        (3, _) => Rgb16,
        _ => Rgba16,
    };
    // The encoder takes bytes: one per 8-bit sample, native-endian pairs for 16-bit.
    let bytes: Vec<u8> = if image.bit_depth == 8 {
        image.data.iter().map(|&s| s as u8).collect()
    } else {
        image.data.iter().flat_map(|s| s.to_ne_bytes()).collect()
    };
    let mut out = Vec::new();
    PngEncoder::new(&mut out)
        .write_image(&bytes, image.width, image.height, color)
        .map_err(|e| GeomError::format(path, format!("cannot encode PNG: {e}")))?;
    super::write_atomic(path, &out)
}
