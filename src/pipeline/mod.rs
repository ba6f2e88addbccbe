//! Pipelines that chain the library crates over datasets (the CLI is a thin layer on them).

pub mod baseline;
pub mod complete;
pub mod dataset;
pub mod eval;
pub mod fit;
pub mod gan;
pub mod heads;
pub mod invert;
pub mod mesh;
pub mod output;
pub mod progress;
pub mod register;
pub mod run_format;
pub mod sample;
pub mod synth;
pub mod table1;
pub mod uv;

use anyhow::Context;

/// A pipeline option outside its range. `option` is the field's name (the CLI turns it
/// into its flag).
#[derive(Debug, thiserror::Error)]
#[error("{option} must be {range}, got {value}")]
pub struct OptionOutOfRange {
    pub option: &'static str,
    pub range: &'static str,
    pub value: String,
}

impl OptionOutOfRange {
    /// `Err` of `option` = `value` for not being `range`.
    pub fn err<T>(
        option: &'static str,
        range: &'static str,
        value: impl ToString,
    ) -> Result<T, Self> {
        Err(OptionOutOfRange {
            option,
            range,
            value: value.to_string(),
        })
    }
}

/// The head model `spec` names, on `device`; errors name the model.
pub fn load_model(
    spec: &hc_optim::head::HeadModelSpec,
    device: &burn::tensor::Device,
) -> anyhow::Result<hc_optim::head::AnyHeadModel> {
    spec.load(device)
        .with_context(|| format!("loading the head model `{spec}`"))
}
