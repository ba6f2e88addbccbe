//! `headcraft synth`: a synthetic dataset in the NPHM layout, with ground truth
//! ([`crate::pipeline::synth`] does the work).

use std::path::PathBuf;

use clap::Args;

use super::Report;
use super::device::DeviceArg;
use super::model_arg::ModelArg;
use super::out_of_range;
use super::progress::Bars;
use crate::pipeline::synth::{CoarseHeads, SynthOptions, SynthSummary, write_dataset};

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Number of subjects.
    #[arg(long)]
    pub count: usize,
    /// Output folder (must not exist or be empty): `<out>/<subject>/<expression>/`, plus
    /// `template.obj`, `regions.json` and `dataset.json` at its root.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Scans per subject: a neutral one, then random expressions.
    #[arg(long, default_value_t = 2)]
    pub expressions: usize,
    /// Pixel pitch of the virtual scanner's range cameras, millimetres.
    #[arg(long, default_value_t = 1.5)]
    pub pixel_mm: f32,
    /// Depth noise (standard deviation), millimetres.
    #[arg(long, default_value_t = 0.2)]
    pub noise_mm: f32,
    /// Butterfly levels from the coarse head to the dense ground truth (0–3).
    #[arg(long, default_value_t = 2)]
    pub dense_levels: u32,
    #[command(flatten)]
    pub model: ModelArg,
    /// Surface iterations of the fit that gives each scan its coarse head `flame.ply`.
    #[arg(long, default_value_t = 200)]
    pub fit_iterations: usize,
    /// Ship the ground-truth coarse head as `flame.ply` instead of a fit (an oracle, for
    /// ablations; the truth is always in `gt_flame.ply`).
    #[arg(long, conflicts_with = "fit_iterations")]
    pub oracle_coarse: bool,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

impl Report for SynthSummary {
    fn text(&self) -> String {
        format!(
            "{} scans of {} subjects written to {} (mean {:.0} scan vertices; coarse heads {})",
            self.scans,
            self.subjects,
            self.out.display(),
            self.mean_scan_vertices,
            match self.coarse {
                CoarseHeads::Fitted { .. } => "fitted",
                CoarseHeads::Truth => "from the ground truth",
                CoarseHeads::Omitted => "omitted",
            }
        )
    }
}

impl SynthArgs {
    /// The pipeline's options; an out-of-range value is an error naming its flag.
    pub fn options(&self) -> anyhow::Result<SynthOptions> {
        let options = SynthOptions {
            count: self.count,
            out: self.out.clone(),
            seed: self.seed,
            expressions: self.expressions,
            pixel_mm: self.pixel_mm,
            noise_mm: self.noise_mm,
            dense_levels: self.dense_levels,
            model: self.model.spec(),
            coarse: if self.oracle_coarse {
                CoarseHeads::Truth
            } else {
                CoarseHeads::Fitted {
                    iterations: self.fit_iterations,
                }
            },
        };
        options.validate().map_err(|e| out_of_range(&e, &[]))?;
        Ok(options)
    }
}

pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let opened = args.device.open()?;
    let device = opened.device.clone();
    write_dataset(&options, &device, &Bars::new())?.print_on(args.json, &opened)
}
