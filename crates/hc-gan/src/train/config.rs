//! Training hyper-parameters (StyleGAN2 config F as HeadCraft trained it; `docs/method.md` §5).

use burn::config::Config;

use crate::config::{DiscriminatorConfig, GeneratorConfig};
use crate::error::{GanError, Result};

#[derive(Config, Debug, PartialEq)]
pub struct TrainConfig {
    pub generator: GeneratorConfig,
    pub discriminator: DiscriminatorConfig,
    /// Minibatch size (paper: 8; HeadCraft release: 2).
    #[config(default = 8)]
    pub batch: usize,
    /// Generator learning rate.
    #[config(default = 2e-3)]
    pub lr_g: f64,
    /// Discriminator learning rate.
    #[config(default = 1e-3)]
    pub lr_d: f64,
    #[config(default = 0.0)]
    pub beta1: f64,
    #[config(default = 0.99)]
    pub beta2: f64,
    #[config(default = 1e-8)]
    pub adam_eps: f64,
    /// R1 weight γ.
    #[config(default = 4.0)]
    pub r1_gamma: f64,
    /// Lazy R1: applied every this many minibatches (scaled by the interval).
    #[config(default = 16)]
    pub r1_interval: u64,
    /// Rescale D's Adam lr and β by `interval / (interval + 1)` for lazy regularisation
    /// (Karras et al. 2020, App. B).
    #[config(default = true)]
    pub lazy_adam_rescale: bool,
    /// Path-length regularisation weight (0: off).
    #[config(default = 2.0)]
    pub pl_weight: f64,
    /// Lazy path-length regularisation: every this many minibatches (scaled by the interval).
    #[config(default = 4)]
    pub pl_interval: u64,
    /// Decay of the running mean path length `a`.
    #[config(default = 0.01)]
    pub pl_decay: f64,
    /// The path-length batch is `batch / pl_batch_shrink` (at least 1).
    #[config(default = 2)]
    pub pl_batch_shrink: usize,
    /// Style-mixing probability.
    #[config(default = 0.9)]
    pub style_mixing_prob: f64,
    /// Generator EMA decay per step.
    #[config(default = 0.995)]
    pub ema_decay: f64,
    /// EMA ramp-up (StyleGAN2-ADA's `ema_rampup`): the EMA half-life is at most this
    /// fraction of the images seen so far, so short runs are not dominated by the initial
    /// weights. `None`: the fixed `ema_decay` (config F).
    #[config(default = "None")]
    pub ema_rampup: Option<f64>,
    /// Seed of initialisation and of every per-step random stream.
    #[config(default = 0)]
    pub seed: u64,
    /// Length of the run in thousands of real images shown to D.
    #[config(default = 1000.0)]
    pub kimg: f64,
    /// Checkpoint every this many steps (and at the end).
    #[config(default = 500)]
    pub checkpoint_every: u64,
    /// Sample grid every this many steps (0: never).
    #[config(default = 500)]
    pub sample_every: u64,
    /// Apply x-mirroring augmentation to reals with probability ½.
    #[config(default = false)]
    pub mirror: bool,
    /// Channels that hold x offsets (negated by x-mirroring); HeadCraft's 6-channel layout
    /// stores (x, y, z) of two displacement fields in channels 0..3 and 3..6.
    #[config(default = "vec![0, 3]")]
    pub x_offset_channels: Vec<usize>,
    /// Stop when |loss| exceeds this (divergence).
    #[config(default = 1e4)]
    pub divergence_threshold: f64,
    /// The device the run last trained on, in words (`cpu (flex)`, `wgpu:0 NVIDIA …`): a
    /// record of where it ran, not a setting; a run may resume on another device.
    #[config(default = "None")]
    pub device: Option<String>,
}

/// Largest minibatch a config may ask for (HeadCraft trains with 32): a bound so that a
/// corrupted config cannot size a step beyond memory.
pub const MAX_BATCH: usize = 1024;

impl TrainConfig {
    /// Whether `other` trains the same run: every field equal but the [`device`] record.
    ///
    /// [`device`]: TrainConfig::device
    pub fn same_run(&self, other: &TrainConfig) -> bool {
        let unrecorded = |c: &TrainConfig| TrainConfig {
            device: None,
            ..c.clone()
        };
        unrecorded(self) == unrecorded(other)
    }

    /// A config whose discriminator matches `generator`.
    pub fn for_generator(generator: GeneratorConfig) -> Self {
        let d = DiscriminatorConfig::matching(&generator);
        TrainConfig::new(generator, d)
    }

    pub fn validate(&self) -> Result<()> {
        self.generator.validate()?;
        self.discriminator.validate()?;
        let (g, d) = (&self.generator, &self.discriminator);
        if g.resolution != d.resolution || g.channels != d.channels {
            return Err(GanError::Config(format!(
                "generator ({}², {} channels) and discriminator ({}², {} channels) disagree",
                g.resolution, g.channels, d.resolution, d.channels
            )));
        }
        if self.batch > MAX_BATCH {
            return Err(GanError::Config(format!(
                "batch must be at most {MAX_BATCH}, got {}",
                self.batch
            )));
        }
        if self.batch == 0
            || self.r1_interval == 0
            || self.pl_interval == 0
            || self.pl_batch_shrink == 0
        {
            return Err(GanError::Config(
                "batch, r1_interval, pl_interval and pl_batch_shrink must be positive".into(),
            ));
        }
        let positive = |v: f64| v > 0.0 && v.is_finite();
        if !positive(self.lr_g) || !positive(self.lr_d) {
            return Err(GanError::Config(format!(
                "the learning rates must be positive and finite, got lr_g {} and lr_d {}",
                self.lr_g, self.lr_d
            )));
        }
        if self.pl_weight < 0.0 || !(0.0..=1.0).contains(&self.pl_decay) {
            return Err(GanError::Config(format!(
                "pl_weight must be ≥ 0 and pl_decay in [0, 1], got {} and {}",
                self.pl_weight, self.pl_decay
            )));
        }
        if matches!(self.ema_rampup, Some(r) if r <= 0.0) {
            return Err(GanError::Config("ema_rampup must be positive".into()));
        }
        let gsz = d.mbstd_group_size.min(self.batch);
        if !self.batch.is_multiple_of(gsz) {
            return Err(GanError::Config(format!(
                "batch {} is not a multiple of the minibatch-stddev group {gsz}",
                self.batch
            )));
        }
        // The x-offset channels only matter when mirroring negates them.
        let bad_channel = self.x_offset_channels.iter().find(|&&c| c >= g.channels);
        if let (true, Some(&c)) = (self.mirror, bad_channel) {
            return Err(GanError::Config(format!(
                "x_offset_channels names channel {c} of {}",
                g.channels
            )));
        }
        Ok(())
    }

    /// Minibatch of the path-length regulariser.
    pub fn pl_batch(&self) -> usize {
        (self.batch / self.pl_batch_shrink).max(1)
    }

    /// EMA decay used after `step` completed steps (with [`Self::ema_rampup`]:
    /// `min(ema_decay, 0.5^(1 / (rampup · (step + 1))))`, the ADA rule in steps).
    pub fn ema_decay_at(&self, step: u64) -> f64 {
        match self.ema_rampup {
            Some(r) => self
                .ema_decay
                .min(0.5f64.powf(1.0 / (r * (step + 1) as f64))),
            None => self.ema_decay,
        }
    }

    /// Total steps for `kimg` (rounding up, with a tolerance for `kimg` values that are
    /// not exact in binary).
    pub fn total_steps(&self) -> u64 {
        ((self.kimg * 1000.0) / self.batch as f64 - 1e-9)
            .ceil()
            .max(0.0) as u64
    }
}
