//! Axis-angle → rotation matrix (Rodrigues' formula) as a differentiable graph.
//!
//! For an axis-angle vector θ with angle t = |θ| and cross-product matrix K = [θ]×
//! (not normalised), Rodrigues' formula reads
//!
//! ```text
//! R(θ) = I + A(t)·K + B(t)·K²,   A = sin t / t,   B = (1 − cos t) / t² = ½·(sin(t/2) / (t/2))²
//! ```
//!
//! (Murray, Li & Sastry, *A Mathematical Introduction to Robotic Manipulation*, 1994,
//! eq. 2.14). Using the unnormalised K keeps the axis out of the formula, so the only
//! singularity is in A and B at t = 0. Both are even, analytic functions of t², and for
//! t² < [`SMALL_ANGLE_SQ`] they are evaluated by their Taylor series in t²
//! (A = 1 − t²/6 + t⁴/120 − t⁶/5040, B = ½ − t²/24 + t⁴/720 − t⁶/40320; truncation error
//! < 3e-18 there). The exact branch sees t² replaced by 1 where it is masked out, so its
//! sqrt/division never produce Inf/NaN that would poison the gradient. Hence R and ∂R/∂θ
//! are exact to rounding everywhere, including θ = 0 where R = I exactly and
//! ∂R/∂θ = ∂K/∂θ. B is written with the half-angle sine because 1 − cos t cancels
//! catastrophically in f32 for small t.

use burn::tensor::Tensor;
use hc_geom::tensor::floats_to_tensor;

/// Below this squared angle (rad²) A and B use their Taylor series.
pub const SMALL_ANGLE_SQ: f64 = 1e-3;

/// Rotation matrices `[N, 3, 3]` of axis-angle vectors `[N, 3]` (row-major, acting on
/// column vectors: x' = R x).
pub fn rodrigues(axis_angle: Tensor<2>) -> Tensor<3> {
    let [n, _] = axis_angle.dims();
    let device = axis_angle.device();
    let dtype = axis_angle.dtype();
    let t2 = (axis_angle.clone() * axis_angle.clone()).sum_dim(1); // [N, 1]
    let small = t2.clone().lower_elem(SMALL_ANGLE_SQ);
    let t = t2.clone().mask_fill(small.clone(), 1.0).sqrt();
    let a_exact = t.clone().sin() / t.clone();
    let half = t.mul_scalar(0.5);
    let sinc_half = half.clone().sin() / half;
    let b_exact = (sinc_half.clone() * sinc_half).mul_scalar(0.5);
    let a_series = series(t2.clone(), [1.0, -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0]);
    let b_series = series(t2, [0.5, -1.0 / 24.0, 1.0 / 720.0, -1.0 / 40320.0]);
    let a = a_exact
        .mask_where(small.clone(), a_series)
        .reshape([n, 1, 1]);
    let b = b_exact.mask_where(small, b_series).reshape([n, 1, 1]);

    let k = cross_matrix(axis_angle);
    let k2 = k.clone().matmul(k.clone());
    let eye = floats_to_tensor(identity_values(), [1, 3, 3], &device, dtype);
    eye + a * k + b * k2
}

/// Cross-product matrices `[N, 3, 3]` of vectors `[N, 3]`: [v]× x = v × x.
pub fn cross_matrix(v: Tensor<2>) -> Tensor<3> {
    let [n, _] = v.dims();
    let x = v.clone().narrow(1, 0, 1);
    let y = v.clone().narrow(1, 1, 1);
    let z = v.narrow(1, 2, 1);
    let o = x.zeros_like();
    Tensor::cat(
        vec![
            o.clone(),
            -z.clone(),
            y.clone(),
            z,
            o.clone(),
            -x.clone(),
            -y,
            x,
            o,
        ],
        1,
    )
    .reshape([n, 3, 3])
}

/// `c0 + c1·s + c2·s² + c3·s³` by Horner's rule.
fn series(s: Tensor<2>, c: [f64; 4]) -> Tensor<2> {
    let p = s.clone().mul_scalar(c[3]).add_scalar(c[2]);
    let p = (p * s.clone()).add_scalar(c[1]);
    (p * s).add_scalar(c[0])
}

fn identity_values() -> Vec<f64> {
    vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
}
