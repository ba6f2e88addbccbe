//! One StyleGAN2 training step at a time: D step (with lazy R1), G step, EMA.

use burn::module::Module;
use burn::optim::{AdamConfig, GradientsParams, ModuleOptimizer};
use burn::tensor::{Device, Tensor};

use super::config::TrainConfig;
use super::ema::update_ema;
use super::optimizer::module_optimizer;
use crate::discriminator::Discriminator;
use crate::error::{GanError, Result};
use crate::generator::Generator;
use crate::layers::NoiseMode;
use crate::loss::{discriminator_loss, generator_loss};
use crate::pl::{PathLength, path_length_penalty};
use crate::r1::r1_penalty;
use crate::rng::{normal_tensor, step_rng};

/// Losses of one step.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct StepStats {
    pub step: u64,
    pub g_loss: f64,
    pub d_loss: f64,
    /// `½γ mean ‖∇D‖²` when this step regularised.
    pub r1: Option<f64>,
    /// Path-length penalty `mean (ℓ − a)²` when this step regularised G.
    pub pl: Option<f64>,
}

/// Random streams of one step.
pub(crate) mod stream {
    pub const D_FAKE: u64 = 1;
    pub const G_FAKE: u64 = 2;
    pub const DATA: u64 = 3;
    pub const PL: u64 = 4;
}

/// Generator, discriminator, EMA generator and both optimisers.
pub struct Trainer {
    pub config: TrainConfig,
    pub g: Generator,
    pub d: Discriminator,
    pub g_ema: Generator,
    pub opt_g: ModuleOptimizer,
    pub opt_d: ModuleOptimizer,
    /// Steps completed.
    pub step: u64,
    /// Running mean path length `a` of the path-length regulariser.
    pub pl_mean: f64,
    pub device: Device,
}

/// Lazy regularisation's rescaling `k / (k + 1)` of Adam's lr and β exponents
/// (Karras et al. 2020, App. B), or 1 without it.
fn lazy_ratio(config: &TrainConfig, lazy_interval: Option<u64>) -> f64 {
    match lazy_interval {
        Some(k) if config.lazy_adam_rescale => k as f64 / (k as f64 + 1.0),
        _ => 1.0,
    }
}

/// G's regularisation interval, when path-length regularisation is on.
fn g_interval(config: &TrainConfig) -> Option<u64> {
    (config.pl_weight > 0.0).then_some(config.pl_interval)
}

/// Adam whose states a resume restores on `device` (see [`module_optimizer`]).
fn adam(config: &TrainConfig, lazy_interval: Option<u64>, device: &Device) -> ModuleOptimizer {
    let ratio = lazy_ratio(config, lazy_interval);
    let adam = AdamConfig::new()
        .with_beta_1(config.beta1.powf(ratio) as f32)
        .with_beta_2(config.beta2.powf(ratio) as f32)
        .with_epsilon(config.adam_eps as f32)
        .build();
    module_optimizer(adam, device)
}

fn scalar(t: Tensor<1>, what: &str, step: u64, threshold: f64) -> Result<f64> {
    let v = crate::rng::to_f64_vec(t)?
        .first()
        .copied()
        .unwrap_or(f64::NAN);
    if !v.is_finite() || v.abs() > threshold {
        return Err(GanError::Diverged {
            step,
            reason: format!("{what} = {v}"),
        });
    }
    Ok(v)
}

impl Trainer {
    /// Fresh networks from `config.seed` on `device` (an autodiff device).
    pub fn new(config: TrainConfig, device: &Device) -> Result<Self> {
        config.validate()?;
        if !device.is_autodiff() {
            return Err(GanError::Config(
                "training needs an autodiff device (Device::autodiff())".into(),
            ));
        }
        let g = Generator::new(&config.generator, config.seed, device)?;
        let d = Discriminator::new(&config.discriminator, config.seed.wrapping_add(1), device)?;
        let g_ema = g.clone();
        let opt_g = adam(&config, g_interval(&config), device);
        let opt_d = adam(&config, Some(config.r1_interval), device);
        Ok(Trainer {
            config,
            g,
            d,
            g_ema,
            opt_g,
            opt_d,
            step: 0,
            pl_mean: 0.0,
            device: device.clone(),
        })
    }

    fn latents(&self, stream: u64) -> (Tensor<2>, Tensor<2>, rand::rngs::StdRng) {
        let mut rng = step_rng(self.config.seed, self.step, stream);
        let shape = [self.config.batch, self.config.generator.z_dim];
        let z = normal_tensor(&mut rng, shape, &self.device);
        let z2 = normal_tensor(&mut rng, shape, &self.device);
        (z, z2, rng)
    }

    /// Discriminator step on `reals` `[B, C, R, R]` (normalised), with R1 every
    /// `r1_interval` steps (weighted by the interval, the lazy form). Updates `w_avg`.
    pub fn d_step(&mut self, reals: Tensor<4>, with_r1: bool) -> Result<(f64, Option<f64>)> {
        let (z, z2, mut rng) = self.latents(stream::D_FAKE);
        // Fakes from a gradient-free copy of G: nothing of G is differentiated here.
        let g = self.g.valid();
        let (ws, w) = g.mixed_ws(
            z.inner(),
            z2.inner(),
            self.config.style_mixing_prob,
            &mut rng,
        );
        let fake = g.synthesis.forward(ws, NoiseMode::Random, &mut rng);
        let mapping = self.g.mapping.clone();
        self.g.mapping = mapping.update_w_avg(&Tensor::from_inner(w));
        let fake = Tensor::from_inner(fake);
        let fake_logits = self.d.forward(fake)?;
        let (real_logits, tape) = self.d.forward_with_tape(reals)?;
        let mut loss = discriminator_loss(fake_logits, real_logits);
        let mut r1_value = None;
        if with_r1 {
            let r1 = r1_penalty(&self.d, &tape, self.config.r1_gamma);
            r1_value = Some(scalar(
                r1.clone(),
                "R1",
                self.step,
                self.config.divergence_threshold,
            )?);
            loss = loss + r1 * self.config.r1_interval as f64;
        }
        let value = scalar(
            loss.clone(),
            "D loss",
            self.step,
            self.config.divergence_threshold * self.config.r1_interval as f64,
        )?;
        let grads = GradientsParams::from_grads(loss.backward(), &self.d);
        let lr = self.config.lr_d * lazy_ratio(&self.config, Some(self.config.r1_interval));
        self.d = self.opt_d.step(lr, self.d.clone(), grads);
        Ok((value, r1_value))
    }

    /// Generator step: `softplus(−D(G(z)))` with style mixing and random noise; D frozen.
    /// With `with_pl`, adds the path-length penalty (weighted by `pl_weight · pl_interval`,
    /// the lazy form) on its own smaller batch and updates the running mean `pl_mean`.
    /// Returns the G loss and the penalty when applied.
    pub fn g_step(&mut self, with_pl: bool) -> Result<(f64, Option<f64>)> {
        let (z, z2, mut rng) = self.latents(stream::G_FAKE);
        let (ws, _) = self
            .g
            .mixed_ws(z, z2, self.config.style_mixing_prob, &mut rng);
        let fake = self.g.synthesis.forward(ws, NoiseMode::Random, &mut rng);
        let d = self.d.clone().no_grad();
        let mut loss = generator_loss(d.forward(fake)?);
        let value = scalar(
            loss.clone(),
            "G loss",
            self.step,
            self.config.divergence_threshold,
        )?;
        let mut pl_value = None;
        if with_pl {
            let pl = self.path_length()?;
            pl_value = Some(scalar(
                pl.penalty.clone(),
                "path-length penalty",
                self.step,
                self.config.divergence_threshold,
            )?);
            self.pl_mean = pl.pl_mean;
            let w = self.config.pl_weight * self.config.pl_interval as f64;
            loss = loss + pl.penalty * w;
        }
        let grads = GradientsParams::from_grads(loss.backward(), &self.g);
        let lr = self.config.lr_g * lazy_ratio(&self.config, g_interval(&self.config));
        self.g = self.opt_g.step(lr, self.g.clone(), grads);
        Ok((value, pl_value))
    }

    /// The path-length penalty on a fresh batch of `pl_batch` latents (style mixing and
    /// random noise as in the main step), `y ~ N(0, I) / √(HW)`.
    fn path_length(&self) -> Result<PathLength> {
        let mut rng = step_rng(self.config.seed, self.step, stream::PL);
        let n = self.config.pl_batch();
        let gc = &self.config.generator;
        let shape = [n, gc.z_dim];
        let z = normal_tensor(&mut rng, shape, &self.device);
        let z2 = normal_tensor(&mut rng, shape, &self.device);
        let (ws, _) = self
            .g
            .mixed_ws(z, z2, self.config.style_mixing_prob, &mut rng);
        let r = gc.resolution;
        let y = normal_tensor(&mut rng, [n, gc.channels, r, r], &self.device) / r as f64;
        path_length_penalty(
            &self.g.synthesis,
            ws,
            y,
            NoiseMode::Random,
            &mut rng,
            self.pl_mean,
            self.config.pl_decay,
        )
    }

    /// One full step (D, then G, then EMA) on a batch of reals; increments the step counter.
    pub fn step(&mut self, reals: Tensor<4>) -> Result<StepStats> {
        let [b, ..] = reals.dims();
        if b != self.config.batch {
            return Err(GanError::Shape(format!(
                "expected a batch of {} reals, got {b}",
                self.config.batch
            )));
        }
        let with_r1 = self.config.r1_gamma > 0.0 && self.step % self.config.r1_interval == 0;
        let with_pl = self.config.pl_weight > 0.0 && self.step % self.config.pl_interval == 0;
        let (d_loss, r1) = self.d_step(reals, with_r1)?;
        let (g_loss, pl) = self.g_step(with_pl)?;
        let decay = self.config.ema_decay_at(self.step);
        self.g_ema = update_ema(self.g_ema.clone(), &self.g, decay);
        self.step += 1;
        Ok(StepStats {
            step: self.step,
            g_loss,
            d_loss,
            r1,
            pl,
        })
    }

    /// Samples of the EMA generator: `count` maps from `seed` with truncation `psi`
    /// and constant noise. Returns `[count, C, R, R]` (normalised units).
    pub fn sample(&self, count: usize, psi: f64, seed: u64) -> Tensor<4> {
        sample(&self.g_ema.valid(), count, psi, seed, &self.device)
    }
}

/// `count` samples of `g` from latents drawn with `seed`; constant noise, truncation `psi`.
pub fn sample(g: &Generator, count: usize, psi: f64, seed: u64, device: &Device) -> Tensor<4> {
    if count == 0 {
        let z = Tensor::<2>::zeros([0, g.z_dim()], device);
        let z = if device.is_autodiff() { z.inner() } else { z };
        return g.forward(z, psi, NoiseMode::Const, &mut step_rng(seed, u64::MAX, 0));
    }
    let mut out = Vec::new();
    sample_batched(g, count, psi, seed, count, device, &mut |_, maps| {
        out.push(maps);
        Ok(())
    })
    .expect("collecting samples cannot fail");
    match out.len() {
        1 => out.remove(0),
        _ => Tensor::cat(out, 0),
    }
}

/// [`sample`] at most `batch` maps at a time, each batch handed to `each` with the index of
/// its first map. The latents are one stream drawn batch by batch (row `i` is the same
/// for every batch size), so map `i` does not depend on `batch`; memory is one batch's.
pub fn sample_batched(
    g: &Generator,
    count: usize,
    psi: f64,
    seed: u64,
    batch: usize,
    device: &Device,
    each: &mut dyn FnMut(usize, Tensor<4>) -> Result<()>,
) -> Result<()> {
    if batch == 0 {
        return Err(GanError::Config(
            "the sampling batch must be positive".into(),
        ));
    }
    let mut rng = step_rng(seed, u64::MAX, 0);
    let mut first = 0;
    while first < count {
        let n = batch.min(count - first);
        let z = normal_tensor(&mut rng, [n, g.z_dim()], device);
        let z = if device.is_autodiff() { z.inner() } else { z };
        // Constant noise draws nothing; a copy keeps the latent stream independent of the
        // generator even so.
        let maps = g.forward(z, psi, NoiseMode::Const, &mut rng.clone());
        each(first, maps)?;
        first += n;
    }
    Ok(())
}
