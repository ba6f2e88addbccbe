//! The ICT Face Model as a head model: a linear morphable model of the whole head from
//! Light Stage scans (Li et al., *Learning Formation of Physically-Based Face
//! Attributes*, CVPR 2020; ICT-FaceKit, MIT licence).
//!
//! ```text
//! v(β, ψ, θ, t) = R(θ_global) · (T + S·β + E·ψ − J) + J + t
//! ```
//!
//! with T the neutral mesh, S the identity modes (β ≈ N(0, 1)), E the 53 ARKit-style
//! expression blendshapes (ψ ∈ [0, 1]; the jaw and mouth are blendshapes: `jawOpen`,
//! `mouthSmile_L`, …), and one joint J — the mean of ICT's rigid-alignment vertices —
//! for the global rotation. It is evaluated by the same [`LbsModel`] graph as FLAME
//! (one joint, no pose correctives).
//!
//! The template ([`template`]) is the skin plus the eyes and the inner mouth as separate,
//! frozen parts, in the two-half UV layout; regions carry FLAME's names ([`regions`]);
//! landmarks are ICT's 68 iBUG vertices. Metres in the API (ICT stores centimetres).
//! [`IctArrays::embedded`] is the subset built into this crate (50 identity modes), the
//! default head of the pipeline; [`IctArrays::load`] reads the full model.

mod arrays;
pub mod regions;
pub mod template;

use burn::tensor::{Device, Tensor};
use glam::Vec3;
use serde::{Deserialize, Serialize};

pub use arrays::{EMBEDDED_NAME, IctArrays};
pub use template::{IctPart, IctTemplate};

use super::kintree::KinematicTree;
use super::landmarks::LandmarkEmbedding;
use super::lbs::{LbsData, LbsModel};
use super::model::{HeadModel, HeadTemplate};
use super::params::{HeadParams, ParamDims};
use super::prior::{ExpressionPrior, ParamPrior};
use crate::error::{OptimError, Result};

/// ICT stores centimetres; the API speaks metres.
const METRES_PER_UNIT: f64 = 0.01;

/// How many of the model's modes to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct IctConfig {
    /// Identity modes (the strongest first); `None`: all the arrays hold.
    pub num_identity: Option<usize>,
    /// Expression blendshapes (in ICT's order); `None`: all.
    pub num_expression: Option<usize>,
}

impl Default for IctConfig {
    fn default() -> Self {
        IctConfig {
            num_identity: None,
            num_expression: None,
        }
    }
}

/// The ICT head on the CPU: template (metres, UVs, regions), landmarks and LBS arrays.
#[derive(Clone, Debug)]
pub struct IctHead {
    pub template: HeadTemplate,
    pub landmarks: LandmarkEmbedding,
    pub lbs: LbsData,
    /// The first `skin_faces` faces are skin; the rest are eyes and inner mouth.
    pub skin_faces: usize,
    /// Names of the expression blendshapes in use, in parameter order.
    pub expression_names: Vec<String>,
    /// Where the arrays came from.
    pub origin: String,
}

impl IctHead {
    /// Build from validated arrays.
    pub fn build(arrays: &IctArrays, config: IctConfig) -> Result<Self> {
        let pick = |want: Option<usize>, have: usize, what: &str| match want {
            None => Ok(have),
            Some(n) if n <= have => Ok(n),
            Some(n) => Err(OptimError::InvalidArgument(format!(
                "{}: {n} {what} requested, the model has {have}",
                arrays.origin
            ))),
        };
        let num_identity = pick(config.num_identity, arrays.num_identity, "identity modes")?;
        let num_expression = pick(
            config.num_expression,
            arrays.expression_names.len(),
            "expression blendshapes",
        )?;
        let cut = IctTemplate::build(arrays)?;
        let nv_ict = arrays.num_vertices();
        let mut to_template = vec![u32::MAX; nv_ict];
        for (t, &v) in cut.source_vertex.iter().enumerate() {
            to_template[v as usize] = t as u32;
        }
        let landmark_vertices: Vec<u32> = arrays
            .landmarks68
            .iter()
            .map(|&v| {
                Some(to_template[v as usize])
                    .filter(|&t| t != u32::MAX)
                    .ok_or_else(|| OptimError::BadValue {
                        origin: arrays.origin.clone(),
                        key: "landmarks68".into(),
                        reason: format!("vertex {v} is not on the skin"),
                    })
            })
            .collect::<Result<_>>()?;
        let regions = regions::regions(&cut, &landmark_vertices)?;
        let (faces, barycentrics) = vertex_landmarks(&cut, &landmark_vertices)?;

        let scale = METRES_PER_UNIT as f32;
        let rest: Vec<Vec3> = cut.mesh.positions().iter().map(|p| *p * scale).collect();
        let mesh = cut.mesh.with_positions(rest)?;
        let landmarks = LandmarkEmbedding::new(faces, barycentrics, mesh.faces())?;

        let nv = cut.source_vertex.len();
        let gather = |deltas: &[f32], k: usize| -> Vec<f64> {
            let base = k * 3 * nv_ict;
            cut.source_vertex
                .iter()
                .flat_map(|&v| {
                    let i = base + 3 * v as usize;
                    [deltas[i], deltas[i + 1], deltas[i + 2]].map(|x| x as f64 * METRES_PER_UNIT)
                })
                .collect()
        };
        let shape_basis: Vec<f64> = (0..num_identity)
            .flat_map(|k| gather(&arrays.identity_deltas, k))
            .collect();
        let expression_basis: Vec<f64> = (0..num_expression)
            .flat_map(|k| gather(&arrays.expression_deltas, k))
            .collect();
        // The rotation centre: ICT's rigid vertices (the skull), else the whole skin.
        let rigid: Vec<u32> = arrays
            .rigid_vertices
            .iter()
            .map(|&v| to_template[v as usize])
            .filter(|&t| t != u32::MAX)
            .collect();
        let centre_set: Vec<u32> = if rigid.is_empty() {
            let mut skin: Vec<u32> = mesh.faces()[..cut.skin_faces]
                .iter()
                .flatten()
                .copied()
                .collect();
            skin.sort_unstable();
            skin.dedup();
            skin
        } else {
            rigid
        };
        let mut joint_regressor = vec![0.0; nv];
        for &v in &centre_set {
            joint_regressor[v as usize] = 1.0 / centre_set.len() as f64;
        }
        let lbs = LbsData {
            template: mesh
                .positions()
                .iter()
                .zip(&cut.source_vertex)
                .flat_map(|(_, &v)| {
                    let i = 3 * v as usize;
                    [0, 1, 2].map(|c| arrays.neutral[i + c] as f64 * METRES_PER_UNIT)
                })
                .collect(),
            shape_basis,
            expression_basis,
            pose_basis: Vec::new(),
            joint_regressor,
            weights: vec![1.0; nv],
            tree: KinematicTree::new(vec![None], &arrays.origin)?,
        };
        Ok(IctHead {
            template: HeadTemplate { mesh, regions },
            landmarks,
            lbs,
            skin_faces: cut.skin_faces,
            expression_names: arrays.expression_names[..num_expression].to_vec(),
            origin: arrays.origin.clone(),
        })
    }
}

/// Each landmark vertex as a face of the skin and the barycentric 1 at its corner.
fn vertex_landmarks(cut: &IctTemplate, vertices: &[u32]) -> Result<(Vec<u32>, Vec<[f64; 3]>)> {
    let skin = &cut.mesh.faces()[..cut.skin_faces];
    let mut corner_of = vec![None::<(u32, usize)>; cut.mesh.num_vertices()];
    for (f, t) in skin.iter().enumerate() {
        for (c, &v) in t.iter().enumerate() {
            corner_of[v as usize].get_or_insert((f as u32, c));
        }
    }
    vertices
        .iter()
        .map(|&v| {
            let (f, c) = corner_of[v as usize].ok_or_else(|| {
                OptimError::InvalidArgument(format!("landmark vertex {v} is on no skin face"))
            })?;
            let mut b = [0.0; 3];
            b[c] = 1.0;
            Ok((f, b))
        })
        .collect::<Result<Vec<_>>>()
        .map(|v| v.into_iter().unzip())
}

/// The ICT Face Model evaluated by [`LbsModel`] on one device.
#[derive(Clone, Debug)]
pub struct IctModel {
    template: HeadTemplate,
    lbs: LbsModel,
    landmarks: LandmarkEmbedding,
    skin_faces: usize,
    expression_names: Vec<String>,
}

impl IctModel {
    /// The built-in subset on `device`.
    pub fn embedded(config: IctConfig, device: &Device) -> Result<Self> {
        Self::from_head(IctHead::build(&IctArrays::embedded()?, config)?, device)
    }

    /// The model at `path` (an ICT-FaceKit `.npz` or a folder holding `ict_facekit.npz`).
    pub fn load(
        path: impl AsRef<std::path::Path>,
        config: IctConfig,
        device: &Device,
    ) -> Result<Self> {
        Self::from_head(IctHead::build(&IctArrays::load(path)?, config)?, device)
    }

    /// Upload a built head.
    pub fn from_head(head: IctHead, device: &Device) -> Result<Self> {
        Ok(IctModel {
            template: head.template,
            lbs: LbsModel::new(head.lbs, device)?,
            landmarks: head.landmarks,
            skin_faces: head.skin_faces,
            expression_names: head.expression_names,
        })
    }

    /// The first `skin_faces()` template faces are skin.
    pub fn skin_faces(&self) -> usize {
        self.skin_faces
    }

    /// Expression blendshape names, in parameter order.
    pub fn expression_names(&self) -> &[String] {
        &self.expression_names
    }

    /// Parameter index of blendshape `name`.
    pub fn expression_index(&self, name: &str) -> Option<usize> {
        self.expression_names.iter().position(|n| n == name)
    }

    /// The LBS graph.
    pub fn lbs(&self) -> &LbsModel {
        &self.lbs
    }
}

impl HeadModel for IctModel {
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
        Some(&self.landmarks)
    }

    fn prior(&self) -> ParamPrior {
        ParamPrior {
            identity_std: 1.0,
            expression: ExpressionPrior::Blendshapes,
        }
    }

    fn expression_names(&self) -> Vec<String> {
        self.expression_names.clone()
    }
}
