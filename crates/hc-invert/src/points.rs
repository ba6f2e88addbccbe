//! Inversion straight against a partial 3D point cloud, through one graph (HeadCraft §4.3
//! fits latents to partial UV maps; here the registration step is skipped):
//!
//! `latent → G_synth → de-normalise → (halves side by side) → bilinear sample at the dense
//! template's UVs → template + offsets / scale → distance(observed points → surface)`,
//! minimised w.r.t. the latent with Adam, plus a prior `λ · ‖w − w_avg‖² / σ_w²` (mean over
//! the latents) that keeps `w` near the W distribution. The distance is one-directional:
//! from every observed point to the generated head (pruned Chamfer to the nearest vertex,
//! or point-to-surface to the nearest point on the triangles), so unobserved regions are
//! free and filled in by the generator. The generator's fixed noise buffers are used.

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
use crate::project::{LatentSpace, LatentState, latent_to_ws, w_statistics};
use crate::schedule::Schedule;
use crate::synthesis::{const_noise_maps, synthesize};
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
    /// Map units per mesh unit: offsets are `map / map_scale` (HeadCraft's training samples
    /// are in working units, 120 × FLAME metres).
    pub map_scale: f64,
    pub schedule: Schedule,
    pub w_avg_samples: usize,
    pub seed: u64,
}

impl Default for PointsConfig {
    fn default() -> Self {
        PointsConfig {
            steps: 200,
            space: LatentSpace::W,
            term: PointTerm::PointToSurface,
            prior_weight: 1e-3,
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

/// One step's record.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointsRecord {
    pub step: usize,
    pub total: f64,
    pub data: f64,
    pub prior: f64,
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
    pub history: Vec<PointsRecord>,
}

/// The generator-to-surface graph shared by the objective and the outputs.
pub struct HeadGenerator<'a> {
    pub net: &'a SynthesisNetwork,
    pub noises: Vec<Tensor<4>>,
    pub norm: &'a Normalization,
    pub layout: MapLayout,
    pub template: &'a UvTemplate,
    pub map_scale: f64,
}

impl HeadGenerator<'_> {
    /// `[1, k, w_dim]` latent → (`[V, 3]` vertices, `[1, 3, H, W]` map in map units).
    pub fn vertices(&self, latent: Tensor<3>) -> Result<(Tensor<2>, Tensor<4>)> {
        let img = synthesize(
            self.net,
            latent_to_ws(latent, self.net.num_ws),
            &self.noises,
        )?;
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

/// The full 3D objective `s² · distance + λ · prior` and its terms, with `s` the map scale
/// (the mean squared distance is measured in map units).
pub fn points_objective(
    head: &HeadGenerator,
    target: &PointTarget,
    latent: Tensor<3>,
    w_avg: Tensor<3>,
    w_std: f64,
    prior_weight: f64,
) -> Result<(Tensor<1>, Tensor<1>, Tensor<1>)> {
    let (v, _) = head.vertices(latent.clone())?;
    // In map units², so that the prior weight means the same whatever the mesh units
    // (HeadCraft: working units for a template in FLAME metres).
    let data = target.distance(v)? * (head.map_scale * head.map_scale);
    let prior = w_prior(latent, w_avg, w_std);
    Ok((data.clone() + prior.clone() * prior_weight, data, prior))
}

/// Mean Euclidean distance from `points` to `mesh` (CPU, BVH).
pub fn mean_point_distance(mesh: &hc_geom::TriMesh, points: &[Vec3]) -> Result<f64> {
    let hits = MeshIndex::build(mesh)?.closest_points(points);
    Ok(hits.iter().map(|h| (h.dist2 as f64).sqrt()).sum::<f64>() / points.len().max(1) as f64)
}

/// Fit a latent so that the generated head passes through `points` (mesh units).
pub fn invert_points(
    generator: &Generator,
    norm: &Normalization,
    layout: MapLayout,
    template: &UvTemplate,
    points: &[Vec3],
    config: &PointsConfig,
    device: &Device,
) -> Result<PointsFit> {
    if config.steps == 0 || !(config.map_scale.is_finite() && config.map_scale > 0.0) {
        return invalid("steps must be positive and map_scale positive and finite");
    }
    let g = generator.clone().no_grad();
    let head = HeadGenerator {
        net: &g.synthesis,
        noises: const_noise_maps(&g.synthesis),
        norm,
        layout,
        template,
        map_scale: config.map_scale,
    };
    let target = PointTarget::new(points, config.term, template, device)?;
    let (avg, w_std) = w_statistics(&g, config.w_avg_samples, config.seed, device)?;
    let d = avg.len();
    let w_avg = tensor_from_f64(avg.clone(), [1, 1, d], device);
    let mut rng = StdRng::seed_from_u64(config.seed);
    let mut state = LatentState::new(&g.synthesis, &avg, config.space, false, &mut rng, device);
    let mesh_at = |latent: Tensor<3>| -> Result<(hc_geom::TriMesh, Tensor<4>)> {
        let (v, map) = head.vertices(latent.detach())?;
        Ok((template.with_positions(tensor_to_points(v)?)?, map))
    };
    let distance_before = mean_point_distance(&mesh_at(state.latent.clone())?.0, points)?;
    let mut history = Vec::with_capacity(config.steps);
    for i in 0..config.steps {
        let t = i as f64 / config.steps as f64;
        let lr = config.schedule.learning_rate_at(t);
        let sigma = config.schedule.latent_noise_at(t, w_std);
        let latent = state.noisy_latent(sigma, &mut rng);
        let (total, data, prior) = points_objective(
            &head,
            &target,
            latent,
            w_avg.clone(),
            w_std,
            config.prior_weight,
        )?;
        let read = |x: &Tensor<1>| -> Result<f64> { Ok(to_f64_vec(x.clone().detach())?[0]) };
        let rec = PointsRecord {
            step: i,
            total: read(&total)?,
            data: read(&data)?,
            prior: read(&prior)?,
            learning_rate: lr,
        };
        if !rec.total.is_finite() {
            return Err(InvertError::NonFinite { step: i });
        }
        state.update(total, lr)?;
        history.push(rec);
    }
    let (mesh, map) = mesh_at(state.latent.clone())?;
    let map_dims = {
        let [_, c, h, w] = map.dims();
        [c, h, w]
    };
    Ok(PointsFit {
        ws: state.ws(g.synthesis.num_ws)?,
        map: to_f64_vec(map)?,
        map_dims,
        distance_after: mean_point_distance(&mesh, points)?,
        mesh,
        distance_before,
        history,
    })
}
