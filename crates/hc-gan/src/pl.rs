//! Path-length regularisation (Karras et al. 2020, §3.2, Eq. 4 and App. B):
//! `E_{w,y} (‖J_wᵀ y‖₂ − a)²`, `y ~ N(0, I) / √(HW)`, `a` a running mean of the lengths
//! (decay 0.01). As in the reference, the length of a sample is
//! `√(mean_k ‖∂⟨G(ws), y⟩/∂ws_k‖²)` over its `num_ws` style inputs.
//!
//! burn's high-level autodiff is first order only, so `J_wᵀ y` is not taken from a backward
//! pass: [`SynthesisNetwork::ws_vjp`] builds it as its own graph of first-order operations
//! (transposed modulated convolutions, the demodulation's derivative, leaky-ReLU and clamp
//! masks, the affine layers' transposes) — the technique the discriminator uses for R1. An
//! ordinary backward of the penalty then gives its exact θ-gradient, with the masks held
//! constant as in PyTorch's double backward, both for the synthesis weights and, through
//! `ws`, for the mapping network.
//!
//! (A central difference in `w` along `J_wᵀ y` was tried first: its θ-gradient picks up
//! `1/h`-sized terms whenever a leaky-ReLU kink lies within `±h`, measured as 10–100 %
//! errors on a 4-channel 8² generator at `h ≥ 1e-4`; the hand-written VJP has none.)

use burn::tensor::Tensor;
use rand::rngs::StdRng;

use crate::error::Result;
use crate::layers::NoiseMode;
use crate::rng::to_f64_vec;
use crate::synthesis::SynthesisNetwork;

/// Result of [`path_length_penalty`].
pub struct PathLength {
    /// `mean_n (ℓₙ − a)²`, `[1]`, tracked (differentiable w.r.t. θ and `ws`).
    pub penalty: Tensor<1>,
    /// Per-sample lengths `ℓₙ`.
    pub lengths: Vec<f64>,
    /// The running mean `a` after this batch: `a + decay (mean ℓ − a)`.
    pub pl_mean: f64,
}

/// `J_wsᵀ y` of the synthesis network at `ws`, differentiable: `[B, K, w_dim]`.
///
/// `ws`: `[B, K, w_dim]`, `y`: `[B, C, R, R]`; `rng` supplies the noise inputs for
/// [`NoiseMode::Random`].
pub fn path_jacobian_transpose(
    synthesis: &SynthesisNetwork,
    ws: Tensor<3>,
    y: Tensor<4>,
    noise: NoiseMode,
    rng: &mut StdRng,
) -> Tensor<3> {
    let (_, tape) = synthesis.forward_with_tape(ws, noise, rng);
    synthesis.ws_vjp(&tape, y)
}

/// Per-sample path lengths `√(mean_k ‖g_k‖²)` of `g = J_wsᵀ y` (`[B, K, D]`) → `[B]`.
pub fn path_lengths(g: Tensor<3>) -> Tensor<1> {
    let [b, _, _] = g.dims();
    g.square().sum_dim(2).mean_dim(1).sqrt().reshape([b])
}

/// Path-length penalty of `synthesis` at `ws` (tracked, e.g. from the mapping network) with
/// projection images `y` (`[B, C, R, R]`, already divided by `√(HW)`), running mean
/// `pl_mean` and its `decay`. The updated mean is detached, as in the reference.
pub fn path_length_penalty(
    synthesis: &SynthesisNetwork,
    ws: Tensor<3>,
    y: Tensor<4>,
    noise: NoiseMode,
    rng: &mut StdRng,
    pl_mean: f64,
    decay: f64,
) -> Result<PathLength> {
    let lengths_t = path_lengths(path_jacobian_transpose(synthesis, ws, y, noise, rng));
    let lengths = to_f64_vec(lengths_t.clone().detach())?;
    let mean_len = lengths.iter().sum::<f64>() / lengths.len().max(1) as f64;
    let a = pl_mean + decay * (mean_len - pl_mean);
    let penalty = (lengths_t - a).square().mean();
    Ok(PathLength {
        penalty,
        lengths,
        pl_mean: a,
    })
}
