//! `headcraft train` and `headcraft generate`: StyleGAN2 on a folder of UV maps, and maps
//! sampled from a trained run.

use std::path::PathBuf;

use anyhow::{Context, bail};
use burn::tensor::Device;
use hc_gan::checkpoint;
use hc_gan::dataset::MapDataset;
use hc_gan::train::{GENERATE_BATCH, MapWriter, Progress, TrainConfig, generate_each, train_on};
use hc_gan::{GanError, GeneratorConfig};
use hc_geom::backend::OpenedDevice;
use serde::Serialize;

use super::OptionOutOfRange;
use super::progress::ProgressSink;

/// A training run. [`TrainOptions::new`] gives the CLI's defaults.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Folder of maps (`.npy` `[C, R, R]` or 16-bit PNG), one square power-of-two size.
    pub data: PathBuf,
    /// Run folder: config, normalisation, checkpoints, sample grids.
    pub out: PathBuf,
    /// Expected map resolution (a mismatch with the data is an error).
    pub resolution: Option<usize>,
    /// Length in thousands of real maps shown to the discriminator (positive).
    pub kimg: f64,
    pub batch: usize,
    /// Latent size (z and w).
    pub latent: usize,
    pub mapping_layers: usize,
    /// Channels at resolution r are min(channel_base / r, channel_max).
    pub channel_base: usize,
    pub channel_max: usize,
    pub r1_gamma: f64,
    pub pl_weight: f64,
    /// Learning rates (positive; default the config's; on `resume` they replace the run's).
    pub lr_g: Option<f64>,
    pub lr_d: Option<f64>,
    pub mirror: bool,
    pub checkpoint_every: u64,
    pub sample_every: u64,
    pub seed: u64,
    /// Continue the run in `out` from its latest checkpoint; without it a folder holding
    /// a checkpoint is refused.
    pub resume: bool,
}

impl TrainOptions {
    /// Training on `data` into `out` with the defaults of `headcraft train`.
    pub fn new(data: PathBuf, out: PathBuf) -> Self {
        TrainOptions {
            data,
            out,
            resolution: None,
            kimg: 1000.0,
            batch: 8,
            latent: 512,
            mapping_layers: 4,
            channel_base: 16384,
            channel_max: 512,
            r1_gamma: 4.0,
            pl_weight: 2.0,
            lr_g: None,
            lr_d: None,
            mirror: false,
            checkpoint_every: 500,
            sample_every: 500,
            seed: 0,
            resume: false,
        }
    }

    /// The numbers checked before anything is read (the config validates the rest).
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        if !(self.kimg > 0.0 && self.kimg.is_finite()) {
            return OptionOutOfRange::err("kimg", "positive", self.kimg);
        }
        for (option, lr) in [("lr_g", self.lr_g), ("lr_d", self.lr_d)] {
            if let Some(lr) = lr
                && !(lr > 0.0 && lr.is_finite())
            {
                return OptionOutOfRange::err(option, "positive and finite", lr);
            }
        }
        Ok(())
    }

    /// The training config for data of `channels × resolution²`.
    fn config(&self, channels: usize, resolution: usize) -> TrainConfig {
        let g = GeneratorConfig::new()
            .with_z_dim(self.latent)
            .with_w_dim(self.latent)
            .with_mapping_layers(self.mapping_layers)
            .with_resolution(resolution)
            .with_channels(channels)
            .with_channel_base(self.channel_base)
            .with_channel_max(self.channel_max);
        let defaults = TrainConfig::for_generator(g.clone());
        TrainConfig::for_generator(g)
            .with_batch(self.batch)
            .with_lr_g(self.lr_g.unwrap_or(defaults.lr_g))
            .with_lr_d(self.lr_d.unwrap_or(defaults.lr_d))
            .with_r1_gamma(self.r1_gamma)
            .with_pl_weight(self.pl_weight)
            .with_mirror(self.mirror)
            .with_checkpoint_every(self.checkpoint_every)
            .with_sample_every(self.sample_every)
            .with_seed(self.seed)
            .with_kimg(self.kimg)
    }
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

/// Train (or resume) `options` on `device` (autodiff is added here), recorded in the run's
/// `config.json`. Progress: the steps at level 0. A diverged run keeps its last good
/// checkpoint and says how to go on.
pub fn train(
    options: &TrainOptions,
    device: &OpenedDevice,
    progress: &dyn ProgressSink,
) -> anyhow::Result<TrainSummary> {
    options.validate()?;
    let data = MapDataset::load(&options.data)
        .with_context(|| format!("reading training maps from {}", options.data.display()))?;
    if let Some(r) = options.resolution
        && r != data.resolution
    {
        bail!(
            "{}: the maps are {}×{}, not the requested --resolution {r}",
            options.data.display(),
            data.resolution,
            data.resolution
        );
    }
    let out = &options.out;
    let latest = checkpoint::latest(out)?;
    if let (false, Some(l)) = (options.resume, &latest) {
        // Starting over would replace its checkpoints at the first save.
        bail!(
            "{} already holds a run (checkpoint at step {}); pass --resume to continue it, or \
             choose another --out",
            out.display(),
            l.step
        );
    }
    let resuming = options.resume && latest.is_some();
    let mut config = if resuming {
        // Continue under the run's own configuration; only the length and the learning
        // rates may change.
        let mut c = checkpoint::load_config(out)?.with_kimg(options.kimg);
        if let Some(lr) = options.lr_g {
            c.lr_g = lr;
        }
        if let Some(lr) = options.lr_d {
            c.lr_d = lr;
        }
        c
    } else {
        options.config(data.channels, data.resolution)
    };
    config
        .validate()
        .with_context(|| format!("training on {}", options.data.display()))?;
    config.device = Some(device.description.clone());
    if resuming {
        checkpoint::save_config(out, &config)?;
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    progress.start(0, "train", config.total_steps());
    let start = std::time::Instant::now();
    let mut last = None;
    let autodiff = device.device.clone().autodiff();
    let result = train_on(
        config,
        &data,
        out,
        resuming,
        &autodiff,
        &mut |p: &Progress| {
            progress.advance(
                0,
                p.stats.step,
                &format!(
                    "G {:.3} D {:.3} ({:.1} maps/s)",
                    p.stats.g_loss, p.stats.d_loss, p.images_per_s
                ),
            );
            last = Some(p.stats);
        },
    );
    progress.finish(0);
    let t = match result {
        Ok(t) => t,
        Err(e @ GanError::Diverged { .. }) => {
            let kept = match checkpoint::latest(out) {
                Ok(Some(l)) => format!(
                    "the last good checkpoint (step {}) is kept in {}; --resume with a lower \
                     --lr-g / --lr-d continues from it",
                    l.step,
                    out.display()
                ),
                _ => format!("{} holds no checkpoint yet", out.display()),
            };
            bail!("{e}; {kept}");
        }
        Err(e) => {
            return Err(e).with_context(|| format!("training on {}", options.data.display()));
        }
    };
    let stats = last.unwrap_or_default();
    Ok(TrainSummary {
        run: out.clone(),
        maps: data.len(),
        channels: data.channels,
        resolution: data.resolution,
        steps: t.step,
        g_loss: stats.g_loss,
        d_loss: stats.d_loss,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Maps sampled from a run.
#[derive(Clone, Debug)]
pub struct GenerateOptions {
    /// A run folder written by `train`.
    pub run: PathBuf,
    /// Maps (≥ 1).
    pub count: usize,
    /// Truncation ψ toward the average latent (finite; 1: none).
    pub truncation: f64,
    pub seed: u64,
    /// Maps run through the generator at once (≥ 1; the maps do not depend on it).
    pub batch: usize,
    /// Output folder for `map-NNNNN.npy` (raw units), PNG previews and a grid.
    pub out: PathBuf,
}

impl GenerateOptions {
    /// Every number within its range.
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        if self.count == 0 {
            return OptionOutOfRange::err("count", "positive", 0);
        }
        if !self.truncation.is_finite() {
            return OptionOutOfRange::err("truncation", "finite", self.truncation);
        }
        if self.batch == 0 {
            return OptionOutOfRange::err("batch", "positive", 0);
        }
        Ok(())
    }

    /// `count` maps of `run` into `out` with the defaults of `headcraft generate`.
    pub fn new(run: PathBuf, count: usize, out: PathBuf) -> Self {
        GenerateOptions {
            run,
            count,
            truncation: 1.0,
            seed: 0,
            batch: GENERATE_BATCH,
            out,
        }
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

/// Generate `options` on `device` in bounded batches; the output folder is made with the
/// first batch, so a run that cannot generate leaves none.
pub fn generate(options: &GenerateOptions, device: &Device) -> anyhow::Result<GenerateSummary> {
    options.validate()?;
    let context = || format!("generating from the run {}", options.run.display());
    let config = checkpoint::load_config(&options.run).with_context(context)?;
    let (c, r) = (config.generator.channels, config.generator.resolution);
    let mut writer: Option<MapWriter> = None;
    generate_each(
        &options.run,
        options.count,
        options.truncation,
        options.seed,
        options.batch,
        device,
        |_, maps| {
            let w = match &mut writer {
                Some(w) => w,
                None => writer.insert(MapWriter::new(&options.out, c, r)?),
            };
            maps.iter().try_for_each(|m| w.push(m))
        },
    )
    .with_context(context)?;
    let files = match writer {
        Some(w) => w.finish()?,
        None => bail!("no maps were generated"),
    };
    Ok(GenerateSummary {
        out: options.out.clone(),
        count: options.count,
        channels: c,
        resolution: r,
        files,
    })
}
