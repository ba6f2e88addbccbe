//! Argument parsing and dispatch. Every command exits non-zero with a one-line reason on bad
//! input (never a panic), and `--json` prints a machine-readable summary on stdout.

mod bench;
mod complete;
mod demo;
mod device;
mod eval;
mod fit;
mod gan;
mod invert;
mod mesh;
pub mod model_arg;
mod output;
mod progress;
mod register;
mod sample;
mod synth;
mod uv;

use clap::{Parser, Subcommand};

pub use output::Report;

/// HeadCraft on burn: register, learn and sample detailed animatable heads.
#[derive(Debug, Parser)]
#[command(name = "headcraft", version, about, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the pipeline on built-in data and write its results to a folder.
    Demo(demo::DemoArgs),
    /// Inspect and process triangle meshes.
    #[command(subcommand)]
    Mesh(mesh::MeshCommand),
    /// Two-stage registration of displacements over an NPHM-layout dataset.
    Register(register::RegisterArgs),
    /// UV maps: bake offset maps, sample them at a template's vertices, preview them.
    #[command(subcommand)]
    Uv(uv::UvCommand),
    /// Write a synthetic dataset (NPHM layout) of procedural heads with known ground truth.
    Synth(synth::SynthArgs),
    /// Fit a head model to a scan (landmark similarity or an ICP pose search, then Adam).
    Fit(fit::FitArgs),
    /// Train StyleGAN2 on a folder of UV maps (resumable).
    Train(gan::TrainArgs),
    /// Sample maps from a trained run (`.npy` maps and PNG previews).
    Generate(gan::GenerateArgs),
    /// Table-1 metrics (MMD, COV, 1-NNA, JSD) of methods' meshes against reference meshes.
    Eval(eval::EvalArgs),
    /// Baselines for `eval`: template-only heads, PCA-sampled UV maps.
    #[command(subcommand)]
    Baseline(eval::BaselineCommand),
    /// Detailed heads from a run's maps (or map files): meshes, maps, metallic previews.
    Sample(sample::SampleArgs),
    /// Animate a detailed head through an expression sequence (numbered meshes, strip, GIF).
    Animate(sample::AnimateArgs),
    /// Fit a run's latent to a full or partial UV map, or to a partial 3D point cloud.
    Invert(invert::InvertArgs),
    /// Complete a head from a depth frame or partial points (paper's route or the 3D one).
    Complete(complete::CompleteArgs),
    /// Measured protocols on built-in data (`table1`: the paper's Table 1 with intervals).
    #[command(subcommand)]
    Bench(bench::BenchCommand),
}

/// A pipeline option out of range, reworded with its flag: `renamed` maps the options whose
/// flag is not the field's name in kebab case (`learning_rate` → `--lr`).
fn out_of_range(e: &crate::pipeline::OptionOutOfRange, renamed: &[(&str, &str)]) -> anyhow::Error {
    let flag = renamed
        .iter()
        .find(|(field, _)| *field == e.option)
        .map_or_else(|| e.option.replace('_', "-"), |(_, flag)| flag.to_string());
    anyhow::anyhow!("--{flag} must be {}, got {}", e.range, e.value)
}

/// A pipeline error, an out-of-range option among them reworded with its flag (`renamed`
/// as for [`out_of_range`]).
fn flag_named(e: anyhow::Error, renamed: &[(&str, &str)]) -> anyhow::Error {
    match e.downcast::<crate::pipeline::OptionOutOfRange>() {
        Ok(range) => out_of_range(&range, renamed),
        Err(e) => e,
    }
}

/// Run a parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Demo(args) => demo::run(&args),
        Command::Mesh(cmd) => mesh::run(cmd),
        Command::Register(args) => register::run(&args),
        Command::Uv(cmd) => uv::run(cmd),
        Command::Synth(args) => synth::run(&args),
        Command::Fit(args) => fit::run(&args),
        Command::Train(args) => gan::train(&args),
        Command::Generate(args) => gan::generate_maps(&args),
        Command::Eval(args) => eval::run(&args),
        Command::Baseline(cmd) => eval::baseline(cmd),
        Command::Sample(args) => sample::sample(&args),
        Command::Animate(args) => sample::animate(&args),
        Command::Invert(args) => invert::run(&args),
        Command::Complete(args) => complete::run(&args),
        Command::Bench(cmd) => bench::run(cmd),
    }
}
