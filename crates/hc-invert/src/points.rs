//! Inversion straight against a partial 3D point cloud, through one graph (HeadCraft §4.3
//! fits latents to partial UV maps; here the registration step is skipped):
//!
//! `latent → G_synth → de-normalise → (halves side by side) → bilinear sample at the dense
//! template's UVs → template + offsets / scale → distance(observed points → surface)`,
//! minimised w.r.t. the latent with Adam, plus a prior `λ · ‖w − w_avg‖² / σ_w²` (mean over
//! the latents) that keeps `w` near the W distribution. The distance is one-directional:
//! from every observed point to the generated head (pruned Chamfer to the nearest vertex,
//! or point-to-surface to the nearest point on the triangles), so unobserved regions are
//! free and filled in by the generator. The generator's fixed noise buffers are used unless
//! [`PointsConfig::optimize_noise`] is set: then the noise maps are optimised as in the UV
//! projector ([`crate::project`]: N(0, 1) start, Adam, `+ λ_n Σ R(n)` with the multi-scale
//! autocorrelation penalty of [`crate::noise`], renormalised to zero mean and unit variance
//! after every step), sharing its latent/noise state.

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use glam::Vec3;
use hc_gan::Generator;
use hc_gan::dataset::Normalization;
use hc_gan::rng::{tensor_from_f64, to_f64_vec};
use hc_gan::synthesis::SynthesisNetwork;
use hc_geom::loss::{
    ChamferCloud, ChamferDirection, ChamferOptions, ChamferTarget, MovingSurface, Reduction,
};
use hc_geom::spatial::MeshIndex;
use hc_geom::tensor::tensor_to_points;
use rand::SeedableRng;
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use crate::error::{InvertError, Result, invalid};
use crate::layout::MapLayout;
use crate::noise::with_noise_penalty;
use crate::project::{LatentSpace, LatentState, latent_to_ws, w_statistics};
use crate::schedule::Schedule;
use crate::template::UvTemplate;

/// The data term from the observed points to the generated surface.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PointTerm {
    /// Squared distance to the nearest generated vertex, pairs with squared distance ≥
    /// `max_dist2` (mesh units²) pruned; mean over kept pairs.
    Chamfer { max_dist2: Option<f64> },
    /// Squared distance to the closest point of the generated triangles; mean.
    PointToSurface,
}

/// Settings of [`PointsInverter`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointsConfig {
    pub steps: usize,
    pub space: LatentSpace,
    pub term: PointTerm,
    /// Weight of the W prior, against the mean squared distance in map units.
    pub prior_weight: f64,
    /// Optimise the noise maps too (default: no — the generator's fixed buffers).
    #[serde(default)]
    pub optimize_noise: bool,
    /// Weight of the noise regulariser when the noise is optimised (projector: 1e5).
    #[serde(default = "default_noise_weight")]
    pub noise_weight: f64,
    /// Map units per mesh unit: offsets are `map / map_scale` (HeadCraft's training samples
    /// are in working units, 120 × FLAME metres).
    pub map_scale: f64,
    pub schedule: Schedule,
    pub w_avg_samples: usize,
    pub seed: u64,
}

fn default_noise_weight() -> f64 {
    1e5
}

impl Default for PointsConfig {
    fn default() -> Self {
        PointsConfig {
            steps: 200,
            space: LatentSpace::W,
            term: PointTerm::PointToSurface,
            prior_weight: 1e-3,
            optimize_noise: false,
            noise_weight: default_noise_weight(),
            map_scale: 120.0,
            schedule: Schedule {
                learning_rate: 0.1,
                ..Schedule::default()
            },
            w_avg_samples: 10_000,
            seed: 0,
        }
    }
}

impl PointsConfig {
    fn validate(&self) -> Result<()> {
        if self.steps == 0 || self.w_avg_samples == 0 {
            return invalid("steps and w_avg_samples must be positive");
        }
        if !(self.map_scale.is_finite() && self.map_scale > 0.0) {
            return invalid(format!("map_scale {} must be positive", self.map_scale));
        }
        if !(self.prior_weight.is_finite() && self.prior_weight >= 0.0) {
            return invalid(format!("prior weight {} must be ≥ 0", self.prior_weight));
        }
        if !(self.noise_weight.is_finite() && self.noise_weight >= 0.0) {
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

/// One step's record.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointsRecord {
    pub step: usize,
    pub total: f64,
    pub data: f64,
    pub prior: f64,
    /// The unweighted noise regulariser (0 when the noise is fixed).
    pub noise: f64,
    pub learning_rate: f64,
}

/// The result of a 3D inversion.
#[derive(Clone, Debug)]
pub struct PointsFit {
    pub ws: Vec<Vec<f64>>,
    /// The generated displacement map over the UV square, `[3, H, W]` (map units).
    pub map: Vec<f64>,
    pub map_dims: [usize; 3],
    /// The complete generated head (every template vertex).
    pub mesh: hc_geom::TriMesh,
    /// Mean distance (mesh units) from the observed points to the surface at `w_avg` and at
    /// the end.
    pub distance_before: f64,
    pub distance_after: f64,
    /// Whether the noise maps were optimised.
    pub noise_optimized: bool,
    /// The final noise maps, one `[R_k·R_k]` per noise layer (the fixed buffers when not
    /// optimised).
    pub noises: Vec<Vec<f64>>,
    pub history: Vec<PointsRecord>,
}

/// The generator-to-surface graph shared by the objective and the outputs.
pub struct HeadGenerator<'a> {
    pub net: &'a SynthesisNetwork,
    pub norm: &'a Normalization,
    pub layout: MapLayout,
    pub template: &'a UvTemplate,
    pub map_scale: f64,
}

impl HeadGenerator<'_> {
    /// `[1, k, w_dim]` latent and one noise map per noise layer (see
    /// [`SynthesisNetwork::forward_with_noise`]) → (`[V, 3]` vertices, `[1, 3, H, W]` map in map
    /// units).
    pub fn vertices(
        &self,
        latent: Tensor<3>,
        noises: &[Tensor<4>],
    ) -> Result<(Tensor<2>, Tensor<4>)> {
        let img = self
            .net
            .forward_with_noise(latent_to_ws(latent, self.net.num_ws), noises)?;
        let map = self.layout.to_uv_map(img, self.norm)?;
        let v = self.template.displaced(map.clone() / self.map_scale)?;
        Ok((v, map))
    }
}

/// The observed points with their search structure.
pub enum PointTarget {
    Chamfer(ChamferTarget, Option<f64>),
    Surface(MovingSurface, Vec<Vec3>),
}

impl PointTarget {
    pub fn new(
        points: &[Vec3],
        term: PointTerm,
        template: &UvTemplate,
        device: &Device,
    ) -> Result<Self> {
        if points.is_empty() {
            return invalid("the point cloud is empty");
        }
        Ok(match term {
            PointTerm::Chamfer { max_dist2 } => {
                PointTarget::Chamfer(ChamferTarget::new(points, None, device)?, max_dist2)
            }
            PointTerm::PointToSurface => {
                PointTarget::Surface(MovingSurface::new(&template.mesh, device)?, points.to_vec())
            }
        })
    }

    /// Mean (squared) distance from the observed points to the surface with `vertices`
    /// (`[V, 3]`), `[1]`; differentiable in `vertices` (the discrete choices are made on the
    /// current positions).
    pub fn distance(&self, vertices: Tensor<2>) -> Result<Tensor<1>> {
        match self {
            PointTarget::Chamfer(t, max_dist2) => {
                let opts = ChamferOptions {
                    direction: ChamferDirection::YToX,
                    max_dist2: *max_dist2,
                    ..Default::default()
                };
                t.chamfer(&ChamferCloud::single(vertices), &opts)?
                    .loss
                    .ok_or_else(|| InvertError::InvalidArgument("chamfer gave no loss".into()))
            }
            PointTarget::Surface(s, pts) => {
                Ok(s.distances(pts, &vertices, None, Reduction::Mean)?.distance)
            }
        }
    }
}

/// `‖w − w_avg‖² / σ_w²`, mean over the `k` latents. `latent`: `[1, k, D]`, `w_avg`:
/// `[1, 1, D]` → `[1]`.
pub fn w_prior(latent: Tensor<3>, w_avg: Tensor<3>, w_std: f64) -> Tensor<1> {
    let k = latent.dims()[1];
    (latent - w_avg).square().sum() / (k as f64 * w_std * w_std)
}

/// The W prior of the 3D route: `weight · ‖w − w_avg‖² / σ_w²` ([`w_prior`]).
#[derive(Clone, Debug)]
pub struct WPrior {
    /// `[1, 1, w_dim]`.
    pub w_avg: Tensor<3>,
    pub w_std: f64,
    pub weight: f64,
}

/// The terms of the 3D objective, each `[1]`.
#[derive(Clone, Debug)]
pub struct PointsObjective {
    /// `data + prior.weight · prior + noise_weight · noise`.
    pub total: Tensor<1>,
    /// `s² · mean (squared) distance`, `s` the map scale.
    pub data: Tensor<1>,
    /// The unweighted W prior.
    pub prior: Tensor<1>,
    /// The unweighted noise regulariser (`None` when its weight is 0).
    pub noise: Option<Tensor<1>>,
}

/// The full 3D objective
/// `s² · distance(points → G(w; n)) + λ_w ‖w − w_avg‖²/σ_w² + λ_n Σ_k R(n_k)`, with `s` the
/// map scale (the mean squared distance is measured in map units) and `R` the projector's
/// noise autocorrelation penalty ([`crate::noise::noise_autocorrelation`]). `latent`:
/// `[1, 1 or num_ws, w_dim]`; `noises`: one `[1, 1, R_k, R_k]` per noise layer.
/// Differentiable in the latent and the noise maps.
pub fn points_objective(
    head: &HeadGenerator,
    target: &PointTarget,
    latent: Tensor<3>,
    noises: &[Tensor<4>],
    prior: &WPrior,
    noise_weight: f64,
) -> Result<PointsObjective> {
    let (v, _) = head.vertices(latent.clone(), noises)?;
    // In map units², so that the prior weight means the same whatever the mesh units
    // (HeadCraft: working units for a template in FLAME metres).
    let data = target.distance(v)? * (head.map_scale * head.map_scale);
    let p = w_prior(latent, prior.w_avg.clone(), prior.w_std);
    let with_prior = data.clone() + p.clone() * prior.weight;
    let (total, noise) = with_noise_penalty(with_prior, noises, noise_weight);
    Ok(PointsObjective {
        total,
        data,
        prior: p,
        noise,
    })
}

/// Mean Euclidean distance from `points` to `mesh` (CPU, BVH).
pub fn mean_point_distance(mesh: &hc_geom::TriMesh, points: &[Vec3]) -> Result<f64> {
    let hits = MeshIndex::build(mesh)?.closest_points(points);
    Ok(hits.iter().map(|h| (h.dist2 as f64).sqrt()).sum::<f64>() / points.len().max(1) as f64)
}

/// The 3D inversion, stepwise (the latent and, optionally, the noise maps under Adam).
pub struct PointsInverter<'a> {
    generator: Generator,
    norm: &'a Normalization,
    layout: MapLayout,
    template: &'a UvTemplate,
    points: Vec<Vec3>,
    config: PointsConfig,
    target: PointTarget,
    prior: WPrior,
    state: LatentState,
    rng: StdRng,
    distance_before: f64,
    history: Vec<PointsRecord>,
}

impl<'a> PointsInverter<'a> {
    /// Prepare a fit of `generator` (on an autodiff `device`; its weights are frozen here) to
    /// `points` (mesh units) through `template`; `norm` de-normalises the generator's maps
    /// and `layout` turns them into `[3, H, W]` UV maps.
    pub fn new(
        generator: &Generator,
        norm: &'a Normalization,
        layout: MapLayout,
        template: &'a UvTemplate,
        points: &[Vec3],
        config: &PointsConfig,
        device: &Device,
    ) -> Result<Self> {
        config.validate()?;
        let generator = generator.clone().no_grad();
        let target = PointTarget::new(points, config.term, template, device)?;
        let (avg, w_std) = w_statistics(&generator, config.w_avg_samples, config.seed, device)?;
        let d = avg.len();
        let prior = WPrior {
            w_avg: tensor_from_f64(avg.clone(), [1, 1, d], device),
            w_std,
            weight: config.prior_weight,
        };
        let mut rng = StdRng::seed_from_u64(config.seed);
        let state = LatentState::new(
            &generator.synthesis,
            &avg,
            config.space,
            config.optimize_noise,
            &mut rng,
            device,
        );
        let mut inv = PointsInverter {
            generator,
            norm,
            layout,
            template,
            points: points.to_vec(),
            config: config.clone(),
            target,
            prior,
            state,
            rng,
            distance_before: 0.0,
            history: Vec::new(),
        };
        inv.distance_before = mean_point_distance(&inv.mesh_and_map()?.0, points)?;
        Ok(inv)
    }

    fn head(&self) -> HeadGenerator<'_> {
        HeadGenerator {
            net: &self.generator.synthesis,
            norm: self.norm,
            layout: self.layout,
            template: self.template,
            map_scale: self.config.map_scale,
        }
    }

    /// The head and the `[1, 3, H, W]` map at the current latent and noise (no latent noise).
    fn mesh_and_map(&self) -> Result<(hc_geom::TriMesh, Tensor<4>)> {
        let noises: Vec<Tensor<4>> = self
            .state
            .noises
            .iter()
            .map(|n| n.clone().detach())
            .collect();
        let (v, map) = self
            .head()
            .vertices(self.state.latent.clone().detach(), &noises)?;
        Ok((self.template.with_positions(tensor_to_points(v)?)?, map))
    }

    /// The current noise maps, one `[R_k·R_k]` per noise layer.
    pub fn noises(&self) -> Result<Vec<Vec<f64>>> {
        self.state.noise_values()
    }

    /// One step: forward at the noisy latent, backward, Adam, noise renormalisation.
    pub fn step(&mut self) -> Result<PointsRecord> {
        let i = self.history.len();
        let t = i as f64 / self.config.steps as f64;
        let lr = self.config.schedule.learning_rate_at(t);
        let sigma = self.config.schedule.latent_noise_at(t, self.prior.w_std);
        let latent = self.state.noisy_latent(sigma, &mut self.rng);
        let noise_weight = if self.config.optimize_noise {
            self.config.noise_weight
        } else {
            0.0
        };
        let obj = points_objective(
            &self.head(),
            &self.target,
            latent,
            &self.state.noises,
            &self.prior,
            noise_weight,
        )?;
        let read = |x: &Tensor<1>| -> Result<f64> { Ok(to_f64_vec(x.clone().detach())?[0]) };
        let rec = PointsRecord {
            step: i,
            total: read(&obj.total)?,
            data: read(&obj.data)?,
            prior: read(&obj.prior)?,
            noise: obj.noise.as_ref().map(read).transpose()?.unwrap_or(0.0),
            learning_rate: lr,
        };
        if !rec.total.is_finite() {
            return Err(InvertError::NonFinite { step: i });
        }
        self.state.update(obj.total, lr)?;
        self.history.push(rec);
        Ok(rec)
    }

    /// Run the remaining steps and return the result.
    pub fn run(mut self) -> Result<PointsFit> {
        while self.history.len() < self.config.steps {
            self.step()?;
        }
        self.finish()
    }

    /// The result at the current latent and noise.
    pub fn finish(self) -> Result<PointsFit> {
        let (mesh, map) = self.mesh_and_map()?;
        let [_, c, h, w] = map.dims();
        Ok(PointsFit {
            ws: self.state.ws(self.generator.synthesis.num_ws)?,
            map: to_f64_vec(map)?,
            map_dims: [c, h, w],
            distance_after: mean_point_distance(&mesh, &self.points)?,
            mesh,
            distance_before: self.distance_before,
            noise_optimized: self.config.optimize_noise,
            noises: self.state.noise_values()?,
            history: self.history,
        })
    }
}

/// Fit a latent so that the generated head passes through `points` (mesh units); see
/// [`PointsInverter`].
pub fn invert_points(
    generator: &Generator,
    norm: &Normalization,
    layout: MapLayout,
    template: &UvTemplate,
    points: &[Vec3],
    config: &PointsConfig,
    device: &Device,
) -> Result<PointsFit> {
    PointsInverter::new(generator, norm, layout, template, points, config, device)?.run()
}
