//! Robust kernels of squared residuals, for data terms that must ignore outliers (scan
//! outliers, hair over a bald head model).

use burn::tensor::Tensor;

use super::{Reduction, check_len, reduce};
use crate::error::{GeomError, Result};

/// Geman–McClure kernel of squared distances `d2` (`[N]`): `ρ(d²) = c²·d² / (d² + c²)`
/// (Geman & McClure 1987; Black & Rangarajan 1996). Near zero it is `d²`; beyond `c` its
/// influence `∂ρ/∂d = 2c⁴d / (d² + c²)²` falls off as `1/d³`, so far points stop pulling.
///
/// `scale` is `c`, in the units of `d`. `weights` `[N]` optional. `reduction`: `None` →
/// `[N]`; `Mean` (weighted mean) / `Sum` → `[1]`. Errors on a non-positive scale or
/// mismatched weights.
pub fn geman_mcclure(
    d2: Tensor<1>,
    scale: f64,
    weights: Option<Tensor<1>>,
    reduction: Reduction,
) -> Result<Tensor<1>> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(GeomError::InvalidArgument(format!(
            "the Geman–McClure scale must be positive, got {scale}"
        )));
    }
    if let Some(w) = &weights {
        check_len(w, d2.dims()[0], "robust kernel weights")?;
    }
    let c2 = scale * scale;
    let rho = d2.clone().mul_scalar(c2) / d2.add_scalar(c2);
    Ok(reduce(rho, weights, reduction))
}
