//! UV maps `[C, H, W]` and their files: float `.npy`, 16-bit PNG with the official
//! encoding, and the official 6-channel training layout.

use std::path::Path;

use ndarray::{ArrayD, IxDyn};

use crate::error::{GeomError, Result};
use crate::io::{Image, read_npy_f32, read_png, write_npy, write_png};

/// The official 16-bit encoding covers `[−PNG_RANGE, PNG_RANGE]` working units.
pub const PNG_RANGE: f32 = 20.0;

/// `units_per_value` of maps whose values already are working units (training samples, the
/// GAN's data and everything it generates): a PNG sample `s` reads as `s/65535·40 − 20`.
pub const WORKING_UNITS: f32 = 1.0;

/// A `[C, H, W]` map, row-major (channel, then row from the top, then column). The shape is
/// validated once, by [`UvMap::new`]; the fields are private so that it stays so. Values
/// may be non-finite (a target map marks unobserved texels that way); readers that need
/// finite values check them ([`read_map`]).
#[derive(Clone, Debug, PartialEq)]
pub struct UvMap {
    channels: usize,
    height: usize,
    width: usize,
    /// `[C·H·W]` values.
    data: Vec<f32>,
}

impl UvMap {
    /// A map, validated: non-zero sizes, `data.len() == C·H·W`.
    pub fn new(channels: usize, height: usize, width: usize, data: Vec<f32>) -> Result<UvMap> {
        if channels == 0 || height == 0 || width == 0 {
            return Err(GeomError::InvalidArgument(format!(
                "map shape [{channels}, {height}, {width}] is empty"
            )));
        }
        if data.len() != channels * height * width {
            return Err(GeomError::ShapeMismatch(format!(
                "map shape [{channels}, {height}, {width}] needs {} values, has {}",
                channels * height * width,
                data.len()
            )));
        }
        Ok(UvMap {
            channels,
            height,
            width,
            data,
        })
    }

    /// A map from f64 values (the GAN's host-side precision), validated like [`UvMap::new`].
    pub fn from_f64(channels: usize, height: usize, width: usize, data: &[f64]) -> Result<UvMap> {
        UvMap::new(
            channels,
            height,
            width,
            data.iter().map(|&v| v as f32).collect(),
        )
    }

    /// A map of zeros.
    pub fn zeros(channels: usize, height: usize, width: usize) -> Result<UvMap> {
        UvMap::new(
            channels,
            height,
            width,
            vec![0.0; channels * height * width],
        )
    }

    pub fn channels(&self) -> usize {
        self.channels
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn width(&self) -> usize {
        self.width
    }

    /// `[C, H, W]`.
    pub fn shape(&self) -> [usize; 3] {
        [self.channels, self.height, self.width]
    }

    /// `[C·H·W]` values, row-major.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The values, mutable in place (the shape cannot change through a slice).
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// The values, giving up the map.
    pub fn into_data(self) -> Vec<f32> {
        self.data
    }

    /// The values as f64, row-major.
    pub fn to_f64(&self) -> Vec<f64> {
        self.data.iter().map(|&v| f64::from(v)).collect()
    }

    /// Every value multiplied by `factor` (a change of units).
    pub fn scaled(mut self, factor: f32) -> UvMap {
        self.data.iter_mut().for_each(|v| *v *= factor);
        self
    }

    /// Value at channel `c`, row `y`, column `x` (panics out of range, like slice indexing).
    pub fn at(&self, c: usize, y: usize, x: usize) -> f32 {
        self.data[(c * self.height + y) * self.width + x]
    }

    /// `[H·W]` plane of channel `c`.
    pub fn plane(&self, c: usize) -> &[f32] {
        let n = self.height * self.width;
        &self.data[c * n..(c + 1) * n]
    }

    /// `[H·W]` plane of channel `c`, mutable.
    pub fn plane_mut(&mut self, c: usize) -> &mut [f32] {
        let n = self.height * self.width;
        &mut self.data[c * n..(c + 1) * n]
    }

    /// The index of the first non-finite value, if any.
    pub fn first_non_finite(&self) -> Option<usize> {
        self.data.iter().position(|v| !v.is_finite())
    }
}

/// A float32 or float64 `.npy` of shape `[C, H, W]` (or `[H, W]`, one channel).
fn read_map_npy(path: &Path) -> Result<UvMap> {
    let a = read_npy_f32(path)?;
    let s = a.shape().to_vec();
    let (c, h, w) = match s.as_slice() {
        [h, w] => (1, *h, *w),
        [c, h, w] => (*c, *h, *w),
        _ => {
            return Err(GeomError::format(
                path,
                format!("a UV map must have shape [C, H, W] or [H, W], found {s:?}"),
            ));
        }
    };
    UvMap::new(c, h, w, a.iter().copied().collect()).map_err(|e| e.in_file(path))
}

/// The official 16-bit encoding of a map with 1–4 channels: `x · units_per_value` working
/// units, clipped to `±PNG_RANGE`, stored as `round((x + 20)/40 · 65535)`. For FLAME metres
/// `units_per_value` is 120 (the working scale); for maps in working units it is
/// [`WORKING_UNITS`].
pub fn encode_png16(map: &UvMap, units_per_value: f32) -> Result<Image> {
    check_units(units_per_value)?;
    if !(1..=4).contains(&map.channels) {
        return Err(GeomError::InvalidArgument(format!(
            "a PNG holds 1 to 4 channels, the map has {} (split it first)",
            map.channels
        )));
    }
    if let Some(i) = map.first_non_finite() {
        return Err(GeomError::InvalidArgument(format!(
            "value {i} of the map is not finite; the 16-bit encoding has no hole value"
        )));
    }
    let n = map.height * map.width;
    let mut data = vec![0u16; n * map.channels];
    for c in 0..map.channels {
        for (i, &v) in map.plane(c).iter().enumerate() {
            let x = (v * units_per_value).clamp(-PNG_RANGE, PNG_RANGE);
            data[i * map.channels + c] =
                ((x + PNG_RANGE) / (2.0 * PNG_RANGE) * 65535.0).round() as u16;
        }
    }
    Image::new(
        map.width as u32,
        map.height as u32,
        map.channels as u8,
        16,
        data,
    )
}

/// Inverse of [`encode_png16`]: `(s / 65535 · 40 − 20) / units_per_value`. 8-bit images
/// are refused (the encoding needs 16 bits).
pub fn decode_png16(image: &Image, units_per_value: f32) -> Result<UvMap> {
    check_units(units_per_value)?;
    if image.bit_depth != 16 {
        return Err(GeomError::InvalidArgument(format!(
            "a {}-bit PNG; maps are stored as 16-bit PNGs",
            image.bit_depth
        )));
    }
    let (c, h, w) = (
        image.channels as usize,
        image.height as usize,
        image.width as usize,
    );
    let mut data = vec![0.0f32; c * h * w];
    for (i, px) in image.data.chunks_exact(c).enumerate() {
        for (k, &s) in px.iter().enumerate() {
            // In f64: `s/65535·40` in f32 is off by up to ~2e-6 working units.
            let working =
                f64::from(s) / 65535.0 * 2.0 * f64::from(PNG_RANGE) - f64::from(PNG_RANGE);
            data[k * h * w + i] = (working / f64::from(units_per_value)) as f32;
        }
    }
    UvMap::new(c, h, w, data)
}

fn check_units(units_per_value: f32) -> Result<()> {
    if units_per_value.is_finite() && units_per_value > 0.0 {
        Ok(())
    } else {
        Err(GeomError::InvalidArgument(format!(
            "working units per map value must be positive, got {units_per_value}"
        )))
    }
}

enum MapFile {
    Npy,
    Png,
}

fn map_file(path: &Path) -> Result<MapFile> {
    match path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .as_deref()
    {
        Some("npy") => Ok(MapFile::Npy),
        Some("png") => Ok(MapFile::Png),
        _ => Err(GeomError::format(
            path,
            "unknown map extension; expected .npy or .png",
        )),
    }
}

/// Whether `path` names a map file [`read_map`] reads (`.npy` or `.png`, any case).
pub fn is_map_file(path: impl AsRef<Path>) -> bool {
    map_file(path.as_ref()).is_ok()
}

/// Read a map by extension, in one set of units for both formats: `.npy` (float32/64
/// `[C, H, W]` or `[H, W]`) holds the values as they are; `.png` holds the official 16-bit
/// encoding of working units, decoded to `working / units_per_value` ([`decode_png16`]).
/// [`WORKING_UNITS`] for maps in working units, the working scale (120) for FLAME metres.
/// Non-finite values are refused, naming the file; see [`read_map_with_holes`].
pub fn read_map(path: impl AsRef<Path>, units_per_value: f32) -> Result<UvMap> {
    let path = path.as_ref();
    let map = read_map_with_holes(path, units_per_value)?;
    if let Some(i) = map.first_non_finite() {
        return Err(GeomError::format(path, format!("value {i} is not finite")));
    }
    Ok(map)
}

/// [`read_map`] that keeps non-finite `.npy` values: a target map marks its unobserved
/// texels with NaN.
pub fn read_map_with_holes(path: impl AsRef<Path>, units_per_value: f32) -> Result<UvMap> {
    let path = path.as_ref();
    match map_file(path)? {
        MapFile::Npy => read_map_npy(path),
        MapFile::Png => {
            decode_png16(&read_png(path)?, units_per_value).map_err(|e| e.in_file(path))
        }
    }
}

/// Write a map by extension, the inverse of [`read_map`]: `.npy` float32 `[C, H, W]` as the
/// values are; `.png` the official 16-bit encoding of `value · units_per_value` working
/// units (1–4 channels, clipped to ±20). Atomic.
pub fn write_map(path: impl AsRef<Path>, map: &UvMap, units_per_value: f32) -> Result<()> {
    let path = path.as_ref();
    match map_file(path)? {
        MapFile::Npy => {
            let a = ArrayD::from_shape_vec(IxDyn(&map.shape()), map.data.clone())
                .map_err(|e| GeomError::InvalidArgument(format!("map shape: {e}")))?;
            write_npy(path, &a)
        }
        MapFile::Png => write_png(
            path,
            &encode_png16(map, units_per_value).map_err(|e| e.in_file(path))?,
        ),
    }
}

/// Split a `[C, H, 2W]` map into its left and right halves stacked as channels:
/// `[2C, H, W]` with channels `0..C` the left half (HeadCraft: face) and `C..2C` the right
/// half (scalp). Exact; [`join_halves`] inverts it.
pub fn split_halves(map: &UvMap) -> Result<UvMap> {
    if map.width % 2 != 0 {
        return Err(GeomError::InvalidArgument(format!(
            "cannot split a map of odd width {}",
            map.width
        )));
    }
    let (c, h, w2) = (map.channels, map.height, map.width / 2);
    let mut data = Vec::with_capacity(map.data.len());
    for half in 0..2 {
        for ch in 0..c {
            for y in 0..h {
                let row = &map.plane(ch)[y * map.width..(y + 1) * map.width];
                data.extend_from_slice(&row[half * w2..(half + 1) * w2]);
            }
        }
    }
    UvMap::new(2 * c, h, w2, data)
}

/// Inverse of [`split_halves`]: `[2C, H, W]` → `[C, H, 2W]`.
pub fn join_halves(map: &UvMap) -> Result<UvMap> {
    if map.channels % 2 != 0 {
        return Err(GeomError::InvalidArgument(format!(
            "cannot join halves of a map with an odd number of channels ({})",
            map.channels
        )));
    }
    let (c, h, w) = (map.channels / 2, map.height, map.width);
    let mut data = Vec::with_capacity(map.data.len());
    for ch in 0..c {
        for y in 0..h {
            for half in 0..2 {
                let p = map.plane(half * c + ch);
                data.extend_from_slice(&p[y * w..(y + 1) * w]);
            }
        }
    }
    UvMap::new(c, h, 2 * w, data)
}

/// Resize every channel to `height × width`: area averaging when both factors are integer
/// reductions (what `cv2.INTER_AREA` does), bilinear with texel-centre alignment
/// (`align_corners = False`, edges clamped) otherwise.
pub fn resize(map: &UvMap, height: usize, width: usize) -> Result<UvMap> {
    if height == 0 || width == 0 {
        return Err(GeomError::InvalidArgument(format!(
            "resize to {height}x{width}"
        )));
    }
    let (h, w) = (map.height, map.width);
    let mut data = Vec::with_capacity(map.channels * height * width);
    let area = h % height == 0 && w % width == 0;
    for c in 0..map.channels {
        let p = map.plane(c);
        for y in 0..height {
            for x in 0..width {
                let v = if area {
                    let (fy, fx) = (h / height, w / width);
                    let mut s = 0.0f64;
                    for yy in y * fy..(y + 1) * fy {
                        for xx in x * fx..(x + 1) * fx {
                            s += p[yy * w + xx] as f64;
                        }
                    }
                    (s / (fy * fx) as f64) as f32
                } else {
                    let sy = ((y as f32 + 0.5) * h as f32 / height as f32 - 0.5).max(0.0);
                    let sx = ((x as f32 + 0.5) * w as f32 / width as f32 - 0.5).max(0.0);
                    let (y0, x0) = (sy.floor() as usize, sx.floor() as usize);
                    let (y0, x0) = (y0.min(h - 1), x0.min(w - 1));
                    let (y1, x1) = ((y0 + 1).min(h - 1), (x0 + 1).min(w - 1));
                    let (ty, tx) = (sy - y0 as f32, sx - x0 as f32);
                    let top = p[y0 * w + x0] * (1.0 - tx) + p[y0 * w + x1] * tx;
                    let bot = p[y1 * w + x0] * (1.0 - tx) + p[y1 * w + x1] * tx;
                    top * (1.0 - ty) + bot * ty
                };
                data.push(v);
            }
        }
    }
    UvMap::new(map.channels, height, width, data)
}

/// The official training sample: a `[C, R, R]` map resized to `size` rows × `2·size`
/// columns, then split into left (face) and right (scalp) halves: `[2C, size, size]`
/// (HeadCraft: `[3, 1024, 1024]` → `[6, 256, 256]`).
pub fn to_training_sample(map: &UvMap, size: usize) -> Result<UvMap> {
    split_halves(&resize(map, size, 2 * size)?)
}

/// Back from a training sample `[2C, S, S]` to one `[C, R, R]` map: halves side by side,
/// then resized to `res × res`.
pub fn from_training_sample(sample: &UvMap, res: usize) -> Result<UvMap> {
    resize(&join_halves(sample)?, res, res)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(c: usize, h: usize, w: usize) -> UvMap {
        UvMap::new(
            c,
            h,
            w,
            (0..c * h * w).map(|i| i as f32 * 0.25 - 3.0).collect(),
        )
        .unwrap()
    }

    #[test]
    fn halves_round_trip_exactly() {
        let m = ramp(3, 4, 8);
        let s = split_halves(&m).unwrap();
        assert_eq!(s.shape(), [6, 4, 4]);
        assert_eq!(s.at(0, 1, 2), m.at(0, 1, 2));
        assert_eq!(s.at(3, 1, 2), m.at(0, 1, 6));
        assert_eq!(s.at(5, 3, 0), m.at(2, 3, 4));
        assert_eq!(join_halves(&s).unwrap(), m);
        assert!(split_halves(&ramp(1, 2, 3)).is_err());
        assert!(join_halves(&ramp(3, 2, 2)).is_err());
    }

    #[test]
    fn training_sample_shapes_and_area_resize() {
        let m = ramp(3, 16, 16);
        let t = to_training_sample(&m, 4).unwrap();
        assert_eq!(t.shape(), [6, 4, 4]);
        // Area average of rows 0..4, columns 0..2 of channel 0.
        let mr = &m;
        let want: f32 = (0..4)
            .flat_map(|y| (0..2).map(move |x| mr.at(0, y, x)))
            .sum::<f32>()
            / 8.0;
        assert!((t.at(0, 0, 0) - want).abs() < 1e-5);
        assert_eq!(from_training_sample(&t, 16).unwrap().shape(), [3, 16, 16]);
        // A constant map survives bilinear up-sampling exactly.
        let k = UvMap::new(1, 3, 5, vec![2.5; 15]).unwrap();
        assert!(resize(&k, 7, 11).unwrap().data().iter().all(|&v| v == 2.5));
    }

    #[test]
    fn png16_encoding_matches_the_official_formula_and_clips() {
        let m = UvMap::new(3, 1, 2, vec![0.0, 0.1, -1.0, 1.0, 0.05, -0.05]).unwrap();
        let img = encode_png16(&m, 120.0).unwrap();
        // Texel 0: (0, −1, 0.05) m → (0, −120 → −20, 6) working units.
        assert_eq!(img.data[0], 32768);
        assert_eq!(img.data[1], 0);
        assert_eq!(
            img.data[2],
            ((6.0f32 + 20.0) / 40.0 * 65535.0).round() as u16
        );
        let back = decode_png16(&img, 120.0).unwrap();
        assert!((back.at(2, 0, 0) - 0.05).abs() < 40.0 / 65535.0 / 120.0);
        assert!((back.at(1, 0, 0) + 20.0 / 120.0).abs() < 1e-6, "clipped");
        assert!(encode_png16(&ramp(6, 1, 1), 1.0).is_err());
    }
}
