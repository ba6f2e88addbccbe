//! Modulated convolution with weight demodulation (Karras et al. 2020, §2.2, Eq. 1–3).
//!
//! `w'_{bijk} = s_{bi} w_{ijk}` (style `s` scales input channel `i`), and with
//! demodulation `w''_{bojk} = w'_{bojk} / √(Σ_{i,k} w'²_{bijk} + ε)`, ε = 1e-8.
//!
//! Two evaluations of the same function ([`ModconvForm`], stylegan2-ada-pytorch's
//! `fused_modconv`): per-sample weights in one grouped convolution (groups = batch), or
//! the input scaled by `s`, one ordinary convolution with the shared weight, and the output
//! scaled by the demodulation coefficients `d_{bo} = (Σ_i s²_{bi} Σ_k w²_{oik} + ε)^{-½}`.

use burn::tensor::Tensor;
use burn::tensor::module::{conv_transpose2d, conv2d};
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};

use super::conv as dense;
use super::fir::blur;

/// Demodulation epsilon.
pub const DEMOD_EPS: f64 = 1e-8;

/// How [`modulated_conv2d`] applies the per-sample styles. Both compute the same function
/// (equal up to rounding; `tests/gradients.rs`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ModconvForm {
    /// Per-sample weights `w''` in one grouped convolution (groups = batch), as the
    /// stylegan2-ada generator evaluates it outside training. Its backward forms the
    /// per-sample weight gradient `∂L/∂w''` (one extra convolution per sample) whenever
    /// the styles need a gradient.
    Fused,
    /// `d ⊙ conv(s ⊙ x, w)`, as stylegan2-ada trains. The styles' gradient comes from the
    /// input gradient and two reductions, so with a frozen weight (inversion) no weight
    /// gradient is formed; with a trained weight it is one convolution over the batch.
    #[default]
    Unfused,
}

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

/// Demodulation coefficients `d_{bo} = (Σ_i s²_{bi} Σ_k w²_{oik} + ε)^{-½}`, `[B, O]`.
///
/// `weight`: `[O, I, k, k]`, `styles`: `[B, I]`.
pub fn demodulation_coefficients(weight: Tensor<4>, styles: Tensor<2>) -> Tensor<2> {
    let [o, i, _, _] = weight.dims();
    let w2 = weight.square().sum_dims(&[2, 3]).reshape([o, i]);
    (styles.square().matmul(w2.transpose()) + DEMOD_EPS)
        .sqrt()
        .recip()
}

/// Modulated convolution of `x` with `weight` scaled per sample by `styles`, evaluated in
/// the given [`ModconvForm`].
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
    form: ModconvForm,
) -> Tensor<4> {
    match form {
        ModconvForm::Fused => fused(x, weight, styles, demodulate, up),
        ModconvForm::Unfused => unfused(x, weight, styles, demodulate, up),
    }
}

fn unfused(
    x: Tensor<4>,
    weight: Tensor<4>,
    styles: Tensor<2>,
    demodulate: bool,
    up: bool,
) -> Tensor<4> {
    let [b, i, _, _] = x.dims();
    let [o, _, _, _] = weight.dims();
    let xs = x * styles.clone().reshape([b, i, 1, 1]);
    let y = grouped_conv(xs, weight.clone(), 1, up);
    if demodulate {
        y * demodulation_coefficients(weight, styles).reshape([b, o, 1, 1])
    } else {
        y
    }
}

/// The convolution both forms share: `groups` groups, weight `[O_total, I_total/groups, k, k]`.
/// Without `up`, "same" padding `k/2`; with `up`, the stride-2 transposed convolution then
/// the FIR blur with padding [`up_blur_pad`] and gain 4 (`conv2d_resample` with `up = 2`).
fn grouped_conv(x: Tensor<4>, weight: Tensor<4>, groups: usize, up: bool) -> Tensor<4> {
    let [ot, ig, k, _] = weight.dims();
    if up {
        // The transposed convolution wants [in, out/groups, k, k] per group.
        let og = ot / groups;
        let w = weight
            .reshape([groups, og, ig, k, k])
            .swap_dims(1, 2)
            .reshape([groups * ig, og, k, k]);
        let y = if groups == 1 {
            dense::conv_transpose2d(x, w, 2, 0)
        } else {
            conv_transpose2d(
                x,
                w,
                None,
                ConvTransposeOptions::new([2, 2], [0, 0], [0, 0], [1, 1], groups),
            )
        };
        blur(y, up_blur_pad(k), 4.0)
    } else {
        let p = k / 2;
        if groups == 1 {
            dense::conv2d(x, weight, 1, p)
        } else {
            conv2d(
                x,
                weight,
                None,
                ConvOptions::new([1, 1], [p, p], [1, 1], groups),
            )
        }
    }
}

fn fused(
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
    let y = grouped_conv(x, w.reshape([b * o, i, k, k]), b, up);
    let [_, _, ho, wo] = y.dims();
    y.reshape([b, o, ho, wo])
}
