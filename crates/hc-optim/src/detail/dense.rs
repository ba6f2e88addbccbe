//! The dense template of a coarse head and the dense vertices of its posed versions.

use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::mesh::VertexRegions;
use hc_geom::subdiv::{SubdivisionOperator, SubdivisionParams};
use hc_geom::uv::{CornerParents, UvLayout, subdivide_with_parents, transfer_layout};
use serde::{Deserialize, Serialize};

use crate::error::{OptimError, Result};

/// How the dense vertices of a re-posed coarse mesh (same topology) are derived.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Derivation {
    /// `X = S·C`: the subdivision's linear operator applied to the new coarse vertices
    /// (exactly the Butterfly surface of the new mesh, edge choices of the template's).
    Subdivision,
    /// `x_i = Σ_k λ_ik C[f_i][k]`: each dense vertex at its fixed barycentrics in its coarse
    /// triangle (the official route: the dense surface lies on the flat coarse triangles).
    Barycentric,
}

/// A coarse head subdivided once, with everything sampling and animation reuse.
#[derive(Clone, Debug)]
pub struct DenseTemplate {
    /// The coarse mesh it was built from.
    pub coarse: TriMesh,
    /// `[V', V]` linear coarse → dense operator.
    pub operator: SubdivisionOperator,
    /// `[V']` coarse face and barycentrics of every dense vertex.
    pub parent: Vec<(u32, Vec3)>,
    /// The dense mesh (the coarse mesh's units), without UVs.
    pub mesh: TriMesh,
    /// Face-corner UVs of the dense faces in the coarse layout.
    pub layout: UvLayout,
    /// The coarse regions carried to the dense vertices.
    pub regions: VertexRegions,
}

impl DenseTemplate {
    /// Subdivide `coarse` (scaled by `working_scale` so the thresholds apply in working
    /// units), transfer `layout` (face-corner UVs of the coarse faces) exactly through the
    /// corner parents, carry `regions` (coarse vertex ids; may be empty).
    pub fn build(
        coarse: &TriMesh,
        layout: &UvLayout,
        regions: &VertexRegions,
        params: &SubdivisionParams,
        working_scale: f32,
    ) -> Result<DenseTemplate> {
        layout.check_topology(coarse.num_vertices(), coarse.faces())?;
        let s = working_scale;
        let bare = coarse.with_corner_uvs(None)?.map_positions(|p| p * s)?;
        let (sub, parents) = subdivide_with_parents(&bare, params)?;
        let mesh = sub.mesh.with_corner_uvs(None)?.map_positions(|p| p / s)?;
        let dense_layout = transfer_layout(&parents, coarse.faces(), layout)?;
        let parent = vertex_parents(mesh.num_vertices(), mesh.faces(), &parents)?;
        let regions = sub.operator.carry_regions(regions)?;
        Ok(DenseTemplate {
            coarse: coarse.with_corner_uvs(None)?,
            operator: sub.operator,
            parent,
            mesh,
            layout: dense_layout,
            regions,
        })
    }

    /// `[V']` dense vertices of a coarse mesh of the template's topology with vertices
    /// `coarse` `[V]` (posed, re-shaped, moved).
    pub fn derive(&self, coarse: &[Vec3], how: Derivation) -> Result<Vec<Vec3>> {
        if coarse.len() != self.coarse.num_vertices() {
            return Err(OptimError::InvalidArgument(format!(
                "{} coarse vertices for a template of {}",
                coarse.len(),
                self.coarse.num_vertices()
            )));
        }
        match how {
            Derivation::Subdivision => Ok(self.operator.apply(coarse)?),
            Derivation::Barycentric => {
                let faces = self.coarse.faces();
                Ok(self
                    .parent
                    .iter()
                    .map(|&(f, l)| {
                        let t = faces[f as usize];
                        coarse[t[0] as usize] * l.x
                            + coarse[t[1] as usize] * l.y
                            + coarse[t[2] as usize] * l.z
                    })
                    .collect())
            }
        }
    }
}

/// `[V']` coarse face and barycentrics of every dense vertex: those of its first corner.
fn vertex_parents(
    num_vertices: usize,
    faces: &[[u32; 3]],
    parents: &CornerParents,
) -> Result<Vec<(u32, Vec3)>> {
    let mut out: Vec<Option<(u32, Vec3)>> = vec![None; num_vertices];
    for (f, face) in faces.iter().enumerate() {
        for k in 0..3 {
            let slot = &mut out[face[k] as usize];
            if slot.is_none() {
                *slot = Some((parents.face[f][k], parents.bary[f][k]));
            }
        }
    }
    out.into_iter()
        .enumerate()
        .map(|(v, p)| {
            p.ok_or_else(|| {
                OptimError::InvalidArgument(format!("dense vertex {v} lies in no face"))
            })
        })
        .collect()
}
