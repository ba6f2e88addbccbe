//! The corner index tensors of a triangle list, built once per topology.

use burn::tensor::{Device, Int, Tensor, TensorData};

use crate::error::{GeomError, Result};

/// A triangle list as three `[F]` int tensors (corner 0, 1, 2 of every face), validated
/// against the vertex count, for gathers of `[V, C]` per-vertex tensors.
#[derive(Clone, Debug)]
pub struct FaceIndices {
    /// `corners[k][f]` is vertex `faces[f][k]`; each `[F]`.
    pub corners: [Tensor<1, Int>; 3],
    /// All corners flat, `[3F]`: face `f`'s corners at `3f, 3f+1, 3f+2`.
    pub flat: Tensor<1, Int>,
    num_vertices: usize,
    num_faces: usize,
}

impl FaceIndices {
    /// Build from `faces` (`[F][3]` vertex indices, each `< num_vertices`) on `device`.
    pub fn new(num_vertices: usize, faces: &[[u32; 3]], device: &Device) -> Result<Self> {
        validate_faces(num_vertices, faces)?;
        let column = |k: usize| -> Tensor<1, Int> {
            let v: Vec<i64> = faces.iter().map(|f| i64::from(f[k])).collect();
            Tensor::from_data(TensorData::new(v, [faces.len()]), device)
        };
        let flat: Vec<i64> = faces.iter().flat_map(|f| f.map(i64::from)).collect();
        Ok(FaceIndices {
            corners: [column(0), column(1), column(2)],
            flat: Tensor::from_data(TensorData::new(flat, [faces.len() * 3]), device),
            num_vertices,
            num_faces: faces.len(),
        })
    }

    /// `V`, the number of vertices the faces index into.
    pub fn num_vertices(&self) -> usize {
        self.num_vertices
    }

    /// `F`.
    pub fn num_faces(&self) -> usize {
        self.num_faces
    }

    /// The three corner positions of every face: `x` `[V, C]` → three `[F, C]`.
    pub fn gather_corners(&self, x: &Tensor<2>) -> [Tensor<2>; 3] {
        self.corners.clone().map(|c| x.clone().select(0, c))
    }

    /// `Err` unless `x` is `[V, C]` with this `V`.
    pub fn check_vertices(&self, x: &Tensor<2>, what: &str) -> Result<()> {
        let [v, _] = x.dims();
        if v != self.num_vertices {
            return Err(GeomError::ShapeMismatch(format!(
                "{what} has {v} rows but the topology has {} vertices",
                self.num_vertices
            )));
        }
        Ok(())
    }
}

/// `Err` naming the first face that indexes past `num_vertices` or repeats a vertex.
pub(crate) fn validate_faces(num_vertices: usize, faces: &[[u32; 3]]) -> Result<()> {
    for (fi, f) in faces.iter().enumerate() {
        if let Some(&bad) = f.iter().find(|&&v| v as usize >= num_vertices) {
            return Err(GeomError::InvalidMesh(format!(
                "face {fi} references vertex {bad}, but there are only {num_vertices} vertices"
            )));
        }
        if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
            return Err(GeomError::InvalidMesh(format!(
                "face {fi} repeats a vertex: {f:?}"
            )));
        }
    }
    Ok(())
}
