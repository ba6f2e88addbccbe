//! Face and vertex normals as differentiable functions of the positions.
//!
//! CPU counterparts without gradients: [`crate::mesh::face_normals`],
//! [`crate::mesh::per_vertex_normals`].

use burn::tensor::{IndexingUpdateOp, Tensor};

use super::{FaceIndices, dtype_like, row_norm2};

/// `‖v_n‖` made differentiable at 0: `sqrt(Σ_c v_nc² + eps²)`, `[N, C]` → `[N, 1]`.
///
/// `eps` (a length) bounds the derivative (`‖∂/∂v‖ ≤ 1`, and finite at `v = 0`); with
/// `eps = 0` the gradient at a zero row is NaN. The value is off by at most `eps`.
pub fn safe_norm(v: Tensor<2>, eps: f64) -> Tensor<2> {
    row_norm2(v).add_scalar(eps * eps).sqrt()
}

/// `a_f = (p₁ − p₀) × (p₂ − p₀)` for every face: `x` `[V, 3]` → `[F, 3]`.
///
/// Twice the face area times its unit normal (right-hand rule on the corner order).
pub fn face_area_vectors(x: &Tensor<2>, faces: &FaceIndices) -> Tensor<2> {
    let [p0, p1, p2] = faces.gather_corners(x);
    (p1 - p0.clone()).cross(p2 - p0, 1)
}

/// Unit face normals `n_f = a_f / sqrt(‖a_f‖² + eps²)` (see [`face_area_vectors`]):
/// `x` `[V, 3]` → `[F, 3]`. A degenerate face gets a normal of length ≈ 0 instead of NaN.
pub fn face_normals(x: &Tensor<2>, faces: &FaceIndices, eps: f64) -> Tensor<2> {
    let a = face_area_vectors(x, faces);
    a.clone() / safe_norm(a, eps)
}

/// Face areas `½‖a_f‖` (as `½ sqrt(‖a_f‖² + eps²)`): `x` `[V, 3]` → `[F]`.
pub fn face_areas(x: &Tensor<2>, faces: &FaceIndices, eps: f64) -> Tensor<1> {
    let f = faces.num_faces();
    safe_norm(face_area_vectors(x, faces), eps)
        .mul_scalar(0.5)
        .reshape([f])
}

/// Area-weighted vertex normals `n_v = s_v / sqrt(‖s_v‖² + eps²)`, `s_v = Σ_{f ∋ v} a_f`
/// (PyTorch3D's `verts_normals_packed`; libigl `per_vertex_normals`, area weighting):
/// `x` `[V, 3]` → `[V, 3]`. Isolated vertices get a zero normal.
pub fn vertex_normals(x: &Tensor<2>, faces: &FaceIndices, eps: f64) -> Tensor<2> {
    let a = face_area_vectors(x, faces);
    let [v, _] = x.dims();
    let mut s = dtype_like(Tensor::zeros([v, 3], (&x.device(), x.dtype())), x);
    for c in faces.corners.clone() {
        s = s.select_assign(0, c, a.clone(), IndexingUpdateOp::Add);
    }
    s.clone() / safe_norm(s, eps)
}
