//! `headcraft train` and `headcraft generate`: StyleGAN2 on a folder of UV maps. The flags
//! become [`TrainOptions`] / [`GenerateOptions`]; [`crate::pipeline::gan`] does the work.

use std::path::PathBuf;

use clap::Args;
use hc_gan::train::GENERATE_BATCH;

use super::Report;
use super::device::DeviceArg;
use super::out_of_range;
use super::progress::Bars;
use crate::pipeline::gan::{
    GenerateOptions, GenerateSummary, TrainOptions, TrainSummary, generate, train as train_run,
};

#[derive(Debug, Args)]
pub struct TrainArgs {
    /// Folder of maps (`.npy` `[C, R, R]` or 16-bit PNG), all of one square power-of-two size.
    #[arg(long)]
    pub data: PathBuf,
    /// Run folder: config, normalisation, checkpoints and sample grids go here.
    #[arg(long)]
    pub out: PathBuf,
    /// Expected map resolution (default: the data's); a mismatch is an error.
    #[arg(long)]
    pub resolution: Option<usize>,
    /// Length of the run in thousands of real maps shown to the discriminator.
    #[arg(long, default_value_t = 1000.0)]
    pub kimg: f64,
    /// Minibatch size (HeadCraft's release: 2; StyleGAN2: 8 or more).
    #[arg(long, default_value_t = 8)]
    pub batch: usize,
    /// Latent size (z and w).
    #[arg(long, default_value_t = 512)]
    pub latent: usize,
    /// Fully connected layers of the mapping network.
    #[arg(long, default_value_t = 4)]
    pub mapping_layers: usize,
    /// Channels at resolution r are min(channel_base / r, channel_max).
    #[arg(long, default_value_t = 16384)]
    pub channel_base: usize,
    #[arg(long, default_value_t = 512)]
    pub channel_max: usize,
    /// R1 weight γ.
    #[arg(long, default_value_t = 4.0)]
    pub r1_gamma: f64,
    /// Path-length regularisation weight (0: off).
    #[arg(long, default_value_t = 2.0)]
    pub pl_weight: f64,
    /// Generator learning rate (default 0.002). With `--resume` it replaces the run's, e.g.
    /// to continue a diverged run from its last good checkpoint more gently.
    #[arg(long)]
    pub lr_g: Option<f64>,
    /// Discriminator learning rate (default 0.001); like `--lr-g` on `--resume`.
    #[arg(long)]
    pub lr_d: Option<f64>,
    /// Mirror maps in x (negating the x-offset channels 0 and 3) with probability ½.
    #[arg(long)]
    pub mirror: bool,
    /// Checkpoint every this many steps (and at the end).
    #[arg(long, default_value_t = 500)]
    pub checkpoint_every: u64,
    /// Write a sample grid every this many steps (0: never).
    #[arg(long, default_value_t = 500)]
    pub sample_every: u64,
    /// Seed of initialisation and of every random draw.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Continue the run in `--out` from its latest checkpoint (until `--kimg`), bit for bit
    /// as if it had never stopped. Without it, a folder that holds a checkpoint is refused.
    #[arg(long)]
    pub resume: bool,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct GenerateArgs {
    /// A run folder written by `headcraft train`.
    #[arg(long)]
    pub run: PathBuf,
    /// Number of maps.
    #[arg(long, default_value_t = 16)]
    pub count: usize,
    /// Truncation ψ toward the average latent (1: none).
    #[arg(long, default_value_t = 1.0)]
    pub truncation: f64,
    /// Seed of the latents.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Maps run through the generator at once (memory grows with it, not with --count; the
    /// maps do not depend on it).
    #[arg(long, default_value_t = GENERATE_BATCH)]
    pub batch: usize,
    /// Output folder for `map-NNNNN.npy` (raw displacement units), PNG previews and a grid.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

impl Report for TrainSummary {
    fn text(&self) -> String {
        format!(
            "trained {} steps on {} maps ({}×{}²) in {:.1} s: G loss {:.4}, D loss {:.4}; run in {}",
            self.steps,
            self.maps,
            self.channels,
            self.resolution,
            self.seconds,
            self.g_loss,
            self.d_loss,
            self.run.display()
        )
    }
}

impl Report for GenerateSummary {
    fn text(&self) -> String {
        format!(
            "wrote {} maps ({}×{}²) with previews to {}",
            self.count,
            self.channels,
            self.resolution,
            self.out.display()
        )
    }
}

impl TrainArgs {
    /// The pipeline's options; an out-of-range value is an error naming its flag.
    pub fn options(&self) -> anyhow::Result<TrainOptions> {
        let options = TrainOptions {
            resolution: self.resolution,
            kimg: self.kimg,
            batch: self.batch,
            latent: self.latent,
            mapping_layers: self.mapping_layers,
            channel_base: self.channel_base,
            channel_max: self.channel_max,
            r1_gamma: self.r1_gamma,
            pl_weight: self.pl_weight,
            lr_g: self.lr_g,
            lr_d: self.lr_d,
            mirror: self.mirror,
            checkpoint_every: self.checkpoint_every,
            sample_every: self.sample_every,
            seed: self.seed,
            resume: self.resume,
            ..TrainOptions::new(self.data.clone(), self.out.clone())
        };
        options.validate().map_err(|e| out_of_range(&e, &[]))?;
        Ok(options)
    }
}

pub fn train(args: &TrainArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let opened = args.device.open()?;
    train_run(&options, &opened, &Bars::new())?.print_on(args.json, &opened)
}

impl GenerateArgs {
    /// The pipeline's options; an out-of-range value is an error naming its flag.
    pub fn options(&self) -> anyhow::Result<GenerateOptions> {
        let options = GenerateOptions {
            truncation: self.truncation,
            seed: self.seed,
            batch: self.batch,
            ..GenerateOptions::new(self.run.clone(), self.count, self.out.clone())
        };
        options.validate().map_err(|e| out_of_range(&e, &[]))?;
        Ok(options)
    }
}

pub fn generate_maps(args: &GenerateArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let opened = args.device.open()?;
    let device = opened.device.clone();
    generate(&options, &device)?.print_on(args.json, &opened)
}
