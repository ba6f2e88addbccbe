//! `headcraft complete`: the whole job on files. The observation is read, the coarse head
//! fitted to it (or given), the run's generator completes it by either route, and the
//! outputs are staged and renamed into place; a ground-truth mesh, when given, is read
//! only to score the result.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use hc_gan::checkpoint;
use hc_gan::dataset::Normalization;
use hc_gan::train::run::{normalization_path, write_grid_png_values};
use hc_geom::TriMesh;
use hc_geom::io::{PlyEncoding, PointCloud, read_mesh, write_atomic, write_ply, write_point_cloud};
use hc_invert::{PointTerm, PointsConfig, ProjectConfig, Schedule};
use hc_optim::detail::{DenseTemplate, DetailConfig};
use hc_optim::fit::{FitConfig, fit_head};
use hc_optim::head::HeadModelSpec;
use hc_optim::register::RegistrationConfig;
use serde::Serialize;

use super::observation::{Observation, read_observation};
use super::{
    Completion, CompletionModel, PaperOptions, RegionOptions, Route, SplitError, complete_paper,
    complete_points, observation_mesh, seen_unseen_error,
};
use crate::pipeline::OptionOutOfRange;
use crate::pipeline::invert::{mean_map, write_render};
use crate::pipeline::output::NewOutput;
use crate::pipeline::sample::{TemplateSpec, load_head};

/// One completion. [`CompleteOptions::new`] gives the CLI's defaults.
#[derive(Clone, Debug)]
pub struct CompleteOptions {
    /// A run folder written by `train`.
    pub run: PathBuf,
    pub observation: Observation,
    /// The seeded random fraction of the observed points kept (in (0, 1]).
    pub observed_fraction: f64,
    pub route: Route,
    /// Output folder (new or empty; staged, then renamed into place).
    pub out: PathBuf,
    /// A coarse head already fitted to the observation, in the model's topology (skips
    /// the fit).
    pub fitted: Option<PathBuf>,
    /// The head model (unless the run's `template.json` names a template).
    pub model: HeadModelSpec,
    /// A ground-truth mesh, read only to score the result.
    pub truth: Option<PathBuf>,
    /// Steps of the latent fit (≥ 1).
    pub steps: usize,
    /// Adam iterations of each registration stage (≥ 1; paper route).
    pub register_iterations: usize,
    /// An observed point marks its nearest template vertex within this distance (metres,
    /// positive).
    pub coverage: f32,
    /// Rings of morphological closing of the observed region.
    pub close_rings: usize,
    /// Rings of the observed region's border held fixed by the registration.
    pub border_rings: usize,
    /// Adam iterations of the coarse head fit.
    pub fit_iterations: usize,
    /// Map units per metre (positive).
    pub map_scale: f64,
    /// With `truth`: a vertex counts as seen within this distance of an observed point
    /// (metres, positive).
    pub seen_distance: f32,
    /// Samples of `z` for `w_avg` and σ_w.
    pub w_avg_samples: usize,
    pub seed: u64,
}

impl CompleteOptions {
    /// `observation` completed by `run` into `out` with the defaults of `headcraft complete`.
    pub fn new(run: PathBuf, observation: Observation, out: PathBuf) -> Self {
        CompleteOptions {
            run,
            observation,
            observed_fraction: 1.0,
            route: Route::Paper,
            out,
            fitted: None,
            model: HeadModelSpec::default(),
            truth: None,
            steps: 300,
            register_iterations: 1000,
            coverage: 0.05,
            close_rings: 2,
            border_rings: 1,
            fit_iterations: 200,
            map_scale: 120.0,
            seen_distance: 0.01,
            w_avg_samples: 10_000,
            seed: 0,
        }
    }

    /// Every number within its range.
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        if self.steps == 0 {
            return OptionOutOfRange::err("steps", "positive", 0);
        }
        if self.register_iterations == 0 {
            return OptionOutOfRange::err("register_iterations", "positive", 0);
        }
        for (option, v) in [
            ("map_scale", self.map_scale),
            ("coverage", f64::from(self.coverage)),
            ("seen_distance", f64::from(self.seen_distance)),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return OptionOutOfRange::err(option, "positive", v);
            }
        }
        let f = self.observed_fraction;
        if !(f > 0.0 && f <= 1.0) {
            return OptionOutOfRange::err("observed_fraction", "in (0, 1]", f);
        }
        Ok(())
    }
}

/// The errors against the truth (metres), seen and unseen regions apart: the completion,
/// the bare fitted head and the fitted head with the mean map.
#[derive(Debug, Serialize)]
pub struct TruthScores {
    pub truth: PathBuf,
    pub seen_distance: f32,
    pub completion: SplitError,
    pub bare_head: SplitError,
    pub mean_map: SplitError,
}

/// What `complete` reports (also `summary.json`).
#[derive(Debug, Serialize)]
pub struct CompleteSummary {
    pub route: Route,
    pub out: PathBuf,
    pub observed_points: usize,
    /// Paper route: fraction of the dense template the registration moved, and of the
    /// map's values observed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub free_vertex_fraction: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub observed_value_fraction: Option<f64>,
    /// Whether the coarse head was fitted here (else `fitted`).
    pub fitted_here: bool,
    pub final_loss: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scores: Option<TruthScores>,
    pub files: Vec<String>,
}

/// Complete `options` on `device` (an autodiff device).
pub fn complete(options: &CompleteOptions, device: &Device) -> anyhow::Result<CompleteSummary> {
    options.validate()?;
    NewOutput::check(&options.out)?;
    let observation = read_observation(
        &options.observation,
        options.observed_fraction,
        options.seed,
    )?;
    let points = &observation.points;
    let normals = observation.normals.clone().unwrap_or_default();
    let truth = match &options.truth {
        Some(p) => Some(read_mesh(p)?),
        None => None,
    };
    let (g, config) = checkpoint::load_generator(&options.run, device)
        .with_context(|| format!("loading the run {}", options.run.display()))?;
    let (c, r) = (config.generator.channels, config.generator.resolution);
    let norm = Normalization::load_for(&normalization_path(&options.run), c)?;
    let (fitted, fitted_here, dense) = fitted_head(options, points, device)?;
    let coarse = fitted.positions().to_vec();
    let detail = DetailConfig::default();
    let model = CompletionModel {
        generator: &g,
        norm: &norm,
        channels: c,
        resolution: r,
        dense: &dense,
        coarse: &coarse,
        map_scale: options.map_scale,
        detail: &detail,
    };
    let completion = match options.route {
        Route::Paper => {
            let mut registration = RegistrationConfig::default();
            registration.stage1.iterations = options.register_iterations;
            registration.stage2.iterations = options.register_iterations;
            let paper = PaperOptions {
                region: RegionOptions {
                    max_distance: options.coverage,
                    close_rings: options.close_rings,
                    border_rings: options.border_rings,
                },
                registration,
                project: ProjectConfig {
                    steps: options.steps,
                    schedule: Schedule::default(),
                    w_avg_samples: options.w_avg_samples,
                    seed: options.seed,
                    ..ProjectConfig::default()
                },
            };
            complete_paper(&model, points, &normals, &paper, device)?
        }
        Route::Points => {
            let config = PointsConfig {
                steps: options.steps,
                term: PointTerm::PointToSurface,
                map_scale: options.map_scale,
                w_avg_samples: options.w_avg_samples,
                seed: options.seed,
                ..PointsConfig::default()
            };
            complete_points(&model, points, &config, device)?
        }
    };
    let scores = match (&truth, &options.truth) {
        (Some(t), Some(path)) => {
            let (mean, _) = mean_map(None, &norm, c, r)?;
            let with_mean = model.detailed_head(&mean)?;
            let split = |m: &TriMesh| seen_unseen_error(m, t, points, options.seen_distance);
            Some(TruthScores {
                truth: path.clone(),
                seen_distance: options.seen_distance,
                completion: split(&completion.mesh)?,
                bare_head: split(&model.dense_head()?)?,
                mean_map: split(&with_mean)?,
            })
        }
        _ => None,
    };
    let claimed = NewOutput::prepare(&options.out)?;
    let files = write_outputs(
        claimed.staging(),
        &observation,
        &fitted,
        &completion,
        truth.as_ref(),
        c,
        r,
    )?;
    let n = (c * r * r) as f64;
    let summary = CompleteSummary {
        route: completion.route,
        out: options.out.clone(),
        observed_points: points.len(),
        free_vertex_fraction: completion.region.as_ref().map(|g| g.free_fraction()),
        observed_value_fraction: completion
            .partial_map
            .as_ref()
            .map(|m| m.iter().filter(|v| v.is_finite()).count() as f64 / n),
        fitted_here,
        final_loss: completion.final_loss,
        scores,
        files,
    };
    let text = serde_json::to_string_pretty(&summary)?;
    write_atomic(claimed.staging().join("summary.json"), text.as_bytes())?;
    claimed.commit()?;
    Ok(summary)
}

/// The coarse head of the observation (read from `options.fitted`, else fitted to the
/// points: observed points → model only, as a partial view has nothing to match the
/// model's unseen parts), whether it was fitted here, and its dense template in the run's
/// layout.
fn fitted_head(
    options: &CompleteOptions,
    points: &[glam::Vec3],
    device: &Device,
) -> anyhow::Result<(TriMesh, bool, DenseTemplate)> {
    let flags = TemplateSpec {
        model: options.model.clone(),
        ..TemplateSpec::default()
    };
    let head = load_head(&TemplateSpec::resolve(&flags, Some(&options.run))?, device)?;
    let (fitted, fitted_here) = match (&options.fitted, &head.model) {
        (Some(p), _) => {
            let mesh = read_mesh(p)?;
            if mesh.num_vertices() != head.mesh.num_vertices() || mesh.faces() != head.mesh.faces()
            {
                bail!(
                    "{}: the fitted head ({} vertices) does not have the {}'s topology ({})",
                    p.display(),
                    mesh.num_vertices(),
                    head.description,
                    head.mesh.num_vertices()
                );
            }
            (mesh, false)
        }
        (None, Some(model)) => {
            let scan = TriMesh::new(points.to_vec(), vec![], None)?;
            let fit_config = FitConfig {
                landmark_iterations: 0,
                surface_iterations: options.fit_iterations,
                model_to_scan_weight: 0.0,
                seed: options.seed,
                ..FitConfig::default()
            };
            let fit = fit_head(model, &scan, None, &fit_config, device, |_| {})
                .context("fitting the head model to the observation")?;
            (fit.mesh, true)
        }
        (None, None) => bail!(
            "the run's template ({}) is a mesh, not a head model: give --fitted MESH",
            head.description
        ),
    };
    let detail = DetailConfig::default();
    let dense = DenseTemplate::build(
        &fitted.with_corner_uvs(None)?,
        &head.layout,
        &head.regions,
        &detail.subdivision,
        detail.working_scale,
    )
    .context("the dense template of the fitted head")?;
    Ok((fitted, fitted_here, dense))
}

/// Write the outputs into the staging folder `staging`; returns their names.
fn write_outputs(
    staging: &Path,
    observation: &PointCloud,
    fitted: &TriMesh,
    completion: &Completion,
    truth: Option<&TriMesh>,
    c: usize,
    r: usize,
) -> anyhow::Result<Vec<String>> {
    let mut files = Vec::new();
    let mut add = |name: &str| {
        files.push(name.to_string());
        staging.join(name)
    };
    let enc = PlyEncoding::BinaryLittleEndian;
    write_ply(add("completed.ply"), &completion.mesh, enc)?;
    write_ply(add("fitted.ply"), fitted, enc)?;
    write_point_cloud(add("observation.ply"), observation)?;
    let npy = |values: &[f64]| {
        ndarray::ArrayD::from_shape_vec(vec![c, r, r], values.iter().map(|&v| v as f32).collect())
    };
    hc_geom::io::write_npy(add("map.npy"), &npy(&completion.map)?)?;
    match &completion.partial_map {
        Some(partial) => {
            hc_geom::io::write_npy(add("partial_map.npy"), &npy(partial)?)?;
            // Preview: observed values (unobserved blank) | completion.
            let shown: Vec<f64> = partial.iter().chain(&completion.map).copied().collect();
            write_grid_png_values(&shown, 2, c, r, &add("map_preview.png"))?;
        }
        None => write_grid_png_values(&completion.map, 1, c, r, &add("map_preview.png"))?,
    }
    if let Some(reg) = &completion.registered {
        write_ply(add("registered.ply"), reg, enc)?;
    }
    let bb = completion
        .mesh
        .bounding_box()
        .map_or(0.001, |b| 0.002 * b.size().length());
    write_render(
        &add("render_observation.png"),
        &observation_mesh(&observation.points, bb)?,
    )?;
    write_render(&add("render_completion.png"), &completion.mesh)?;
    if let Some(t) = truth {
        write_render(&add("render_truth.png"), t)?;
    }
    Ok(files)
}
