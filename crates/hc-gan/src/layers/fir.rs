//! FIR resampling with the separable `[1, 3, 3, 1]` filter (Karras et al. 2020, App. B;
//! Zhang 2019, "Making convolutional networks shift-invariant again").
//!
//! The 2-D filter is `f = t tᵀ / (Σt)²`. All operations are depthwise (one filter per
//! channel): the blur is [`depthwise_fir2d`] (burn's grouped convolution with an input gradient
//! of its own on flex), the resampling filters grouped (transposed) convolutions with stride 2.

use burn::tensor::module::{conv_transpose2d, conv2d};
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};
use burn::tensor::{Device, Tensor};

use super::depthwise_fir::depthwise_fir2d;
use crate::rng::tensor_from_f64;

/// Filter taps (before normalisation).
pub const FIR_TAPS: [f64; 4] = [1.0, 3.0, 3.0, 1.0];
/// Filter width.
pub const FIR_WIDTH: usize = FIR_TAPS.len();

/// Depthwise weight `[channels, 1, 4, 4]` holding `gain · t tᵀ / (Σt)²`.
pub fn fir_kernel(channels: usize, gain: f64, device: &Device) -> Tensor<4> {
    let sum: f64 = FIR_TAPS.iter().sum();
    let mut one = Vec::with_capacity(FIR_WIDTH * FIR_WIDTH);
    for a in FIR_TAPS {
        for b in FIR_TAPS {
            one.push(gain * a * b / (sum * sum));
        }
    }
    let mut all = Vec::with_capacity(channels * one.len());
    for _ in 0..channels {
        all.extend_from_slice(&one);
    }
    tensor_from_f64(all, [channels, 1, FIR_WIDTH, FIR_WIDTH], device)
}

/// `upfirdn2d` with `up = down = 1`: zero-pad by `pad = (before, after)` on both spatial axes,
/// then correlate each channel with `gain · f`.
///
/// `x`: `[N, C, H, W]` → `[N, C, H + p₀ + p₁ − 3, W + p₀ + p₁ − 3]`.
pub fn blur(x: Tensor<4>, pad: (usize, usize), gain: f64) -> Tensor<4> {
    let [_, c, _, _] = x.dims();
    let k = fir_kernel(c, gain, &x.device());
    depthwise_fir2d(x, k, pad.0, pad.1)
}

/// Vector–Jacobian product of [`blur`] with respect to its input: correlation of the
/// output gradient with the (symmetric) filter after padding `(3 − p₀, 3 − p₁)`.
///
/// `dy`: `[N, C, H', W']` → `[N, C, H, W]` of the forward input.
pub fn blur_input_vjp(dy: Tensor<4>, pad: (usize, usize), gain: f64) -> Tensor<4> {
    let q = (FIR_WIDTH - 1 - pad.0, FIR_WIDTH - 1 - pad.1);
    blur(dy, q, gain)
}

/// 2× FIR upsampling (`upfirdn2d` with `up = 2`, padding `(2, 1)`, gain 4): zero insertion
/// followed by the blur, computed as one depthwise transposed convolution (stride 2,
/// padding 1).
///
/// `x`: `[N, C, H, W]` → `[N, C, 2H, 2W]`.
pub fn upsample2d(x: Tensor<4>) -> Tensor<4> {
    let [_, c, _, _] = x.dims();
    let k = fir_kernel(c, 4.0, &x.device());
    let options = ConvTransposeOptions::new([2, 2], [1, 1], [0, 0], [1, 1], c);
    conv_transpose2d(x, k, None, options)
}

/// Adjoint of [`upsample2d`] (its VJP w.r.t. the input): the stride-2 depthwise
/// convolution with the same kernel and padding 1. `dy`: `[N, C, 2H, 2W]` → `[N, C, H, W]`.
pub fn upsample2d_adjoint(dy: Tensor<4>) -> Tensor<4> {
    let [_, c, _, _] = dy.dims();
    let k = fir_kernel(c, 4.0, &dy.device());
    let options = ConvOptions::new([2, 2], [1, 1], [1, 1], c);
    conv2d(dy, k, None, options)
}

/// 2× FIR downsampling (`upfirdn2d` with `down = 2`, padding `(1, 1)`): blur, then keep
/// every second sample, as one depthwise stride-2 convolution.
///
/// `x`: `[N, C, H, W]` (H, W even) → `[N, C, H/2, W/2]`.
pub fn downsample2d(x: Tensor<4>) -> Tensor<4> {
    let [_, c, _, _] = x.dims();
    let k = fir_kernel(c, 1.0, &x.device());
    let options = ConvOptions::new([2, 2], [1, 1], [1, 1], c);
    conv2d(x, k, None, options)
}
