//! `headcraft train` and `headcraft generate`: StyleGAN2 on a folder of UV maps.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;
use hc_gan::GanError;
use hc_gan::GeneratorConfig;
use hc_gan::checkpoint;
use hc_gan::dataset::MapDataset;
use hc_gan::train::{GENERATE_BATCH, MapWriter, Progress, TrainConfig, generate_each, train_on};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::device::DeviceArg;
use super::Report;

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

/// What `train` reports.
#[derive(Debug, Serialize)]
pub struct TrainSummary {
    pub run: PathBuf,
    pub maps: usize,
    pub channels: usize,
    pub resolution: usize,
    pub steps: u64,
    pub g_loss: f64,
    pub d_loss: f64,
    pub seconds: f64,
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

/// What `generate` reports.
#[derive(Debug, Serialize)]
pub struct GenerateSummary {
    pub out: PathBuf,
    pub count: usize,
    pub channels: usize,
    pub resolution: usize,
    pub files: Vec<PathBuf>,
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

/// The training config for `args` on data of `channels × resolution²`.
fn train_config(args: &TrainArgs, channels: usize, resolution: usize) -> TrainConfig {
    let g = GeneratorConfig::new()
        .with_z_dim(args.latent)
        .with_w_dim(args.latent)
        .with_mapping_layers(args.mapping_layers)
        .with_resolution(resolution)
        .with_channels(channels)
        .with_channel_base(args.channel_base)
        .with_channel_max(args.channel_max);
    let defaults = TrainConfig::for_generator(g.clone());
    TrainConfig::for_generator(g)
        .with_batch(args.batch)
        .with_lr_g(args.lr_g.unwrap_or(defaults.lr_g))
        .with_lr_d(args.lr_d.unwrap_or(defaults.lr_d))
        .with_r1_gamma(args.r1_gamma)
        .with_pl_weight(args.pl_weight)
        .with_mirror(args.mirror)
        .with_checkpoint_every(args.checkpoint_every)
        .with_sample_every(args.sample_every)
        .with_seed(args.seed)
        .with_kimg(args.kimg)
}

pub fn train(args: &TrainArgs) -> anyhow::Result<()> {
    if !(args.kimg > 0.0 && args.kimg.is_finite()) {
        bail!("--kimg must be positive, got {}", args.kimg);
    }
    let opened = args.device.open()?;
    let data = MapDataset::load(&args.data)
        .with_context(|| format!("reading training maps from {}", args.data.display()))?;
    if let Some(r) = args.resolution
        && r != data.resolution
    {
        bail!(
            "{}: the maps are {}×{}, not the requested --resolution {r}",
            args.data.display(),
            data.resolution,
            data.resolution
        );
    }
    for (flag, lr) in [("--lr-g", args.lr_g), ("--lr-d", args.lr_d)] {
        if let Some(lr) = lr
            && !(lr > 0.0 && lr.is_finite())
        {
            bail!("{flag} must be positive and finite, got {lr}");
        }
    }
    let latest = checkpoint::latest(&args.out)?;
    if let (false, Some(l)) = (args.resume, &latest) {
        // Starting over would replace its checkpoints at the first save.
        bail!(
            "{} already holds a run (checkpoint at step {}); pass --resume to continue it, or \
             choose another --out",
            args.out.display(),
            l.step
        );
    }
    let resuming = args.resume && latest.is_some();
    let mut config = if resuming {
        // Continue under the run's own configuration; only the length and the learning
        // rates may change.
        let mut c = checkpoint::load_config(&args.out)?.with_kimg(args.kimg);
        if let Some(lr) = args.lr_g {
            c.lr_g = lr;
        }
        if let Some(lr) = args.lr_d {
            c.lr_d = lr;
        }
        c
    } else {
        train_config(args, data.channels, data.resolution)
    };
    config
        .validate()
        .with_context(|| format!("training on {}", args.data.display()))?;
    config.device = Some(opened.description.clone());
    if resuming {
        checkpoint::save_config(&args.out, &config)?;
    }
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let total = config.total_steps();
    let bar = ProgressBar::new(total).with_style(
        ProgressStyle::with_template("train {bar:40} {pos}/{len} G {msg} [{elapsed} < {eta}]")
            .map_err(|e| anyhow::anyhow!("progress style: {e}"))?,
    );
    let device = opened.device.clone().autodiff();
    let start = std::time::Instant::now();
    let mut last = None;
    let result = train_on(
        config,
        &data,
        &args.out,
        resuming,
        &device,
        &mut |p: &Progress| {
            bar.set_position(p.stats.step);
            bar.set_message(format!(
                "{:.3} D {:.3} ({:.1} maps/s)",
                p.stats.g_loss, p.stats.d_loss, p.images_per_s
            ));
            last = Some(p.stats);
        },
    );
    let t = match result {
        Ok(t) => t,
        Err(e @ GanError::Diverged { .. }) => {
            bar.finish_and_clear();
            let kept = match checkpoint::latest(&args.out) {
                Ok(Some(l)) => format!(
                    "the last good checkpoint (step {}) is kept in {}; --resume with a lower \
                     --lr-g / --lr-d continues from it",
                    l.step,
                    args.out.display()
                ),
                _ => format!("{} holds no checkpoint yet", args.out.display()),
            };
            bail!("{e}; {kept}");
        }
        Err(e) => {
            return Err(e).with_context(|| format!("training on {}", args.data.display()));
        }
    };
    bar.finish_and_clear();
    let stats = last.unwrap_or_default();
    TrainSummary {
        run: args.out.clone(),
        maps: data.len(),
        channels: data.channels,
        resolution: data.resolution,
        steps: t.step,
        g_loss: stats.g_loss,
        d_loss: stats.d_loss,
        seconds: start.elapsed().as_secs_f64(),
    }
    .print_on(args.json, &opened)
}

pub fn generate_maps(args: &GenerateArgs) -> anyhow::Result<()> {
    if args.count == 0 {
        bail!("--count must be positive");
    }
    if !args.truncation.is_finite() {
        bail!("--truncation must be finite, got {}", args.truncation);
    }
    if args.batch == 0 {
        bail!("--batch must be positive");
    }
    let opened = args.device.open()?;
    let device = opened.device.clone();
    let context = || format!("generating from the run {}", args.run.display());
    let config = checkpoint::load_config(&args.run).with_context(context)?;
    let (c, r) = (config.generator.channels, config.generator.resolution);
    // Made with the first batch, so a run that cannot generate leaves no output folder.
    let mut writer: Option<MapWriter> = None;
    generate_each(
        &args.run,
        args.count,
        args.truncation,
        args.seed,
        args.batch,
        &device,
        |_, maps| {
            let w = match &mut writer {
                Some(w) => w,
                None => writer.insert(MapWriter::new(&args.out, c, r)?),
            };
            maps.iter().try_for_each(|m| w.push(m))
        },
    )
    .with_context(context)?;
    let files = match writer {
        Some(w) => w.finish()?,
        None => bail!("no maps were generated"),
    };
    GenerateSummary {
        out: args.out.clone(),
        count: args.count,
        channels: c,
        resolution: r,
        files,
    }
    .print_on(args.json, &opened)
}
