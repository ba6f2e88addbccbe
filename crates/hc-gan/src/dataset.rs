//! A folder of UV maps as training data.
//!
//! Each file is one map, read by [`hc_geom::uv::read_map`] in working units
//! ([`WORKING_UNITS`]): `.npy` (f32 or f64, `[C, H, W]`, or `[H, W]` for one channel) as
//! stored, or a 16-bit PNG (grey, grey+alpha, RGB or RGBA) in the official ±20 encoding,
//! `s/65535·40 − 20`. Every command that reads maps (training, `invert`, `sample --nearest`)
//! goes through that one reader, so they agree on units.
//! Maps are normalised per channel, `(x − μ_c) / σ_c`; the statistics are saved beside the
//! run (`normalization.json`) so generated maps map back to displacements.

use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor};
use hc_geom::uv::WORKING_UNITS;
use rand::Rng;
use rand::rngs::StdRng;

use crate::error::{GanError, Result};
use crate::rng::tensor_from_f64;

/// Per-channel statistics of a map dataset: `normalised = (raw − mean) / std`. Valid by
/// construction ([`Normalization::new`], [`Normalization::load`]): one finite mean and one
/// finite positive std per channel.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Normalization {
    mean: Vec<f64>,
    std: Vec<f64>,
}

/// The smallest standard deviation a channel is divided by: below it (a constant channel, or
/// statistics from a hostile file) normalised values would overflow the f32 tensors.
pub const MIN_STD: f64 = 1e-12;

impl Normalization {
    /// Statistics of `mean.len()` channels, validated: as many stds as means, at least one
    /// channel, every mean finite, every std finite and at least [`MIN_STD`].
    pub fn new(mean: Vec<f64>, std: Vec<f64>) -> Result<Self> {
        if mean.is_empty() {
            return Err(GanError::Data(
                "normalisation statistics have no channel".into(),
            ));
        }
        if mean.len() != std.len() {
            return Err(GanError::Data(format!(
                "normalisation statistics have {} means and {} stds",
                mean.len(),
                std.len()
            )));
        }
        if let Some(c) = mean.iter().position(|m| !m.is_finite()) {
            return Err(GanError::Data(format!(
                "normalisation mean of channel {c} is {}",
                mean[c]
            )));
        }
        if let Some(c) = std.iter().position(|s| !(s.is_finite() && *s >= MIN_STD)) {
            return Err(GanError::Data(format!(
                "normalisation std of channel {c} is {:e}, must be finite and at least {MIN_STD:e}",
                std[c]
            )));
        }
        Ok(Normalization { mean, std })
    }

    /// The identity statistics of `channels` channels (mean 0, std 1).
    pub fn identity(channels: usize) -> Result<Self> {
        Normalization::new(vec![0.0; channels], vec![1.0; channels])
    }

    pub fn channels(&self) -> usize {
        self.mean.len()
    }

    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    pub fn std(&self) -> &[f64] {
        &self.std
    }

    /// An error unless these statistics have exactly `channels` channels.
    pub fn check_channels(&self, channels: usize) -> Result<()> {
        if self.channels() == channels {
            Ok(())
        } else {
            Err(GanError::Data(format!(
                "normalisation statistics have {} channels, the maps {channels}",
                self.channels()
            )))
        }
    }

    /// Raw displacements from normalised maps (one map, `[C·H·W]` row-major, `C` = the
    /// statistics' channels). Errors when the map is not `C` planes of `hw` values.
    pub fn denormalize(&self, map: &mut [f64], hw: usize) -> Result<()> {
        self.check_planes(map.len(), hw)?;
        for (c, chunk) in map.chunks_mut(hw).enumerate() {
            let (m, s) = (self.mean[c], self.std[c]);
            chunk.iter_mut().for_each(|v| *v = *v * s + m);
        }
        Ok(())
    }

    /// Normalised maps from raw ones, the inverse of [`Normalization::denormalize`].
    pub fn normalize(&self, map: &mut [f64], hw: usize) -> Result<()> {
        self.check_planes(map.len(), hw)?;
        for (c, chunk) in map.chunks_mut(hw).enumerate() {
            let (m, s) = (self.mean[c], self.std[c]);
            chunk.iter_mut().for_each(|v| *v = (*v - m) / s);
        }
        Ok(())
    }

    fn check_planes(&self, len: usize, hw: usize) -> Result<()> {
        if hw == 0 || len != self.channels() * hw {
            return Err(GanError::Shape(format!(
                "a map of {len} values is not {} channels of {hw} texels",
                self.channels()
            )));
        }
        Ok(())
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self)
            .map_err(|e| GanError::format(path, e.to_string()))?;
        hc_geom::io::write_atomic(path, text.as_bytes())?;
        Ok(())
    }

    /// Read and validate `normalization.json` ([`Normalization::new`]); errors name the file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|e| GanError::io(path, e))?;
        let raw: Normalization =
            serde_json::from_str(&text).map_err(|e| GanError::format(path, e.to_string()))?;
        Normalization::new(raw.mean, raw.std).map_err(|e| GanError::format(path, e.to_string()))
    }

    /// [`Normalization::load`], then [`Normalization::check_channels`]: the statistics of a
    /// run whose generator makes `channels` channels.
    pub fn load_for(path: &Path, channels: usize) -> Result<Self> {
        let n = Normalization::load(path)?;
        n.check_channels(channels)
            .map_err(|e| GanError::format(path, e.to_string()))?;
        Ok(n)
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

/// The map files of a folder, sorted by name.
pub fn list_maps(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| GanError::io(dir, e))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| hc_geom::uv::is_map_file(p))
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
        // One NaN would turn every statistic, and so every normalised map, into NaN.
        for (i, m) in maps.iter().enumerate() {
            if let Some(j) = m.iter().position(|v| !v.is_finite()) {
                return Err(GanError::Data(format!("map {i}: value {j} is {}", m[j])));
            }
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
            .map(|v| if v.sqrt() >= MIN_STD { v.sqrt() } else { 1.0 })
            .collect();
        let normalization = Normalization::new(mean, std)?;
        let maps = maps
            .into_iter()
            .map(|mut m| normalization.normalize(&mut m, hw).map(|()| m))
            .collect::<Result<Vec<_>>>()?;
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
        let m = hc_geom::uv::read_map(first, WORKING_UNITS)?;
        let (c, h, w) = (m.channels(), m.height(), m.width());
        if h != w || !h.is_power_of_two() {
            return Err(GanError::format(
                first,
                format!("maps must be square with a power-of-two side, got {h}×{w}"),
            ));
        }
        let mut maps = Vec::with_capacity(files.len());
        for f in &files {
            let m = hc_geom::uv::read_map(f, WORKING_UNITS)?;
            let (c2, h2, w2) = (m.channels(), m.height(), m.width());
            if (c2, h2, w2) != (c, h, w) {
                return Err(GanError::format(
                    f,
                    format!("shape {c2}×{h2}×{w2} differs from {c}×{h}×{w} of the first map"),
                ));
            }
            maps.push(m.to_f64());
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

#[cfg(test)]
mod tests {
    use super::*;

    fn message<T: std::fmt::Debug>(r: Result<T>) -> String {
        r.unwrap_err().to_string()
    }

    #[test]
    fn statistics_are_validated_where_made_and_where_loaded() {
        assert!(message(Normalization::new(vec![], vec![])).contains("no channel"));
        assert!(message(Normalization::new(vec![0.0; 3], vec![1.0; 2])).contains("3 means and 2"));
        let e = message(Normalization::new(vec![0.0, f64::NAN], vec![1.0; 2]));
        assert!(e.contains("mean of channel 1 is NaN"), "{e}");
        let e = message(Normalization::new(vec![0.0; 2], vec![1.0, 0.0]));
        assert!(e.contains("std of channel 1 is 0"), "{e}");
        let e = message(Normalization::new(vec![0.0; 2], vec![-2.0, 1.0]));
        assert!(e.contains("std of channel 0 is -2"), "{e}");
        // A subnormal std would overflow every normalised value.
        let e = message(Normalization::new(vec![0.0; 2], vec![1.0, 1e-300]));
        assert!(e.contains("std of channel 1 is 1e-300"), "{e}");
        assert!(Normalization::new(vec![0.0], vec![MIN_STD]).is_ok());

        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            p
        };
        let empty = write("empty.json", r#"{"mean": [], "std": []}"#);
        let e = message(Normalization::load(&empty));
        assert!(e.contains("empty.json") && e.contains("no channel"), "{e}");
        let short = write("short.json", r#"{"mean": [0.0, 1.0], "std": [1.0]}"#);
        assert!(message(Normalization::load(&short)).contains("short.json"));
        let zero = write("zero.json", r#"{"mean": [0.0], "std": [0.0]}"#);
        assert!(message(Normalization::load(&zero)).contains("zero.json"));
        let two = write("two.json", r#"{"mean": [0.0, 1.0], "std": [1.0, 2.0]}"#);
        assert_eq!(Normalization::load(&two).unwrap().channels(), 2);
        // A run whose generator makes 6 channels does not take 2-channel statistics.
        let e = message(Normalization::load_for(&two, 6));
        assert!(
            e.contains("two.json") && e.contains("2 channels, the maps 6"),
            "{e}"
        );
        // Nor is a map of another channel count denormalised by wrapping around.
        let n = Normalization::load_for(&two, 2).unwrap();
        let mut six = vec![0.0; 6 * 4];
        assert!(message(n.denormalize(&mut six, 4)).contains("not 2 channels of 4"));
        let mut two_maps = vec![0.0; 2 * 4];
        n.denormalize(&mut two_maps, 4).unwrap();
        assert_eq!(two_maps[4..], [1.0; 4]);
    }

    #[test]
    fn from_raw_refuses_non_finite_maps() {
        let good = vec![1.0; 2 * 4];
        let mut nan = good.clone();
        nan[5] = f64::NAN;
        let e = message(MapDataset::from_raw(vec![good.clone(), nan], 2, 2));
        assert!(e.contains("map 1: value 5 is NaN"), "{e}");
        let mut inf = good.clone();
        inf[0] = f64::NEG_INFINITY;
        let e = message(MapDataset::from_raw(vec![inf, good.clone()], 2, 2));
        assert!(e.contains("map 0: value 0 is -inf"), "{e}");
        assert!(MapDataset::from_raw(vec![good.clone(), good], 2, 2).is_ok());
    }

    #[test]
    fn load_names_the_file_with_a_non_finite_value() {
        let dir = tempfile::tempdir().unwrap();
        let a =
            ndarray::ArrayD::from_shape_vec(vec![1, 2, 2], vec![0.0f32, 1.0, 2.0, 3.0]).unwrap();
        hc_geom::io::write_npy(dir.path().join("a.npy"), &a).unwrap();
        let b = ndarray::ArrayD::from_shape_vec(vec![1, 2, 2], vec![0.0f32, f32::NAN, 2.0, 3.0])
            .unwrap();
        hc_geom::io::write_npy(dir.path().join("b.npy"), &b).unwrap();
        let e = message(MapDataset::load(dir.path()));
        assert!(e.contains("b.npy") && e.contains("not finite"), "{e}");
    }
}
