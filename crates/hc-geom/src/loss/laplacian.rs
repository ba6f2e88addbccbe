//! Laplacian smoothness losses: HeadCraft's uniform form, PyTorch3D's uniform form, and the
//! cotangent (Laplace–Beltrami) form with the mass matrix.

use burn::tensor::Tensor;

use super::{Reduction, reduce};
use crate::diff::{CotanLaplacian, UniformLaplacian, safe_norm};
use crate::error::Result;

/// HeadCraft's Laplacian term on offsets `D` (`[V, 3]`): the uniform Laplacian `L = D⁻¹A − I`
/// applied to `D`, per-vertex L2 norm `‖(L D)_i‖ · 1/V`, then the L2 norm over vertices:
/// `sqrt(Σ_i (‖(L D)_i‖ / V)²) = ‖L D‖_F / V` (HeadCraft stage 1, `docs/method.md` §2).
///
/// Computed as `sqrt(‖L D‖_F² + eps²) / V` so the gradient is finite when `L D = 0`
/// (e.g. at `D = 0`, the usual initialisation); pick `eps` well below the expected
/// `‖L D‖_F` (`1e-12` for metres). Returns `[1]`.
pub fn laplacian_loss_headcraft(
    offsets: &Tensor<2>,
    laplacian: &UniformLaplacian,
    eps: f64,
) -> Result<Tensor<1>> {
    let ld = laplacian.apply(offsets)?;
    let v = laplacian.num_vertices().max(1) as f64;
    Ok((ld.clone() * ld)
        .sum()
        .add_scalar(eps * eps)
        .sqrt()
        .div_scalar(v))
}

/// PyTorch3D's `mesh_laplacian_smoothing(method="uniform")` for one mesh: per-vertex
/// `‖(L x)_i‖` with `L = D⁻¹A − I`, `x` `[V, C]` (positions or offsets).
///
/// Norms are `sqrt(‖·‖² + eps²)` (finite gradient where `L x = 0`). `reduction`: `None` →
/// `[V]`; `Mean` (PyTorch3D's value) / `Sum` → `[1]`.
pub fn laplacian_loss_uniform(
    x: &Tensor<2>,
    laplacian: &UniformLaplacian,
    reduction: Reduction,
    eps: f64,
) -> Result<Tensor<1>> {
    let ld = laplacian.apply(x)?;
    let v = laplacian.num_vertices();
    Ok(reduce(safe_norm(ld, eps).reshape([v]), None, reduction))
}

/// Cotangent Laplacian loss: per-vertex `‖(Δf)_i‖` with `Δ = M⁻¹C` the Laplace–Beltrami
/// operator built from `positions` (`[V, 3]`, cotangent weights and barycentric mass, see
/// [`CotanLaplacian`]) and applied to `field` (`[V, C]`: the positions themselves — the mean
/// curvature `‖Δx‖ = 2|H|` — or offsets on a template). Gradients flow into both.
///
/// Norms are `sqrt(‖·‖² + eps²)`. `reduction`: `None` → `[V]`; `Mean` / `Sum` → `[1]`.
/// PyTorch3D's `"cotcurv"` equals this `Mean` divided by 6 (its weights are `cot α + cot β`
/// and its areas the full one-ring area).
pub fn laplacian_loss_cotan(
    positions: &Tensor<2>,
    field: &Tensor<2>,
    laplacian: &CotanLaplacian,
    reduction: Reduction,
    eps: f64,
) -> Result<Tensor<1>> {
    let lf = laplacian.laplace_beltrami(positions, field)?;
    let v = laplacian.faces().num_vertices();
    Ok(reduce(safe_norm(lf, eps).reshape([v]), None, reduction))
}
