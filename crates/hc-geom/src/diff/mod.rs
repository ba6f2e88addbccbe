//! Differentiable geometric operators on burn tensors (normals, Laplacians, smoothing).
//!
//! Every operator is a graph of gathers (`select`), element-wise maths and scatter-adds
//! (`select_assign(.., IndexingUpdateOp::Add)`) over index tensors that depend only on the
//! topology. Those index tensors are built once per topology by the structs here
//! ([`FaceIndices`], [`UniformLaplacian`], [`CotanLaplacian`]); burn has no sparse tensors.
//!
//! Shapes: positions and per-vertex fields are `[V, 3]` float tensors; faces enter as
//! `[F][3]` `u32` triples at construction. Float constants created inside a graph take the
//! dtype of the input (`x.dtype()`), so the same code runs in f32 and in f64 (gradient checks).
//!
//! Square roots of quantities that can be zero (lengths of degenerate normals, norms of zero
//! Laplacians) are taken as `sqrt(s + eps²)`: the derivative of `sqrt` at 0 is infinite and
//! would turn into NaN. Each function documents its `eps`.

mod faces;
mod laplacian;
mod normals;
mod smoothing;

pub use faces::FaceIndices;
pub(crate) use faces::validate_faces;
pub use laplacian::{CotanLaplacian, UniformLaplacian, mass_matrix_barycentric};
pub use normals::{face_area_vectors, face_areas, face_normals, safe_norm, vertex_normals};
pub use smoothing::{laplacian_smooth, laplacian_smooth_cotan};

use burn::tensor::Tensor;

/// `t` in the dtype of `like` (a no-op when they already agree). Index-derived constants
/// are stored in the device's default float dtype and follow the input here.
pub fn dtype_like<const D: usize, const D2: usize>(t: Tensor<D>, like: &Tensor<D2>) -> Tensor<D> {
    if t.dtype() == like.dtype() {
        t
    } else {
        t.cast(like.dtype())
    }
}

/// Squared row norms: `[N, C]` → `[N, 1]`, `Σ_c v_nc²`.
pub fn row_norm2(v: Tensor<2>) -> Tensor<2> {
    (v.clone() * v).sum_dim(1)
}
