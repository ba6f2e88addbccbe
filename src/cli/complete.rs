//! `headcraft complete`: a full detailed head from a partial observation (HeadCraft §4.3,
//! Fig. 7) — a depth frame and its camera, or a point cloud — through a trained run, by the
//! paper's route (partial registration → partial map → projector) or the 3D route (latent
//! fitted to the points). The coarse head is fitted to the observation first (or given);
//! a `--truth` mesh is read only to score the result.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use clap::{Args, ValueEnum};
use hc_gan::checkpoint;
use hc_gan::dataset::Normalization;
use hc_gan::train::run::{normalization_path, write_grid_png_values};
use hc_geom::TriMesh;
use hc_geom::io::{
    PlyEncoding, PointCloud, read_mesh, read_point_cloud, write_atomic, write_ply,
    write_point_cloud,
};
use hc_geom::mesh::estimate_point_normals;
use hc_invert::{PointTerm, PointsConfig, ProjectConfig, Schedule};
use hc_optim::detail::{DenseTemplate, DetailConfig};
use hc_optim::fit::{FitConfig, fit_head};
use hc_optim::register::RegistrationConfig;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde::Serialize;

use super::device::DeviceArg;
use super::Report;
use super::model_arg::ModelArg;
use crate::pipeline::complete::{
    Completion, CompletionModel, PaperOptions, RegionOptions, Route, SplitError, complete_paper,
    complete_points, observation_mesh, seen_unseen_error,
};
use crate::pipeline::invert::{mean_map, write_render};
use crate::pipeline::sample::{TemplateSpec, load_head};
use crate::pipeline::staging_dir;

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum RouteArg {
    /// Partial registration of the covered region, partial map + mask, the projector.
    Paper,
    /// The latent fitted straight to the points through the generator.
    Points,
}

#[derive(Debug, Args)]
pub struct CompleteArgs {
    /// A run folder written by `headcraft train`.
    #[arg(long)]
    pub run: PathBuf,
    /// A depth frame: a 16-bit grey PNG or an `.npy` `[H, W]` (docs/formats.md, "Depth
    /// frames").
    #[arg(long, requires = "camera", conflicts_with = "points")]
    pub depth: Option<PathBuf>,
    /// The depth frame's camera (`.json`: intrinsics, `depth_scale`, camera-to-world pose).
    #[arg(long, requires = "depth")]
    pub camera: Option<PathBuf>,
    /// Observed points instead of a depth frame (PLY/OBJ, FLAME metres; normals estimated
    /// when the file has none).
    #[arg(long)]
    pub points: Option<PathBuf>,
    /// Keep this seeded random fraction of the observed points (sparse observations).
    #[arg(long, default_value_t = 1.0)]
    pub observed_fraction: f64,
    /// The completion route.
    #[arg(long, value_enum, default_value_t = RouteArg::Paper)]
    pub route: RouteArg,
    /// Output folder (must not exist; staged, then renamed into place).
    #[arg(long)]
    pub out: PathBuf,
    /// A coarse head already fitted to the observation, in the head model's topology
    /// (skips the fit).
    #[arg(long)]
    pub fitted: Option<PathBuf>,
    #[command(flatten)]
    pub model: ModelArg,
    /// A ground-truth mesh, read only to score the result (`summary.json`).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Steps of the latent fit (either route).
    #[arg(long, default_value_t = 300)]
    pub steps: usize,
    /// Adam iterations of each registration stage (paper route).
    #[arg(long, default_value_t = 1000)]
    pub register_iterations: usize,
    /// An observed point marks its nearest template vertex within this distance (metres).
    #[arg(long, default_value_t = 0.05)]
    pub coverage: f32,
    /// Rings of morphological closing of the observed region.
    #[arg(long, default_value_t = 2)]
    pub close_rings: usize,
    /// Rings of the observed region's border held fixed by the registration.
    #[arg(long, default_value_t = 1)]
    pub border_rings: usize,
    /// Adam iterations of the coarse head fit (observed points → model only).
    #[arg(long, default_value_t = 200)]
    pub fit_iterations: usize,
    /// Map units per metre (the paper's training samples: 120 working units).
    #[arg(long, default_value_t = 120.0)]
    pub map_scale: f64,
    /// With `--truth`: a vertex counts as seen when an observed point lies within this
    /// distance (metres).
    #[arg(long, default_value_t = 0.01)]
    pub seen_distance: f32,
    /// Samples of `z` for `w_avg` and σ_w.
    #[arg(long, default_value_t = 10_000)]
    pub w_avg_samples: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The errors against `--truth` (metres), seen and unseen regions apart: the completion,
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
    /// Whether the coarse head was fitted here (else `--fitted`).
    pub fitted_here: bool,
    pub final_loss: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scores: Option<TruthScores>,
    pub files: Vec<String>,
}

impl Report for CompleteSummary {
    fn text(&self) -> String {
        let mut s = format!(
            "completed ({:?} route) from {} points",
            self.route, self.observed_points
        );
        if let Some(f) = self.free_vertex_fraction {
            s += &format!(", {:.1} % of the head registered", 100.0 * f);
        }
        if let Some(t) = &self.scores {
            let mm = |e: &SplitError| {
                e.unseen
                    .completeness
                    .map_or("-".to_string(), |d| format!("{:.2}", 1e3 * d.mean))
            };
            s += &format!(
                "; unseen truth → result {} mm (bare head {}, mean map {})",
                mm(&t.completion),
                mm(&t.bare_head),
                mm(&t.mean_map)
            );
        }
        s + &format!("; outputs in {}", self.out.display())
    }
}

pub fn run(args: &CompleteArgs) -> anyhow::Result<()> {
    let opened = args.device.open()?;
    complete(args, &opened.device.clone().autodiff())?.print_on(args.json, &opened)
}

fn validate(args: &CompleteArgs) -> anyhow::Result<()> {
    if args.depth.is_none() && args.points.is_none() {
        bail!("give --depth FRAME --camera CAMERA or --points CLOUD");
    }
    if args.steps == 0 {
        bail!("--steps must be positive");
    }
    if args.register_iterations == 0 {
        bail!("--register-iterations must be positive");
    }
    for (flag, v) in [
        ("--map-scale", args.map_scale),
        ("--coverage", f64::from(args.coverage)),
        ("--seen-distance", f64::from(args.seen_distance)),
    ] {
        if !(v.is_finite() && v > 0.0) {
            bail!("{flag} must be positive, got {v}");
        }
    }
    if !(args.observed_fraction > 0.0 && args.observed_fraction <= 1.0) {
        bail!(
            "--observed-fraction must be in (0, 1], got {}",
            args.observed_fraction
        );
    }
    if args.out.exists() {
        bail!(
            "{}: already exists; complete writes a new folder",
            args.out.display()
        );
    }
    Ok(())
}

/// The observation as points with normals.
fn read_observation(args: &CompleteArgs) -> anyhow::Result<PointCloud> {
    let cloud = match (&args.depth, &args.camera, &args.points) {
        (Some(d), Some(c), _) => hc_geom::depth::read_depth_points(d, c)?,
        (_, _, Some(p)) => {
            let cloud = read_point_cloud(p)?;
            if cloud.points.len() < 3 {
                bail!(
                    "{}: {} points; an observation needs at least 3",
                    p.display(),
                    cloud.points.len()
                );
            }
            match cloud.normals {
                Some(_) => cloud,
                None => {
                    let normals = estimate_point_normals(&cloud.points, 12)
                        .with_context(|| format!("normals of {}", p.display()))?;
                    PointCloud::new(cloud.points, Some(normals))?
                }
            }
        }
        _ => bail!("give --depth FRAME --camera CAMERA or --points CLOUD"),
    };
    if args.observed_fraction >= 1.0 {
        return Ok(cloud);
    }
    // A seeded subsample (each point kept with the given probability; at least 3).
    let mut rng = StdRng::seed_from_u64(args.seed ^ 0x0b5e_17ed);
    let keep: Vec<usize> = (0..cloud.points.len())
        .filter(|_| rng.random::<f64>() < args.observed_fraction)
        .collect();
    if keep.len() < 3 {
        bail!(
            "--observed-fraction {} keeps {} of {} points; an observation needs at least 3",
            args.observed_fraction,
            keep.len(),
            cloud.points.len()
        );
    }
    let pick = |v: &[glam::Vec3]| keep.iter().map(|&i| v[i]).collect::<Vec<_>>();
    Ok(PointCloud::new(
        pick(&cloud.points),
        cloud.normals.as_deref().map(pick),
    )?)
}

/// Everything `headcraft complete` does but printing.
pub fn complete(args: &CompleteArgs, device: &Device) -> anyhow::Result<CompleteSummary> {
    validate(args)?;
    let observation = read_observation(args)?;
    let points = &observation.points;
    let normals = observation.normals.clone().unwrap_or_default();
    let truth = match &args.truth {
        Some(p) => Some(read_mesh(p)?),
        None => None,
    };
    let (g, config) = checkpoint::load_generator(&args.run, device)
        .with_context(|| format!("loading the run {}", args.run.display()))?;
    let (c, r) = (config.generator.channels, config.generator.resolution);
    let norm = Normalization::load_for(&normalization_path(&args.run), c)?;
    let flags = TemplateSpec {
        model: args.model.spec(),
        coarse: args.model.coarse,
        ..TemplateSpec::default()
    };
    let head = load_head(&TemplateSpec::resolve(&flags, Some(&args.run))?, device)?;
    let (fitted, fitted_here) = match (&args.fitted, &head.model) {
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
            let scan = TriMesh::new(points.clone(), vec![], None)?;
            let fit_config = FitConfig {
                landmark_iterations: 0,
                surface_iterations: args.fit_iterations,
                // A partial view: only observed points → model; the model's unseen parts
                // have nothing to match.
                model_to_scan_weight: 0.0,
                seed: args.seed,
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
    let coarse = fitted.positions().to_vec();
    let model = CompletionModel {
        generator: &g,
        norm: &norm,
        channels: c,
        resolution: r,
        dense: &dense,
        coarse: &coarse,
        map_scale: args.map_scale,
        detail: &detail,
    };
    let schedule = Schedule::default();
    let completion = match args.route {
        RouteArg::Paper => {
            let mut registration = RegistrationConfig::default();
            registration.stage1.iterations = args.register_iterations;
            registration.stage2.iterations = args.register_iterations;
            let options = PaperOptions {
                region: RegionOptions {
                    max_distance: args.coverage,
                    close_rings: args.close_rings,
                    border_rings: args.border_rings,
                },
                registration,
                project: ProjectConfig {
                    steps: args.steps,
                    schedule,
                    w_avg_samples: args.w_avg_samples,
                    seed: args.seed,
                    ..ProjectConfig::default()
                },
            };
            complete_paper(&model, points, &normals, &options, device)?
        }
        RouteArg::Points => {
            let config = PointsConfig {
                steps: args.steps,
                term: PointTerm::PointToSurface,
                map_scale: args.map_scale,
                w_avg_samples: args.w_avg_samples,
                seed: args.seed,
                ..PointsConfig::default()
            };
            complete_points(&model, points, &config, device)?
        }
    };
    let bare = model.dense_head()?;
    let scores = match &truth {
        Some(t) => {
            let (mean, _) = mean_map(None, &norm, c, r)?;
            let with_mean = model.detailed_head(&mean)?;
            let split = |m: &TriMesh| seen_unseen_error(m, t, points, args.seen_distance);
            Some(TruthScores {
                truth: args.truth.clone().unwrap_or_default(),
                seen_distance: args.seen_distance,
                completion: split(&completion.mesh)?,
                bare_head: split(&bare)?,
                mean_map: split(&with_mean)?,
            })
        }
        None => None,
    };
    let staging = staging_dir(&args.out)?;
    let files = write_outputs(
        &staging,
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
        out: args.out.clone(),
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
    let finish = || -> anyhow::Result<()> {
        write_atomic(staging.join("summary.json"), text.as_bytes())?;
        if args.out.exists() {
            bail!(
                "{}: appeared while completing; left alone",
                args.out.display()
            );
        }
        std::fs::rename(&staging, &args.out)
            .with_context(|| format!("moving {} into place", args.out.display()))
    };
    if let Err(e) = finish() {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    Ok(summary)
}

/// Write the outputs into the staging folder `staging` (removed again on failure);
/// returns their names.
fn write_outputs(
    staging: &Path,
    observation: &PointCloud,
    fitted: &TriMesh,
    completion: &Completion,
    truth: Option<&TriMesh>,
    c: usize,
    r: usize,
) -> anyhow::Result<Vec<String>> {
    let write = || -> anyhow::Result<Vec<String>> {
        let mut files = Vec::new();
        let mut add = |name: &str| {
            files.push(name.to_string());
            staging.join(name)
        };
        let enc = PlyEncoding::BinaryLittleEndian;
        write_ply(add("completed.ply"), &completion.mesh, enc)?;
        write_ply(add("fitted.ply"), fitted, enc)?;
        write_point_cloud(add("observation.ply"), observation)?;
        let map = ndarray::ArrayD::from_shape_vec(
            vec![c, r, r],
            completion.map.iter().map(|&v| v as f32).collect(),
        )?;
        hc_geom::io::write_npy(add("map.npy"), &map)?;
        match &completion.partial_map {
            Some(partial) => {
                let arr = ndarray::ArrayD::from_shape_vec(
                    vec![c, r, r],
                    partial.iter().map(|&v| v as f32).collect(),
                )?;
                hc_geom::io::write_npy(add("partial_map.npy"), &arr)?;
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
    };
    write().inspect_err(|_| {
        let _ = std::fs::remove_dir_all(staging);
    })
}
