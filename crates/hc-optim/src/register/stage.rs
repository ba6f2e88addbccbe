//! One Adam stage of the registration: offsets `D(θ)` of a template fitted to a scan by
//! minimising `w_d · Data(T + D) + w_e · Edge(D) + w_l · Laplacian(D)` (Sevastopolsky et al.
//! 2025, Sec. 3.1; the terms are documented in `hc_geom::loss`).
//!
//! Stage 1 learns vector offsets `D = θ ⊙ m` (`θ` `[V, 3]`); stage 2 offsets along fixed
//! normals `N` on top of stage 1's `D₁`: `D = D₁ + N ⊙ (θ ⊙ m)` with `θ` `[V, 1]` (the
//! paper) or `[V, 3]` (the official code). `m` is the stage's free-vertex mask, so frozen
//! vertices keep exactly the offset they start with. The regularisers act on the total
//! offset `D`, as the official code does.

use burn::optim::{Adam, AdamConfig, AdamState, Optimizer};
use burn::tensor::{DType, Device, Tensor};
use glam::Vec3;
use hc_geom::GeomError;
use hc_geom::TriMesh;
use hc_geom::diff::{FaceIndices, UniformLaplacian};
use hc_geom::loss::{Reduction, edge_loss_headcraft, laplacian_loss_headcraft};
use hc_geom::mesh::per_vertex_normals_of;
use hc_geom::tensor::{floats_to_tensor, points_to_tensor, tensor_to_f64, tensor_to_points};
use serde::{Deserialize, Serialize};

use super::config::{NearestSearch, NormalOffsets, StageConfig};
use super::convergence::{ConvergenceMonitor, WindowCheck};
use super::data_term::{DataTarget, Searches, SeenVertices};

/// The weighted terms of one iteration (working units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LossRecord {
    pub iteration: usize,
    pub total: f64,
    pub chamfer: f64,
    pub edge: f64,
    pub laplacian: f64,
}

/// What a stage optimises.
#[derive(Clone, Debug)]
pub(crate) enum Parametrisation {
    /// `D = θ ⊙ m`.
    Vector,
    /// `D = D₁ + N ⊙ (θ ⊙ m)`: `start` `D₁` and `normals` `N` are `[V, 3]` constants.
    AlongNormals {
        start: Tensor<2>,
        normals: Tensor<2>,
        mode: NormalOffsets,
    },
}

/// An Adam stage in progress: call [`StageFitter::step`] until [`StageFitter::finished`]
/// (`config.iterations` times, or fewer once its convergence rule fires), then read
/// [`StageFitter::offsets`].
pub struct StageFitter<'a> {
    config: StageConfig,
    target: &'a DataTarget,
    /// The sources of the template → scan direction (`None`: every vertex).
    seen: Option<&'a SeenVertices>,
    faces: &'a FaceIndices,
    laplacian: &'a UniformLaplacian,
    /// The template's topology (positions replaced for the CPU-side normals).
    template: &'a TriMesh,
    base: Tensor<2>,
    mask: Tensor<2>,
    parametrisation: Parametrisation,
    theta: Tensor<2>,
    adam: Adam,
    state: Option<AdamState<2>>,
    iteration: usize,
    scale: f32,
    /// What the Chamfer searches carry over between iterations.
    searches: Searches,
    /// The stage's convergence rule at work, if it has one.
    monitor: Option<ConvergenceMonitor>,
    converged: bool,
}

impl<'a> StageFitter<'a> {
    /// `base`: template positions `[V, 3]` (working units, on an autodiff `device`);
    /// `free`: `[V]`; `scale`: working units per input unit (for [`Self::offsets`]).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        config: &StageConfig,
        target: &'a DataTarget,
        seen: Option<&'a SeenVertices>,
        faces: &'a FaceIndices,
        laplacian: &'a UniformLaplacian,
        template: &'a TriMesh,
        base: Tensor<2>,
        free: &[bool],
        parametrisation: Parametrisation,
        scale: f32,
    ) -> Result<Self, GeomError> {
        let [v, _] = base.dims();
        if free.len() != v {
            return Err(GeomError::ShapeMismatch(format!(
                "the template has {v} vertices but the free-vertex mask has {}",
                free.len()
            )));
        }
        let (device, dtype) = (base.device(), base.dtype());
        let mask = floats_to_tensor(
            free.iter().map(|&f| if f { 1.0 } else { 0.0 }).collect(),
            [v, 1],
            &device,
            dtype,
        );
        let width = match &parametrisation {
            Parametrisation::AlongNormals {
                mode: NormalOffsets::Scalar,
                ..
            } => 1,
            _ => 3,
        };
        let theta = floats_to_tensor(
            gaussian(v * width, config.init_std, config.seed),
            [v, width],
            &device,
            dtype,
        ) * mask.clone();
        let adam = AdamConfig::new()
            .with_beta_1(0.9)
            .with_beta_2(0.999)
            .with_epsilon(1e-8)
            .build();
        let monitor = config
            .convergence
            .as_ref()
            .map(ConvergenceMonitor::new)
            .transpose()
            .map_err(|e| GeomError::InvalidArgument(e.to_string()))?;
        Ok(StageFitter {
            config: config.clone(),
            target,
            seen,
            faces,
            laplacian,
            template,
            base,
            mask,
            parametrisation,
            theta,
            adam,
            state: None,
            iteration: 0,
            scale,
            searches: Searches::new(config.search),
            monitor,
            converged: false,
        })
    }

    /// The total offsets `D(θ)` `[V, 3]` (working units).
    fn offsets_of(&self, theta: Tensor<2>) -> Tensor<2> {
        let free = theta * self.mask.clone();
        match &self.parametrisation {
            Parametrisation::Vector => free,
            Parametrisation::AlongNormals { start, normals, .. } => {
                start.clone() + normals.clone() * free
            }
        }
    }

    /// How the Chamfer searches carry over between iterations (default: the config's
    /// `search`; the loss and its gradient are the same every way, see
    /// `ChamferTarget::chamfer_warm` and `chamfer_tracked`). Warm searches bound the
    /// queries whose previous pair lies beyond `max_dist2` by that distance, which can pay
    /// off on scans with many points far from the template; everywhere else they cost one
    /// more random read per query: `register_stage1_step` (no far points) measured 156–170
    /// ms warm against 141–144 ms cold (alternating runs, loaded 2-core machine).
    pub fn with_search(mut self, kind: NearestSearch) -> Self {
        self.searches = Searches::new(kind);
        self
    }

    /// [`Self::with_search`] warm (`true`) or cold.
    pub fn with_warm_start(self, on: bool) -> Self {
        self.with_search(if on {
            NearestSearch::Warm
        } else {
            NearestSearch::Cold
        })
    }

    /// Iterations done so far.
    pub fn iteration(&self) -> usize {
        self.iteration
    }

    /// Vertices of the template this stage moves (`V`).
    pub fn vertices(&self) -> usize {
        self.base.dims()[0]
    }

    /// The configured number of iterations.
    pub fn iterations(&self) -> usize {
        self.config.iterations
    }

    /// Whether the stage's convergence rule has fired (never without a rule).
    pub fn converged(&self) -> bool {
        self.converged
    }

    /// Whether the stage is over: all its iterations run, or converged.
    pub fn finished(&self) -> bool {
        self.converged || self.iteration >= self.config.iterations
    }

    /// The convergence rule's checks so far (empty without a rule).
    pub fn checks(&self) -> &[WindowCheck] {
        self.monitor.as_ref().map_or(&[], |m| m.checks())
    }

    /// One Adam iteration: search (outside the graph), loss, backward, update. Errors on a
    /// non-finite loss, naming the iteration and the terms.
    pub fn step(&mut self) -> Result<LossRecord, GeomError> {
        let c = &self.config;
        let theta = self.theta.clone().require_grad();
        let offsets = self.offsets_of(theta.clone());
        let moving = self.base.clone() + offsets.clone();
        // The search reads the positions back anyway; the pruning normals (constants) are
        // cheaper on the CPU than as a scatter-add graph.
        let points = tensor_to_points(moving.clone().detach())?;
        let normals = points_to_tensor(
            &per_vertex_normals_of(&points, self.template.faces()),
            &moving.device(),
            moving.dtype(),
        );
        let data = self.target.loss(
            moving,
            &points,
            normals,
            c.max_dist2,
            c.max_normal_deviation,
            self.seen,
            &mut self.searches,
        )?;
        let edge = edge_loss_headcraft(&offsets, self.faces, Reduction::Mean)?;
        let lap = laplacian_loss_headcraft(&offsets, self.laplacian, 1e-12)?;
        let terms = [
            data.mul_scalar(c.chamfer_weight),
            edge.mul_scalar(c.edge_weight),
            lap.mul_scalar(c.laplacian_weight),
        ];
        let values = tensor_to_f64(Tensor::cat(
            terms.iter().map(|t| t.clone().detach()).collect(),
            0,
        ))?;
        let record = LossRecord {
            iteration: self.iteration,
            total: values.iter().sum(),
            chamfer: values[0],
            edge: values[1],
            laplacian: values[2],
        };
        if !record.total.is_finite() {
            return Err(GeomError::InvalidArgument(format!(
                "the registration loss became non-finite at iteration {} ({record:?})",
                self.iteration
            )));
        }
        // `points` is the moving template before this update; the template is fixed during
        // the stage, so its changes are the offsets' changes.
        if let Some(monitor) = &mut self.monitor {
            self.converged |= monitor.observe(self.iteration, record.total, &points);
        }
        let [d, e, l] = terms;
        let grads = (d + e + l).backward();
        let grad = theta
            .grad(&grads)
            .ok_or_else(|| GeomError::InvalidArgument("the offsets received no gradient".into()))?;
        let (next, state) = self
            .adam
            .step(c.learning_rate, theta.inner(), grad, self.state.take());
        self.theta = next.autodiff() * self.mask.clone();
        self.state = state;
        self.iteration += 1;
        Ok(record)
    }

    /// The current total offsets `[V]` in input units (zero, or the stage's starting
    /// offset, at frozen vertices).
    pub fn offsets(&self) -> Result<Vec<Vec3>, GeomError> {
        let d = tensor_to_points(self.offsets_of(self.theta.clone()).detach())?;
        let inv = 1.0 / self.scale;
        Ok(d.into_iter().map(|x| x * inv).collect())
    }
}

/// `points` (`[V]`) scaled by `s` as a `[V, 3]` tensor.
pub(crate) fn scaled_tensor(points: &[Vec3], s: f32, device: &Device, dtype: DType) -> Tensor<2> {
    let scaled: Vec<Vec3> = points.iter().map(|p| *p * s).collect();
    points_to_tensor(&scaled, device, dtype)
}

/// `n` samples of N(0, std²), seeded (a standard normal scaled, so `std = 0` gives zeros).
fn gaussian(n: usize, std: f64, seed: u64) -> Vec<f64> {
    use rand::{Rng, SeedableRng};
    rand::rngs::StdRng::seed_from_u64(seed)
        .sample_iter(rand_distr::StandardNormal)
        .take(n)
        .map(|e: f64| std * e)
        .collect()
}
