//! Laplacian smoothing as an operation (post-processing; differentiable all the same).

use burn::tensor::Tensor;

use super::{CotanLaplacian, UniformLaplacian};
use crate::error::{GeomError, Result};

fn check_lambda(lambda: f64) -> Result<()> {
    if !(lambda.is_finite() && lambda > 0.0 && lambda <= 1.0) {
        return Err(GeomError::InvalidArgument(format!(
            "smoothing step λ must be in (0, 1], got {lambda}"
        )));
    }
    Ok(())
}

/// Explicit umbrella smoothing, `x ← x + λ L x` repeated `iterations` times with the uniform
/// Laplacian (Taubin 1995, the λ step; libigl / trimesh `filter_laplacian`): `[V, C]` →
/// `[V, C]`. `λ ∈ (0, 1]`; `λ = 1` moves every vertex to its neighbours' centroid. Shrinks
/// closed surfaces; isolated vertices do not move.
pub fn laplacian_smooth(
    x: &Tensor<2>,
    laplacian: &UniformLaplacian,
    lambda: f64,
    iterations: usize,
) -> Result<Tensor<2>> {
    check_lambda(lambda)?;
    let mut y = x.clone();
    for _ in 0..iterations {
        y = y.clone() + laplacian.apply(&y)?.mul_scalar(lambda);
    }
    Ok(y)
}

/// Explicit mean-curvature-flow smoothing, `x ← x + λ·h²·M⁻¹ C x` (Desbrun et al.,
/// "Implicit fairing of irregular meshes", SIGGRAPH 1999, explicit form), with weights
/// recomputed each step: `[V, 3]` → `[V, 3]`. `h` is the mean edge length of the input, so
/// `λ` is dimensionless; explicit steps are stable for small `λ` only (≈ 0.1).
pub fn laplacian_smooth_cotan(
    x: &Tensor<2>,
    laplacian: &CotanLaplacian,
    lambda: f64,
    iterations: usize,
    mean_edge_length: f64,
) -> Result<Tensor<2>> {
    check_lambda(lambda)?;
    if !(mean_edge_length.is_finite() && mean_edge_length > 0.0) {
        return Err(GeomError::InvalidArgument(format!(
            "mean edge length must be positive, got {mean_edge_length}"
        )));
    }
    let step = lambda * mean_edge_length * mean_edge_length;
    let mut y = x.clone();
    for _ in 0..iterations {
        y = y.clone() + laplacian.laplace_beltrami(&y, &y)?.mul_scalar(step);
    }
    Ok(y)
}
