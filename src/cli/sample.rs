//! `headcraft sample` and `headcraft animate`: detailed heads from a trained run's maps
//! (or given map files), with metallic previews; animation through expression sequences.

use std::path::{Path, PathBuf};

use super::model_arg::ModelArg;
use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use hc_gan::checkpoint::load_generator;
use hc_gan::dataset::{Normalization, list_maps};
use hc_gan::latent::{draw_latents, lerp, map_latents, nearest_by_l2, slerp, synthesize_w};
use hc_gan::train::run::normalization_path;
use hc_geom::io::write_atomic;
use hc_geom::subdiv::SubdivisionParams;
use hc_geom::uv::{UvMap, WORKING_UNITS, read_map};
use hc_optim::detail::animate::read_expression_sequence;
use hc_optim::detail::{DenseTemplate, Derivation, DetailConfig};
use serde::Serialize;

use super::device::DeviceArg;
use super::Report;
use crate::pipeline::sample::{
    HeadReport, LoadedHead, Nearest, PreviewOptions, TemplateSpec, coarse_vertices, load_head,
    map_scale, sample_params, write_animation_previews, write_sample,
};
use crate::pipeline::staging_dir;

/// Template, post-processing and preview flags shared by `sample` and `animate`.
#[derive(Debug, Args)]
pub struct DetailArgs {
    /// Coarse template the maps belong to (`.obj` with `vt`); default: the run's
    /// `template.json`, else the head model (`--model`).
    #[arg(long)]
    pub template: Option<PathBuf>,
    /// The template's UV layout (`.obj` with `vt` on its faces or `.npy` corner UVs).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// The template's regions (`regions.json`; default: the one beside the template).
    #[arg(long)]
    pub regions: Option<PathBuf>,
    /// The head model used without a template file.
    #[command(flatten)]
    pub model: ModelArg,
    /// Statistics random heads are drawn from (JSON: shape_std, expression_std,
    /// expression_factor, jaw_mean, jaw_std, blendshapes); default: the model's.
    #[arg(long)]
    pub statistics: Option<PathBuf>,
    /// Uniform Butterfly levels instead of HeadCraft's adaptive subdivision.
    #[arg(long)]
    pub levels: Option<u32>,
    /// Rings the seam band is dilated by.
    #[arg(long, default_value_t = 10)]
    pub seam_rings: usize,
    /// Laplacian iterations on the seam band (0: off).
    #[arg(long, default_value_t = 10)]
    pub seam_iterations: usize,
    /// Smooth only the offsets on the seam band (the official code smooths positions).
    #[arg(long)]
    pub seam_offsets_only: bool,
    /// Skip the region pre-smoothing of the dense template.
    #[arg(long)]
    pub no_presmooth: bool,
    /// Skip the light smoothing of the face half of the map.
    #[arg(long)]
    pub no_face_smoothing: bool,
    /// Side of the reassembled 3-channel map (default: twice a 6-channel map's side).
    #[arg(long)]
    pub map_resolution: Option<usize>,
    /// Mesh units per map unit (default: 1/120 for 6-channel maps in working units, 1 for
    /// 3-channel maps in FLAME metres).
    #[arg(long)]
    pub map_scale: Option<f32>,
    /// Viewpoints on a circle in each preview (0: none).
    #[arg(long, default_value_t = 4)]
    pub views: usize,
    /// Side of each preview view in pixels.
    #[arg(long, default_value_t = 256)]
    pub size: u32,
}

impl DetailArgs {
    fn config(&self) -> anyhow::Result<DetailConfig> {
        if self.size == 0 || self.size > 4096 {
            bail!("--size must be in 1..=4096, got {}", self.size);
        }
        if let Some(s) = self.map_scale
            && !(s.is_finite() && s > 0.0)
        {
            bail!("--map-scale must be positive, got {s}");
        }
        let mut c = DetailConfig {
            seam_rings: self.seam_rings,
            seam_iterations: self.seam_iterations,
            seam_smooth_offsets: self.seam_offsets_only,
            smooth_face: !self.no_face_smoothing,
            map_resolution: self.map_resolution,
            ..DetailConfig::default()
        };
        if let Some(l) = self.levels {
            if !(1..=3).contains(&l) {
                bail!("--levels must be 1..=3, got {l}");
            }
            c.subdivision = SubdivisionParams::Uniform { levels: l };
        }
        if self.no_presmooth {
            c.presmooth.clear();
        }
        Ok(c)
    }

    fn spec(&self) -> TemplateSpec {
        TemplateSpec {
            template: self.template.clone(),
            layout: self.layout.clone(),
            regions: self.regions.clone(),
            model: self.model.spec(),
            coarse: false,
            statistics: self.statistics.clone(),
        }
    }

    fn preview(&self) -> PreviewOptions {
        PreviewOptions {
            views: self.views,
            size: self.size,
        }
    }
}

#[derive(Debug, Args)]
pub struct SampleArgs {
    /// A trained run (`headcraft train`); its EMA generator makes the maps.
    #[arg(long, required_unless_present = "map", conflicts_with = "map")]
    pub run: Option<PathBuf>,
    /// Map files to apply instead of a run (`.npy` `[3, R, R]` / `[6, S, S]`, or 16-bit PNG).
    #[arg(long, num_args = 1..)]
    pub map: Vec<PathBuf>,
    /// Heads to sample from the run.
    #[arg(long, default_value_t = 4)]
    pub count: usize,
    /// Truncation ψ toward the mean latent (1: none).
    #[arg(long, default_value_t = 1.0)]
    pub truncation: f64,
    /// Random identity, expression and jaw from the head model's statistics (else the
    /// template's neutral head).
    #[arg(long)]
    pub random_identity: bool,
    /// Head-model parameters for every head (JSON: shape, expression, pose, translation).
    #[arg(long, conflicts_with = "random_identity")]
    pub params: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also write K heads interpolating samples 0 and 1 (W lerp and Z slerp).
    #[arg(long, default_value_t = 0)]
    pub interpolate: usize,
    /// A folder of training maps: report each sample's nearest one by L2 over the scalp half,
    /// in working units (the folder read as `train` reads it; samples converted by
    /// `--map-scale` and the working scale).
    #[arg(long)]
    pub nearest: Option<PathBuf>,
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub detail: DetailArgs,
    #[command(flatten)]
    pub device: DeviceArg,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct SampleSummary {
    out: PathBuf,
    template: String,
    heads: Vec<HeadReport>,
    interpolations: Vec<HeadReport>,
}

impl Report for SampleSummary {
    fn text(&self) -> String {
        let mut s = format!(
            "wrote {} heads ({} dense vertices each, {}) to {}",
            self.heads.len(),
            self.heads.first().map_or(0, |h| h.dense_vertices),
            self.template,
            self.out.display()
        );
        for h in &self.heads {
            s += &format!(
                "\n  {}: seam jump {:.3} → {:.3} mm",
                h.dir.display(),
                h.seam_jump_before_mm,
                h.seam_jump_after_mm
            );
            if let Some(n) = &h.nearest {
                s += &format!(", nearest {} (L2 {:.4})", n.file.display(), n.distance);
            }
        }
        if !self.interpolations.is_empty() {
            s += &format!("\n  {} interpolated heads", self.interpolations.len());
        }
        s
    }
}

/// Maps `[N]` of one run as raw (denormalised) values and the generator's map shape.
struct RunMaps {
    maps: Vec<Vec<f64>>,
    c: usize,
    r: usize,
}

fn to_uv_map(m: &[f64], c: usize, r: usize) -> anyhow::Result<UvMap> {
    Ok(UvMap::from_f64(c, r, r, m)?)
}

pub fn sample(args: &SampleArgs) -> anyhow::Result<()> {
    if !args.truncation.is_finite() {
        bail!("--truncation must be finite, got {}", args.truncation);
    }
    if args.run.is_some() && args.count == 0 {
        bail!("--count must be positive");
    }
    if args.interpolate > 0 && (args.run.is_none() || args.count < 2) {
        bail!("--interpolate needs --run and --count ≥ 2 (it joins samples 0 and 1)");
    }
    let config = args.detail.config()?;
    let opened = args.device.open()?;
    let device = opened.device.clone();
    let spec = TemplateSpec::resolve(&args.detail.spec(), args.run.as_deref())?;
    let head = load_head(&spec, &device)?;
    let dense = DenseTemplate::build(
        &head.mesh,
        &head.layout,
        &head.regions,
        &config.subdivision,
        config.working_scale,
    )
    .with_context(|| format!("building the dense template of the {}", head.description))?;

    // The maps: generated by the run, or read from files.
    let (maps, run_maps) = match &args.run {
        Some(run) => {
            let (maps, c, r) =
                hc_gan::train::generate(run, args.count, args.truncation, args.seed, &device)
                    .with_context(|| format!("generating from the run {}", run.display()))?;
            let uv = maps
                .iter()
                .map(|m| to_uv_map(m, c, r))
                .collect::<anyhow::Result<Vec<_>>>()?;
            (uv, Some(RunMaps { maps, c, r }))
        }
        None => {
            let uv = args
                .map
                .iter()
                .map(|p| read_checked_map(p, config.working_scale))
                .collect::<anyhow::Result<Vec<_>>>()?;
            (uv, None)
        }
    };
    let training = match &args.nearest {
        Some(dir) => Some(read_training(dir)?),
        None => None,
    };

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut heads = Vec::new();
    for (i, map) in maps.iter().enumerate() {
        let params = sample_params(
            &head,
            args.params.as_deref(),
            args.random_identity,
            args.random_identity,
            args.seed.wrapping_add(i as u64),
        )?;
        let coarse = coarse_vertices(&head, &params, &device)?;
        let scale = map_scale(map, args.detail.map_scale, config.working_scale);
        let dest = args.out.join(format!("sample-{i:05}"));
        let (_, mut report) = write_sample(
            &dest,
            &dense,
            &coarse,
            map,
            scale,
            &config,
            head.model.as_ref().map(|_| &params),
            &args.detail.preview(),
        )
        .with_context(|| format!("writing {}", dest.display()))?;
        if let Some((files, data)) = &training {
            // Mesh units per map unit times working units per mesh unit.
            let working = scale * config.working_scale;
            report.nearest = Some(nearest(map, working, files, data)?);
        }
        heads.push(report);
    }

    let mut interpolations = Vec::new();
    if let (Some(run), Some(rm)) = (&args.run, &run_maps)
        && args.interpolate > 0
    {
        interpolations = interpolate(args, run, rm, &head, &dense, &config, &device)?;
    }
    let summary = SampleSummary {
        out: args.out.clone(),
        template: head.description.clone(),
        heads,
        interpolations,
    };
    write_atomic(
        args.out.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    summary.print_on(args.json, &opened)
}

/// A map file with 3 (offsets) or 6 (training sample) channels; errors name the file.
/// Mesh units: a 16-bit PNG is decoded from working units by `working_scale`, as the
/// `.npy` offset maps beside it store mesh units.
fn read_checked_map(path: &Path, working_scale: f32) -> anyhow::Result<UvMap> {
    let map = read_map(path, working_scale)?;
    if map.channels() != 3 && map.channels() != 6 {
        bail!(
            "{}: a map of {} channels is neither an offset map (3) nor a training sample (6)",
            path.display(),
            map.channels()
        );
    }
    Ok(map)
}

type Training = (Vec<PathBuf>, Vec<Vec<f64>>);

/// The maps of `dir` as the training dataset reads them (working units), each in the
/// 6-channel training layout so that offset maps and training samples compare alike.
fn read_training(dir: &Path) -> anyhow::Result<Training> {
    let files = list_maps(dir)?;
    if files.is_empty() {
        bail!("{}: no maps (.npy or .png) to compare with", dir.display());
    }
    let data = files
        .iter()
        .map(|f| -> anyhow::Result<Vec<f64>> {
            let m = read_map(f, WORKING_UNITS)?;
            Ok(six_channels(&m)
                .with_context(|| format!("{}", f.display()))?
                .to_f64())
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok((files, data))
}

/// A map in the 6-channel training layout: as is, or a 3-channel map split into halves.
fn six_channels(map: &UvMap) -> anyhow::Result<UvMap> {
    Ok(match map.channels() {
        6 => map.clone(),
        _ => hc_geom::uv::split_halves(map)?,
    })
}

/// Nearest training map by L2 over the scalp: channels 3..6 of a 6-channel training
/// sample (its right half); a 3-channel map is split into halves first. `working` turns
/// the map's values into working units, the units the training maps are read in.
fn nearest(
    map: &UvMap,
    working: f32,
    files: &[PathBuf],
    data: &[Vec<f64>],
) -> anyhow::Result<Nearest> {
    let six = six_channels(map)?;
    let q: Vec<f64> = six
        .data()
        .iter()
        .map(|&v| f64::from(v) * f64::from(working))
        .collect();
    let hw = six.height() * six.width();
    let (i, d) = nearest_by_l2(&q, data, hw, 3..6)
        .with_context(|| format!("comparing with the maps beside {}", files[0].display()))?;
    Ok(Nearest {
        file: files[i].clone(),
        distance: d,
    })
}

#[allow(clippy::too_many_arguments)]
fn interpolate(
    args: &SampleArgs,
    run: &Path,
    rm: &RunMaps,
    head: &LoadedHead,
    dense: &DenseTemplate,
    config: &DetailConfig,
    device: &burn::tensor::Device,
) -> anyhow::Result<Vec<HeadReport>> {
    let (g, _) = load_generator(run, device)?;
    let norm = Normalization::load_for(&normalization_path(run), rm.c)?;
    let zs = draw_latents(&g, 2, args.seed);
    let ws = map_latents(&g, &zs, device)?;
    let k = args.interpolate;
    let ts: Vec<f64> = (0..k).map(|j| j as f64 / (k.max(2) - 1) as f64).collect();
    let w_path: Vec<Vec<f64>> = ts.iter().map(|&t| lerp(&ws[0], &ws[1], t)).collect();
    let z_path: Vec<Vec<f64>> = ts.iter().map(|&t| slerp(&zs[0], &zs[1], t)).collect();
    let z_ws = map_latents(&g, &z_path, device)?;
    let params = sample_params(head, args.params.as_deref(), false, false, 0)?;
    let coarse = coarse_vertices(head, &params, device)?;
    let mut out = Vec::new();
    for (name, path) in [("w", w_path), ("z", z_ws)] {
        let maps = synthesize_w(&g, &path, args.truncation, device)?;
        for (j, mut m) in maps.into_iter().enumerate() {
            norm.denormalize(&mut m, rm.r * rm.r)?;
            let map = to_uv_map(&m, rm.c, rm.r)?;
            let scale = map_scale(&map, args.detail.map_scale, config.working_scale);
            let dest = args.out.join(format!("interp-{name}-{j:02}"));
            let (_, report) = write_sample(
                &dest,
                dense,
                &coarse,
                &map,
                scale,
                config,
                None,
                &args.detail.preview(),
            )?;
            out.push(report);
        }
    }
    // The ends of the W path are samples 0 and 1 themselves (same latents, same noise).
    let _ = &rm.maps;
    Ok(out)
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DerivationArg {
    Subdivision,
    Barycentric,
}

#[derive(Debug, Args)]
pub struct AnimateArgs {
    /// A trained run; the head is its sample `--index` for `--seed`.
    #[arg(long, required_unless_present = "map", conflicts_with = "map")]
    pub run: Option<PathBuf>,
    /// A map file to animate instead of a run's sample.
    #[arg(long)]
    pub map: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    pub index: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 1.0)]
    pub truncation: f64,
    /// Random identity (and jaw) from the head model's statistics.
    #[arg(long)]
    pub random_identity: bool,
    /// Head-model parameters (JSON); the sequence replaces their expression.
    #[arg(long, conflicts_with = "random_identity")]
    pub params: Option<PathBuf>,
    /// Per-frame expression coefficients (`.npy` `[T, K]`); default: generated.
    #[arg(long)]
    pub expressions: Option<PathBuf>,
    /// Frames of a generated sequence (±amplitude on a random subset of the first ten).
    #[arg(long, default_value_t = 24)]
    pub frames: usize,
    #[arg(long, default_value_t = 2.0)]
    pub amplitude: f64,
    /// Dense vertices of each frame: re-run the subdivision operator, or the official
    /// barycentric lookup in the coarse triangles.
    #[arg(long, value_enum, default_value = "subdivision")]
    pub derivation: DerivationArg,
    /// Also write `animation.gif`.
    #[arg(long)]
    pub gif: bool,
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub detail: DetailArgs,
    #[command(flatten)]
    pub device: DeviceArg,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct AnimateSummary {
    out: PathBuf,
    frames: usize,
    dense_vertices: usize,
    seam_jump_before_mm: f32,
    seam_jump_after_mm: f32,
    files: Vec<PathBuf>,
}

impl Report for AnimateSummary {
    fn text(&self) -> String {
        format!(
            "wrote {} frames ({} dense vertices) with strip.png to {}",
            self.frames,
            self.dense_vertices,
            self.out.display()
        )
    }
}

pub fn animate(args: &AnimateArgs) -> anyhow::Result<()> {
    if args.expressions.is_none() && args.frames == 0 {
        bail!("--frames must be positive");
    }
    if !(args.amplitude.is_finite() && args.truncation.is_finite()) {
        bail!("--amplitude and --truncation must be finite");
    }
    let mut config = args.detail.config()?;
    config.derivation = match args.derivation {
        DerivationArg::Subdivision => Derivation::Subdivision,
        DerivationArg::Barycentric => Derivation::Barycentric,
    };
    let opened = args.device.open()?;
    let device = opened.device.clone();
    let spec = TemplateSpec::resolve(&args.detail.spec(), args.run.as_deref())?;
    let head = load_head(&spec, &device)?;
    let Some(model) = &head.model else {
        bail!(
            "{}: animation needs a head model's parameters (--model)",
            head.description
        );
    };
    let dims = hc_optim::head::HeadModel::dims(model);
    let map = match (&args.run, &args.map) {
        (Some(run), _) => {
            let (maps, c, r) =
                hc_gan::train::generate(run, args.index + 1, args.truncation, args.seed, &device)
                    .with_context(|| format!("generating from the run {}", run.display()))?;
            to_uv_map(&maps[args.index], c, r)?
        }
        (None, Some(p)) => read_checked_map(p, config.working_scale)?,
        (None, None) => bail!("give --run or --map"),
    };
    let sequence = match &args.expressions {
        Some(p) => read_expression_sequence(p, dims.expression)?,
        None => crate::pipeline::heads::performance(model, args.frames, args.amplitude, args.seed),
    };
    let base = sample_params(
        &head,
        args.params.as_deref(),
        false,
        args.random_identity,
        args.seed,
    )?;
    let mut neutral = base.clone();
    neutral.expression.iter_mut().for_each(|x| *x = 0.0);
    let dense = DenseTemplate::build(
        &head.mesh,
        &head.layout,
        &head.regions,
        &config.subdivision,
        config.working_scale,
    )?;
    let coarse = coarse_vertices(&head, &neutral, &device)?;
    let scale = map_scale(&map, args.detail.map_scale, config.working_scale);
    let detailed = hc_optim::detail::DetailedHead::new(dense, &coarse, &map, scale, &config)?;

    let staging = staging_dir(&args.out)?;
    let run = || -> anyhow::Result<Vec<PathBuf>> {
        let meshes = crate::pipeline::sample::write_animation_frames(
            &staging,
            &head,
            &detailed,
            &base,
            &sequence,
            &device,
            &mut |_| {},
        )?;
        let mut files = write_animation_previews(&staging, &meshes, args.detail.size, args.gif)?;
        files.extend(crate::pipeline::sample::write_previews(
            &staging,
            &detailed.mesh(detailed.detailed.clone())?,
            &args.detail.preview(),
        )?);
        Ok(files)
    };
    let files = match run() {
        Ok(f) => f,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    if args.out.exists() {
        std::fs::remove_dir_all(&args.out)
            .with_context(|| format!("replacing {}", args.out.display()))?;
    }
    std::fs::rename(&staging, &args.out)
        .with_context(|| format!("moving {} into place", args.out.display()))?;
    let files = files
        .iter()
        .map(|f| args.out.join(f.file_name().unwrap_or_default()))
        .collect();
    AnimateSummary {
        out: args.out.clone(),
        frames: sequence.len(),
        dense_vertices: detailed.detailed.len(),
        seam_jump_before_mm: 1e3 * detailed.seam.jump_before,
        seam_jump_after_mm: 1e3 * detailed.seam.jump_after,
        files,
    }
    .print_on(args.json, &opened)
}
