//! Bias, activation, gain and clamp (`bias_act` of StyleGAN2-ADA).

use burn::tensor::Tensor;

use super::scaled_lrelu::scaled_leaky_relu;

/// Negative slope of every leaky ReLU in StyleGAN2.
pub const LRELU_SLOPE: f64 = 0.2;
/// Gain after a leaky ReLU that keeps the signal's second moment (He et al. 2015).
pub const LRELU_GAIN: f64 = std::f64::consts::SQRT_2;

/// `clamp(gain · act(x + b), ±clamp)` with `act` leaky ReLU (slope 0.2, then one fused
/// operation with the gain and clamp: [`scaled_leaky_relu`]) or identity; `clamp = None` (or
/// non-finite) leaves values unclamped. `gain > 0`.
///
/// `x`: `[N, C, ...]` with `D` dims, `b`: `[C]`.
pub fn bias_act<const D: usize>(
    x: Tensor<D>,
    b: Option<Tensor<1>>,
    lrelu: bool,
    gain: f64,
    clamp: Option<f64>,
) -> Tensor<D> {
    let mut x = match b {
        Some(b) => {
            let c = b.dims()[0];
            let mut shape = [1usize; D];
            shape[1] = c;
            x + b.reshape(shape)
        }
        None => x,
    };
    if lrelu {
        return scaled_leaky_relu(x, gain, clamp);
    }
    if gain != 1.0 {
        x = x * gain;
    }
    match clamp {
        Some(c) if c.is_finite() => x.clamp(-c, c),
        _ => x,
    }
}

/// The leaky-ReLU derivative `1` (a > 0) or `0.2` (a ≤ 0) as a float tensor, for hand-written
/// vector–Jacobian products; it is locally constant in everything upstream (detached).
pub fn lrelu_slope_mask<const D: usize>(pre: &Tensor<D>) -> Tensor<D> {
    let neg = pre.clone().detach().lower_equal_elem(0.0).float();
    neg * (LRELU_SLOPE - 1.0) + 1.0
}
