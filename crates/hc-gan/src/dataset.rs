//! A folder of UV maps as training data.
//!
//! Each file is one map: `.npy` (f32 or f64, `[C, H, W]`, or `[H, W]` for one channel) or a
//! 16-bit PNG (grey, grey+alpha, RGB or RGBA; samples are read as `v / 65535`, the encoding
//! registration writes with its own scale, which the per-channel normalisation absorbs).
//! Maps are normalised per channel, `(x − μ_c) / σ_c`; the statistics are saved beside the
//! run (`normalization.json`) so generated maps map back to displacements.

use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor};
use ndarray::{Array2, Array3};
use rand::Rng;
use rand::rngs::StdRng;

use crate::error::{GanError, Result};
use crate::rng::tensor_from_f64;

/// Per-channel statistics: `normalised = (raw − mean) / std`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalization {
    pub mean: Vec<f64>,
    pub std: Vec<f64>,
}

impl Normalization {
    /// Raw displacements from normalised maps (one map, `[C·H·W]` row-major).
    pub fn denormalize(&self, map: &mut [f64], hw: usize) {
        for (c, chunk) in map.chunks_mut(hw).enumerate() {
            let (m, s) = (self.mean[c % self.mean.len()], self.std[c % self.std.len()]);
            chunk.iter_mut().for_each(|v| *v = *v * s + m);
        }
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| GanError::format(path, e.to_string()))?;
        hc_geom::io::write_atomic(path, text.as_bytes())?;
        Ok(())
    }

    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| GanError::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| GanError::format(path, e.to_string()))
    }
}

/// Normalised maps held in memory, `[N][C·H·W]`.
#[derive(Clone, Debug)]
pub struct MapDataset {
    pub maps: Vec<Vec<f64>>,
    pub channels: usize,
    pub resolution: usize,
    pub normalization: Normalization,
}

fn read_npy(path: &Path) -> Result<(usize, usize, usize, Vec<f64>)> {
    use ndarray_npy::read_npy;
    let as3 = |a: Array3<f64>| {
        let (c, h, w) = a.dim();
        (c, h, w, a.iter().copied().collect::<Vec<f64>>())
    };
    if let Ok(a) = read_npy::<_, Array3<f32>>(path) {
        return Ok(as3(a.mapv(f64::from)));
    }
    if let Ok(a) = read_npy::<_, Array3<f64>>(path) {
        return Ok(as3(a));
    }
    if let Ok(a) = read_npy::<_, Array2<f32>>(path) {
        let (h, w) = a.dim();
        return Ok((1, h, w, a.iter().map(|&v| f64::from(v)).collect()));
    }
    if let Ok(a) = read_npy::<_, Array2<f64>>(path) {
        let (h, w) = a.dim();
        return Ok((1, h, w, a.iter().copied().collect()));
    }
    Err(GanError::format(
        path,
        "expected a float32/float64 .npy array of shape [C, H, W] or [H, W]",
    ))
}

fn read_png16(path: &Path) -> Result<(usize, usize, usize, Vec<f64>)> {
    let img = image::open(path).map_err(|e| GanError::format(path, e.to_string()))?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let (c, data): (usize, Vec<u16>) = match img {
        image::DynamicImage::ImageLuma16(i) => (1, i.into_raw()),
        image::DynamicImage::ImageLumaA16(i) => (2, i.into_raw()),
        image::DynamicImage::ImageRgb16(i) => (3, i.into_raw()),
        image::DynamicImage::ImageRgba16(i) => (4, i.into_raw()),
        _ => {
            return Err(GanError::format(
                path,
                "expected a 16-bit PNG (grey, grey+alpha, RGB or RGBA)",
            ));
        }
    };
    // Interleaved [H, W, C] → planar [C, H, W].
    let mut out = vec![0.0; c * h * w];
    for (i, v) in data.iter().enumerate() {
        let (p, ch) = (i / c, i % c);
        out[ch * h * w + p] = f64::from(*v) / 65535.0;
    }
    Ok((c, h, w, out))
}

/// One map file as `(C, H, W, values)`.
pub fn read_map(path: &Path) -> Result<(usize, usize, usize, Vec<f64>)> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("npy") => read_npy(path),
        Some("png") => read_png16(path),
        _ => Err(GanError::format(path, "not a .npy or .png map")),
    }
}

/// The map files of a folder, sorted by name.
pub fn list_maps(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| GanError::io(dir, e))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| matches!(p.extension().and_then(|e| e.to_str()), Some("npy" | "png")))
        .collect();
    files.sort();
    Ok(files)
}

impl MapDataset {
    /// Normalised maps from raw ones (`[N][C·R·R]`), computing per-channel statistics.
    pub fn from_raw(maps: Vec<Vec<f64>>, channels: usize, resolution: usize) -> Result<Self> {
        let hw = resolution * resolution;
        if maps.is_empty() {
            return Err(GanError::Config("the dataset is empty".into()));
        }
        if let Some(m) = maps.iter().find(|m| m.len() != channels * hw) {
            return Err(GanError::Shape(format!(
                "a map has {} values, expected {channels}×{resolution}×{resolution}",
                m.len()
            )));
        }
        let n = (maps.len() * hw) as f64;
        let mut mean = vec![0.0; channels];
        let mut var = vec![0.0; channels];
        for m in &maps {
            for c in 0..channels {
                mean[c] += m[c * hw..(c + 1) * hw].iter().sum::<f64>() / n;
            }
        }
        for m in &maps {
            for c in 0..channels {
                var[c] += m[c * hw..(c + 1) * hw]
                    .iter()
                    .map(|v| (v - mean[c]).powi(2))
                    .sum::<f64>()
                    / n;
            }
        }
        // A constant channel keeps unit scale instead of dividing by zero.
        let std: Vec<f64> = var
            .iter()
            .map(|v| if v.sqrt() > 1e-12 { v.sqrt() } else { 1.0 })
            .collect();
        let normalization = Normalization { mean, std };
        let maps = maps
            .into_iter()
            .map(|mut m| {
                for c in 0..channels {
                    let (mu, s) = (normalization.mean[c], normalization.std[c]);
                    m[c * hw..(c + 1) * hw]
                        .iter_mut()
                        .for_each(|v| *v = (*v - mu) / s);
                }
                m
            })
            .collect();
        Ok(MapDataset {
            maps,
            channels,
            resolution,
            normalization,
        })
    }

    /// Every map of `dir` (all must share shape; square, power-of-two side).
    pub fn load(dir: &Path) -> Result<Self> {
        let files = list_maps(dir)?;
        let first = files
            .first()
            .ok_or_else(|| GanError::format(dir, "no .npy or .png maps in the folder"))?;
        let (c, h, w, _) = read_map(first)?;
        if h != w || !h.is_power_of_two() {
            return Err(GanError::format(
                first,
                format!("maps must be square with a power-of-two side, got {h}×{w}"),
            ));
        }
        let mut maps = Vec::with_capacity(files.len());
        for f in &files {
            let (c2, h2, w2, v) = read_map(f)?;
            if (c2, h2, w2) != (c, h, w) {
                return Err(GanError::format(
                    f,
                    format!("shape {c2}×{h2}×{w2} differs from {c}×{h}×{w} of the first map"),
                ));
            }
            maps.push(v);
        }
        MapDataset::from_raw(maps, c, h)
    }

    pub fn len(&self) -> usize {
        self.maps.len()
    }

    pub fn is_empty(&self) -> bool {
        self.maps.is_empty()
    }

    /// A random batch (with replacement) `[B, C, R, R]`; with `mirror`, each map is flipped
    /// in x with probability ½ and the `x_channels` change sign (an x offset mirrors to its
    /// negative).
    pub fn batch(
        &self,
        rng: &mut StdRng,
        batch: usize,
        mirror: bool,
        x_channels: &[usize],
        device: &Device,
    ) -> Tensor<4> {
        let (c, r) = (self.channels, self.resolution);
        let mut out = Vec::with_capacity(batch * c * r * r);
        for _ in 0..batch {
            let m = &self.maps[rng.random_range(0..self.maps.len())];
            if mirror && rng.random::<bool>() {
                out.extend(mirror_x(m, c, r, x_channels, &self.normalization));
            } else {
                out.extend_from_slice(m);
            }
        }
        tensor_from_f64(out, [batch, c, r, r], device)
    }
}

/// A normalised map `m` (`[C, R, R]`) flipped along x (the last axis), with the raw values
/// of `x_channels` negated: `raw' = −raw` is `n' = −n − 2μ/σ` in normalised units.
pub fn mirror_x(
    m: &[f64],
    c: usize,
    r: usize,
    x_channels: &[usize],
    norm: &Normalization,
) -> Vec<f64> {
    let mut out = vec![0.0; m.len()];
    for ch in 0..c {
        let (sign, shift) = if x_channels.contains(&ch) {
            (-1.0, -2.0 * norm.mean[ch] / norm.std[ch])
        } else {
            (1.0, 0.0)
        };
        for y in 0..r {
            for x in 0..r {
                out[(ch * r + y) * r + x] = sign * m[(ch * r + y) * r + (r - 1 - x)] + shift;
            }
        }
    }
    out
}
