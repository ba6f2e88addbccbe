//! Fitting a head model to a scan: the "FLAME fit" registration starts from.
//!
//! 1. **Similarity from landmarks** (when the scan has them): Umeyama between the model's
//!    rest landmarks and the scan's gives rotation R, translation and (optionally) scale
//!    s. The scan is divided by s (the model has no scale parameter), R initialises the
//!    global joint's axis-angle and the translation is chosen so the landmark centroids
//!    agree. Landmarks may be any subset of the model's, or any points given an embedding
//!    ([`ScanLandmarks`]). Without landmarks, trimmed ICP from many starting rotations
//!    finds the rigid pose ([`rigid_initialisation`]) and the fit runs in the frame it
//!    gives (the model's pose stays near rest; [`HeadFit::frame`] maps back).
//! 2. **Adam** over identity β, expression ψ, the pose of the chosen joints (global and
//!    jaw by default) and the translation, in two phases: landmarks only, then landmarks
//!    plus a robust surface term in both directions:
//!
//! ```text
//! E = w_l · mean_l ‖L_l(p) − L*_l‖²            (w_l lowered once the surface terms join)
//!   + w_s · mean_k ρ(d²(s_k, model))  + w_m · mean_i ρ(d²(v_i, scan))
//!   + w_β ‖β‖² + w_ψ ‖ψ‖² + w_θ ‖θ_jaw‖²,        ρ(d²) = c² d² / (d² + c²)  (Geman–McClure)
//! ```
//!
//! in millimetres² (so the weights read naturally). `d²(s, model)` is the squared distance
//! from a scan sample to the current model surface (closest face and barycentrics found
//! on the CPU each iteration, distance differentiable in the vertices:
//! `hc_geom::loss::samples_to_moving_surface_distance`), `d²(v, scan)` from a model
//! vertex to the fixed scan surface (`hc_geom::loss::FixedSurface`), or to the nearest
//! scan point when the scan has no faces. The Geman–McClure kernel caps the influence of
//! hair, holes and outliers: a residual far beyond `c` contributes ≈ c² and no gradient.
//! Thick hair is within reach of the kernel, so for scans with hair the surface terms
//! can be restricted to model regions (`surface_regions`, e.g. the face): a scan sample
//! counts when its closest model face touches them.
//! Parameters are optimised in scaled units (β, ψ: 1; pose: 0.1 rad; translation: 1 cm)
//! so one Adam learning rate fits all. On a model whose expressions are blendshape weights
//! (ICT) ψ is projected onto [0, 1] after every step (projected gradient descent): unbounded,
//! negative weights and identity trade off and the face ends ~2× further from the truth.

use burn::optim::{AdamConfig, Optimizer};
use burn::tensor::{Device, Int, Tensor};
use glam::{Quat, Vec3};
use hc_geom::loss::{FixedSurface, MovingSurface, Reduction, geman_mcclure};
use hc_geom::spatial::PointIndex;
use hc_geom::tensor::{floats_to_tensor, indices_to_tensor, points_to_tensor, tensor_to_f64};
use hc_geom::{GeomError, TriMesh};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

use crate::align::{Similarity, umeyama};
use crate::error::{OptimError, Result};
use crate::head::model::HIDDEN_REGIONS;
use crate::head::{ExpressionPrior, HeadModel, HeadParams};
use crate::synth::ParamValues;

mod rigid_init;
mod scan_landmarks;

pub use rigid_init::{RigidInit, RigidInitConfig, rigid_initialisation, rotation_angle_between};
pub use scan_landmarks::{
    IBUG_INNER_LANDMARKS, IBUG_LANDMARKS, MIN_OBSERVED_LANDMARKS, ScanLandmarks,
    read_scan_landmarks,
};

/// Every knob of [`fit_head`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitConfig {
    /// Adam iterations on landmarks only, then with the surface terms.
    pub landmark_iterations: usize,
    pub surface_iterations: usize,
    /// Adam learning rate (scaled units).
    pub learning_rate: f64,
    /// How the learning rate falls over the iterations.
    #[serde(default)]
    pub schedule: LearningRateSchedule,
    /// Keep blendshape weights in their range [0, 1] (projected after every step) on models
    /// whose expressions are blendshapes; PCA expressions are never bounded.
    #[serde(default = "bounded_blendshapes")]
    pub bound_blendshapes: bool,
    /// Landmark weight in the landmark phase, and once the surface terms join (noisy
    /// detections should not outvote the surface).
    pub landmark_weight: f64,
    pub surface_landmark_weight: f64,
    pub scan_to_model_weight: f64,
    pub model_to_scan_weight: f64,
    /// Geman–McClure scale c, metres.
    pub robust_scale: f64,
    pub shape_prior: f64,
    pub expression_prior: f64,
    pub jaw_prior: f64,
    /// Joints whose pose is fitted (FLAME order: 0 global, 1 neck, 2 jaw, 3–4 eyes);
    /// joints beyond the model's are ignored.
    pub joints: Vec<usize>,
    /// Estimate a scale from the landmarks (scans not in metres, e.g. NPHM's 4×).
    pub estimate_scale: bool,
    /// Model regions the surface terms see (e.g. `["face"]` for scans with hair: hair,
    /// beards and hats lie outside a bald head model); empty: the whole model.
    pub surface_regions: Vec<String>,
    /// Scan samples used by the scan → model term.
    pub max_scan_samples: usize,
    /// The pose search without landmarks.
    pub rigid_init: RigidInitConfig,
    pub seed: u64,
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            landmark_iterations: 100,
            surface_iterations: 200,
            learning_rate: 0.1,
            schedule: LearningRateSchedule::default(),
            bound_blendshapes: true,
            landmark_weight: 1.0,
            surface_landmark_weight: 0.1,
            scan_to_model_weight: 1.0,
            model_to_scan_weight: 1.0,
            robust_scale: 0.003,
            shape_prior: 1e-4,
            expression_prior: 1e-4,
            jaw_prior: 0.01,
            joints: vec![0, 2],
            estimate_scale: false,
            surface_regions: Vec::new(),
            max_scan_samples: 8000,
            rigid_init: RigidInitConfig::default(),
            seed: 0,
        }
    }
}

fn bounded_blendshapes() -> bool {
    true
}

/// The learning rate over a fit's iterations, as a factor of [`FitConfig::learning_rate`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LearningRateSchedule {
    /// 1 until the last `fraction` of all iterations, then `factor`.
    Step { fraction: f64, factor: f64 },
    /// 1 through the landmark phase, then a half cosine over the surface phase from 1 to
    /// `final_factor` (SGDR's annealing, Loshchilov & Hutter 2017, without restarts): the
    /// small final steps let Adam settle instead of jittering around the minimum.
    Cosine { final_factor: f64 },
}

impl Default for LearningRateSchedule {
    fn default() -> Self {
        LearningRateSchedule::Step {
            fraction: 0.2,
            factor: 0.3,
        }
    }
}

impl LearningRateSchedule {
    /// The factor at `iteration` of `landmark + surface` iterations.
    pub fn factor(&self, iteration: usize, landmark: usize, surface: usize) -> f64 {
        let total = landmark + surface;
        match *self {
            LearningRateSchedule::Step { fraction, factor } => {
                let from = total as f64 * (1.0 - fraction);
                if iteration as f64 >= from {
                    factor
                } else {
                    1.0
                }
            }
            LearningRateSchedule::Cosine { final_factor } => {
                if iteration < landmark || surface < 2 {
                    return 1.0;
                }
                let t = (iteration - landmark) as f64 / (surface - 1) as f64;
                final_factor + (1.0 - final_factor) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
            }
        }
    }
}

/// The terms of one iteration (weighted, mm²).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitRecord {
    pub iteration: usize,
    pub total: f64,
    pub landmarks: f64,
    pub scan_to_model: f64,
    pub model_to_scan: f64,
    pub prior: f64,
}

/// The result of [`fit_head`].
#[derive(Clone, Debug)]
pub struct HeadFit {
    /// Fitted parameters, in `frame`.
    pub params: ParamValues,
    /// The initial similarity model → scan: from the landmarks, or the ICP pose search.
    pub similarity: Similarity,
    /// Where the parameters live: the fitted head is `frame` applied to the model at
    /// `params`. With landmarks only their scale (so the pose is the scan's); without,
    /// the ICP motion.
    pub frame: Similarity,
    /// `frame`'s scale.
    pub scale: f32,
    /// The fitted coarse head in the scan's frame.
    pub mesh: TriMesh,
    pub history: Vec<FitRecord>,
}

/// Parameter scaling: optimised value × scale = parameter.
const POSE_UNIT: f64 = 0.1;
const TRANSLATION_UNIT: f64 = 0.01;

/// Fit `model` to a scan: `scan` (a mesh, possibly with no faces: then a point set) and
/// optional `landmarks` (observed scan points matched to the model's surface). Runs on `device`
/// (autodiff is enabled on it here). `progress` sees every iteration's record.
pub fn fit_head(
    model: &dyn HeadModel,
    scan: &TriMesh,
    landmarks: Option<&ScanLandmarks>,
    config: &FitConfig,
    device: &Device,
    mut progress: impl FnMut(&FitRecord),
) -> Result<HeadFit> {
    if scan.num_vertices() == 0 {
        return Err(OptimError::InvalidArgument(
            "the scan has no vertices".into(),
        ));
    }
    if !(config.robust_scale.is_finite() && config.robust_scale > 0.0) {
        return Err(OptimError::InvalidArgument(
            "robust scale must be positive".into(),
        ));
    }
    let device = device.clone().autodiff();
    let dtype = hc_geom::backend::default_float_dtype(&device);
    let dims = model.dims();
    let zero = ParamValues::zeros(dims);

    // 1. Similarity from landmarks, or trimmed ICP from many starts without them.
    let rest = points(model.vertices(&zero.to_params(&device))?)?;
    let rest_lmk = landmarks
        .map(|l| l.embedding().points_on(&rest))
        .transpose()?;
    // The frame the parameters live in: the landmark similarity's scale (its rotation
    // goes to the global joint), or the whole ICP motion, so that the model's pose stays
    // near rest however the scan is oriented (Adam on a large axis-angle is slow).
    let (similarity, frame) = match (&rest_lmk, landmarks) {
        (Some(src), Some(l)) => {
            let s = umeyama(src, l.points(), config.estimate_scale)?;
            let scale_only = Similarity {
                rotation: glam::Mat3::IDENTITY,
                scale: s.scale,
                translation: Vec3::ZERO,
            };
            (s, scale_only)
        }
        _ => {
            // Scanners see the outer surface only: eyeballs and the mouth's inside would
            // catch scan points and reward poses that put them outside.
            let outer = model.template().outer_surface(&rest)?;
            let m = rigid_initialisation(&outer, scan.positions(), &config.rigid_init)?.motion;
            (m, m)
        }
    };
    let scale = frame.scale;
    let frame_t = frame.rotation.transpose();
    let to_frame = |p: Vec3| frame_t * (p - frame.translation) / frame.scale;
    let scan_m = scan.map_positions(to_frame)?;
    let target: Option<Vec<Vec3>> =
        landmarks.map(|l| l.points().iter().map(|p| to_frame(*p)).collect());
    let embedding = landmarks.map(ScanLandmarks::embedding);

    // Initial pose: the similarity's rotation left after the frame on the global joint;
    // the translation that puts the posed model where the similarity puts it (landmark
    // centroids, or the whole rest surface).
    let rotation = frame_t * similarity.rotation;
    let (axis, angle) = Quat::from_mat3(&rotation).to_axis_angle();
    let mut init = zero.clone();
    if dims.joints > 0 && angle.abs() > 0.0 {
        let aa = axis * angle;
        init.pose[..3].copy_from_slice(&[aa.x as f64, aa.y as f64, aa.z as f64]);
    }
    let rotated = points(model.vertices(&init.to_params(&device))?)?;
    let (from, to) = match (&target, &rest_lmk, embedding) {
        (Some(t), Some(_), Some(e)) => (e.points_on(&rotated)?, t.clone()),
        _ => {
            let moved = rest
                .iter()
                .map(|p| to_frame(similarity.apply(*p)))
                .collect();
            (rotated, moved)
        }
    };
    let shift = to.iter().copied().sum::<Vec3>() / to.len() as f32
        - from.iter().copied().sum::<Vec3>() / from.len() as f32;
    init.translation = vec![shift.x as f64, shift.y as f64, shift.z as f64];

    // Scaled parameter vector x: [β | ψ | θ / 0.1 | t / 0.01].
    let (ns, ne, np) = (dims.shape, dims.expression, 3 * dims.joints);
    let width = ns + ne + np + 3;
    let mut x0 = Vec::with_capacity(width);
    x0.extend_from_slice(&init.shape);
    x0.extend_from_slice(&init.expression);
    x0.extend(init.pose.iter().map(|v| v / POSE_UNIT));
    x0.extend(init.translation.iter().map(|v| v / TRANSLATION_UNIT));
    let mut mask = vec![1.0; ns + ne];
    for j in 0..dims.joints {
        let on = if config.joints.contains(&j) { 1.0 } else { 0.0 };
        mask.extend([on; 3]);
    }
    mask.extend([1.0; 3]);
    let mask_t = floats_to_tensor(mask, [1, width], &device, dtype);
    let unit: Vec<f64> = (0..width)
        .map(|i| match i {
            i if i < ns + ne => 1.0,
            i if i < ns + ne + np => POSE_UNIT,
            _ => TRANSLATION_UNIT,
        })
        .collect();
    let unit_t = floats_to_tensor(unit, [1, width], &device, dtype);
    let jaw_cols: Vec<f64> = (0..width)
        .map(|i| {
            if dims.joints >= 3 && (ns + ne + 6..ns + ne + 9).contains(&i) {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let jaw_t = floats_to_tensor(jaw_cols, [1, width], &device, dtype);
    let prior_w: Vec<f64> = (0..width)
        .map(|i| match i {
            i if i < ns => config.shape_prior,
            i if i < ns + ne => config.expression_prior,
            _ => 0.0,
        })
        .collect();
    let prior_t = floats_to_tensor(prior_w, [1, width], &device, dtype);
    // Blendshape weights projected onto [0, 1] after every step; nothing else bounded.
    let bounds = (config.bound_blendshapes
        && matches!(model.prior().expression, ExpressionPrior::Blendshapes))
    .then(|| {
        let bound = |value: f64, other: f64| -> Vec<f64> {
            (0..width)
                .map(|i| {
                    if (ns..ns + ne).contains(&i) {
                        value
                    } else {
                        other
                    }
                })
                .collect()
        };
        (
            floats_to_tensor(bound(0.0, f64::NEG_INFINITY), [1, width], &device, dtype).inner(),
            floats_to_tensor(bound(1.0, f64::INFINITY), [1, width], &device, dtype).inner(),
        )
    });
    let lmk_target = target
        .as_ref()
        .map(|t| points_to_tensor(t, &device, dtype).reshape([1, t.len(), 3]));

    // Surface terms: fixed scan surface (or points), sampled scan points.
    let fixed = if scan_m.num_faces() > 0 {
        Some(FixedSurface::new(&scan_m)?)
    } else {
        None
    };
    let point_index = if fixed.is_none() {
        Some(PointIndex::build(scan_m.positions())?)
    } else {
        None
    };
    let mut order: Vec<usize> = (0..scan_m.num_vertices()).collect();
    order.shuffle(&mut StdRng::seed_from_u64(config.seed));
    order.truncate(config.max_scan_samples.max(1));
    let samples: Vec<Vec3> = order.iter().map(|&i| scan_m.positions()[i]).collect();
    let moving = MovingSurface::new(&model.template().mesh, &device)?;
    let nv = model.template().mesh.num_vertices();
    // Which model vertices the surface terms see (all, or the configured regions).
    let region_mask: Option<Vec<bool>> = if config.surface_regions.is_empty() {
        None
    } else {
        let names: Vec<&str> = config.surface_regions.iter().map(String::as_str).collect();
        Some(
            model
                .template()
                .regions
                .mask(&names, model.template().mesh.num_vertices())?,
        )
    };
    // Model → scan sees the configured regions, never the hidden parts (eyeballs, the
    // mouth's inside): no scan surface lies in front of them to pull them to.
    let hidden = model
        .template()
        .regions
        .mask(&visible_names(model, &HIDDEN_REGIONS), nv)?;
    // Only those vertices are searched for: the others (ICT's mouth and eyeballs are over
    // half its vertices, deep inside the scan) would cost the most expensive queries of the
    // fit for a zero weight. Selecting them is the 0/1-weighted mean exactly.
    let seen_vertices: Option<Tensor<1, Int>> = if region_mask.is_none() && !hidden.contains(&true)
    {
        None
    } else {
        let seen: Vec<u32> = (0..nv)
            .filter(|&v| region_mask.as_ref().is_none_or(|m| m[v]) && !hidden[v])
            .map(|v| v as u32)
            .collect();
        if seen.is_empty() {
            return Err(OptimError::InvalidArgument(
                "the fit's surface regions leave no model vertex for the model → scan term".into(),
            ));
        }
        Some(indices_to_tensor(&seen, &device))
    };
    let template_faces = model.template().mesh.faces().to_vec();
    // Weighted mean of the Geman–McClure kernel of squared distances (m²).
    let gm = |d2_m2: Tensor<1>, w: Option<Tensor<1>>| -> Result<Tensor<1>> {
        let scale_mm = config.robust_scale * 1e3;
        Ok(geman_mcclure(
            d2_m2.mul_scalar(1e6),
            scale_mm,
            w,
            Reduction::Mean,
        )?)
    };

    let adam = AdamConfig::new().with_epsilon(1e-8).build();
    let mut state = None;
    let mut x = floats_to_tensor(x0, [1, width], &device, dtype);
    let total_iters = config.landmark_iterations + config.surface_iterations;
    let mut history = Vec::with_capacity(total_iters);
    for iteration in 0..total_iters {
        let surface_phase = iteration >= config.landmark_iterations;
        let xg = x.clone().require_grad();
        let p = xg.clone() * unit_t.clone();
        let params = HeadParams {
            shape: p.clone().narrow(1, 0, ns),
            expression: p.clone().narrow(1, ns, ne),
            pose: p.clone().narrow(1, ns + ne, np),
            translation: p.clone().narrow(1, ns + ne + np, 3),
        };
        let verts = model.vertices(&params)?; // [1, V, 3]
        let mut terms: Vec<(usize, Tensor<1>)> = Vec::new();
        if let (Some(t), Some(e)) = (&lmk_target, embedding) {
            let l = e.landmarks(verts.clone());
            let d = (l - t.clone())
                .powi_scalar(2)
                .sum_dim(2)
                .mean()
                .reshape([1]);
            let w = if surface_phase {
                config.surface_landmark_weight
            } else {
                config.landmark_weight
            };
            terms.push((0, d.mul_scalar(1e6 * w)));
        }
        if surface_phase || lmk_target.is_none() {
            let v2 = verts.clone().reshape([nv, 3]);
            let s2m = moving.distances(&samples, &v2, None, Reduction::None)?;
            // A scan sample counts when its closest model face touches the regions.
            let sample_weights = region_mask.as_ref().map(|m| {
                let w = s2m
                    .faces
                    .iter()
                    .map(|&f| {
                        let on = template_faces[f as usize].iter().any(|&v| m[v as usize]);
                        f64::from(u8::from(on))
                    })
                    .collect();
                floats_to_tensor(w, [s2m.faces.len()], &device, dtype)
            });
            terms.push((
                1,
                gm(s2m.distance, sample_weights)?.mul_scalar(config.scan_to_model_weight),
            ));
            let seen = match &seen_vertices {
                Some(ix) => v2.clone().select(0, ix.clone()),
                None => v2.clone(),
            };
            let m2s = match (&fixed, &point_index) {
                (Some(f), _) => f.distances(&seen, None, Reduction::None)?.distance,
                (None, Some(index)) => {
                    let q = hc_geom::tensor::tensor_to_points(seen.clone().detach())?;
                    let nn: Vec<Vec3> = q
                        .iter()
                        .map(|p| scan_m.positions()[index.nearest(*p).index as usize])
                        .collect();
                    let c = points_to_tensor(&nn, &device, dtype);
                    hc_geom::loss::point_to_fixed_surface_distance(
                        &seen,
                        &c,
                        None,
                        Reduction::None,
                    )?
                }
                _ => unreachable!("one of the scan indices exists"),
            };
            terms.push((2, gm(m2s, None)?.mul_scalar(config.model_to_scan_weight)));
        }
        let prior = (xg.clone().powi_scalar(2) * prior_t.clone()).sum()
            + (p.clone().powi_scalar(2) * jaw_t.clone())
                .sum()
                .mul_scalar(config.jaw_prior * 1e2);
        terms.push((3, prior));
        let mut values = [0.0f64; 4];
        for (k, t) in &terms {
            values[*k] = tensor_to_f64(t.clone().detach())?[0];
        }
        let record = FitRecord {
            iteration,
            total: values.iter().sum(),
            landmarks: values[0],
            scan_to_model: values[1],
            model_to_scan: values[2],
            prior: values[3],
        };
        if !record.total.is_finite() {
            return Err(OptimError::Geom(GeomError::InvalidArgument(format!(
                "fit loss became non-finite at iteration {iteration} ({record:?})"
            ))));
        }
        let total = terms
            .into_iter()
            .map(|(_, t)| t)
            .reduce(|a, b| a + b)
            .ok_or_else(|| OptimError::InvalidArgument("no loss terms".into()))?;
        let grads = total.backward();
        let grad = xg
            .grad(&grads)
            .ok_or_else(|| OptimError::InvalidArgument("parameters received no gradient".into()))?
            * mask_t.clone().inner();
        let lr = config.learning_rate
            * config.schedule.factor(
                iteration,
                config.landmark_iterations,
                config.surface_iterations,
            );
        let (next, next_state) = adam.step(lr, xg.inner(), grad, state);
        x = match &bounds {
            Some((lower, upper)) => next.max_pair(lower.clone()).min_pair(upper.clone()),
            None => next,
        }
        .autodiff();
        state = next_state;
        history.push(record);
        progress(&record);
    }
    let p = (x * unit_t).detach();
    let params = HeadParams {
        shape: p.clone().narrow(1, 0, ns),
        expression: p.clone().narrow(1, ns, ne),
        pose: p.clone().narrow(1, ns + ne, np),
        translation: p.clone().narrow(1, ns + ne + np, 3),
    };
    let fitted = points(model.vertices(&params)?.reshape([nv, 3]))?;
    let mesh = model
        .template()
        .mesh
        .with_positions(fitted.iter().map(|p| frame.apply(*p)).collect())?;
    Ok(HeadFit {
        params: ParamValues::from_params(&params)?,
        similarity,
        frame,
        scale,
        mesh,
        history,
    })
}

/// Those of `names` that are regions of `model`'s template.
fn visible_names<'a>(model: &dyn HeadModel, names: &[&'a str]) -> Vec<&'a str> {
    names
        .iter()
        .copied()
        .filter(|n| model.template().regions.get(n).is_some())
        .collect()
}

/// `[1, N, 3]` or `[N, 3]`-shaped float tensor → points.
fn points<const D: usize>(t: Tensor<D>) -> Result<Vec<Vec3>> {
    let v = tensor_to_f64(t)?;
    Ok(v.chunks_exact(3)
        .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::LearningRateSchedule;

    #[test]
    fn the_step_schedule_drops_for_the_last_fraction_of_all_iterations() {
        let s = LearningRateSchedule::Step {
            fraction: 0.2,
            factor: 0.3,
        };
        // 100 + 200 iterations: the last 60 run at 0.3.
        assert_eq!(s.factor(0, 100, 200), 1.0);
        assert_eq!(s.factor(239, 100, 200), 1.0);
        assert_eq!(s.factor(240, 100, 200), 0.3);
        assert_eq!(s.factor(299, 100, 200), 0.3);
    }

    #[test]
    fn the_cosine_schedule_anneals_the_surface_phase_from_one_to_its_floor() {
        let s = LearningRateSchedule::Cosine { final_factor: 0.01 };
        assert_eq!(s.factor(50, 100, 201), 1.0);
        assert!((s.factor(100, 100, 201) - 1.0).abs() < 1e-12);
        assert!((s.factor(200, 100, 201) - 0.505).abs() < 1e-12);
        assert!((s.factor(300, 100, 201) - 0.01).abs() < 1e-12);
        let f: Vec<f64> = (100..301).map(|i| s.factor(i, 100, 201)).collect();
        assert!(f.windows(2).all(|w| w[1] <= w[0]), "not monotone");
    }
}
