//! How a head model's parameters are distributed: what random heads are drawn from and
//! what range a fit may reach.

use serde::{Deserialize, Serialize};

/// The distribution of expression coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ExpressionPrior {
    /// Principal components (FLAME, the procedural head): ψ ~ N(0, σ²).
    Gaussian { std: f64 },
    /// Blendshape weights in [0, 1] (ICT's ARKit-style shapes): a sparse set active.
    Blendshapes,
}

/// Identity and expression priors of a model.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamPrior {
    /// Standard deviation of the identity coefficients in the model's units (1 for
    /// PCA modes normalised to unit variance).
    pub identity_std: f64,
    pub expression: ExpressionPrior,
}

impl Default for ParamPrior {
    /// PCA-like coefficients of unit variance.
    fn default() -> Self {
        ParamPrior {
            identity_std: 1.0,
            expression: ExpressionPrior::Gaussian { std: 1.0 },
        }
    }
}
