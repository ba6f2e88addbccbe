//! The `--model` flag every command that builds heads shares.

use burn::tensor::Device;
use clap::Args;
use hc_optim::head::{AnyHeadModel, HeadModelSpec};

/// Which head model a command uses.
#[derive(Clone, Debug, Args)]
pub struct ModelArg {
    /// The head model: `ict` (the built-in ICT Face Model), `ict-facekit:PATH` (the full
    /// ICT-FaceKit model), `procedural`, `procedural-coarse`, `flame:PATH` (FLAME `.npz`).
    #[arg(long, default_value = "ict")]
    pub model: HeadModelSpec,
    /// Shorthand for `--model procedural-coarse` (1,094 vertices; fast tests).
    #[arg(long)]
    pub coarse: bool,
}

impl Default for ModelArg {
    fn default() -> Self {
        ModelArg {
            model: HeadModelSpec::default(),
            coarse: false,
        }
    }
}

impl ModelArg {
    /// The model the flags name.
    pub fn spec(&self) -> HeadModelSpec {
        if self.coarse {
            HeadModelSpec::Procedural { coarse: true }
        } else {
            self.model.clone()
        }
    }

    /// Load it on `device`; errors name the model.
    pub fn load(&self, device: &Device) -> anyhow::Result<AnyHeadModel> {
        crate::pipeline::load_model(&self.spec(), device)
    }
}
