//! `headcraft invert`: fit a run's generator to a full or partial UV map, or straight to a
//! partial 3D point cloud, or to two maps for a region transfer (`--region-map`,
//! `--region`). The flags become [`InvertOptions`]; [`crate::pipeline::invert`] does the
//! work and writes the completed map, the mesh, previews, the loss history and
//! `summary.json`.

use std::path::PathBuf;

use anyhow::bail;
use clap::{Args, ValueEnum};
use hc_invert::{LatentSpace, MapLoss, PointTerm};

use super::Report;
use super::device::DeviceArg;
use super::flag_named;
use crate::pipeline::invert::{InvertOptions, InvertSummary, InvertTarget, invert};

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum LossArg {
    L1,
    L2,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
pub enum TermArg {
    /// Point-to-surface: observed point → closest point on the generated triangles.
    Surface,
    /// One-directional pruned Chamfer: observed point → nearest generated vertex.
    Chamfer,
}

#[derive(Debug, Args)]
pub struct InvertArgs {
    /// A run folder written by `headcraft train`.
    #[arg(long)]
    pub run: PathBuf,
    /// Target map, the run's size, in the units the run's data was read in: `.npy`
    /// `[C, R, R]` as stored, or a 16-bit PNG in the official ±20 working-unit encoding (as
    /// `train` reads PNGs); non-finite `.npy` texels count as unobserved.
    #[arg(long, conflicts_with = "points")]
    pub map: Option<PathBuf>,
    /// Observed texels (`.npy` `[R, R]`, `[1, R, R]` or `[C, R, R]`, or a 16-bit PNG: black
    /// unobserved, white observed; ≥ 0.5 = observed). Default: every finite texel.
    #[arg(long, requires = "map")]
    pub mask: Option<PathBuf>,
    /// Region transfer (HeadCraft Fig. 8, right): a second head's map (same format as
    /// `--map`; non-finite texels unobserved). Both maps are fitted; the result takes
    /// `--region` from this one's completed map and the rest from `--map`'s (the source),
    /// and is applied to `--template` when given.
    #[arg(long, requires = "map", requires = "region")]
    pub region_map: Option<PathBuf>,
    /// The UV region to transfer (`.npy` or PNG; ≥ 0.5 = take from `--region-map`):
    /// `[R, R]` (every channel), `[C, R, R]`, or for a 6-channel training-layout run the UV
    /// square `[R, 2R]` (split into the two halves like the maps).
    #[arg(long, requires = "region_map")]
    pub region: Option<PathBuf>,
    /// Observed 3D points (PLY/OBJ) in the template's units.
    #[arg(long, requires = "template")]
    pub points: Option<PathBuf>,
    /// Dense template mesh with face-corner UVs in the run's layout (OBJ with `vt`): the
    /// generated map is sampled at its UVs and added to it.
    #[arg(long)]
    pub template: Option<PathBuf>,
    /// Map units per template unit (HeadCraft's training samples: 120 working units per
    /// FLAME metre).
    #[arg(long, default_value_t = 120.0)]
    pub map_scale: f64,
    /// Output folder.
    #[arg(long)]
    pub out: PathBuf,
    /// Optimisation steps.
    #[arg(long, default_value_t = 300)]
    pub steps: usize,
    /// Optimise one w per synthesis input (W+) instead of one w.
    #[arg(long)]
    pub w_plus: bool,
    /// Keep the generator's fixed noise instead of optimising the noise maps (map route,
    /// which optimises them by default).
    #[arg(long, conflicts_with = "points")]
    pub fixed_noise: bool,
    /// Optimise the noise maps too (3D route, which keeps the fixed noise by default): Adam
    /// from N(0, 1), the projector's autocorrelation regulariser, renormalised every step.
    #[arg(long, requires = "points")]
    pub optimize_noise: bool,
    /// Weight of the noise regulariser when the noise maps are optimised.
    #[arg(long, default_value_t = 1e5)]
    pub noise_weight: f64,
    /// Texel distance of the map route.
    #[arg(long, value_enum, default_value_t = LossArg::L2)]
    pub loss: LossArg,
    /// Peak learning rate of the projector's ramp.
    #[arg(long, default_value_t = 0.1)]
    pub lr: f64,
    /// Data term of the 3D route.
    #[arg(long, value_enum, default_value_t = TermArg::Surface)]
    pub term: TermArg,
    /// Chamfer pruning: drop pairs with squared distance ≥ this (template units²).
    #[arg(long)]
    pub max_dist2: Option<f64>,
    /// Weight of the W prior against the mean squared distance in map units (3D route).
    #[arg(long, default_value_t = 1e-3)]
    pub prior: f64,
    /// The run's training maps, for the per-texel mean map of `error_mean_map` (default: the
    /// per-channel means in `normalization.json`).
    #[arg(long)]
    pub data: Option<PathBuf>,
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

/// Options whose flag is not the field's name.
const RENAMED: &[(&str, &str)] = &[("learning_rate", "lr")];

impl InvertArgs {
    /// The pipeline's options; a bad value is an error naming its flag.
    pub fn options(&self) -> anyhow::Result<InvertOptions> {
        let target = match (&self.map, &self.points) {
            (Some(map), _) => match (&self.region_map, &self.region) {
                (Some(region_map), Some(region)) => InvertTarget::Region {
                    map: map.clone(),
                    mask: self.mask.clone(),
                    region_map: region_map.clone(),
                    region: region.clone(),
                },
                _ => InvertTarget::Map {
                    map: map.clone(),
                    mask: self.mask.clone(),
                },
            },
            (None, Some(points)) => InvertTarget::Points {
                points: points.clone(),
            },
            (None, None) => {
                bail!("give --map MAP (UV route) or --points CLOUD --template T (3D route)")
            }
        };
        let points = matches!(target, InvertTarget::Points { .. });
        let options = InvertOptions {
            template: self.template.clone(),
            map_scale: self.map_scale,
            steps: self.steps,
            space: if self.w_plus {
                LatentSpace::WPlus
            } else {
                LatentSpace::W
            },
            optimize_noise: if points {
                self.optimize_noise
            } else {
                !self.fixed_noise
            },
            noise_weight: self.noise_weight,
            loss: match self.loss {
                LossArg::L1 => MapLoss::L1,
                LossArg::L2 => MapLoss::L2,
            },
            learning_rate: self.lr,
            term: match self.term {
                TermArg::Surface => PointTerm::PointToSurface,
                TermArg::Chamfer => PointTerm::Chamfer {
                    max_dist2: self.max_dist2,
                },
            },
            prior: self.prior,
            data: self.data.clone(),
            w_avg_samples: self.w_avg_samples,
            seed: self.seed,
            ..InvertOptions::new(self.run.clone(), target, self.out.clone())
        };
        options.validate().map_err(|e| flag_named(e, RENAMED))?;
        Ok(options)
    }
}

impl Report for InvertSummary {
    fn text(&self) -> String {
        let mut s = format!(
            "inverted ({} route, {} steps, {:?}, {} noise): error on observed {:.4e}",
            self.route,
            self.steps,
            self.space,
            if self.noise_optimized {
                "optimised"
            } else {
                "fixed"
            },
            self.error_observed
        );
        if let Some(b) = self.error_observed_start {
            s += &format!(" (at w_avg {b:.4e})");
        }
        if let (Some(e), Some(f)) = (self.error_region_observed, self.region_fraction) {
            s += &format!(
                "; region fit {e:.4e}, {:.1} % of the values transferred",
                100.0 * f
            );
        }
        if let Some(h) = &self.error_hidden {
            s += &format!(
                "; hidden texels {:.4e} (mean map {:.4e})",
                h.completed, h.mean_map
            );
        }
        if let (Some(a), Some(m)) = (self.error_all, self.error_mean_map) {
            s += &format!("; all texels {a:.4e} (mean map {m:.4e})");
        }
        s + &format!("; outputs in {}", self.out.display())
    }
}

pub fn run(args: &InvertArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let opened = args.device.open()?;
    let device = opened.device.clone().autodiff();
    invert(&options, &device)?
        .summary
        .print_on(args.json, &opened)
}
