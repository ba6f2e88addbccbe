//! R1 gradient penalty (Mescheder et al. 2018, Eq. 9): `R1 = ½ γ E_x ‖∇ₓ D(x)‖²` on reals.
//!
//! Exact: `∇ₓ D` is [`Discriminator::input_gradient`], a first-order graph of D's parameters,
//! so `R1.backward()` gives `∂R1/∂θ` without double backward and without the biased
//! finite-difference estimator.

use burn::tensor::Tensor;

use crate::discriminator::{Discriminator, DiscriminatorTape};

/// Per-sample squared gradient norms `‖∇ₓ D(x)ₙ‖²`, `[N]`, from the tape of `D(x)`.
pub fn r1_norms(d: &Discriminator, tape: &DiscriminatorTape) -> Tensor<1> {
    let g = d.input_gradient(tape);
    let [n, _, _, _] = g.dims();
    g.square().sum_dims(&[1, 2, 3]).reshape([n])
}

/// `½ γ mean_n ‖∇ₓ D(x)ₙ‖²`, `[1]`.
pub fn r1_penalty(d: &Discriminator, tape: &DiscriminatorTape, gamma: f64) -> Tensor<1> {
    r1_norms(d, tape).mean() * (0.5 * gamma)
}
