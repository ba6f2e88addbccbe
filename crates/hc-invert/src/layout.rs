//! Graph versions of the map-format conversions the 3D route needs: de-normalisation with
//! the run's statistics and the 6-channel training layout back to one map over the UV
//! square (the tensor twin of [`hc_geom::uv::join_halves`]).

use burn::tensor::Tensor;
use hc_gan::dataset::Normalization;
use hc_gan::rng::tensor_from_f64;

use crate::error::{Result, invalid};

/// `x · σ_c + μ_c` per channel, as [`Normalization::denormalize`] does. `x`:
/// `[B, C, H, W]` → same; errors unless the statistics have `C` channels.
pub fn denormalize(x: Tensor<4>, norm: &Normalization) -> Result<Tensor<4>> {
    let [_, c, _, _] = x.dims();
    if norm.channels() != c {
        return invalid(format!(
            "normalisation statistics have {} channels, the maps {c}",
            norm.channels()
        ));
    }
    let dev = x.device();
    let dtype = x.dtype();
    let s = tensor_from_f64(norm.std().to_vec(), [1, c, 1, 1], &dev).cast(dtype);
    let m = tensor_from_f64(norm.mean().to_vec(), [1, c, 1, 1], &dev).cast(dtype);
    Ok(x * s + m)
}

/// The training sample's halves side by side: `[B, 2C, S, S]` → `[B, C, S, 2S]`, channels
/// `0..C` (face) on the left (`u < ½`), `C..2C` (scalp) on the right; exact and linear.
pub fn join_halves(sample: Tensor<4>) -> Result<Tensor<4>> {
    let [_, c2, _, _] = sample.dims();
    if c2 % 2 != 0 {
        return invalid(format!(
            "cannot join halves of a map with an odd number of channels ({c2})"
        ));
    }
    let c = c2 / 2;
    Ok(Tensor::cat(
        vec![sample.clone().narrow(1, 0, c), sample.narrow(1, c, c)],
        3,
    ))
}

/// How a generated sample becomes a map over the full UV square.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MapLayout {
    /// The generator's `[C, R, R]` output covers the UV square as is.
    Square,
    /// HeadCraft's training sample `[2C, S, S]`: halves side by side, `[C, S, 2S]`.
    Halves,
}

impl MapLayout {
    /// `Halves` for 6 channels (the HeadCraft layout), `Square` otherwise.
    pub fn for_channels(channels: usize) -> Self {
        if channels == 6 {
            MapLayout::Halves
        } else {
            MapLayout::Square
        }
    }

    /// De-normalise, then assemble: `[B, C_g, R, R]` → `[B, C, H, W]` displacement map.
    pub fn to_uv_map(self, generated: Tensor<4>, norm: &Normalization) -> Result<Tensor<4>> {
        let raw = denormalize(generated, norm)?;
        match self {
            MapLayout::Square => Ok(raw),
            MapLayout::Halves => join_halves(raw),
        }
    }
}
