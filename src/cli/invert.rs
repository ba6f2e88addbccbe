//! `headcraft invert`: fit a run's generator to a full or partial UV map, or straight to a
//! partial 3D point cloud, or to two maps for a region transfer (`--region-map`,
//! `--region`), and write the completed map, the mesh, previews, the loss history and
//! `summary.json`.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use clap::{Args, ValueEnum};
use glam::Vec3;
use hc_gan::Generator;
use hc_gan::checkpoint;
use hc_gan::dataset::{MapDataset, Normalization};
use hc_gan::rng::{tensor_from_f64, to_f64_vec};
use hc_gan::train::run::{normalization_path, write_grid_png_values};
use hc_geom::TriMesh;
use hc_geom::io::{read_mesh, read_point_cloud, write_atomic, write_mesh, write_npy, write_png};
use hc_geom::render::{OrthoView, render_shaded_views};
use hc_geom::uv::{UvMap, WORKING_UNITS, preview_map, read_map, read_map_with_holes};
use hc_invert::{
    LatentSpace, MapLayout, MapLoss, MapTarget, PointTerm, PointsConfig, ProjectConfig, Projection,
    Schedule, UvTemplate, invert_points, project, transfer_region,
};
use ndarray::{ArrayD, IxDyn};
use serde::Serialize;

use super::Report;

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
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// What `invert` reports (also written as `summary.json`).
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
    /// Complete target maps: MSE of the completed map over all texels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_all: Option<f64>,
    /// Complete target maps: MSE of the dataset's mean map.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_mean_map: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mean_map: Option<String>,
    /// Map route, a mask hiding values the target holds: MSE of the completed map and of
    /// the mean map on those hidden values.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_hidden: Option<hc_invert::HiddenError>,
    /// Region route: MSE of the `--region-map` fit on its observed texels.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_region_observed: Option<f64>,
    /// Region route: the fraction of values taken from `--region-map`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub region_fraction: Option<f64>,
    pub observed_fraction: Option<f64>,
    pub final_loss: f64,
    pub files: Vec<PathBuf>,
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
            s += &format!("; hidden {:.4e} (mean map {:.4e})", h.completed, h.mean_map);
        }
        if let (Some(a), Some(m)) = (self.error_all, self.error_mean_map) {
            s += &format!("; all texels {a:.4e} (mean map {m:.4e})");
        }
        s + &format!("; outputs in {}", self.out.display())
    }
}

pub fn run(args: &InvertArgs) -> anyhow::Result<()> {
    invert(args)?.print(args.json)
}

/// Everything `headcraft invert` does but printing: the fit, its outputs and
/// `summary.json` in `args.out`; returns the summary (the demo calls this).
pub fn invert(args: &InvertArgs) -> anyhow::Result<InvertSummary> {
    if args.steps == 0 {
        bail!("--steps must be positive");
    }
    if !(args.lr.is_finite() && args.lr > 0.0) {
        bail!("--lr must be positive, got {}", args.lr);
    }
    if !(args.noise_weight.is_finite() && args.noise_weight >= 0.0) {
        bail!("--noise-weight must be ≥ 0, got {}", args.noise_weight);
    }
    if !(args.map_scale.is_finite() && args.map_scale > 0.0) {
        bail!("--map-scale must be positive, got {}", args.map_scale);
    }
    if args.map.is_none() && args.points.is_none() {
        bail!("give --map MAP (UV route) or --points CLOUD --template T (3D route)");
    }
    let device = hc_geom::backend::cpu_autodiff();
    let (g, config) = checkpoint::load_generator(&args.run, &device)
        .with_context(|| format!("loading the run {}", args.run.display()))?;
    let (c, r) = (config.generator.channels, config.generator.resolution);
    let norm = Normalization::load_for(&normalization_path(&args.run), c)?;
    let template = match &args.template {
        Some(p) => Some(read_template(p, &device)?),
        None => None,
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let space = if args.w_plus {
        LatentSpace::WPlus
    } else {
        LatentSpace::W
    };
    let summary = match (&args.map, &args.points) {
        (Some(map), _) if args.region_map.is_some() => invert_region(
            args,
            map,
            &g,
            &norm,
            c,
            r,
            space,
            template.as_ref(),
            &device,
        )?,
        (Some(map), _) => invert_map(
            args,
            map,
            &g,
            &norm,
            c,
            r,
            space,
            template.as_ref(),
            &device,
        )?,
        (None, Some(points)) => {
            let t = template.as_ref().context("--points needs --template")?;
            invert_cloud(args, points, &g, &norm, c, space, t, &device)?
        }
        (None, None) => unreachable!("checked above"),
    };
    let text = serde_json::to_string_pretty(&summary)?;
    write_atomic(args.out.join("summary.json"), text.as_bytes())?;
    Ok(summary)
}

fn read_template(path: &Path, device: &Device) -> anyhow::Result<UvTemplate> {
    let mesh = read_mesh(path)?;
    if mesh.corner_uvs().is_none() {
        bail!(
            "{}: the template has no face-corner UVs (vt)",
            path.display()
        );
    }
    UvTemplate::from_mesh(&mesh, device).with_context(|| format!("template {}", path.display()))
}

/// `[R·R]` or `[C·R·R]` 0/1 values from a mask file (a 16-bit PNG mask: black 0, white 1).
fn read_mask(path: &Path, c: usize, r: usize) -> anyhow::Result<(usize, Vec<f64>)> {
    let m = read_map(path, WORKING_UNITS)?;
    let (mc, h, w, v) = (m.channels(), m.height(), m.width(), m.to_f64());
    if h != r || w != r || (mc != 1 && mc != c) {
        bail!(
            "{}: mask is [{mc}, {h}, {w}], expected [1, {r}, {r}] or [{c}, {r}, {r}]",
            path.display()
        );
    }
    Ok((
        mc,
        v.iter()
            .map(|&x| if x >= 0.5 { 1.0 } else { 0.0 })
            .collect(),
    ))
}

pub(crate) fn mse(a: &[f64], b: &[f64], keep: impl Fn(usize) -> bool) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for i in 0..a.len() {
        if keep(i) {
            s += (a[i] - b[i]).powi(2);
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { s / n as f64 }
}

fn write_array(path: &Path, shape: &[usize], v: &[f64]) -> anyhow::Result<()> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), v.iter().map(|&x| x as f32).collect())?;
    write_npy(path, &a)?;
    Ok(())
}

fn write_csv(path: &Path, header: &str, rows: impl Iterator<Item = String>) -> anyhow::Result<()> {
    let mut text = format!("{header}\n");
    rows.for_each(|r| {
        text += &r;
        text.push('\n');
    });
    write_atomic(path, text.as_bytes())?;
    Ok(())
}

pub(crate) fn write_render(path: &Path, mesh: &TriMesh) -> anyhow::Result<()> {
    let views = [
        OrthoView::looking(-Vec3::Z, 256),
        OrthoView::looking(Vec3::X, 256),
        OrthoView::looking(Vec3::Z, 256),
    ];
    write_png(path, &render_shaded_views(mesh, &views)?)?;
    Ok(())
}

/// Sample a raw `[C, R, R]` map onto the template: the mesh and the `[3, H, W]` UV map.
fn apply_map(
    map: &[f64],
    c: usize,
    r: usize,
    norm: &Normalization,
    template: &UvTemplate,
    map_scale: f64,
    device: &Device,
) -> anyhow::Result<(TriMesh, Vec<f64>, [usize; 3])> {
    // `map` is raw: to_uv_map de-normalises, so pass the identity statistics.
    let identity = Normalization::identity(norm.channels())?;
    let t = tensor_from_f64(map.to_vec(), [1, c, r, r], device);
    let uv = MapLayout::for_channels(c).to_uv_map(t, &identity)?;
    let [_, uc, h, w] = uv.dims();
    if uc != 3 {
        bail!("the run's maps have {c} channels: a template takes 3 (or 6 in the training layout)");
    }
    let v = template.displaced(uv.clone() / map_scale)?;
    let mesh = template.with_positions(hc_geom::tensor::tensor_to_points(v)?)?;
    Ok((mesh, to_f64_vec(uv)?, [uc, h, w]))
}

/// A target map read for the map route: raw values, the observed mask and the projector's
/// target (normalised units).
struct LoadedTarget {
    /// `[C·R·R]` in the data's units (non-finite = unobserved).
    raw: Vec<f64>,
    /// `[R·R]` (`channels` = 1) or `[C·R·R]` 0/1 values.
    mask: Vec<f64>,
    mask_channels: usize,
    target: MapTarget,
}

impl LoadedTarget {
    fn observed(&self, i: usize) -> bool {
        let hw = self.mask.len() / self.mask_channels;
        self.mask[if self.mask_channels == 1 { i % hw } else { i }] > 0.5
    }
}

fn load_target(
    path: &Path,
    mask_path: Option<&Path>,
    norm: &Normalization,
    c: usize,
    r: usize,
    device: &Device,
) -> anyhow::Result<LoadedTarget> {
    // The one map reader, in the run's units (working units: training samples, PNGs).
    let map = read_map_with_holes(path, WORKING_UNITS)?;
    let (mc, h, w, raw) = (map.channels(), map.height(), map.width(), map.to_f64());
    if (mc, h, w) != (c, r, r) {
        bail!(
            "{}: map is [{mc}, {h}, {w}], the run's generator makes [{c}, {r}, {r}]",
            path.display()
        );
    }
    let hw = r * r;
    let (mask_c, mut mask) = match mask_path {
        Some(p) => read_mask(p, c, r)?,
        None => (1, vec![1.0; hw]),
    };
    // Non-finite texels are unobserved: widen the mask to every channel if needed.
    if raw.iter().any(|v| !v.is_finite()) {
        if mask_c == 1 {
            mask = (0..c * hw).map(|i| mask[i % hw]).collect();
        }
        for (m, v) in mask.iter_mut().zip(&raw) {
            if !v.is_finite() {
                *m = 0.0;
            }
        }
    }
    let mc = mask.len() / hw;
    let mut normed: Vec<f64> = raw
        .iter()
        .map(|v| if v.is_finite() { *v } else { 0.0 })
        .collect();
    norm.normalize(&mut normed, hw)
        .with_context(|| format!("normalising {}", path.display()))?;
    let target = MapTarget::new(
        tensor_from_f64(normed, [1, c, r, r], device),
        Some(tensor_from_f64(mask.clone(), [1, mc, r, r], device)),
    )
    .with_context(|| format!("target {}", path.display()))?;
    Ok(LoadedTarget {
        raw,
        mask,
        mask_channels: mc,
        target,
    })
}

fn project_config(args: &InvertArgs, space: LatentSpace) -> ProjectConfig {
    ProjectConfig {
        steps: args.steps,
        space,
        optimize_noise: !args.fixed_noise,
        noise_weight: args.noise_weight,
        loss: match args.loss {
            LossArg::L1 => MapLoss::L1,
            LossArg::L2 => MapLoss::L2,
        },
        schedule: Schedule {
            learning_rate: args.lr,
            ..Schedule::default()
        },
        w_avg_samples: args.w_avg_samples,
        seed: args.seed,
    }
}

fn write_latent(path: &Path, ws: &[Vec<f64>]) -> anyhow::Result<()> {
    let flat: Vec<f64> = ws.iter().flatten().copied().collect();
    write_array(path, &[ws.len(), ws[0].len()], &flat)
}

fn write_map_history(path: &Path, fits: &[(&str, &Projection)]) -> anyhow::Result<()> {
    let several = fits.len() > 1;
    let header = if several {
        "fit,step,total,data,noise,learning_rate"
    } else {
        "step,total,data,noise,learning_rate"
    };
    write_csv(
        path,
        header,
        fits.iter().flat_map(|(name, p)| {
            p.history.iter().map(move |s| {
                let row = format!(
                    "{},{},{},{},{}",
                    s.step, s.total, s.data, s.noise, s.learning_rate
                );
                if several {
                    format!("{name},{row}")
                } else {
                    row
                }
            })
        }),
    )
}

#[allow(clippy::too_many_arguments)]
fn invert_map(
    args: &InvertArgs,
    path: &Path,
    g: &Generator,
    norm: &Normalization,
    c: usize,
    r: usize,
    space: LatentSpace,
    template: Option<&UvTemplate>,
    device: &Device,
) -> anyhow::Result<InvertSummary> {
    let hw = r * r;
    let t = load_target(path, args.mask.as_deref(), norm, c, r, device)?;
    let observed = |i: usize| t.observed(i);
    let complete = (0..c * hw).all(observed);
    let cfg = project_config(args, space);
    let p = project(g, t.target.clone(), &cfg, device)?;
    let mut completed = p.map.clone();
    norm.denormalize(&mut completed, hw)?;
    let raw = &t.raw;

    let out = &args.out;
    let mut files = Vec::new();
    let f = out.join("map.npy");
    write_array(&f, &[c, r, r], &completed)?;
    files.push(f);
    let f = out.join("latent.npy");
    write_latent(&f, &p.ws)?;
    files.push(f);
    // Preview: target (unobserved texels blank), completed map.
    let shown: Vec<f64> = raw
        .iter()
        .enumerate()
        .map(|(i, &v)| if observed(i) { v } else { f64::NAN })
        .chain(completed.iter().copied())
        .collect();
    let f = out.join("preview.png");
    write_grid_png_values(&shown, 2, c, r, &f)?;
    files.push(f);
    let f = out.join("loss.csv");
    write_map_history(&f, &[("map", &p)])?;
    files.push(f);
    if let Some(t) = template {
        let (mesh, uv, dims) = apply_map(&completed, c, r, norm, t, args.map_scale, device)?;
        files.extend(write_mesh_outputs(out, &mesh, &uv, dims)?);
    }

    let hides_values = (0..c * hw).any(|i| !observed(i) && raw[i].is_finite());
    let (error_all, error_mean_map, mean_map, error_hidden) = if complete || hides_values {
        let (mean, source) = mean_map(args.data.as_deref(), norm, c, r)?;
        let hidden = hc_invert::hidden_error(&completed, &mean, raw, observed)?;
        let all = |m: &[f64]| complete.then(|| mse(m, raw, |_| true));
        (all(&completed), all(&mean), Some(source), hidden)
    } else {
        (None, None, None, None)
    };
    let seen = (0..c * hw).filter(|&i| observed(i)).count();
    Ok(InvertSummary {
        route: "map",
        out: out.clone(),
        steps: args.steps,
        space,
        noise_optimized: cfg.optimize_noise,
        error_observed: mse(&completed, raw, observed),
        error_observed_start: None,
        error_all,
        error_mean_map,
        mean_map,
        error_hidden,
        error_region_observed: None,
        region_fraction: None,
        observed_fraction: Some(seen as f64 / (c * hw) as f64),
        final_loss: p.history.last().map(|s| s.total).unwrap_or(f64::NAN),
        files,
    })
}

/// The region mask of `--region` as `[C·R·R]` 0/1 values (see [`InvertArgs::region`]).
fn read_region(path: &Path, c: usize, r: usize) -> anyhow::Result<Vec<f64>> {
    let m = read_map(path, WORKING_UNITS)?;
    let (mc, h, w, v) = (m.channels(), m.height(), m.width(), m.to_f64());
    let bin = |x: f64| if x >= 0.5 { 1.0 } else { 0.0 };
    let hw = r * r;
    if h == r && w == r && (mc == 1 || mc == c) {
        return Ok((0..c * hw)
            .map(|i| bin(v[if mc == 1 { i % hw } else { i }]))
            .collect());
    }
    if MapLayout::for_channels(c) == MapLayout::Halves && mc == 1 && h == r && w == 2 * r {
        // Split the UV square into the training layout's halves: channel k is half k / (C/2).
        let halves = hc_geom::uv::split_halves(&m)?;
        let half_c = c / 2;
        return Ok((0..c * hw)
            .map(|i| {
                let (k, t) = (i / hw, i % hw);
                bin(f64::from(halves.data()[(k / half_c) * hw + t]))
            })
            .collect());
    }
    let uv = if MapLayout::for_channels(c) == MapLayout::Halves {
        format!(", or the UV square [{r}, {}]", 2 * r)
    } else {
        String::new()
    };
    bail!(
        "{}: region mask is [{mc}, {h}, {w}], expected [{r}, {r}], [{c}, {r}, {r}]{uv}",
        path.display()
    )
}

/// Region transfer: fit `--map` (the source) and `--region-map`, take `--region` from the
/// second completed map and the rest from the first.
#[allow(clippy::too_many_arguments)]
fn invert_region(
    args: &InvertArgs,
    path: &Path,
    g: &Generator,
    norm: &Normalization,
    c: usize,
    r: usize,
    space: LatentSpace,
    template: Option<&UvTemplate>,
    device: &Device,
) -> anyhow::Result<InvertSummary> {
    let hw = r * r;
    let other_path = args.region_map.as_deref().context("--region-map")?;
    let region_path = args.region.as_deref().context("--region")?;
    let region = read_region(region_path, c, r)?;
    let source = load_target(path, args.mask.as_deref(), norm, c, r, device)?;
    let other = load_target(other_path, None, norm, c, r, device)?;
    let cfg = project_config(args, space);
    let tr = transfer_region(
        g,
        other.target.clone(),
        source.target.clone(),
        &region,
        &cfg,
        device,
    )
    .with_context(|| {
        format!(
            "transferring {} onto {}",
            other_path.display(),
            path.display()
        )
    })?;
    let raw_of = |m: &[f64]| -> anyhow::Result<Vec<f64>> {
        let mut m = m.to_vec();
        norm.denormalize(&mut m, hw)?;
        Ok(m)
    };
    let (blended, fit_source, fit_other) = (
        raw_of(&tr.map)?,
        raw_of(&tr.rest_source.map)?,
        raw_of(&tr.region_source.map)?,
    );
    let out = &args.out;
    let mut files = Vec::new();
    for (name, m) in [
        ("map.npy", &blended),
        ("fit_source.npy", &fit_source),
        ("fit_region.npy", &fit_other),
    ] {
        let f = out.join(name);
        write_array(&f, &[c, r, r], m)?;
        files.push(f);
    }
    for (name, p) in [
        ("latent_source.npy", &tr.rest_source),
        ("latent_region.npy", &tr.region_source),
    ] {
        let f = out.join(name);
        write_latent(&f, &p.ws)?;
        files.push(f);
    }
    // Preview: the source fit, the region fit, the transfer.
    let shown: Vec<f64> = fit_source
        .iter()
        .chain(&fit_other)
        .chain(&blended)
        .copied()
        .collect();
    let f = out.join("preview.png");
    write_grid_png_values(&shown, 3, c, r, &f)?;
    files.push(f);
    let f = out.join("loss.csv");
    write_map_history(
        &f,
        &[("source", &tr.rest_source), ("region", &tr.region_source)],
    )?;
    files.push(f);
    if let Some(t) = template {
        let (mesh, uv, dims) = apply_map(&blended, c, r, norm, t, args.map_scale, device)?;
        files.extend(write_mesh_outputs(out, &mesh, &uv, dims)?);
    }
    let seen = (0..c * hw).filter(|&i| source.observed(i)).count();
    Ok(InvertSummary {
        route: "region",
        out: out.clone(),
        steps: args.steps,
        space,
        noise_optimized: cfg.optimize_noise,
        error_observed: mse(&fit_source, &source.raw, |i| source.observed(i)),
        error_observed_start: None,
        error_all: None,
        error_mean_map: None,
        mean_map: None,
        error_hidden: None,
        error_region_observed: Some(mse(&fit_other, &other.raw, |i| other.observed(i))),
        region_fraction: Some(region.iter().sum::<f64>() / region.len() as f64),
        observed_fraction: Some(seen as f64 / (c * hw) as f64),
        final_loss: tr
            .rest_source
            .history
            .last()
            .map(|s| s.total)
            .unwrap_or(f64::NAN),
        files,
    })
}

/// The dataset's mean map `[C·R·R]` (raw units) and where it came from.
pub(crate) fn mean_map(
    data: Option<&Path>,
    norm: &Normalization,
    c: usize,
    r: usize,
) -> anyhow::Result<(Vec<f64>, String)> {
    let hw = r * r;
    match data {
        Some(dir) => {
            let ds = MapDataset::load(dir)?;
            if (ds.channels, ds.resolution) != (c, r) {
                bail!(
                    "{}: maps are [{}, {r2}, {r2}], the run's are [{c}, {r}, {r}]",
                    dir.display(),
                    ds.channels,
                    r2 = ds.resolution
                );
            }
            let n = ds.maps.len() as f64;
            let mut m: Vec<f64> = (0..c * hw)
                .map(|i| ds.maps.iter().map(|x| x[i]).sum::<f64>() / n)
                .collect();
            ds.normalization.denormalize(&mut m, hw)?;
            Ok((m, format!("per-texel mean of {}", dir.display())))
        }
        None => {
            let mut m = vec![0.0; c * hw];
            norm.denormalize(&mut m, hw)?;
            Ok((m, "per-channel means of normalization.json".into()))
        }
    }
}

fn write_mesh_outputs(
    out: &Path,
    mesh: &TriMesh,
    uv: &[f64],
    dims: [usize; 3],
) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let f = out.join("mesh.obj");
    write_mesh(&f, mesh)?;
    files.push(f);
    let f = out.join("render.png");
    write_render(&f, mesh)?;
    files.push(f);
    let f = out.join("uv_map.npy");
    write_array(&f, &dims, uv)?;
    files.push(f);
    let [c, h, w] = dims;
    let m = UvMap::from_f64(c, h, w, uv)?;
    let f = out.join("uv_map.png");
    write_png(&f, &preview_map(&m)?)?;
    files.push(f);
    Ok(files)
}

#[allow(clippy::too_many_arguments)]
fn invert_cloud(
    args: &InvertArgs,
    path: &Path,
    g: &Generator,
    norm: &Normalization,
    c: usize,
    space: LatentSpace,
    template: &UvTemplate,
    device: &Device,
) -> anyhow::Result<InvertSummary> {
    let cloud = read_point_cloud(path)?;
    if cloud.points.is_empty() {
        bail!("{}: the point cloud is empty", path.display());
    }
    let layout = MapLayout::for_channels(c);
    let uv_channels = if layout == MapLayout::Halves {
        c / 2
    } else {
        c
    };
    if uv_channels != 3 {
        bail!(
            "the run's maps have {c} channels: the 3D route needs 3 (or 6 in the training layout)"
        );
    }
    let cfg = PointsConfig {
        steps: args.steps,
        space,
        term: match args.term {
            TermArg::Surface => PointTerm::PointToSurface,
            TermArg::Chamfer => PointTerm::Chamfer {
                max_dist2: args.max_dist2,
            },
        },
        prior_weight: args.prior,
        optimize_noise: args.optimize_noise,
        noise_weight: args.noise_weight,
        map_scale: args.map_scale,
        schedule: Schedule {
            learning_rate: args.lr,
            ..Schedule::default()
        },
        w_avg_samples: args.w_avg_samples,
        seed: args.seed,
    };
    let fit = invert_points(g, norm, layout, template, &cloud.points, &cfg, device)
        .with_context(|| format!("fitting to {}", path.display()))?;
    let out = &args.out;
    let mut files = write_mesh_outputs(out, &fit.mesh, &fit.map, fit.map_dims)?;
    // The generated map in the run's own format too (the training layout for 6 channels).
    let f = out.join("map.npy");
    let [uc, h, w] = fit.map_dims;
    let own = match layout {
        MapLayout::Square => fit.map.clone(),
        MapLayout::Halves => {
            let m = UvMap::from_f64(uc, h, w, &fit.map)?;
            hc_geom::uv::split_halves(&m)?.to_f64()
        }
    };
    write_array(&f, &[c, h, own.len() / (c * h)], &own)?;
    files.push(f);
    let f = out.join("latent.npy");
    write_latent(&f, &fit.ws)?;
    files.push(f);
    let f = out.join("loss.csv");
    write_csv(
        &f,
        "step,total,data,prior,noise,learning_rate",
        fit.history.iter().map(|s| {
            format!(
                "{},{},{},{},{},{}",
                s.step, s.total, s.data, s.prior, s.noise, s.learning_rate
            )
        }),
    )?;
    files.push(f);
    Ok(InvertSummary {
        route: "points",
        out: out.clone(),
        steps: args.steps,
        space,
        noise_optimized: fit.noise_optimized,
        error_observed: fit.distance_after,
        error_observed_start: Some(fit.distance_before),
        error_all: None,
        error_mean_map: None,
        mean_map: None,
        error_hidden: None,
        error_region_observed: None,
        region_fraction: None,
        observed_fraction: None,
        final_loss: fit.history.last().map(|s| s.total).unwrap_or(f64::NAN),
        files,
    })
}
