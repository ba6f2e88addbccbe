//! The built-in procedural head: a FLAME-like parametric model that needs no download.
//!
//! - **Surface**: an analytic, watertight skin (cranium, face with nose, brow, eye
//!   sockets, cheek bones, lips, chin and jaw, ears, neck with a closed cap; see
//!   [`shape`]) sampled on a ring grid, plus two closed eyeball spheres — FLAME scale
//!   (metres, y up, z forward, x to the subject's left, head ≈ 0.22 m tall without the
//!   neck). Default: 60 rings × 80 segments, 5,126 vertices, 10,240 faces.
//! - **UVs**: face-corner UVs in a HeadCraft-like custom layout: the face on the left
//!   half (u < 0.5, with the eyeball hemispheres in its corners), scalp, ears and neck
//!   on the right half; no triangle straddles u = 0.5.
//! - **Regions** mirroring FLAME's masks ([`rig::regions`]).
//! - **Parameters** as FLAME: identity β (16 knobs, linearised: [`shape::IDENTITY_NAMES`]),
//!   expression ψ (10 fields: [`shape::EXPRESSION_NAMES`]), pose θ for FLAME's five
//!   joints (global, neck, jaw, eyes) and a translation, evaluated by the same
//!   [`LbsModel`] as FLAME. It has no pose correctives (P = 0).
//! - **Landmarks**: FLAME's 68 in iBUG order.
//!
//! Everything is deterministic: there is no randomness in the construction.
//! [`ProceduralModel::on_template`] instead puts a synthetic smooth basis on any given
//! template (e.g. the real FLAME mesh), for tests on real topology.

pub mod mesh;
pub mod rig;
pub mod shape;
mod synthetic_basis;

use burn::tensor::{Device, Tensor};
use glam::{DVec3, Vec3};
use hc_geom::TriMesh;
use serde::{Deserialize, Serialize};

use super::kintree::KinematicTree;
use super::landmarks::LandmarkEmbedding;
use super::lbs::{LbsData, LbsModel, LbsOutput};
use super::model::{HeadModel, HeadTemplate};
use super::params::{HeadParams, ParamDims};
use super::prior::{ExpressionPrior, ParamPrior};
use crate::error::{OptimError, Result};

pub use synthetic_basis::SyntheticBasisConfig;

/// Resolution and basis sizes of the procedural head.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProceduralConfig {
    /// Skin rings between the two poles (≥ 8).
    pub rings: usize,
    /// Segments per ring (even, ≥ 8).
    pub segments: usize,
    /// Icosphere level of each eyeball (0–4).
    pub eyeball_level: u32,
    /// Identity components (≤ [`shape::NUM_IDENTITY`]).
    pub num_shape: usize,
    /// Expression components (≤ [`shape::NUM_EXPRESSION`]).
    pub num_expression: usize,
}

impl Default for ProceduralConfig {
    fn default() -> Self {
        ProceduralConfig {
            rings: 60,
            segments: 80,
            eyeball_level: 2,
            num_shape: shape::NUM_IDENTITY,
            num_expression: shape::NUM_EXPRESSION,
        }
    }
}

impl ProceduralConfig {
    /// A coarse variant for fast tests (28 × 36 skin, 1,094 vertices).
    pub fn coarse() -> Self {
        ProceduralConfig {
            rings: 28,
            segments: 36,
            eyeball_level: 1,
            ..Default::default()
        }
    }

    fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(OptimError::InvalidArgument(m));
        if self.rings < 8 {
            return bad(format!(
                "procedural head needs ≥ 8 rings, got {}",
                self.rings
            ));
        }
        if self.segments < 8 || self.segments % 2 != 0 {
            return bad(format!(
                "procedural head needs an even number ≥ 8 of segments, got {}",
                self.segments
            ));
        }
        if self.eyeball_level > 4 {
            return bad(format!("eyeball level {} > 4", self.eyeball_level));
        }
        if self.num_shape > shape::NUM_IDENTITY || self.num_expression > shape::NUM_EXPRESSION {
            return bad(format!(
                "at most {} identity and {} expression components, got {} and {}",
                shape::NUM_IDENTITY,
                shape::NUM_EXPRESSION,
                self.num_shape,
                self.num_expression
            ));
        }
        Ok(())
    }
}

/// The procedural head on the CPU: mesh (with UVs), regions, landmarks and LBS arrays.
#[derive(Clone, Debug)]
pub struct ProceduralHead {
    pub template: HeadTemplate,
    pub landmarks: LandmarkEmbedding,
    pub lbs: LbsData,
    /// The first `skin_faces` faces are the skin; the rest are the two eyeballs.
    pub skin_faces: usize,
    pub config: ProceduralConfig,
}

/// Central-difference step (knob units) of the identity linearisation.
const FD_STEP: f64 = 1e-3;

fn flatten(p: &[DVec3]) -> Vec<f64> {
    p.iter().flat_map(|v| [v.x, v.y, v.z]).collect()
}

impl ProceduralHead {
    /// Build the head (deterministic). Errors only on an invalid `config`.
    pub fn build(config: ProceduralConfig) -> Result<Self> {
        config.validate()?;
        let grid = mesh::Grid::new(config.rings, config.segments, config.eyeball_level);
        let zero = [0.0; shape::NUM_IDENTITY];
        let rest = grid.positions(&zero);
        let rest32: Vec<Vec3> = rest.iter().map(|p| p.as_vec3()).collect();
        let faces = grid.faces();
        let regions = rig::regions(&grid, &rest32)?;
        let face_region = regions.mask(&["face"], grid.num_vertices())?;
        let uvs = mesh::corner_uvs(&grid, &faces, &rest32, &face_region);
        let mesh = TriMesh::new(rest32.clone(), faces, Some(uvs))?;

        let nv3 = 3 * grid.num_vertices();
        let mut shape_basis = Vec::with_capacity(config.num_shape * nv3);
        for k in 0..config.num_shape {
            let (mut plus, mut minus) = (zero, zero);
            plus[k] = FD_STEP;
            minus[k] = -FD_STEP;
            let (a, b) = (grid.positions(&plus), grid.positions(&minus));
            shape_basis.extend(
                a.iter()
                    .zip(&b)
                    .flat_map(|(a, b)| ((*a - *b) / (2.0 * FD_STEP)).to_array()),
            );
        }
        let n_skin = grid.num_skin();
        let mut expression_basis = Vec::with_capacity(config.num_expression * nv3);
        for e in 0..config.num_expression {
            expression_basis.extend(rest.iter().enumerate().flat_map(|(v, p)| {
                if v < n_skin {
                    shape::expression_field(e, *p).to_array()
                } else {
                    [0.0; 3]
                }
            }));
        }
        let joints = rig::joint_positions(&zero);
        let joint_regressor = rig::joint_regressor(&grid, &rest, &joints)?;
        let skin_faces = grid.num_skin_faces();
        let (lf, lb) = rig::landmarks(&mesh, skin_faces)?;
        let landmarks = LandmarkEmbedding::new(lf, lb, mesh.faces())?;
        let lbs = LbsData {
            // The template in f64 as computed, so zero parameters give it exactly in f64.
            template: flatten(&rest),
            shape_basis,
            expression_basis,
            pose_basis: vec![0.0; 36 * nv3],
            joint_regressor,
            weights: rig::skinning_weights(&grid),
            tree: KinematicTree::flame(),
        };
        Ok(ProceduralHead {
            template: HeadTemplate { mesh, regions },
            landmarks,
            lbs,
            skin_faces,
            config,
        })
    }
}

/// A head model evaluated by [`LbsModel`]: the procedural head, or a synthetic basis on a
/// given template.
#[derive(Clone, Debug)]
pub struct ProceduralModel {
    template: HeadTemplate,
    lbs: LbsModel,
    landmarks: Option<LandmarkEmbedding>,
}

impl ProceduralModel {
    /// The procedural head on `device`.
    pub fn new(config: ProceduralConfig, device: &Device) -> Result<Self> {
        Self::from_head(ProceduralHead::build(config)?, device)
    }

    /// Upload a built [`ProceduralHead`].
    pub fn from_head(head: ProceduralHead, device: &Device) -> Result<Self> {
        Ok(ProceduralModel {
            template: head.template,
            lbs: LbsModel::new(head.lbs, device)?,
            landmarks: Some(head.landmarks),
        })
    }

    /// A synthetic identity/expression basis on any `template` (e.g. the real FLAME mesh):
    /// see [`SyntheticBasisConfig`]. One joint (global rotation about the centroid).
    pub fn on_template(
        template: HeadTemplate,
        config: &SyntheticBasisConfig,
        device: &Device,
    ) -> Result<Self> {
        let (lbs, landmarks) = synthetic_basis::build(&template.mesh, config)?;
        Ok(ProceduralModel {
            template,
            lbs: LbsModel::new(lbs, device)?,
            landmarks: Some(landmarks),
        })
    }

    /// The LBS graph.
    pub fn lbs(&self) -> &LbsModel {
        &self.lbs
    }

    /// Vertices and posed joints.
    pub fn forward(&self, params: &HeadParams) -> Result<LbsOutput> {
        self.lbs.forward(params)
    }
}

impl HeadModel for ProceduralModel {
    fn template(&self) -> &HeadTemplate {
        &self.template
    }

    fn dims(&self) -> ParamDims {
        self.lbs.dims()
    }

    fn vertices(&self, params: &HeadParams) -> Result<Tensor<3>> {
        Ok(self.lbs.forward(params)?.vertices)
    }

    fn landmark_embedding(&self) -> Option<&LandmarkEmbedding> {
        self.landmarks.as_ref()
    }

    /// The procedural knobs are linearised around the mean head: identity N(0, 0.8²) and
    /// expression fields N(0, 0.6²) give plausible, non-degenerate heads.
    fn prior(&self) -> ParamPrior {
        ParamPrior {
            identity_std: 0.8,
            expression: ExpressionPrior::Gaussian { std: 0.6 },
        }
    }
}
