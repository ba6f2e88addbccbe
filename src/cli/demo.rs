//! `headcraft demo`: the flags become [`DemoSettings`], [`crate::demo::run`] runs the
//! chain, and this prints its summary.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use hc_geom::subdiv::SubdivisionParams;
use hc_optim::head::HeadModelSpec;

use super::Report;
use super::device::DeviceArg;
use super::model_arg::ModelArg;
use super::progress::Bars;
use crate::demo::{DemoSettings, DemoSummary, Profile};
use crate::pipeline::synth::CoarseHeads;

/// Settings presets: `fast` runs in minutes on 2 CPU cores; `paper` uses the paper's
/// iteration counts, the full head, 1024² maps and 256² training samples (for a GPU).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ProfileArg {
    Fast,
    Paper,
}

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder: new or empty, or a previous demo's with `--overwrite`.
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// Replace the stage folders of a previous demo in `--out` (nothing else is touched).
    #[arg(long)]
    pub overwrite: bool,
    /// Settings preset; the flags below override it.
    #[arg(long, value_enum, default_value = "fast")]
    pub profile: ProfileArg,
    /// Synthetic subjects (one neutral scan each).
    #[arg(long)]
    pub subjects: Option<usize>,
    /// Stage-1 Adam iterations (the paper: 1000).
    #[arg(long)]
    pub stage1_iterations: Option<usize>,
    /// Stage-2 Adam iterations (the paper: 1000).
    #[arg(long)]
    pub stage2_iterations: Option<usize>,
    /// Side of the GAN's 6-channel training samples (a power of two; the paper: 256).
    #[arg(long)]
    pub gan_resolution: Option<usize>,
    /// Thousands of training maps shown to the GAN.
    #[arg(long)]
    pub gan_kimg: Option<f64>,
    /// Uniform Butterfly levels from the coarse head to the registered template (default
    /// in the fast profile: 1 on the default head, 2 with `--coarse`; the paper profile
    /// uses HeadCraft's adaptive subdivision).
    #[arg(long)]
    pub dense_levels: Option<u32>,
    /// Maps sampled from the trained GAN (and heads built from them).
    #[arg(long, default_value_t = 8)]
    pub samples: usize,
    /// Points sampled per mesh for the evaluation metrics (HeadCraft: 10,000).
    #[arg(long, default_value_t = 10_000)]
    pub eval_points: usize,
    /// Frames of the animated head (default: 8 fast, 24 paper).
    #[arg(long)]
    pub frames: Option<usize>,
    /// Optimisation steps of each inversion (default: 100 fast, 1000 paper).
    #[arg(long)]
    pub inversion_steps: Option<usize>,
    /// Skip the 3D inversion route (partial scan → head).
    #[arg(long)]
    pub no_point_inversion: bool,
    /// Register from the ground-truth coarse heads instead of fitted ones (an oracle, for
    /// ablations).
    #[arg(long)]
    pub oracle_coarse: bool,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub model: ModelArg,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

impl DemoArgs {
    /// The settings of the run the flags ask for: the profile's, overridden by the flags.
    pub fn settings(&self) -> anyhow::Result<DemoSettings> {
        let profile = match self.profile {
            ProfileArg::Fast => Profile::Fast,
            ProfileArg::Paper => Profile::Paper,
        };
        let paper = profile == Profile::Paper;
        let s = DemoSettings {
            profile,
            subjects: self.subjects.unwrap_or(if paper { 32 } else { 4 }),
            model: self.model.spec(),
            stage1_iterations: self
                .stage1_iterations
                .unwrap_or(if paper { 1000 } else { 300 }),
            stage2_iterations: self
                .stage2_iterations
                .unwrap_or(if paper { 1000 } else { 200 }),
            subdivision: match (self.dense_levels, paper) {
                (Some(levels), _) => SubdivisionParams::Uniform { levels },
                (None, true) => SubdivisionParams::HEADCRAFT,
                // The ICT skin is already 2.8× FLAME's density; the procedural head's
                // coarse variant needs two levels to reach a comparable one.
                (None, false) => SubdivisionParams::Uniform {
                    levels: if matches!(
                        self.model.spec(),
                        HeadModelSpec::Procedural { coarse: true }
                    ) {
                        2
                    } else {
                        1
                    },
                },
            },
            map_resolution: if paper { 1024 } else { 256 },
            gan_resolution: self.gan_resolution.unwrap_or(if paper { 256 } else { 32 }),
            gan_kimg: self.gan_kimg.unwrap_or(if paper { 2000.0 } else { 2.0 }),
            samples: self.samples,
            eval_points: self.eval_points,
            frames: self.frames.unwrap_or(if paper { 24 } else { 8 }),
            inversion_steps: self
                .inversion_steps
                .unwrap_or(if paper { 1000 } else { 100 }),
            point_inversion: !self.no_point_inversion,
            coarse: if self.oracle_coarse {
                CoarseHeads::Truth
            } else {
                CoarseHeads::FITTED
            },
            seed: self.seed,
        };
        if matches!(s.subdivision, SubdivisionParams::Uniform { levels } if levels > 3) {
            anyhow::bail!("--dense-levels must be at most 3");
        }
        if s.subjects == 0
            || s.samples == 0
            || s.eval_points == 0
            || s.frames == 0
            || s.inversion_steps == 0
        {
            anyhow::bail!(
                "--subjects, --samples, --eval-points, --frames and --inversion-steps must be \
                 positive"
            );
        }
        if !(s.gan_resolution.is_power_of_two() && (8..=1024).contains(&s.gan_resolution)) {
            anyhow::bail!(
                "--gan-resolution must be a power of two in 8..=1024, got {}",
                s.gan_resolution
            );
        }
        if !(s.gan_kimg.is_finite() && s.gan_kimg > 0.0) {
            anyhow::bail!("--gan-kimg must be positive, got {}", s.gan_kimg);
        }
        Ok(s)
    }
}

impl Report for DemoSummary {
    fn text(&self) -> String {
        let mut t = format!(
            "demo ({:?} profile) written to {} in {:.0} s\n",
            self.settings.profile,
            self.out.display(),
            self.seconds
        );
        for s in &self.registration.scans {
            if let Some(e) = s.error_mm {
                t += &format!(
                    "  {}/{}: error to ground truth (accuracy/completeness mm) {} -> {} (stage 1) -> {} (stage 2)\n",
                    s.subject,
                    s.expression,
                    e.initial.brief(),
                    e.stage1.map_or("-".into(), |e| e.brief()),
                    e.stage2.map_or("-".into(), |e| e.brief()),
                );
            }
        }
        t += &format!(
            "  StyleGAN2: {} maps of {}², {} steps (G {:.3}, D {:.3}) in {:.0} s\n",
            self.gan.maps,
            self.gan.resolution,
            self.gan.steps,
            self.gan.g_loss,
            self.gan.d_loss,
            self.gan.seconds
        );
        let a = &self.animation;
        t += &format!(
            "  animation: sample {} through {} frames ({} dense vertices) in {:.0} s\n",
            a.sample, a.frames, a.dense_vertices, a.seconds
        );
        let u = &self.inversion.uv;
        t += &format!(
            "  inversion (UV, {:.0}% of the texels seen): MSE observed {:.3e}, unobserved \
             {:.3e} (mean map {:.3e}) in {:.0} s\n",
            100.0 * u.observed_fraction,
            u.error_observed,
            u.error_unobserved,
            u.mean_map_unobserved,
            u.seconds
        );
        if let Some(p) = &self.inversion.points {
            t += &format!(
                "  inversion (3D, front half of a held-out scan): {:.2} mm -> {:.2} mm to the \
                 observed points; ground truth to the head {:.2} mm (bare head {:.2} mm) in \
                 {:.0} s\n",
                p.observed_start_mm, p.observed_mm, p.truth_mm, p.truth_bare_mm, p.seconds
            );
        }
        t += &format!(
            "  stages: {}\n  report: {}",
            self.stages_run.len(),
            self.out.join("index.html").display()
        );
        t
    }
}

pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let settings = args.settings()?;
    let device = args.device.open()?;
    let summary = crate::demo::run(&settings, &args.out, args.overwrite, &device, &Bars::new())?;
    // The summary records its device itself.
    summary.print(args.json)
}
