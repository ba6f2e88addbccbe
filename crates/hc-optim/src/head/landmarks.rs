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

    /// The landmarks `indices` (in that order) as an embedding of their own.
    pub fn subset(&self, indices: &[usize]) -> Result<Self> {
        let mut faces = Vec::with_capacity(indices.len());
        let mut barycentrics = Vec::with_capacity(indices.len());
        let mut corners = Vec::with_capacity(3 * indices.len());
        for &i in indices {
            if i >= self.len() {
                return Err(OptimError::InvalidArgument(format!(
                    "landmark {i} requested of an embedding with {}",
                    self.len()
                )));
            }
            faces.push(self.faces[i]);
            barycentrics.push(self.barycentrics[i]);
            corners.extend_from_slice(&self.corners[3 * i..3 * i + 3]);
        }
        Ok(LandmarkEmbedding {
            faces,
            barycentrics,
            corners,
        })
    }

    /// Landmark positions `[L]` on a mesh with vertex positions `positions` (CPU; the
    /// same barycentric sum as [`LandmarkEmbedding::landmarks`]).
    pub fn points_on(&self, positions: &[glam::Vec3]) -> Result<Vec<glam::Vec3>> {
        self.corners
            .chunks_exact(3)
            .zip(&self.barycentrics)
            .map(|(c, b)| {
                let mut p = glam::DVec3::ZERO;
                for (&v, &w) in c.iter().zip(b) {
                    let q = positions.get(v as usize).ok_or_else(|| {
                        OptimError::InvalidArgument(format!(
                            "landmark corner {v} is beyond the mesh's {} vertices",
                            positions.len()
                        ))
                    })?;
                    p += q.as_dvec3() * w;
                }
                Ok(p.as_vec3())
            })
            .collect()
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
