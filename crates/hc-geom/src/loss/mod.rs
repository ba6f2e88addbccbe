//! Differentiable geometry losses, one file per loss.
//!
//! API in the style of PyTorch3D's `pytorch3d.loss`: every loss takes an explicit
//! [`Reduction`], per-element weights or masks where they make sense, and documents its
//! shapes. Topology-dependent index tensors are built once by a struct
//! ([`crate::diff::FaceIndices`], [`MeshEdges`], [`FacePairs`], [`crate::diff::UniformLaplacian`],
//! [`crate::diff::CotanLaplacian`]) and reused every call. Discrete choices (nearest
//! neighbours, closest faces) come from [`crate::spatial`] outside the graph as int tensors;
//! every distance built from them is differentiable (the gradient of `min_j ‖x − y_j‖²`
//! is `2(x − y_{j*})` away from ties — what PyTorch3D's `knn_points` gives).

pub mod chamfer;
pub mod edge;
pub mod laplacian;
pub mod normal_consistency;
pub mod point_to_surface;
pub mod robust;

pub use chamfer::{
    ChamferCloud, ChamferDirection, ChamferOptions, ChamferOutput, ChamferSide, ChamferTarget,
    ChamferTracking, Correspondences, chamfer_distance,
};
pub use edge::{MeshEdges, edge_length_loss, edge_loss_headcraft};
pub use laplacian::{laplacian_loss_cotan, laplacian_loss_headcraft, laplacian_loss_uniform};
pub use normal_consistency::{FacePairs, normal_consistency_loss};
pub use point_to_surface::{
    FixedSurface, MovingSurface, SurfaceDistances, point_to_fixed_surface_distance,
    samples_to_moving_surface_distance,
};
pub use robust::geman_mcclure;

use burn::tensor::Tensor;

use crate::error::{GeomError, Result};

/// How per-element loss values are combined.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Reduction {
    /// Per-element values (shape documented on each loss).
    None,
    /// The (weighted) mean, `[1]`.
    #[default]
    Mean,
    /// The (weighted) sum, `[1]`.
    Sum,
}

/// Reduce per-element values `[N]` with optional weights `[N]`:
/// `None` → `w ⊙ v` `[N]`; `Sum` → `Σ wᵢvᵢ`; `Mean` → `Σ wᵢvᵢ / Σ wᵢ` (plain mean without
/// weights; `0` when all weights are zero).
pub(crate) fn reduce(
    values: Tensor<1>,
    weights: Option<Tensor<1>>,
    reduction: Reduction,
) -> Tensor<1> {
    let n = values.dims()[0];
    match (weights, reduction) {
        (None, Reduction::None) => values,
        (None, Reduction::Sum) => values.sum(),
        (None, Reduction::Mean) => values.sum().div_scalar(n.max(1) as f64),
        (Some(w), Reduction::None) => values * w,
        (Some(w), Reduction::Sum) => (values * w).sum(),
        (Some(w), Reduction::Mean) => {
            let total = w.clone().sum().clamp_min(f64::from(f32::MIN_POSITIVE));
            (values * w).sum() / total
        }
    }
}

/// `Err` unless `weights` is `[n]`.
pub(crate) fn check_len(t: &Tensor<1>, n: usize, what: &str) -> Result<()> {
    let [m] = t.dims();
    if m != n {
        return Err(GeomError::ShapeMismatch(format!(
            "{what} has {m} entries, expected {n}"
        )));
    }
    Ok(())
}
