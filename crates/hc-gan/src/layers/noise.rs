//! Per-pixel noise inputs with a learned per-layer strength (Karras et al. 2019, §2).

use burn::tensor::{Device, Tensor};
use rand::rngs::StdRng;

use crate::rng::normal_tensor;

/// Which noise the synthesis layers add.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseMode {
    /// Fresh `N(0, 1)` noise per sample and call (training).
    #[default]
    Random,
    /// Each layer's fixed noise buffer (reproducible generation).
    Const,
    /// No noise.
    None,
}

/// Random noise for a batch: `[B, 1, R, R]`.
pub fn random_noise(rng: &mut StdRng, batch: usize, res: usize, device: &Device) -> Tensor<4> {
    normal_tensor(rng, [batch, 1, res, res], device)
}
