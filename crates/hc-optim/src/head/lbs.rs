//! Blendshapes, joint regression and linear blend skinning as one differentiable graph
//! (the FLAME / SMPL model: Li et al., *Learning a model of facial shape and expression
//! from 4D scans*, SIGGRAPH Asia 2017, eqs. 1–5; Loper et al., SMPL, 2015):
//!
//! ```text
//! T_P(β, ψ, θ) = T + S·β + E·ψ + P·vec(R_k(θ) − I, k ≥ 1)      (shaped, posed template)
//! J(β, ψ)      = 𝒥 · (T + S·β + E·ψ)                              (rest joints)
//! v_i          = Σ_k W_ik · A_k(θ, J) · T_P,i  + t                (skinning, translation)
//! ```
//!
//! A_k maps rest space to posed space for joint k: A_k = A_parent(k) ∘ L_k with
//! L_k(x) = R_k (x − J_k) + J_k (a rotation about the rest joint). This is the usual
//! G_k · translate(−J_k) of the SMPL code, written without the joint-relative offsets
//! J_k − J_parent so that θ = 0 gives A_k = id *exactly* (no `(J_p + (J_k − J_p)) − J_k`
//! rounding). Skinning is evaluated as `v + Σ_k W_ik (A_k(v) − v)`, which equals
//! `Σ_k W_ik A_k(v)` because skinning weights sum to one per vertex ([`LbsModel::new`]
//! checks this), and leaves a vertex bit-for-bit fixed when every joint it depends on is
//! at rest.

use burn::tensor::{DType, Device, Tensor};
use hc_geom::backend::default_float_dtype;
use hc_geom::tensor::floats_to_tensor;

use super::kintree::KinematicTree;
use super::params::{HeadParams, ParamDims};
use super::rotation::rodrigues;
use crate::error::{OptimError, Result};

/// Largest accepted |Σ_k W_ik − 1| (FLAME's weights sum to one to ~1e-7).
pub const WEIGHT_SUM_TOLERANCE: f64 = 1e-4;

/// CPU-side, row-major arrays of a blend-skinned model, already in graph layout.
#[derive(Clone, Debug)]
pub struct LbsData {
    /// Rest template T, `[V · 3]` (vertex-major, xyz).
    pub template: Vec<f64>,
    /// Identity basis S, `[n_shape, V · 3]`: row j is blendshape j.
    pub shape_basis: Vec<f64>,
    /// Expression basis E, `[n_expression, V · 3]`.
    pub expression_basis: Vec<f64>,
    /// Pose correctives P, `[9 · (J − 1), V · 3]`: row `9(k − 1) + 3r + c` multiplies
    /// `(R_k − I)[r][c]`.
    pub pose_basis: Vec<f64>,
    /// Joint regressor 𝒥, `[J, V]`.
    pub joint_regressor: Vec<f64>,
    /// Skinning weights W, `[V, J]`; rows sum to one.
    pub weights: Vec<f64>,
    /// Parents of the J joints.
    pub tree: KinematicTree,
}

/// The tensors of a blend-skinned model on one device (float dtype: the device default).
#[derive(Clone, Debug)]
pub struct LbsModel {
    num_vertices: usize,
    dims: ParamDims,
    template: Tensor<2>,
    shape_basis: Option<Tensor<2>>,
    expression_basis: Option<Tensor<2>>,
    pose_basis: Option<Tensor<2>>,
    joint_regressor: Tensor<2>,
    weights: Tensor<2>,
    tree: KinematicTree,
}

/// Posed vertices and joints of a batch.
#[derive(Clone, Debug)]
pub struct LbsOutput {
    /// `[B, V, 3]`, translation included.
    pub vertices: Tensor<3>,
    /// Posed joint positions `[B, J, 3]`, translation included.
    pub joints: Tensor<3>,
}

fn check_len(what: &str, got: usize, rows: usize, cols: usize) -> Result<()> {
    if got == rows * cols {
        Ok(())
    } else {
        Err(OptimError::InvalidArgument(format!(
            "{what} has {got} values, expected [{rows}, {cols}] = {}",
            rows * cols
        )))
    }
}

impl LbsModel {
    /// Upload `data` to `device` after checking its sizes against V = `template.len() / 3`
    /// and J = `tree.len()`, and that the skinning weights are finite and sum to one.
    pub fn new(data: LbsData, device: &Device) -> Result<Self> {
        let v3 = data.template.len();
        if v3 == 0 || !v3.is_multiple_of(3) {
            return Err(OptimError::InvalidArgument(format!(
                "template has {v3} values, expected a positive multiple of 3"
            )));
        }
        let nv = v3 / 3;
        let nj = data.tree.len();
        let n_shape = data.shape_basis.len() / v3;
        let n_expr = data.expression_basis.len() / v3;
        check_len("shape basis", data.shape_basis.len(), n_shape, v3)?;
        check_len("expression basis", data.expression_basis.len(), n_expr, v3)?;
        check_len("pose basis", data.pose_basis.len(), 9 * (nj - 1), v3)?;
        check_len("joint regressor", data.joint_regressor.len(), nj, nv)?;
        check_len("skinning weights", data.weights.len(), nv, nj)?;
        for (i, row) in data.weights.chunks_exact(nj).enumerate() {
            let sum: f64 = row.iter().sum();
            if !sum.is_finite() || (sum - 1.0).abs() > WEIGHT_SUM_TOLERANCE {
                return Err(OptimError::InvalidArgument(format!(
                    "skinning weights of vertex {i} sum to {sum}, expected 1"
                )));
            }
        }
        let dtype = default_float_dtype(device);
        let up = |values: Vec<f64>, rows: usize, cols: usize| -> Option<Tensor<2>> {
            (rows > 0).then(|| floats_to_tensor(values, [rows, cols], device, dtype))
        };
        Ok(LbsModel {
            num_vertices: nv,
            dims: ParamDims {
                shape: n_shape,
                expression: n_expr,
                joints: nj,
            },
            template: floats_to_tensor(data.template, [1, v3], device, dtype),
            shape_basis: up(data.shape_basis, n_shape, v3),
            expression_basis: up(data.expression_basis, n_expr, v3),
            pose_basis: up(data.pose_basis, 9 * (nj - 1), v3),
            joint_regressor: floats_to_tensor(data.joint_regressor, [nj, nv], device, dtype),
            weights: floats_to_tensor(data.weights, [nv, nj], device, dtype),
            tree: data.tree,
        })
    }

    /// Parameter widths.
    pub fn dims(&self) -> ParamDims {
        self.dims
    }

    /// Number of template vertices V.
    pub fn num_vertices(&self) -> usize {
        self.num_vertices
    }

    /// The kinematic tree.
    pub fn tree(&self) -> &KinematicTree {
        &self.tree
    }

    /// The float dtype of the model's tensors.
    pub fn dtype(&self) -> DType {
        self.template.dtype()
    }

    /// Shaped template T + S·β + E·ψ, `[B, V · 3]`.
    pub fn shaped_template(&self, params: &HeadParams) -> Result<Tensor<2>> {
        let batch = params.validate(self.dims)?;
        let mut v = self.template.clone().expand([batch, 3 * self.num_vertices]);
        if let Some(s) = &self.shape_basis {
            v = v + params.shape.clone().matmul(s.clone());
        }
        if let Some(e) = &self.expression_basis {
            v = v + params.expression.clone().matmul(e.clone());
        }
        Ok(v)
    }

    /// Rest joints 𝒥·v_shaped: `[B, V · 3]` → `[B, J, 3]`.
    pub fn regress_joints(&self, shaped: Tensor<2>) -> Tensor<3> {
        let [batch, _] = shaped.dims();
        let (nv, nj) = (self.num_vertices, self.tree.len());
        // [B, V, 3] → [V, B·3] so one 2-D matmul serves the whole batch.
        let cols = shaped
            .reshape([batch, nv, 3])
            .swap_dims(0, 1)
            .reshape([nv, batch * 3]);
        self.joint_regressor
            .clone()
            .matmul(cols)
            .reshape([nj, batch, 3])
            .swap_dims(0, 1)
    }

    /// Evaluate the model: vertices `[B, V, 3]` and posed joints `[B, J, 3]`.
    pub fn forward(&self, params: &HeadParams) -> Result<LbsOutput> {
        let shaped = self.shaped_template(params)?;
        let [batch, _] = shaped.dims();
        let (nv, nj) = (self.num_vertices, self.tree.len());
        let joints = self.regress_joints(shaped.clone()); // [B, J, 3]

        let rot =
            rodrigues(params.pose.clone().reshape([batch * nj, 3])).reshape([batch, nj, 3, 3]);
        let eye = floats_to_tensor(
            vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            [1, 1, 3, 3],
            &rot.device(),
            self.dtype(),
        );
        let rot_minus_eye = rot.clone() - eye.clone(); // [B, J, 3, 3]

        // Pose correctives from the non-root joints.
        let mut posed = shaped;
        if let Some(p) = &self.pose_basis {
            let feature = rot_minus_eye
                .clone()
                .narrow(1, 1, nj - 1)
                .reshape([batch, 9 * (nj - 1)]);
            posed = posed + feature.matmul(p.clone());
        }
        let posed = posed.reshape([batch, nv, 3]);

        // Chain A_k = A_parent ∘ L_k, L_k(x) = R_k x + (J_k − R_k J_k), as (rotation, offset).
        let mut a_rot: Vec<Tensor<3>> = Vec::with_capacity(nj);
        let mut a_off: Vec<Tensor<3>> = Vec::with_capacity(nj);
        for k in 0..nj {
            let r = rot.clone().narrow(1, k, 1).reshape([batch, 3, 3]);
            let j = joints.clone().narrow(1, k, 1).reshape([batch, 3, 1]);
            let off = j.clone() - r.clone().matmul(j);
            let (r, off) = match self.tree.parent(k) {
                None => (r, off),
                Some(p) => (
                    a_rot[p].clone().matmul(r),
                    a_rot[p].clone().matmul(off) + a_off[p].clone(),
                ),
            };
            a_rot.push(r);
            a_off.push(off);
        }
        let a_rot = Tensor::stack::<4>(a_rot, 1); // [B, J, 3, 3]
        let a_off = Tensor::stack::<4>(a_off, 1).reshape([batch, nj, 3]);

        // Blend the deviations from identity: M_i = Σ_k W_ik (R_k − I), b_i = Σ_k W_ik b_k.
        let dev = Tensor::cat(
            vec![(a_rot.clone() - eye).reshape([batch, nj, 9]), a_off.clone()],
            2,
        ); // [B, J, 12]
        let blended = self
            .weights
            .clone()
            .matmul(dev.swap_dims(0, 1).reshape([nj, batch * 12]))
            .reshape([nv, batch, 12])
            .swap_dims(0, 1); // [B, V, 12]
        let m = blended.clone().narrow(2, 0, 9).reshape([batch, nv, 3, 3]);
        let b = blended.narrow(2, 9, 3);
        let moved = (m * posed.clone().reshape([batch, nv, 1, 3]))
            .sum_dim(3)
            .reshape([batch, nv, 3]);
        let trans = params.translation.clone().reshape([batch, 1, 3]);
        let vertices = posed + moved + b + trans.clone();

        // Posed joints: A_k(J_k) = R^A_k J_k + b_k.
        let posed_joints = (a_rot * joints.clone().reshape([batch, nj, 1, 3]))
            .sum_dim(3)
            .reshape([batch, nj, 3])
            + a_off
            + trans;
        Ok(LbsOutput {
            vertices,
            joints: posed_joints,
        })
    }
}
