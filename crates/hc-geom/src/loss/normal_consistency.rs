//! Normal consistency between faces that share an edge (PyTorch3D `mesh_normal_consistency`).

use burn::tensor::{Device, Int, Tensor, TensorData};

use super::{Reduction, reduce};
use crate::diff::{FaceIndices, face_normals, validate_faces};
use crate::error::Result;
use crate::mesh::edge_faces;

/// Every pair of faces that share an edge, as two `[P]` int tensors, plus the faces' index
/// tensors. An interior manifold edge gives one pair; a non-manifold edge with `k` faces
/// gives all `k(k−1)/2` pairs (as PyTorch3D); boundary edges give none.
#[derive(Clone, Debug)]
pub struct FacePairs {
    faces: FaceIndices,
    first: Tensor<1, Int>,
    second: Tensor<1, Int>,
    num_pairs: usize,
}

impl FacePairs {
    /// Build from `faces` (`[F][3]`, indices `< num_vertices`) on `device`.
    pub fn new(num_vertices: usize, faces: &[[u32; 3]], device: &Device) -> Result<Self> {
        validate_faces(num_vertices, faces)?;
        let (_, incident) = edge_faces(faces);
        let (mut first, mut second) = (Vec::new(), Vec::new());
        for fs in &incident {
            for (i, &a) in fs.iter().enumerate() {
                for &b in &fs[i + 1..] {
                    first.push(i64::from(a));
                    second.push(i64::from(b));
                }
            }
        }
        let p = first.len();
        Ok(FacePairs {
            faces: FaceIndices::new(num_vertices, faces, device)?,
            first: Tensor::from_data(TensorData::new(first, [p]), device),
            second: Tensor::from_data(TensorData::new(second, [p]), device),
            num_pairs: p,
        })
    }

    /// `P`, the number of adjacent face pairs.
    pub fn num_pairs(&self) -> usize {
        self.num_pairs
    }

    /// The face index tensors.
    pub fn faces(&self) -> &FaceIndices {
        &self.faces
    }
}

/// `1 − n_f · n_g` for every pair of faces `(f, g)` sharing an edge, with unit face normals
/// of `x` (`[V, 3]`; normals from the corner order, so the mesh must be consistently
/// oriented). 0 for coplanar neighbours, 2 for a fold-back. PyTorch3D
/// `mesh_normal_consistency` (which forms the same normals from the edge and the two
/// opposite vertices).
///
/// Normals are `a / sqrt(‖a‖² + eps²)` (finite at degenerate faces). `reduction`: `None` →
/// `[P]` in [`FacePairs`] order; `Mean` (PyTorch3D's value for one mesh) / `Sum` → `[1]`.
pub fn normal_consistency_loss(
    x: &Tensor<2>,
    pairs: &FacePairs,
    reduction: Reduction,
    eps: f64,
) -> Result<Tensor<1>> {
    pairs
        .faces
        .check_vertices(x, "normal-consistency positions")?;
    let n = face_normals(x, &pairs.faces, eps);
    let a = n.clone().select(0, pairs.first.clone());
    let b = n.select(0, pairs.second.clone());
    let cos = (a * b).sum_dim(1).reshape([pairs.num_pairs]);
    Ok(reduce(cos.neg().add_scalar(1.0), None, reduction))
}
