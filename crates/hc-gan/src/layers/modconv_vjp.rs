//! Vector–Jacobian products of [`modulated_conv2d`](super::modconv::modulated_conv2d) with
//! respect to its input and its styles, written as graphs of first-order operations
//! (convolutions, transposed convolutions, products), so that they can themselves be
//! differentiated w.r.t. the weights — what path-length regularisation needs
//! (`crate::pl`), in the same way as the discriminator's hand-written input gradient for R1.
//!
//! With `w'' = demod(s ⊙ W)` (see [`modulate_weights`]) and `G = ∂L/∂w''` (per sample):
//! `∂L/∂w'_{oik} = d_o G_{oik} − d_o³ A_o w'_{oik}`, `A_o = Σ_{jl} G_{ojl} w'_{ojl}`,
//! `d_o = (Σ_{ik} w'²_{oik} + ε)^{−½}`, and `∂L/∂s_i = Σ_{o,k} ∂L/∂w'_{oik} W_{oik}`
//! (without demodulation `∂L/∂s_i = Σ_{o,k} G_{oik} W_{oik}`).

use burn::tensor::Tensor;
use burn::tensor::module::{conv_transpose2d, conv2d};
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};

use super::fir::blur_input_vjp;
use super::modconv::{DEMOD_EPS, modulate_weights, up_blur_pad};

/// `(∂L/∂x, ∂L/∂s)` of `y = modulated_conv2d(x, weight, styles, demodulate, up)` for the
/// output gradient `dy`.
///
/// `x`: `[B, I, H, W]`, `weight`: `[O, I, k, k]`, `styles`: `[B, I]`,
/// `dy`: `[B, O, H', W']` (`H' = H`, or `2H` with `up`) → (`[B, I, H, W]`, `[B, I]`).
pub fn modulated_conv2d_vjp(
    x: &Tensor<4>,
    weight: &Tensor<4>,
    styles: &Tensor<2>,
    demodulate: bool,
    up: bool,
    dy: Tensor<4>,
) -> (Tensor<4>, Tensor<2>) {
    let [b, i, h, wd] = x.dims();
    let [o, _, k, _] = weight.dims();
    let wmod = modulate_weights(weight.clone(), styles.clone(), demodulate); // [B, O, I, k, k]
    let [_, _, ho, wo] = dy.dims();
    let (dx, g) = if up {
        // Forward: y = blur(convᵀ₂(x, w)); backward through the blur first.
        let dy_pre = blur_input_vjp(dy.reshape([1, b * o, ho, wo]), up_blur_pad(k), 4.0);
        let [_, _, hp, wp] = dy_pre.dims();
        let wt = wmod.clone().swap_dims(1, 2).reshape([b * i, o, k, k]);
        // Adjoint of the stride-2 transposed convolution: a stride-2 convolution.
        let dx = conv2d(
            dy_pre.clone(),
            wt,
            None,
            ConvOptions::new([2, 2], [0, 0], [1, 1], b),
        );
        // Weight gradient GT[i, o, k] = Σ_p x[i, p] dy_pre[o, 2p + k]: the input as a
        // dilation-2 kernel sliding over dy_pre (batch = O, channels = B).
        let gt = conv2d(
            dy_pre.reshape([b, o, hp, wp]).swap_dims(0, 1),
            x.clone().reshape([b * i, 1, h, wd]),
            None,
            ConvOptions::new([1, 1], [0, 0], [2, 2], b),
        ); // [O, B·I, k, k]
        let g = gt.reshape([o, b, i, k, k]).swap_dims(0, 1); // [B, O, I, k, k]
        (dx, g)
    } else {
        let p = k / 2;
        let dy1 = dy.reshape([1, b * o, ho, wo]);
        let dx = conv_transpose2d(
            dy1.clone(),
            wmod.clone().reshape([b * o, i, k, k]),
            None,
            ConvTransposeOptions::new([1, 1], [p, p], [0, 0], [1, 1], b),
        );
        // G[o, i, k] = Σ_p dy[o, p] x_pad[i, p + k]: dy as the kernel over x (batch = I,
        // channels = B).
        let g = conv2d(
            x.clone().swap_dims(0, 1),
            dy1.reshape([b * o, 1, ho, wo]),
            None,
            ConvOptions::new([1, 1], [p, p], [1, 1], b),
        ); // [I, B·O, k, k]
        let g = g.reshape([i, b, o, k, k]).permute([1, 2, 0, 3, 4]); // [B, O, I, k, k]
        (dx, g)
    };
    let dx = dx.reshape([b, i, h, wd]);
    let w5 = weight.clone().unsqueeze_dim::<5>(0); // [1, O, I, k, k]
    let dwprime = if demodulate {
        let wprime = w5.clone() * styles.clone().reshape([b, 1, i, 1, 1]);
        let d = (wprime.clone().square().sum_dims(&[2, 3, 4]) + DEMOD_EPS)
            .sqrt()
            .recip(); // [B, O, 1, 1, 1]
        let a = (g.clone() * wprime.clone()).sum_dims(&[2, 3, 4]);
        g * d.clone() - wprime * (d.powi_scalar(3) * a)
    } else {
        g
    };
    let ds = (dwprime * w5).sum_dims(&[1, 3, 4]).reshape([b, i]);
    (dx, ds)
}
