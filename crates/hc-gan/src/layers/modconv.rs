//! Modulated convolution with weight demodulation (Karras et al. 2020, §2.2, Eq. 1–3),
//! batched as one grouped convolution (groups = batch).
//!
//! `w'_{bijk} = s_{bi} w_{ijk}` (style `s` scales input channel `i`), and with
//! demodulation `w''_{bojk} = w'_{bojk} / √(Σ_{i,k} w'²_{bijk} + ε)`, ε = 1e-8.

use burn::tensor::Tensor;
use burn::tensor::module::{conv_transpose2d, conv2d};
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};

use super::fir::blur;

/// Demodulation epsilon.
pub const DEMOD_EPS: f64 = 1e-8;

/// Per-sample modulated (and optionally demodulated) weights.
///
/// `weight`: `[O, I, k, k]`, `styles`: `[B, I]` → `[B, O, I, k, k]`.
pub fn modulate_weights(weight: Tensor<4>, styles: Tensor<2>, demodulate: bool) -> Tensor<5> {
    let [b, i] = styles.dims();
    let w = weight.unsqueeze_dim::<5>(0) * styles.reshape([b, 1, i, 1, 1]);
    if demodulate {
        let d = (w.clone().square().sum_dims(&[2, 3, 4]) + DEMOD_EPS)
            .sqrt()
            .recip();
        w * d
    } else {
        w
    }
}

/// Blur padding after the stride-2 transposed convolution of the upsampling variant:
/// `(fw + up − 1)/2 + k/2 − (k − 1)` and `(fw − up)/2 + k/2 − (k − up)` (`conv2d_resample`),
/// i.e. one sample on each side for `k = 3`.
pub fn up_blur_pad(k: usize) -> (usize, usize) {
    (2 + k / 2 - (k - 1), 1 + k / 2 + 2 - k)
}

/// Modulated convolution of `x` with `weight` scaled per sample by `styles`.
///
/// - `up = false`: `k × k` convolution with "same" padding `k/2`:
///   `[B, I, H, W]` → `[B, O, H, W]`.
/// - `up = true`: 2× upsampling as in StyleGAN2 (`conv2d_resample` with `up = 2`): a stride-2
///   transposed convolution, then the FIR blur with padding `(1, 1)` and gain 4:
///   `[B, I, H, W]` → `[B, O, 2H, 2W]` (for `k = 3`).
///
/// `weight`: `[O, I, k, k]`, `styles`: `[B, I]`.
pub fn modulated_conv2d(
    x: Tensor<4>,
    weight: Tensor<4>,
    styles: Tensor<2>,
    demodulate: bool,
    up: bool,
) -> Tensor<4> {
    let [b, i, h, wd] = x.dims();
    let [o, _, k, _] = weight.dims();
    let w = modulate_weights(weight, styles, demodulate);
    let x = x.reshape([1, b * i, h, wd]);
    let y = if up {
        // Transposed convolution wants [in, out/groups, k, k] per group.
        let w = w.swap_dims(1, 2).reshape([b * i, o, k, k]);
        let y = conv_transpose2d(
            x,
            w,
            None,
            ConvTransposeOptions::new([2, 2], [0, 0], [0, 0], [1, 1], b),
        );
        blur(y, up_blur_pad(k), 4.0)
    } else {
        let w = w.reshape([b * o, i, k, k]);
        let p = k / 2;
        conv2d(x, w, None, ConvOptions::new([1, 1], [p, p], [1, 1], b))
    };
    let [_, _, ho, wo] = y.dims();
    y.reshape([b, o, ho, wo])
}
