//! `headcraft sample` and `headcraft animate`: detailed heads from a trained run's maps
//! (or given map files), with metallic previews; animation through expression sequences.
//! The flags become [`SampleOptions`] / [`AnimateOptions`]; [`crate::pipeline::sample`]
//! does the work.

use std::path::PathBuf;

use anyhow::bail;
use clap::{Args, ValueEnum};
use hc_optim::detail::Derivation;

use super::Report;
use super::device::DeviceArg;
use super::model_arg::ModelArg;
use super::out_of_range;
use super::progress::Bars;
use crate::pipeline::sample::{
    AnimateOptions, AnimateSource, AnimateSummary, DetailOptions, Expressions, PreviewOptions,
    SampleOptions, SampleSource, SampleSummary, TemplateSpec, animate as animate_head,
    sample as sample_heads,
};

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
    fn options(&self) -> DetailOptions {
        DetailOptions {
            template: TemplateSpec {
                template: self.template.clone(),
                layout: self.layout.clone(),
                regions: self.regions.clone(),
                model: self.model.spec(),
                coarse: false,
                statistics: self.statistics.clone(),
            },
            levels: self.levels,
            seam_rings: self.seam_rings,
            seam_iterations: self.seam_iterations,
            seam_offsets_only: self.seam_offsets_only,
            presmooth: !self.no_presmooth,
            face_smoothing: !self.no_face_smoothing,
            map_resolution: self.map_resolution,
            map_scale: self.map_scale,
            preview: PreviewOptions {
                views: self.views,
                size: self.size,
            },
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
    /// Output folder (new or empty; written in full or not at all).
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub detail: DetailArgs,
    #[command(flatten)]
    pub device: DeviceArg,
    #[arg(long)]
    pub json: bool,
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

impl SampleArgs {
    /// The pipeline's options; an out-of-range value is an error naming its flag.
    pub fn options(&self) -> anyhow::Result<SampleOptions> {
        if self.interpolate > 0 && (self.run.is_none() || self.count < 2) {
            bail!("--interpolate needs --run and --count ≥ 2 (it joins samples 0 and 1)");
        }
        let options = SampleOptions {
            source: match &self.run {
                Some(run) => SampleSource::Run {
                    run: run.clone(),
                    count: self.count,
                    truncation: self.truncation,
                    interpolate: self.interpolate,
                },
                None => SampleSource::Maps(self.map.clone()),
            },
            random_identity: self.random_identity,
            params: self.params.clone(),
            seed: self.seed,
            nearest: self.nearest.clone(),
            out: self.out.clone(),
            detail: self.detail.options(),
        };
        options.validate().map_err(|e| out_of_range(&e, &[]))?;
        Ok(options)
    }
}

pub fn sample(args: &SampleArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let opened = args.device.open()?;
    let device = opened.device.clone();
    sample_heads(&options, &device, &Bars::new())?.print_on(args.json, &opened)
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

impl AnimateArgs {
    /// The pipeline's options; an out-of-range value is an error naming its flag.
    pub fn options(&self) -> anyhow::Result<AnimateOptions> {
        let source = match (&self.run, &self.map) {
            (Some(run), _) => AnimateSource::Run {
                run: run.clone(),
                index: self.index,
                truncation: self.truncation,
            },
            (None, Some(p)) => AnimateSource::Map(p.clone()),
            (None, None) => bail!("give --run or --map"),
        };
        let options = AnimateOptions {
            source,
            expressions: match &self.expressions {
                Some(p) => Expressions::File(p.clone()),
                None => Expressions::Generated {
                    frames: self.frames,
                    amplitude: self.amplitude,
                },
            },
            seed: self.seed,
            random_identity: self.random_identity,
            params: self.params.clone(),
            derivation: match self.derivation {
                DerivationArg::Subdivision => Derivation::Subdivision,
                DerivationArg::Barycentric => Derivation::Barycentric,
            },
            gif: self.gif,
            out: self.out.clone(),
            detail: self.detail.options(),
        };
        options.validate().map_err(|e| out_of_range(&e, &[]))?;
        Ok(options)
    }
}

pub fn animate(args: &AnimateArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let opened = args.device.open()?;
    let device = opened.device.clone();
    animate_head(&options, &device, &Bars::new())?.print_on(args.json, &opened)
}
