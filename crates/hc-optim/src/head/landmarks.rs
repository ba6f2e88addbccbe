//! Landmarks embedded in a mesh's surface by barycentric coordinates (FLAME's
//! `lmk_faces_idx` / `lmk_bary_coords`): l = Σ_c b_c · v[f_c].

use burn::tensor::{Device, Int, Tensor, TensorData};
use hc_geom::backend::default_float_dtype;
use hc_geom::tensor::floats_to_tensor;

use crate::error::{OptimError, Result};

/// L landmarks, each a face and barycentric coordinates in it.
#[derive(Clone, Debug, PartialEq)]
pub struct LandmarkEmbedding {
    faces: Vec<u32>,
    barycentrics: Vec<[f64; 3]>,
    /// The three vertex indices of each landmark's face, `[L · 3]`.
    corners: Vec<u32>,
}

impl LandmarkEmbedding {
    /// Landmarks on faces `faces[l]` of `mesh_faces` with barycentrics `barycentrics[l]`
    /// (finite; they need not sum to one, as some exports store slightly off values).
    pub fn new(
        faces: Vec<u32>,
        barycentrics: Vec<[f64; 3]>,
        mesh_faces: &[[u32; 3]],
    ) -> Result<Self> {
        if faces.len() != barycentrics.len() {
            return Err(OptimError::InvalidArgument(format!(
                "{} landmark faces but {} barycentric triples",
                faces.len(),
                barycentrics.len()
            )));
        }
        let mut corners = Vec::with_capacity(3 * faces.len());
        for (l, (&f, b)) in faces.iter().zip(&barycentrics).enumerate() {
            let face = mesh_faces.get(f as usize).ok_or_else(|| {
                OptimError::InvalidArgument(format!(
                    "landmark {l} is on face {f}, but the mesh has {} faces",
                    mesh_faces.len()
                ))
            })?;
            if b.iter().any(|x| !x.is_finite()) {
                return Err(OptimError::InvalidArgument(format!(
                    "landmark {l} has non-finite barycentrics {b:?}"
                )));
            }
            corners.extend_from_slice(face);
        }
        Ok(LandmarkEmbedding {
            faces,
            barycentrics,
            corners,
        })
    }

    /// Number of landmarks L.
    pub fn len(&self) -> usize {
        self.faces.len()
    }

    /// No landmarks.
    pub fn is_empty(&self) -> bool {
        self.faces.is_empty()
    }

    /// Face of each landmark, `[L]`.
    pub fn faces(&self) -> &[u32] {
        &self.faces
    }

    /// Barycentrics of each landmark, `[L]`.
    pub fn barycentrics(&self) -> &[[f64; 3]] {
        &self.barycentrics
    }

    /// Landmarks `[B, L, 3]` of vertices `[B, V, 3]` (a gather of the face corners and a
    /// barycentric sum; differentiable w.r.t. the vertices). The barycentrics are
    /// uploaded in the device's default float dtype.
    pub fn landmarks(&self, vertices: Tensor<3>) -> Tensor<3> {
        let [batch, _, _] = vertices.dims();
        let device: Device = vertices.device();
        let l = self.len();
        let idx: Vec<i64> = self.corners.iter().map(|&i| i64::from(i)).collect();
        let idx = Tensor::<1, Int>::from_data(TensorData::new(idx, [3 * l]), &device);
        let bary: Vec<f64> = self.barycentrics.iter().flatten().copied().collect();
        let bary = floats_to_tensor(bary, [1, l, 3, 1], &device, default_float_dtype(&device));
        (vertices.select(1, idx).reshape([batch, l, 3, 3]) * bary)
            .sum_dim(2)
            .reshape([batch, l, 3])
    }
}
