//! `headcraft complete`: a full detailed head from a partial observation (HeadCraft §4.3,
//! Fig. 7) — a depth frame and its camera, or a point cloud — through a trained run, by the
//! paper's route (partial registration → partial map → projector) or the 3D route (latent
//! fitted to the points). The coarse head is fitted to the observation first (or given);
//! a `--truth` mesh is read only to score the result.

use std::path::PathBuf;

use anyhow::bail;
use clap::{Args, ValueEnum};

use super::Report;
use super::device::DeviceArg;
use super::model_arg::ModelArg;
use super::out_of_range;
use crate::pipeline::complete::{
    CompleteOptions, CompleteSummary, Observation, Route, SplitError, complete,
};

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
    /// Output folder (must not exist or be empty; staged, then renamed into place).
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

impl CompleteArgs {
    /// The pipeline's options; a bad value is an error naming its flag.
    pub fn options(&self) -> anyhow::Result<CompleteOptions> {
        let observation = match (&self.depth, &self.camera, &self.points) {
            (Some(frame), Some(camera), _) => Observation::Depth {
                frame: frame.clone(),
                camera: camera.clone(),
            },
            (_, _, Some(points)) => Observation::Points(points.clone()),
            _ => bail!("give --depth FRAME --camera CAMERA or --points CLOUD"),
        };
        let options = CompleteOptions {
            observed_fraction: self.observed_fraction,
            route: match self.route {
                RouteArg::Paper => Route::Paper,
                RouteArg::Points => Route::Points,
            },
            fitted: self.fitted.clone(),
            model: self.model.spec(),
            truth: self.truth.clone(),
            steps: self.steps,
            register_iterations: self.register_iterations,
            coverage: self.coverage,
            close_rings: self.close_rings,
            border_rings: self.border_rings,
            fit_iterations: self.fit_iterations,
            map_scale: self.map_scale,
            seen_distance: self.seen_distance,
            w_avg_samples: self.w_avg_samples,
            seed: self.seed,
            ..CompleteOptions::new(self.run.clone(), observation, self.out.clone())
        };
        options.validate().map_err(|e| out_of_range(&e, &[]))?;
        Ok(options)
    }
}

pub fn run(args: &CompleteArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let opened = args.device.open()?;
    let device = opened.device.clone().autodiff();
    complete(&options, &device)?.print_on(args.json, &opened)
}
