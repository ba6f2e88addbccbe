//! Edge losses: HeadCraft's offset-smoothness term and PyTorch3D's edge-length term.

use burn::tensor::{Device, Int, Tensor, TensorData};

use super::{Reduction, check_len, reduce};
use crate::diff::{FaceIndices, validate_faces};
use crate::error::{GeomError, Result};
use crate::mesh::unique_edges;

/// The unique undirected edges of a topology as two `[E]` int tensors (endpoints `a < b`).
#[derive(Clone, Debug)]
pub struct MeshEdges {
    a: Tensor<1, Int>,
    b: Tensor<1, Int>,
    num_edges: usize,
    num_vertices: usize,
}

impl MeshEdges {
    /// Build from `faces` (`[F][3]`, indices `< num_vertices`) on `device`.
    pub fn new(num_vertices: usize, faces: &[[u32; 3]], device: &Device) -> Result<Self> {
        validate_faces(num_vertices, faces)?;
        let edges = unique_edges(faces);
        let col = |k: usize| {
            let v: Vec<i64> = edges.iter().map(|e| i64::from(e[k])).collect();
            Tensor::from_data(TensorData::new(v, [edges.len()]), device)
        };
        Ok(MeshEdges {
            a: col(0),
            b: col(1),
            num_edges: edges.len(),
            num_vertices,
        })
    }

    /// `E`.
    pub fn num_edges(&self) -> usize {
        self.num_edges
    }

    /// `x_b − x_a` for every edge: `[V, C]` → `[E, C]`.
    pub fn differences(&self, x: &Tensor<2>) -> Result<Tensor<2>> {
        let [v, _] = x.dims();
        if v != self.num_vertices {
            return Err(GeomError::ShapeMismatch(format!(
                "edge input has {v} rows but the topology has {} vertices",
                self.num_vertices
            )));
        }
        Ok(x.clone().select(0, self.b.clone()) - x.clone().select(0, self.a.clone()))
    }
}

/// HeadCraft's edge term on offsets `D` (`[V, 3]`):
/// `Σ_{(i,j) ∈ {(0,1),(1,2),(2,0)}} (1/F) Σ_f ‖D_{f_j} − D_{f_i}‖²`, i.e. for each of the three
/// vertex pairs of every face the mean over faces of the squared difference, summed over the
/// three pairs (interior edges count twice). HeadCraft stage 1 (Sevastopolsky et al. 2025,
/// see `docs/method.md` §2); not PyTorch3D's `mesh_edge_loss`.
///
/// `reduction`: `None` → per-face `Σ_pairs ‖·‖²` `[F]`; `Mean` → the HeadCraft value `[1]`;
/// `Sum` → `[1]`. Smooth everywhere (no square root).
pub fn edge_loss_headcraft(
    offsets: &Tensor<2>,
    faces: &FaceIndices,
    reduction: Reduction,
) -> Result<Tensor<1>> {
    faces.check_vertices(offsets, "edge-loss offsets")?;
    let d = faces.gather_corners(offsets);
    let f = faces.num_faces();
    let per_face = [(0, 1), (1, 2), (2, 0)]
        .into_iter()
        .map(|(i, j)| {
            let e = d[j].clone() - d[i].clone();
            (e.clone() * e).sum_dim(1)
        })
        .reduce(|a, b| a + b)
        .map(|t| t.reshape([f]));
    match per_face {
        Some(t) => Ok(reduce(t, None, reduction)),
        None => Err(GeomError::InvalidArgument("edge loss on zero faces".into())),
    }
}

/// PyTorch3D's `mesh_edge_loss`: `(‖x_b − x_a‖ − t)²` per unique edge, `x` `[V, 3]`.
///
/// `target_length = 0` uses `‖x_b − x_a‖²` directly (smooth); otherwise the length is
/// `sqrt(‖·‖² + eps²)` (finite gradient for a collapsed edge). `weights` `[E]` (edge order
/// of [`MeshEdges`]) optional. `reduction`: `None` → `[E]`, `Mean` (PyTorch3D's value for
/// one mesh) / `Sum` → `[1]`.
pub fn edge_length_loss(
    x: &Tensor<2>,
    edges: &MeshEdges,
    target_length: f64,
    weights: Option<Tensor<1>>,
    reduction: Reduction,
    eps: f64,
) -> Result<Tensor<1>> {
    if !target_length.is_finite() || target_length < 0.0 {
        return Err(GeomError::InvalidArgument(format!(
            "target edge length must be finite and ≥ 0, got {target_length}"
        )));
    }
    if let Some(w) = &weights {
        check_len(w, edges.num_edges, "edge weights")?;
    }
    let e = edges.num_edges;
    let d = edges.differences(x)?;
    let len2 = (d.clone() * d).sum_dim(1).reshape([e]);
    let per_edge = if target_length == 0.0 {
        len2
    } else {
        let dev = len2.add_scalar(eps * eps).sqrt().sub_scalar(target_length);
        dev.clone() * dev
    };
    Ok(reduce(per_edge, weights, reduction))
}
