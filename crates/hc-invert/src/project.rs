//! UV-space inversion: the stylegan2-ada-pytorch projector (Karras et al. 2020, §5) with a
//! masked L1/L2 distance on observed texels instead of LPIPS (HeadCraft §4.3 completes
//! partial maps this way).
//!
//! The latent is one `w` (W) or one per synthesis input (W+), started at `w_avg`; the
//! objective is `d(G(w; n), x; m) + λ_n Σ_noise R(n)` with `d` the mean over observed values
//! (`m = 1`) of `|G − x|` or `(G − x)²` and `R` the noise autocorrelation penalty. Adam
//! (β 0.9, 0.999) with the projector's learning-rate ramp; Gaussian noise of scale
//! `σ_w · 0.05 · max(0, 1 − t/0.75)²` is added to the latent each step; the noise maps, when
//! optimised, start from N(0, 1) and are renormalised after every step.

use burn::module::Module;
use burn::optim::{Adam, AdamConfig, AdamState, Optimizer};
use burn::tensor::{Device, Tensor, TensorData};
use hc_gan::Generator;
use hc_gan::rng::{normal_tensor, tensor_from_f64, to_f64_vec};
use hc_gan::synthesis::SynthesisNetwork;
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use crate::error::{InvertError, Result, invalid};
use crate::noise::{renormalize, with_noise_penalty};
use crate::schedule::Schedule;

/// Which latent space is optimised.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LatentSpace {
    /// One `w` shared by every synthesis input.
    #[default]
    W,
    /// One `w` per synthesis input (`num_ws` of them).
    WPlus,
}

/// The per-texel distance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MapLoss {
    L1,
    #[default]
    L2,
}

/// Settings of [`Projector`] (defaults: the stylegan2-ada projector, 1000 steps).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProjectConfig {
    pub steps: usize,
    pub space: LatentSpace,
    /// Optimise the noise maps too (projector: yes); otherwise the generator's fixed
    /// buffers are used.
    pub optimize_noise: bool,
    /// Weight of the noise regulariser (projector: 1e5).
    pub noise_weight: f64,
    pub loss: MapLoss,
    pub schedule: Schedule,
    /// `z` samples mapped to estimate `w_avg` and `σ_w` (projector: 10 000).
    pub w_avg_samples: usize,
    pub seed: u64,
}

impl Default for ProjectConfig {
    fn default() -> Self {
        ProjectConfig {
            steps: 1000,
            space: LatentSpace::W,
            optimize_noise: true,
            noise_weight: 1e5,
            loss: MapLoss::L2,
            schedule: Schedule::default(),
            w_avg_samples: 10_000,
            seed: 0,
        }
    }
}

impl ProjectConfig {
    fn validate(&self) -> Result<()> {
        if self.steps == 0 || self.w_avg_samples == 0 {
            return invalid("steps and w_avg_samples must be positive");
        }
        if !self.noise_weight.is_finite() || self.noise_weight < 0.0 {
            return invalid(format!("noise weight {} must be ≥ 0", self.noise_weight));
        }
        if !(self.schedule.learning_rate.is_finite() && self.schedule.learning_rate > 0.0) {
            return invalid(format!(
                "learning rate {} must be positive",
                self.schedule.learning_rate
            ));
        }
        Ok(())
    }
}

/// `w_avg` (`[w_dim]`) and the projector's spread `σ_w = √(Σ_i ‖w_i − w_avg‖² / N)` from
/// `n` mapped `z ~ N(0, I)` (seeded).
pub fn w_statistics(
    g: &Generator,
    n: usize,
    seed: u64,
    device: &Device,
) -> Result<(Vec<f64>, f64)> {
    let mut rng = StdRng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15);
    let (zd, wd) = (g.z_dim(), g.mapping.w_dim);
    let chunk = 1000.min(n);
    let mut ws: Vec<f64> = Vec::with_capacity(n * wd);
    let mut done = 0;
    while done < n {
        let b = chunk.min(n - done);
        let z = normal_tensor(&mut rng, [b, zd], device);
        ws.extend(to_f64_vec(g.mapping.forward(z).detach())?);
        done += b;
    }
    let mut avg = vec![0.0; wd];
    for w in ws.chunks(wd) {
        avg.iter_mut().zip(w).for_each(|(a, v)| *a += v / n as f64);
    }
    let var: f64 = ws
        .chunks(wd)
        .map(|w| {
            w.iter()
                .zip(&avg)
                .map(|(v, a)| (v - a).powi(2))
                .sum::<f64>()
        })
        .sum::<f64>()
        / n as f64;
    Ok((avg, var.sqrt()))
}

/// A map to fit: `target` `[1, C, R, R]` (normalised units) and `mask` `[1, 1 or C, R, R]`
/// (1 = observed; a full map is a mask of ones).
#[derive(Clone, Debug)]
pub struct MapTarget {
    pub target: Tensor<4>,
    pub mask: Tensor<4>,
    /// Observed values `Σ m` broadcast over channels.
    pub observed: f64,
}

impl MapTarget {
    /// Validate shapes and values and count the observed values. `mask: None` = all
    /// observed. Mask values are weights: finite and `≥ 0` (a NaN weight would pass any
    /// `≤ 0` test and poison the sum). Target values must be finite where observed; where
    /// unobserved they are ignored (set to 0, since `NaN · 0` is NaN).
    pub fn new(target: Tensor<4>, mask: Option<Tensor<4>>) -> Result<Self> {
        let [b, c, h, w] = target.dims();
        if b != 1 {
            return invalid(format!("one target map at a time, got a batch of {b}"));
        }
        let mask = match mask {
            Some(m) => {
                let [mb, mc, mh, mw] = m.dims();
                if mb != 1 || (mc != 1 && mc != c) || mh != h || mw != w {
                    return invalid(format!(
                        "mask [{mb}, {mc}, {mh}, {mw}] does not fit the map [1, {c}, {h}, {w}]"
                    ));
                }
                m
            }
            None => Tensor::ones([1, 1, h, w], (&target.device(), target.dtype())),
        };
        let mc = mask.dims()[1];
        let weights = to_f64_vec(mask.clone())?;
        if let Some(i) = weights.iter().position(|m| !(m.is_finite() && *m >= 0.0)) {
            return invalid(format!(
                "mask value {i} is {}; mask weights must be finite and ≥ 0",
                weights[i]
            ));
        }
        let sum: f64 = weights.iter().sum();
        let observed = sum * (c / mc) as f64;
        if observed <= 0.0 {
            return invalid("the mask observes no texel");
        }
        let hw = h * w;
        let weight = |i: usize| weights[if mc == 1 { i % hw } else { i }];
        let mut values = to_f64_vec(target.clone())?;
        if let Some(i) = (0..values.len()).find(|&i| !values[i].is_finite() && weight(i) > 0.0) {
            return invalid(format!(
                "target value {i} is {} where the mask observes it",
                values[i]
            ));
        }
        let target = if values.iter().any(|v| !v.is_finite()) {
            values
                .iter_mut()
                .filter(|v| !v.is_finite())
                .for_each(|v| *v = 0.0);
            let (device, dtype) = (target.device(), target.dtype());
            Tensor::from_data(TensorData::new(values, [1, c, h, w]), (&device, dtype))
        } else {
            target
        };
        Ok(MapTarget {
            target,
            mask,
            observed,
        })
    }

    /// `Σ m·|G − x|^p / Σ m` (`p` = 1 or 2). `img`: `[1, C, R, R]` → `[1]`.
    pub fn distance(&self, img: Tensor<4>, loss: MapLoss) -> Tensor<1> {
        let diff = img - self.target.clone();
        let e = match loss {
            MapLoss::L1 => diff.abs(),
            MapLoss::L2 => diff.square(),
        };
        (e * self.mask.clone()).sum() / self.observed
    }
}

/// `[1, k, D]` latent → `[1, num_ws, D]` synthesis inputs (`k` = 1 is broadcast).
pub fn latent_to_ws(latent: Tensor<3>, num_ws: usize) -> Tensor<3> {
    let [b, k, d] = latent.dims();
    if k == 1 {
        latent.expand([b, num_ws, d])
    } else {
        latent
    }
}

/// The terms of the inversion objective.
#[derive(Clone, Debug)]
pub struct Objective {
    /// `data + noise_weight · noise`, `[1]`.
    pub total: Tensor<1>,
    pub data: Tensor<1>,
    pub noise: Option<Tensor<1>>,
    /// The generated map `[1, C, R, R]`.
    pub map: Tensor<4>,
}

/// The full UV-space objective at `latent` (`[1, 1 or num_ws, w_dim]`) with `noises` (one
/// per noise layer): masked distance plus the weighted noise regulariser.
pub fn map_objective(
    net: &SynthesisNetwork,
    latent: Tensor<3>,
    noises: &[Tensor<4>],
    target: &MapTarget,
    loss: MapLoss,
    noise_weight: f64,
) -> Result<Objective> {
    let map = net.forward_with_noise(latent_to_ws(latent, net.num_ws), noises)?;
    let data = target.distance(map.clone(), loss);
    let (total, noise) = with_noise_penalty(data.clone(), noises, noise_weight);
    Ok(Objective {
        total,
        data,
        noise,
        map,
    })
}

/// One step's record.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub step: usize,
    pub total: f64,
    pub data: f64,
    pub noise: f64,
    pub learning_rate: f64,
}

/// The result of an inversion.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Projection {
    pub space: LatentSpace,
    /// `[num_ws][w_dim]` synthesis inputs of the final latent (no latent noise).
    pub ws: Vec<Vec<f64>>,
    /// The completed map `[C·R·R]` (normalised units), `G(w; n)` at the end.
    pub map: Vec<f64>,
    pub channels: usize,
    pub resolution: usize,
    pub history: Vec<StepRecord>,
}

/// Latent + noise maps under Adam, shared by the UV and the 3D routes.
pub(crate) struct LatentState {
    pub latent: Tensor<3>,
    pub noises: Vec<Tensor<4>>,
    pub optimize_noise: bool,
    adam: Adam,
    latent_state: Option<AdamState<3>>,
    noise_state: Vec<Option<AdamState<4>>>,
}

impl LatentState {
    pub fn new(
        net: &SynthesisNetwork,
        w_avg: &[f64],
        space: LatentSpace,
        optimize_noise: bool,
        rng: &mut StdRng,
        device: &Device,
    ) -> Self {
        let d = w_avg.len();
        let k = match space {
            LatentSpace::W => 1,
            LatentSpace::WPlus => net.num_ws,
        };
        let init: Vec<f64> = (0..k).flat_map(|_| w_avg.iter().copied()).collect();
        let latent = tensor_from_f64(init, [1, k, d], device).require_grad();
        let noises: Vec<Tensor<4>> = if optimize_noise {
            net.noise_layers()
                .iter()
                .map(|l| {
                    normal_tensor(rng, [1, 1, l.resolution, l.resolution], device).require_grad()
                })
                .collect()
        } else {
            net.const_noise_maps()
        };
        let n = noises.len();
        LatentState {
            latent,
            noises,
            optimize_noise,
            adam: AdamConfig::new()
                .with_beta_1(0.9)
                .with_beta_2(0.999)
                .with_epsilon(1e-8)
                .build(),
            latent_state: None,
            noise_state: vec![None; n],
        }
    }

    /// The latent with Gaussian noise of scale `sigma` added (outside the graph's leaf).
    pub fn noisy_latent(&self, sigma: f64, rng: &mut StdRng) -> Tensor<3> {
        if sigma == 0.0 {
            return self.latent.clone();
        }
        let dims = self.latent.dims();
        let dev = self.latent.device();
        self.latent.clone() + normal_tensor(rng, dims, &dev) * sigma
    }

    /// One Adam update from the gradients of `loss`; then the noise renormalisation.
    pub fn update(&mut self, loss: Tensor<1>, lr: f64) -> Result<()> {
        let grads = loss.backward();
        let g = self.latent.grad(&grads).ok_or_else(|| {
            InvertError::InvalidArgument("the latent received no gradient".into())
        })?;
        let (next, state) =
            self.adam
                .step(lr, self.latent.clone().inner(), g, self.latent_state.take());
        self.latent = next.autodiff().require_grad();
        self.latent_state = state;
        if self.optimize_noise {
            for (k, n) in self.noises.iter_mut().enumerate() {
                let inner = n.clone().inner();
                let next = match n.grad(&grads) {
                    Some(g) => {
                        let (t, s) = self.adam.step(lr, inner, g, self.noise_state[k].take());
                        self.noise_state[k] = s;
                        t
                    }
                    None => inner,
                };
                *n = renormalize(next).autodiff().require_grad();
            }
        }
        Ok(())
    }

    /// The current noise maps, one `[R_k·R_k]` vector per noise layer.
    pub fn noise_values(&self) -> Result<Vec<Vec<f64>>> {
        let mut out = Vec::with_capacity(self.noises.len());
        for n in &self.noises {
            out.push(to_f64_vec(n.clone().detach())?);
        }
        Ok(out)
    }

    /// `[num_ws][w_dim]` of the current latent.
    pub fn ws(&self, num_ws: usize) -> Result<Vec<Vec<f64>>> {
        let ws = latent_to_ws(self.latent.clone().detach(), num_ws);
        let d = ws.dims()[2];
        Ok(to_f64_vec(ws)?.chunks(d).map(|c| c.to_vec()).collect())
    }
}

/// The projector, stepwise (a bench times [`Projector::step`]).
pub struct Projector {
    generator: Generator,
    config: ProjectConfig,
    target: MapTarget,
    pub w_avg: Vec<f64>,
    pub w_std: f64,
    state: LatentState,
    rng: StdRng,
    history: Vec<StepRecord>,
}

impl Projector {
    /// Prepare an inversion of `target` (see [`MapTarget`]) with a generator on an autodiff
    /// `device` (its weights are frozen here). Errors if the map does not match the
    /// generator's `[C, R, R]`.
    pub fn new(
        generator: &Generator,
        target: MapTarget,
        config: &ProjectConfig,
        device: &Device,
    ) -> Result<Self> {
        config.validate()?;
        let generator = generator.clone().no_grad();
        let [_, c, h, w] = target.target.dims();
        let blk =
            generator.synthesis.blocks.last().ok_or_else(|| {
                InvertError::InvalidArgument("the generator has no blocks".into())
            })?;
        let (gc, gr) = (blk.torgb.bias.val().dims()[0], blk.resolution);
        if (c, h, w) != (gc, gr, gr) {
            return invalid(format!(
                "the map is [{c}, {h}, {w}] but the generator makes [{gc}, {gr}, {gr}]"
            ));
        }
        let (w_avg, w_std) = w_statistics(&generator, config.w_avg_samples, config.seed, device)?;
        let mut rng = StdRng::seed_from_u64(config.seed);
        let state = LatentState::new(
            &generator.synthesis,
            &w_avg,
            config.space,
            config.optimize_noise,
            &mut rng,
            device,
        );
        Ok(Projector {
            generator,
            config: config.clone(),
            target,
            w_avg,
            w_std,
            state,
            rng,
            history: Vec::new(),
        })
    }

    /// One step: forward at the noisy latent, backward, Adam, noise renormalisation.
    pub fn step(&mut self) -> Result<StepRecord> {
        let i = self.history.len();
        let t = i as f64 / self.config.steps as f64;
        let lr = self.config.schedule.learning_rate_at(t);
        let sigma = self.config.schedule.latent_noise_at(t, self.w_std);
        let latent = self.state.noisy_latent(sigma, &mut self.rng);
        let obj = map_objective(
            &self.generator.synthesis,
            latent,
            &self.state.noises,
            &self.target,
            self.config.loss,
            if self.config.optimize_noise {
                self.config.noise_weight
            } else {
                0.0
            },
        )?;
        let read = |x: &Tensor<1>| -> Result<f64> { Ok(to_f64_vec(x.clone().detach())?[0]) };
        let record = StepRecord {
            step: i,
            total: read(&obj.total)?,
            data: read(&obj.data)?,
            noise: obj.noise.as_ref().map(read).transpose()?.unwrap_or(0.0),
            learning_rate: lr,
        };
        if !record.total.is_finite() {
            return Err(InvertError::NonFinite { step: i });
        }
        self.state.update(obj.total, lr)?;
        self.history.push(record);
        Ok(record)
    }

    /// Run the remaining steps and return the result.
    pub fn run(mut self) -> Result<Projection> {
        while self.history.len() < self.config.steps {
            self.step()?;
        }
        self.finish()
    }

    /// The result at the current latent (no latent noise).
    pub fn finish(self) -> Result<Projection> {
        let net = &self.generator.synthesis;
        let ws = latent_to_ws(self.state.latent.clone().detach(), net.num_ws);
        let noises: Vec<Tensor<4>> = self
            .state
            .noises
            .iter()
            .map(|n| n.clone().detach())
            .collect();
        let map = net.forward_with_noise(ws, &noises)?;
        let [_, c, r, _] = map.dims();
        Ok(Projection {
            space: self.config.space,
            ws: self.state.ws(net.num_ws)?,
            map: to_f64_vec(map)?,
            channels: c,
            resolution: r,
            history: self.history,
        })
    }
}

/// Invert `target` with `config` (see [`Projector`]).
pub fn project(
    generator: &Generator,
    target: MapTarget,
    config: &ProjectConfig,
    device: &Device,
) -> Result<Projection> {
    Projector::new(generator, target, config, device)?.run()
}
