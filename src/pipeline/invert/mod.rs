//! Latent inversion of a trained run: the work of `headcraft invert` and of the demo's
//! inversion stage. One route a file: [`map`] (a full or partial UV map), [`region`] (two
//! maps, a UV region from the second), [`points`] (a partial 3D point cloud); the files
//! they write in [`outputs`].

mod map;
mod outputs;
mod points;
mod region;

use std::path::PathBuf;

use anyhow::{Context, bail};
use burn::tensor::Device;
use hc_gan::checkpoint;
use hc_gan::dataset::Normalization;
use hc_gan::train::run::normalization_path;
use hc_invert::{LatentSpace, MapLoss, PointTerm, ProjectConfig, Schedule};
use serde::Serialize;

pub use outputs::{dataset_mean, mean_map, mse, write_render};

use super::OptionOutOfRange;
use super::output::NewOutput;

/// What the latent is fitted to.
#[derive(Clone, Debug)]
pub enum InvertTarget {
    /// A map of the run's size in the units its data was read in (`.npy` `[C, R, R]`, or a
    /// 16-bit PNG in the official encoding); non-finite `.npy` texels are unobserved, and
    /// so are the texels `mask` (`[R, R]`, `[1, R, R]` or `[C, R, R]`, ≥ 0.5 observed) hides.
    Map { map: PathBuf, mask: Option<PathBuf> },
    /// Region transfer (HeadCraft Fig. 8, right): `map` (the source, partly observed as
    /// above) and `region_map` are both fitted; the result takes `region` (≥ 0.5) from the
    /// second completed map and the rest from the first.
    Region {
        map: PathBuf,
        mask: Option<PathBuf>,
        region_map: PathBuf,
        region: PathBuf,
    },
    /// Observed 3D points (PLY/OBJ) in the template's units; needs a template.
    Points { points: PathBuf },
}

/// Settings of one inversion. [`InvertOptions::new`] gives the CLI's defaults.
#[derive(Clone, Debug)]
pub struct InvertOptions {
    /// A run folder written by `train`.
    pub run: PathBuf,
    pub target: InvertTarget,
    /// Dense template mesh with face-corner UVs in the run's layout: the fitted map is
    /// sampled at its UVs and added to it (required by the 3D route).
    pub template: Option<PathBuf>,
    /// Map units per template unit (120 working units per FLAME metre).
    pub map_scale: f64,
    /// Output folder: new or empty; staged and renamed into place.
    pub out: PathBuf,
    pub steps: usize,
    pub space: LatentSpace,
    /// Optimise the noise maps (the map routes do by default, the 3D route does not).
    pub optimize_noise: bool,
    /// Weight of the noise regulariser when the noise maps are optimised.
    pub noise_weight: f64,
    /// Texel distance of the map routes.
    pub loss: MapLoss,
    /// Peak learning rate of the projector's ramp.
    pub learning_rate: f64,
    /// Data term of the 3D route.
    pub term: PointTerm,
    /// Weight of the W prior against the mean squared distance in map units (3D route).
    pub prior: f64,
    /// The run's training maps, for the per-texel mean map (default: the per-channel means
    /// of `normalization.json`).
    pub data: Option<PathBuf>,
    /// Samples of `z` for `w_avg` and σ_w.
    pub w_avg_samples: usize,
    pub seed: u64,
}

impl InvertOptions {
    /// `target` of `run` into `out` with the defaults of `headcraft invert`.
    pub fn new(run: PathBuf, target: InvertTarget, out: PathBuf) -> Self {
        let points = matches!(target, InvertTarget::Points { .. });
        InvertOptions {
            run,
            target,
            template: None,
            map_scale: 120.0,
            out,
            steps: 300,
            space: LatentSpace::W,
            optimize_noise: !points,
            noise_weight: 1e5,
            loss: MapLoss::L2,
            learning_rate: 0.1,
            term: PointTerm::PointToSurface,
            prior: 1e-3,
            data: None,
            w_avg_samples: 10_000,
            seed: 0,
        }
    }

    /// Every number within its range (the error names the option), and a template for
    /// the 3D route.
    pub fn validate(&self) -> anyhow::Result<()> {
        if self.steps == 0 {
            OptionOutOfRange::err("steps", "positive", self.steps)?;
        }
        if !(self.learning_rate.is_finite() && self.learning_rate > 0.0) {
            OptionOutOfRange::err("learning_rate", "positive", self.learning_rate)?;
        }
        if !(self.noise_weight.is_finite() && self.noise_weight >= 0.0) {
            OptionOutOfRange::err("noise_weight", "≥ 0", self.noise_weight)?;
        }
        if !(self.map_scale.is_finite() && self.map_scale > 0.0) {
            OptionOutOfRange::err("map_scale", "positive", self.map_scale)?;
        }
        if !(self.prior.is_finite() && self.prior >= 0.0) {
            OptionOutOfRange::err("prior", "≥ 0", self.prior)?;
        }
        if self.w_avg_samples == 0 {
            OptionOutOfRange::err("w_avg_samples", "positive", self.w_avg_samples)?;
        }
        if let PointTerm::Chamfer {
            max_dist2: Some(d2),
        } = self.term
            && !(d2.is_finite() && d2 > 0.0)
        {
            OptionOutOfRange::err("max_dist2", "positive", d2)?;
        }
        if matches!(self.target, InvertTarget::Points { .. }) && self.template.is_none() {
            bail!("the 3D route needs a template");
        }
        Ok(())
    }

    fn project_config(&self) -> ProjectConfig {
        ProjectConfig {
            steps: self.steps,
            space: self.space,
            optimize_noise: self.optimize_noise,
            noise_weight: self.noise_weight,
            loss: self.loss,
            schedule: Schedule {
                learning_rate: self.learning_rate,
                ..Schedule::default()
            },
            w_avg_samples: self.w_avg_samples,
            seed: self.seed,
        }
    }
}

/// What an inversion reports (also written as `summary.json`).
#[derive(Debug, Serialize)]
pub struct InvertSummary {
    pub route: &'static str,
    pub out: PathBuf,
    pub steps: usize,
    pub space: LatentSpace,
    /// Whether the noise maps were optimised (otherwise the generator's fixed buffers).
    pub noise_optimized: bool,
    /// Map route: MSE on the observed texels (data units). 3D route: mean distance from the
    /// observed points to the fitted surface (template units).
    pub error_observed: f64,
    /// 3D route: that distance at `w_avg`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_observed_start: Option<f64>,
    /// Map route, where the map file holds values at texels the mask hides: the MSE of the
    /// completed map and of the mean map there (the completion error).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_hidden: Option<hc_invert::HiddenError>,
    /// Complete target maps: MSE of the completed map over all texels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_all: Option<f64>,
    /// Complete target maps: MSE of the dataset's mean map.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_mean_map: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_map: Option<String>,
    /// Region route: MSE of the region map's fit on its observed texels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_region_observed: Option<f64>,
    /// Region route: the fraction of values taken from the region map.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub region_fraction: Option<f64>,
    pub observed_fraction: Option<f64>,
    pub final_loss: f64,
    /// The files written, at their final paths under `out`.
    pub files: Vec<PathBuf>,
}

/// A finished inversion: its summary and what it made, for callers that go on with them.
#[derive(Debug)]
pub struct Inverted {
    pub summary: InvertSummary,
    /// The completed (or generated) map `[C·R·R]` in the run's format and units.
    pub map: Vec<f64>,
    /// The template displaced by the map, when a template was given.
    pub head: Option<hc_geom::TriMesh>,
    /// The total objective after each step (`loss.csv`'s `total`; the region route's two
    /// fits one after the other).
    pub objective: Vec<f64>,
}

/// The run, its normalisation and the template one inversion reads.
struct Loaded {
    generator: hc_gan::Generator,
    norm: Normalization,
    channels: usize,
    resolution: usize,
    template: Option<hc_invert::UvTemplate>,
}

fn load(options: &InvertOptions, device: &Device) -> anyhow::Result<Loaded> {
    let (generator, config) = checkpoint::load_generator(&options.run, device)
        .with_context(|| format!("loading the run {}", options.run.display()))?;
    let (channels, resolution) = (config.generator.channels, config.generator.resolution);
    let norm = Normalization::load_for(&normalization_path(&options.run), channels)?;
    let template = match &options.template {
        Some(p) => Some(outputs::read_template(p, device)?),
        None => None,
    };
    Ok(Loaded {
        generator,
        norm,
        channels,
        resolution,
        template,
    })
}

/// Fit the run's latent to `options.target` on `device` (an autodiff device): every output
/// and `summary.json` are written into a staging folder renamed onto `options.out` at the
/// end, so a failed inversion leaves nothing behind.
pub fn invert(options: &InvertOptions, device: &Device) -> anyhow::Result<Inverted> {
    options.validate()?;
    // The inputs first: a bad run or template is reported whatever the output folder holds.
    let loaded = load(options, device)?;
    let claimed = NewOutput::prepare(&options.out)?;
    let staging = claimed.staging();
    let mut inverted = match &options.target {
        InvertTarget::Map { map, mask } => {
            map::invert_map(options, map, mask.as_deref(), &loaded, staging, device)
        }
        InvertTarget::Region {
            map,
            mask,
            region_map,
            region,
        } => region::invert_region(
            options,
            (map, mask.as_deref()),
            (region_map, region),
            &loaded,
            staging,
            device,
        ),
        InvertTarget::Points { points } => {
            points::invert_cloud(options, points, &loaded, staging, device)
        }
    }?;
    let summary = &mut inverted.summary;
    // Paths as they will be once the folder is in place.
    summary.out = options.out.clone();
    summary.files = summary
        .files
        .iter()
        .map(|f| claimed.final_path(f))
        .collect();
    let text = serde_json::to_string_pretty(summary)?;
    hc_geom::io::write_atomic(staging.join("summary.json"), text.as_bytes())?;
    claimed.commit()?;
    Ok(inverted)
}
