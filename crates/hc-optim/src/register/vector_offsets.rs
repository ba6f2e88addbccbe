//! Stage 1: free per-vertex vector offsets fitted to a scan.
//!
//! Minimises, over offsets `D` (`[V, 3]`, zero where a vertex is frozen),
//! `w_c · Chamfer(T + D, S) + w_e · Edge(D) + w_l · Laplacian(D)` with Adam, where the
//! Chamfer term is HeadCraft's pruned, bidirectional squared Chamfer between the moving
//! vertices and the scan points (pairs farther than `max_dist2` or whose normals deviate by
//! `1 − |cos| ≥ max_normal_deviation` are dropped), `Edge` is HeadCraft's edge term on the
//! offsets and `Laplacian` its uniform Laplacian term on the offsets
//! (Sevastopolsky et al. 2025, Sec. 3.1; `hc_geom::loss` documents each term).
//!
//! The paper's weights and thresholds were tuned in a working space of 120 × FLAME metres.
//! Inputs are in FLAME metres; the fit scales them by `working_scale` internally and returns
//! offsets in the input's units, so the published values apply as they are.

use burn::optim::{AdamConfig, Optimizer};
use burn::tensor::Device;
use glam::Vec3;
use hc_geom::diff::{FaceIndices, UniformLaplacian, vertex_normals};
use hc_geom::loss::{
    ChamferCloud, ChamferOptions, ChamferTarget, Reduction, edge_loss_headcraft,
    laplacian_loss_headcraft,
};
use hc_geom::tensor::{floats_to_tensor, points_to_tensor, tensor_to_f64, tensor_to_points};
use hc_geom::{GeomError, TriMesh};
use serde::{Deserialize, Serialize};

/// Every knob of the stage-1 fit, defaulting to the paper's stage 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct VectorOffsetConfig {
    /// Adam iterations. Paper: 1000.
    pub iterations: usize,
    /// Adam learning rate (working units). Paper: 3e-2.
    pub learning_rate: f64,
    /// Weight of the Chamfer term. Paper: 2000.
    pub chamfer_weight: f64,
    /// Weight of the edge term. Paper: 200000.
    pub edge_weight: f64,
    /// Weight of the Laplacian term. Paper: 10000.
    pub laplacian_weight: f64,
    /// Pairs with squared distance ≥ this (working units²) are pruned. Paper: 3.0.
    pub max_dist2: f64,
    /// Pairs with `1 − |cos(n_a, n_b)|` ≥ this are pruned. Paper: 1.0 (prunes only
    /// perpendicular normals).
    pub max_normal_deviation: f64,
    /// Working units per input unit. 120 for FLAME metres (the paper's space).
    pub working_scale: f32,
    /// Standard deviation of the initial offsets (working units). Paper: 1e-4.
    pub init_std: f64,
    /// Seed of the initial offsets.
    pub seed: u64,
}

impl Default for VectorOffsetConfig {
    fn default() -> Self {
        VectorOffsetConfig {
            iterations: 1000,
            learning_rate: 3e-2,
            chamfer_weight: 2000.0,
            edge_weight: 200_000.0,
            laplacian_weight: 10_000.0,
            max_dist2: 3.0,
            max_normal_deviation: 1.0,
            working_scale: 120.0,
            init_std: 1e-4,
            seed: 0,
        }
    }
}

/// The terms of one iteration (weighted, working units).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LossRecord {
    pub iteration: usize,
    pub total: f64,
    pub chamfer: f64,
    pub edge: f64,
    pub laplacian: f64,
}

/// The result of [`fit_vector_offsets`].
#[derive(Clone, Debug)]
pub struct VectorOffsetFit {
    /// `[V]` offsets in input units (zero at frozen vertices).
    pub offsets: Vec<Vec3>,
    /// The template moved by the offsets.
    pub registered: TriMesh,
    /// One record per iteration.
    pub history: Vec<LossRecord>,
}

/// Fit stage-1 vector offsets of `template` to the scan `scan_points` (with `scan_normals`).
///
/// - `template`: `[V]` vertices, input units; `free`: `[V]`, `true` where a vertex may move.
/// - `scan_points`, `scan_normals`: `[M]`, input units / unit vectors.
/// - `progress(record)` is called after every iteration.
///
/// Runs on `device` (autodiff is enabled on it here). Errors on mismatched lengths, an
/// empty scan, or a non-finite loss (reported with the iteration).
pub fn fit_vector_offsets(
    template: &TriMesh,
    free: &[bool],
    scan_points: &[Vec3],
    scan_normals: &[Vec3],
    config: &VectorOffsetConfig,
    device: &Device,
    mut progress: impl FnMut(&LossRecord),
) -> Result<VectorOffsetFit, GeomError> {
    let v = template.num_vertices();
    if free.len() != v {
        return Err(GeomError::ShapeMismatch(format!(
            "template has {v} vertices but the free-vertex mask has {}",
            free.len()
        )));
    }
    if !(config.working_scale.is_finite() && config.working_scale > 0.0) {
        return Err(GeomError::InvalidArgument(format!(
            "working scale must be positive, got {}",
            config.working_scale
        )));
    }
    let device = device.clone().autodiff();
    let dtype = hc_geom::backend::default_float_dtype(&device);
    let s = config.working_scale;
    let scaled: Vec<Vec3> = scan_points.iter().map(|p| *p * s).collect();
    let target = ChamferTarget::new(&scaled, Some(scan_normals), &device)?;
    let faces = FaceIndices::new(v, template.faces(), &device)?;
    let laplacian = UniformLaplacian::new(v, template.faces(), &device)?;
    let base_points: Vec<Vec3> = template.positions().iter().map(|p| *p * s).collect();
    let base = points_to_tensor(&base_points, &device, dtype);
    let free_mask = floats_to_tensor(
        free.iter().map(|&f| if f { 1.0 } else { 0.0 }).collect(),
        [v, 1],
        &device,
        dtype,
    );
    let mut offsets = floats_to_tensor(
        gaussian(v * 3, config.init_std, config.seed),
        [v, 3],
        &device,
        dtype,
    ) * free_mask.clone();
    let chamfer_options = ChamferOptions::headcraft(config.max_dist2, config.max_normal_deviation);
    let adam = AdamConfig::new()
        .with_beta_2(0.999)
        .with_epsilon(1e-8)
        .build();
    let mut state = None;
    let mut history = Vec::with_capacity(config.iterations);
    for iteration in 0..config.iterations {
        let d = offsets.clone().require_grad();
        let masked = d.clone() * free_mask.clone();
        let moving = base.clone() + masked.clone();
        let normals = vertex_normals(&moving.clone().detach(), &faces, 1e-12);
        let cloud = ChamferCloud::single(moving).with_normals(normals);
        let chamfer = target
            .chamfer(&cloud, &chamfer_options)?
            .loss
            .ok_or_else(|| GeomError::InvalidArgument("chamfer returned no loss".into()))?;
        let edge = edge_loss_headcraft(&masked, &faces, Reduction::Mean)?;
        let lap = laplacian_loss_headcraft(&masked, &laplacian, 1e-12)?;
        let terms = [
            chamfer.mul_scalar(config.chamfer_weight),
            edge.mul_scalar(config.edge_weight),
            lap.mul_scalar(config.laplacian_weight),
        ];
        let values: Vec<f64> = terms
            .iter()
            .map(|t| tensor_to_f64(t.clone().detach()).map(|v| v[0]))
            .collect::<Result<_, _>>()?;
        let [c, e, l] = terms;
        let total = c + e + l;
        let record = LossRecord {
            iteration,
            total: values.iter().sum(),
            chamfer: values[0],
            edge: values[1],
            laplacian: values[2],
        };
        if !record.total.is_finite() {
            return Err(GeomError::InvalidArgument(format!(
                "stage-1 loss became non-finite at iteration {iteration} ({record:?})"
            )));
        }
        let grads = total.backward();
        let grad = d
            .grad(&grads)
            .ok_or_else(|| GeomError::InvalidArgument("offsets received no gradient".into()))?;
        let (next, next_state) = adam.step(config.learning_rate, d.inner(), grad, state);
        offsets = next.autodiff() * free_mask.clone().detach();
        state = next_state;
        history.push(record);
        progress(&record);
    }
    let inv = 1.0 / s;
    let offsets_working = tensor_to_points((offsets * free_mask).detach())?;
    let offsets: Vec<Vec3> = offsets_working.iter().map(|d| *d * inv).collect();
    let registered = template.with_positions(
        template
            .positions()
            .iter()
            .zip(&offsets)
            .map(|(p, d)| *p + *d)
            .collect(),
    )?;
    Ok(VectorOffsetFit {
        offsets,
        registered,
        history,
    })
}

/// `n` samples of N(0, std²), seeded (Box–Muller on a seeded `StdRng`).
fn gaussian(n: usize, std: f64, seed: u64) -> Vec<f64> {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let u1: f64 = rng.random_range(f64::MIN_POSITIVE..1.0);
            let u2: f64 = rng.random();
            std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        })
        .collect()
}
