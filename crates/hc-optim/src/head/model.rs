//! The head-model abstraction.
//!
//! A head model is a [`HeadTemplate`] (fixed topology, face-corner UVs, named regions)
//! plus a differentiable map from [`HeadParams`] to vertex positions. It is a trait so
//! that registration can run on FLAME ([`super::flame::FlameModel`]) or on a built-in
//! procedural model without knowing which; both evaluate through [`super::lbs::LbsModel`].

use burn::tensor::Tensor;
use hc_geom::TriMesh;
use hc_geom::mesh::VertexRegions;

use super::landmarks::LandmarkEmbedding;
use super::params::{HeadParams, ParamDims};
use super::prior::ParamPrior;
use crate::error::{OptimError, Result};

/// A head model's fixed topology: the rest mesh (with face-corner UVs when known) and
/// named vertex regions (scalp, face, ears, …; may be empty).
#[derive(Clone, Debug)]
pub struct HeadTemplate {
    pub mesh: TriMesh,
    pub regions: VertexRegions,
}

/// Regions inside the head (FLAME's and ICT's names) that no scanner sees and no detail
/// covers: the eyeballs and the mouth's inside.
pub const HIDDEN_REGIONS: [&str; 3] = ["left_eyeball", "right_eyeball", "inner_mouth"];

impl HeadTemplate {
    /// The outer surface at `positions` (one per template vertex): the faces that touch no
    /// [`HIDDEN_REGIONS`] vertex, on the vertices they use (renumbered in order). A
    /// template without those regions is returned whole.
    pub fn outer_surface(&self, positions: &[glam::Vec3]) -> Result<TriMesh> {
        let n = self.mesh.num_vertices();
        if positions.len() != n {
            return Err(OptimError::InvalidArgument(format!(
                "{} positions for a template of {n} vertices",
                positions.len()
            )));
        }
        let mut hidden = vec![false; n];
        for name in HIDDEN_REGIONS {
            for &v in self.regions.get(name).unwrap_or(&[]) {
                if let Some(h) = hidden.get_mut(v as usize) {
                    *h = true;
                }
            }
        }
        let faces: Vec<[u32; 3]> = self
            .mesh
            .faces()
            .iter()
            .filter(|f| f.iter().all(|&v| !hidden[v as usize]))
            .copied()
            .collect();
        let mut new_index = vec![u32::MAX; n];
        let mut kept = Vec::new();
        for f in &faces {
            for &v in f {
                if new_index[v as usize] == u32::MAX {
                    new_index[v as usize] = kept.len() as u32;
                    kept.push(positions[v as usize]);
                }
            }
        }
        let faces = faces
            .iter()
            .map(|f| f.map(|v| new_index[v as usize]))
            .collect();
        Ok(TriMesh::new(kept, faces, None)?)
    }
}

/// A parametric head: parameters → vertices as a burn graph on the model's device.
pub trait HeadModel {
    /// The rest mesh and its regions.
    fn template(&self) -> &HeadTemplate;

    /// Widths of the parameter groups.
    fn dims(&self) -> ParamDims;

    /// Vertices `[B, V, 3]` for parameters of batch B (differentiable w.r.t. every group).
    fn vertices(&self, params: &HeadParams) -> Result<Tensor<3>>;

    /// The model's landmark embedding, if it has one.
    fn landmark_embedding(&self) -> Option<&LandmarkEmbedding>;

    /// How the parameters are distributed (random heads, fit ranges).
    fn prior(&self) -> ParamPrior {
        ParamPrior::default()
    }

    /// Names of the expression coefficients, when they have names (blendshapes).
    fn expression_names(&self) -> Vec<String> {
        Vec::new()
    }

    /// Landmarks `[B, L, 3]` for parameters of batch B.
    fn landmarks(&self, params: &HeadParams) -> Result<Tensor<3>> {
        let emb = self.landmark_embedding().ok_or_else(|| {
            OptimError::InvalidArgument("this head model has no landmark embedding".into())
        })?;
        Ok(emb.landmarks(self.vertices(params)?))
    }
}
