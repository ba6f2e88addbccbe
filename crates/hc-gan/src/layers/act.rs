//! Bias, activation, gain and clamp (`bias_act` of StyleGAN2-ADA).

use burn::tensor::Tensor;

use super::scaled_lrelu::scaled_leaky_relu;
use super::shape::{self, or_panic};

/// Negative slope of every leaky ReLU in StyleGAN2.
pub const LRELU_SLOPE: f64 = 0.2;
/// Gain after a leaky ReLU that keeps the signal's second moment (He et al. 2015).
pub const LRELU_GAIN: f64 = std::f64::consts::SQRT_2;

/// `clamp(gain · act(x + b), ±clamp)` with `act` leaky ReLU (slope 0.2, then one fused
/// operation with the gain and clamp: [`scaled_leaky_relu`]) or identity; `clamp = None` (or
/// non-finite) leaves values unclamped. `gain > 0`.
///
/// `x`: `[N, C, ...]` with `D` dims, `b`: `[C]`.
///
/// # Panics
/// With the [`KernelShapeError`](crate::error::KernelShapeError) message where `b` is given
/// and its length is not `x`'s channel count (or `x` has no channel axis): burn would broadcast
/// a length-1 bias over the channels silently.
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
            let channels = x.dims().get(1).copied();
            or_panic(shape::same_shape(
                "bias_act",
                "bias",
                &b.dims(),
                channels.as_slice(),
            ));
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

/// The leaky-ReLU derivative `1` (a ≥ 0) or `0.2` (a < 0) as a float tensor, for hand-written
/// vector–Jacobian products; it is locally constant in everything upstream (detached).
///
/// At the kink `a = 0` it is 1, the identity branch's: burn's `leaky_relu` convention (its
/// autodiff masks `a < 0`), which the fused [`scaled_leaky_relu`] follows too, so that a
/// hand-written VJP equals autodiff's gradient at exact zeros as well.
pub fn lrelu_slope_mask<const D: usize>(pre: &Tensor<D>) -> Tensor<D> {
    let neg = pre.clone().detach().lower_elem(0.0).float();
    neg * (LRELU_SLOPE - 1.0) + 1.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::KernelShapeError;
    use crate::layers::EqualizedLinear;
    use crate::layers::conv::tests::panic_message;
    use crate::rng::{tensor_from_f64, to_f64_vec};
    use burn::tensor::Device;
    use rand::SeedableRng;

    fn dev() -> Device {
        hc_geom::backend::cpu_autodiff()
    }

    /// At exactly 0 (and −0) every leaky-ReLU derivative is the identity branch's — burn's
    /// `leaky_relu` under autodiff, the fused operation inside `bias_act`, and the hand-written
    /// mask — and so a hand-written VJP through a zero pre-activation equals autodiff's.
    #[test]
    fn every_leaky_relu_derivative_is_one_at_zero() {
        let d = dev();
        let x = || tensor_from_f64(vec![-1.0, -0.0, 0.0, 0.5], [1, 4], &d).require_grad();
        let grad_of = |f: &dyn Fn(Tensor<2>) -> Tensor<2>| {
            let x = x();
            let grads = f(x.clone()).sum().backward();
            to_f64_vec(x.grad(&grads).unwrap()).unwrap()
        };
        let burns = grad_of(&|x| burn::tensor::activation::leaky_relu(x, LRELU_SLOPE));
        assert_eq!(burns, [0.2, 1.0, 1.0, 1.0].map(|v: f64| v as f32 as f64));
        let fused = grad_of(&|x| bias_act(x, None, true, 1.0, None));
        assert_eq!(fused, burns);
        // The mask forms 0.2 as `1 + (0.2 − 1)`: one f32 rounding off the slope.
        let mask = to_f64_vec(lrelu_slope_mask(&x())).unwrap();
        assert_eq!(mask[1..], burns[1..]);
        assert!(
            (mask[0] - burns[0]).abs() < 1e-7,
            "{} vs {}",
            mask[0],
            burns[0]
        );

        // A zero input and zero bias give exactly zero pre-activations.
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let layer = EqualizedLinear::new(5, 4, true, 0.0, 1.0, true, &mut rng, &d);
        let x = tensor_from_f64(vec![0.0; 10], [2, 5], &d).require_grad();
        let pre = layer.pre_activation(x.clone());
        assert!(to_f64_vec(pre.clone()).unwrap().iter().all(|&v| v == 0.0));
        let dy = tensor_from_f64((0..8).map(|v| v as f64 - 3.5).collect(), [2, 4], &d);
        let grads = (layer.forward(x.clone()) * dy.clone()).sum().backward();
        let autodiff = to_f64_vec(x.grad(&grads).unwrap()).unwrap();
        let by_hand = to_f64_vec(layer.input_vjp(dy, &pre)).unwrap();
        for (a, h) in autodiff.iter().zip(&by_hand) {
            assert!((a - h).abs() <= 1e-5 * (1.0 + a.abs()), "{a} vs {h}");
        }
    }

    /// A bias of another length than the channels panics — a length-1 bias too, which burn's
    /// addition would broadcast over the channels.
    #[test]
    fn bias_of_the_wrong_length_panics() {
        let d = dev();
        let x = tensor_from_f64(vec![0.5; 24], [2, 3, 4], &d);
        for len in [1, 2, 4] {
            let b = tensor_from_f64(vec![0.1; len], [len], &d);
            let x1 = x.clone();
            let message = panic_message(|| bias_act(x1, Some(b), true, LRELU_GAIN, None));
            let expected = KernelShapeError::Shape {
                op: "bias_act",
                argument: "bias",
                got: vec![len],
                expected: vec![3],
            };
            assert_eq!(message, expected.to_string());
        }
        let b = tensor_from_f64(vec![0.1; 3], [3], &d);
        let y = to_f64_vec(bias_act(x, Some(b), false, 2.0, None)).unwrap();
        assert!(y.iter().all(|&v| (v - 1.2).abs() < 1e-6));
    }
}
