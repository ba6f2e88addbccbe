//! Architecture configuration. Defaults are HeadCraft's released generator (`docs/method.md`
//! §5: 256², 6 channels, z = w = 512, 4 mapping layers, channel_base 16384,
//! channel_max 512); [`GeneratorConfig::benchmark`] is the peer PyTorch benchmark config.

use burn::config::Config;

use crate::error::{GanError, Result};

/// Generator (mapping + synthesis) hyper-parameters.
#[derive(Config, Debug, PartialEq)]
pub struct GeneratorConfig {
    /// Latent `z` dimension.
    #[config(default = 512)]
    pub z_dim: usize,
    /// Intermediate latent `w` dimension.
    #[config(default = 512)]
    pub w_dim: usize,
    /// Fully connected layers of the mapping network (paper: 8; HeadCraft release: 4).
    #[config(default = 4)]
    pub mapping_layers: usize,
    /// Learning-rate multiplier of the mapping network.
    #[config(default = 0.01)]
    pub mapping_lr_mul: f64,
    /// Decay of the running average `w_avg` used for truncation.
    #[config(default = 0.995)]
    pub w_avg_beta: f64,
    /// Output resolution (a power of two, 4…1024).
    #[config(default = 256)]
    pub resolution: usize,
    /// Output channels (6 for HeadCraft's UV displacement layout).
    #[config(default = 6)]
    pub channels: usize,
    /// Channels at resolution `r` are `min(channel_base / r, channel_max)`.
    #[config(default = 16384)]
    pub channel_base: usize,
    #[config(default = 512)]
    pub channel_max: usize,
    /// Clamp of synthesis activations (`None`: unclamped).
    #[config(default = "Some(256.0)")]
    pub conv_clamp: Option<f64>,
}

/// Discriminator hyper-parameters.
#[derive(Config, Debug, PartialEq)]
pub struct DiscriminatorConfig {
    #[config(default = 256)]
    pub resolution: usize,
    #[config(default = 6)]
    pub channels: usize,
    #[config(default = 16384)]
    pub channel_base: usize,
    #[config(default = 512)]
    pub channel_max: usize,
    /// Minibatch-stddev group size.
    #[config(default = 4)]
    pub mbstd_group_size: usize,
    /// Minibatch-stddev feature channels.
    #[config(default = 1)]
    pub mbstd_channels: usize,
}

/// Largest `channels` (map channels) a config may ask for; HeadCraft's maps have 6.
pub const MAX_MAP_CHANNELS: usize = 64;
/// Largest `channel_max` (feature channels of a layer): StyleGAN2 config F's 512.
pub const MAX_FEATURE_CHANNELS: usize = 512;
/// Largest `z_dim` and `w_dim`: StyleGAN2 uses 512.
pub const MAX_LATENT_DIM: usize = 2048;
/// Largest `mapping_layers`: StyleGAN2 uses 8.
pub const MAX_MAPPING_LAYERS: usize = 32;

/// `min(channel_base / res, channel_max)`.
pub fn channels_at(res: usize, channel_base: usize, channel_max: usize) -> usize {
    (channel_base / res).min(channel_max)
}

fn check_common(resolution: usize, channels: usize, base: usize, max: usize) -> Result<()> {
    if !(4..=1024).contains(&resolution) || !resolution.is_power_of_two() {
        return Err(GanError::Config(format!(
            "resolution must be a power of two in 4..=1024, got {resolution}"
        )));
    }
    if !(1..=MAX_MAP_CHANNELS).contains(&channels) {
        return Err(GanError::Config(format!(
            "channels must be within 1..={MAX_MAP_CHANNELS}, got {channels}"
        )));
    }
    // Bounded so that a corrupted config cannot size networks beyond memory.
    if max > MAX_FEATURE_CHANNELS {
        return Err(GanError::Config(format!(
            "channel_max must be at most {MAX_FEATURE_CHANNELS}, got {max}"
        )));
    }
    if max == 0 || base / resolution == 0 {
        return Err(GanError::Config(format!(
            "channel_base {base} / resolution {resolution} gives no channels"
        )));
    }
    Ok(())
}

impl GeneratorConfig {
    /// The peer benchmark config (its parameter counts: `crates/hc-gan/tests/data/stylegan2_params.json`): 64², 1 channel,
    /// z = w = 256, 8 mapping layers, channel_base 4096, channel_max 256, and no activation
    /// clamp — the reference network (`stylegan2_model.py`, config F) does not clamp, so the
    /// benchmarks time the same computation.
    pub fn benchmark() -> Self {
        GeneratorConfig::new()
            .with_z_dim(256)
            .with_w_dim(256)
            .with_mapping_layers(8)
            .with_resolution(64)
            .with_channels(1)
            .with_channel_base(4096)
            .with_channel_max(256)
            .with_conv_clamp(None)
    }

    /// Resolutions of the synthesis blocks, 4…resolution.
    pub fn block_resolutions(&self) -> Vec<usize> {
        let log2 = self.resolution.trailing_zeros();
        (2..=log2).map(|i| 1usize << i).collect()
    }

    /// Number of `w` vectors the synthesis network consumes: one per convolution plus one
    /// for the last toRGB, `2·log₂(R) − 2`.
    pub fn num_ws(&self) -> usize {
        let blocks = self.block_resolutions().len();
        2 * blocks
    }

    pub fn validate(&self) -> Result<()> {
        check_common(
            self.resolution,
            self.channels,
            self.channel_base,
            self.channel_max,
        )?;
        let latent = 1..=MAX_LATENT_DIM;
        if !latent.contains(&self.z_dim)
            || !latent.contains(&self.w_dim)
            || !(1..=MAX_MAPPING_LAYERS).contains(&self.mapping_layers)
        {
            return Err(GanError::Config(format!(
                "z_dim and w_dim must be within 1..={MAX_LATENT_DIM} and mapping_layers within \
                 1..={MAX_MAPPING_LAYERS}, got {}, {} and {}",
                self.z_dim, self.w_dim, self.mapping_layers
            )));
        }
        if !(0.0..1.0).contains(&self.w_avg_beta) || self.mapping_lr_mul <= 0.0 {
            return Err(GanError::Config(format!(
                "w_avg_beta must be in [0, 1) and mapping_lr_mul positive, got {} and {}",
                self.w_avg_beta, self.mapping_lr_mul
            )));
        }
        Ok(())
    }
}

impl DiscriminatorConfig {
    /// The discriminator matching [`GeneratorConfig::benchmark`].
    pub fn benchmark() -> Self {
        DiscriminatorConfig::new()
            .with_resolution(64)
            .with_channels(1)
            .with_channel_base(4096)
            .with_channel_max(256)
    }

    /// The discriminator matching a generator's resolution, channels and widths.
    pub fn matching(g: &GeneratorConfig) -> Self {
        DiscriminatorConfig::new()
            .with_resolution(g.resolution)
            .with_channels(g.channels)
            .with_channel_base(g.channel_base)
            .with_channel_max(g.channel_max)
    }

    pub fn validate(&self) -> Result<()> {
        check_common(
            self.resolution,
            self.channels,
            self.channel_base,
            self.channel_max,
        )?;
        let c4 = channels_at(4, self.channel_base, self.channel_max);
        if self.mbstd_channels == 0 || !c4.is_multiple_of(self.mbstd_channels) {
            return Err(GanError::Config(format!(
                "mbstd_channels {} must divide the 4×4 channel count {c4}",
                self.mbstd_channels
            )));
        }
        Ok(())
    }
}
