//! Point-to-surface distances through closest faces found outside the graph.
//!
//! - **Points to a fixed mesh**: for moving points `x_i` and the closest points `c_i` on a
//!   fixed surface, `d_i = ‖x_i − c_i‖²`. With `c_i` held constant, `∂d_i/∂x_i = 2(x_i − c_i)`
//!   is the exact gradient of the squared distance to the surface (envelope theorem: the
//!   closest point moves, but `d` is stationary in it).
//! - **Fixed samples to a moving mesh**: for samples `s_k` with closest face `f_k` and
//!   barycentrics `β_k` on the current mesh, `d_k = ‖s_k − Σ_c β_kc v_{f_k,c}‖²`. Holding
//!   `(f_k, β_k)` fixed gives the exact gradient in the vertices (the minimum over the
//!   triangle is stationary in `β`, and the triangle's parametrisation does not depend on
//!   the vertices). PyTorch3D's `point_mesh_face_distance` differentiates the same quantity.

use burn::tensor::{Int, Tensor};

use super::{Reduction, check_len, reduce};
use crate::diff::{FaceIndices, dtype_like, row_norm2};
use crate::error::{GeomError, Result};

/// Squared distances `‖x_i − c_i‖²` from moving points `x` (`[N, 3]`) to their closest
/// points `closest` (`[N, 3]`, on a fixed surface; treated as constants).
///
/// `weights` `[N]` optional. `reduction`: `None` → `[N]`; `Mean` / `Sum` → `[1]`.
pub fn point_to_fixed_surface_distance(
    x: &Tensor<2>,
    closest: &Tensor<2>,
    weights: Option<Tensor<1>>,
    reduction: Reduction,
) -> Result<Tensor<1>> {
    let [n, c] = x.dims();
    if closest.dims() != [n, 3] || c != 3 {
        return Err(GeomError::ShapeMismatch(format!(
            "points {:?} and closest points {:?} must both be [N, 3]",
            x.dims(),
            closest.dims()
        )));
    }
    if let Some(w) = &weights {
        check_len(w, n, "point-to-surface weights")?;
    }
    let c = dtype_like(closest.clone().detach(), x);
    Ok(reduce(
        row_norm2(x.clone() - c).reshape([n]),
        weights,
        reduction,
    ))
}

/// Squared distances from fixed `samples` (`[S, 3]`) to a moving mesh `vertices` (`[V, 3]`,
/// topology `faces`) through each sample's closest face `face_ids` (`[S]` int) and
/// barycentrics `bary` (`[S, 3]`, constants): `‖s − Σ_c β_c v_{f,c}‖²`.
///
/// `weights` `[S]` optional. `reduction`: `None` → `[S]`; `Mean` / `Sum` → `[1]`.
/// `face_ids` must be `< F` (not checked on the device; the spatial queries guarantee it).
pub fn samples_to_moving_surface_distance(
    samples: &Tensor<2>,
    vertices: &Tensor<2>,
    faces: &FaceIndices,
    face_ids: &Tensor<1, Int>,
    bary: &Tensor<2>,
    weights: Option<Tensor<1>>,
    reduction: Reduction,
) -> Result<Tensor<1>> {
    faces.check_vertices(vertices, "moving-surface vertices")?;
    let [s, c] = samples.dims();
    if c != 3 || bary.dims() != [s, 3] || face_ids.dims() != [s] {
        return Err(GeomError::ShapeMismatch(format!(
            "samples {:?}, barycentrics {:?} and face ids {:?} must be [S, 3], [S, 3], [S]",
            samples.dims(),
            bary.dims(),
            face_ids.dims()
        )));
    }
    if let Some(w) = &weights {
        check_len(w, s, "surface-sample weights")?;
    }
    let bary = dtype_like(bary.clone().detach(), vertices);
    let point = (0..3)
        .map(|k| {
            let vid = faces.corners[k].clone().select(0, face_ids.clone());
            vertices.clone().select(0, vid) * bary.clone().narrow(1, k, 1)
        })
        .reduce(|a, b| a + b)
        .ok_or_else(|| GeomError::InvalidArgument("no corners".into()))?;
    let target = dtype_like(samples.clone().detach(), vertices);
    Ok(reduce(
        row_norm2(target - point).reshape([s]),
        weights,
        reduction,
    ))
}
