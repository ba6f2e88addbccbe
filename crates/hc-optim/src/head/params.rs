//! Head-model parameters: identity β, expression ψ, pose θ (axis-angle per joint) and a
//! global translation, each with a leading batch dimension B.

use burn::tensor::{Device, Tensor};

use crate::error::{OptimError, Result};

/// Widths of the parameter groups of a head model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ParamDims {
    /// Identity (shape) coefficients.
    pub shape: usize,
    /// Expression coefficients.
    pub expression: usize,
    /// Joints; the pose has `3 · joints` axis-angle entries.
    pub joints: usize,
}

/// Parameters of a batch of B heads, as float tensors on one device.
#[derive(Clone, Debug)]
pub struct HeadParams {
    /// β `[B, n_shape]`.
    pub shape: Tensor<2>,
    /// ψ `[B, n_expression]`.
    pub expression: Tensor<2>,
    /// θ `[B, 3 · joints]`: axis-angle of joint k in columns `3k..3k+3` (FLAME: global,
    /// neck, jaw, left eye, right eye).
    pub pose: Tensor<2>,
    /// Global translation `[B, 3]`, added after skinning.
    pub translation: Tensor<2>,
}

impl HeadParams {
    /// All-zero parameters (the template) for `batch` heads, in the device's default
    /// float dtype.
    pub fn zeros(batch: usize, dims: ParamDims, device: &Device) -> Self {
        HeadParams {
            shape: Tensor::zeros([batch, dims.shape], device),
            expression: Tensor::zeros([batch, dims.expression], device),
            pose: Tensor::zeros([batch, 3 * dims.joints], device),
            translation: Tensor::zeros([batch, 3], device),
        }
    }

    /// The batch size B, after checking every group against `dims`.
    pub fn validate(&self, dims: ParamDims) -> Result<usize> {
        let batch = self.shape.dims()[0];
        let groups = [
            ("shape", &self.shape, dims.shape),
            ("expression", &self.expression, dims.expression),
            ("pose", &self.pose, 3 * dims.joints),
            ("translation", &self.translation, 3),
        ];
        for (name, t, width) in groups {
            let [b, w] = t.dims();
            if b != batch || w != width {
                return Err(OptimError::BadParams(format!(
                    "{name} has shape [{b}, {w}], expected [{batch}, {width}]"
                )));
            }
        }
        Ok(batch)
    }
}
