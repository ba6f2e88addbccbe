//! `headcraft demo`: the main job on built-in data, no download.
//!
//! synthesise a dataset of realistic heads (the built-in ICT Face Model: random
//! identities) with known hair / beard / detail
//! displacements and scanner artefacts (`synth`) → two-stage registration of every scan
//! with the paper's losses (`register`) → UV offset maps in the head's face/scalp layout
//! and their 6-channel training samples → a short StyleGAN2 run on them (`train`) → new
//! maps sampled from it (`generate`) → detailed heads on random identities (`sample`), with
//! the PCA and template-only baselines → one sampled head animated through an expression
//! sequence (`animate`) → partial observations completed by inverting the generator, a UV
//! map seen on 30% of its texels and the front half of a held-out scan (`invert`) → Table 1
//! against held-out scans (`eval`) → one folder with an `index.html` report;
//! `summary.json` lists what ran.

mod heads;
mod inversion;
mod output;
mod report;

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::{Args, ValueEnum};
use hc_gan::GeneratorConfig;
use hc_gan::dataset::MapDataset;
use hc_gan::train::{Progress, TrainConfig, generate, train_on, write_maps};
use hc_geom::TriMesh;
use hc_geom::subdiv::SubdivisionParams;
use hc_optim::register::{RegistrationConfig, StageConfig};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use crate::cli::model_arg::ModelArg;
use crate::cli::synth::{SynthArgs, write_dataset};
use crate::pipeline::baseline::pca_maps;
use crate::pipeline::dataset::Shard;
use crate::pipeline::eval::metrics_json;
use crate::pipeline::heads::HeadTemplate;
use crate::pipeline::register::{DatasetSummary, RegisterOptions, StageMasks, register_dataset};
use hc_optim::head::HeadModelSpec;

/// Settings presets: `fast` runs in minutes on 2 CPU cores; `paper` uses the paper's
/// iteration counts, the full head, 1024² maps and 256² training samples (for a GPU).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
pub enum Profile {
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
    pub profile: Profile,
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
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub model: ModelArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The settings a run uses, after the profile and the flags.
#[derive(Clone, Debug, Serialize)]
pub struct DemoSettings {
    pub profile: Profile,
    pub subjects: usize,
    pub model: HeadModelSpec,
    pub stage1_iterations: usize,
    pub stage2_iterations: usize,
    pub subdivision: SubdivisionParams,
    pub map_resolution: usize,
    pub gan_resolution: usize,
    pub gan_kimg: f64,
    pub samples: usize,
    pub eval_points: usize,
    pub frames: usize,
    pub inversion_steps: usize,
    pub point_inversion: bool,
    pub seed: u64,
}

impl DemoSettings {
    /// Butterfly levels of the synthetic scans' ground truth: finer than the procedural
    /// coarse head's registration template, as dense as the ICT head's (already 2.8× FLAME).
    fn truth_levels(&self) -> u32 {
        if matches!(self.model, HeadModelSpec::Procedural { coarse: true }) {
            2
        } else {
            1
        }
    }
}

impl DemoArgs {
    fn settings(&self) -> anyhow::Result<DemoSettings> {
        let paper = self.profile == Profile::Paper;
        let s = DemoSettings {
            profile: self.profile,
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

/// What the demo reports (and writes as `summary.json`).
#[derive(Debug, Serialize)]
pub struct DemoSummary {
    pub out: PathBuf,
    pub settings: DemoSettings,
    pub seconds: f64,
    /// Per scan: status, times, final losses, and the mean distance to the ground-truth
    /// displaced surface before / after stage 1 / after stage 2 (mm).
    pub registration: DatasetSummary,
    pub gan: GanSummary,
    /// Table 1 on the demo: `{method: {mmd, cov, nna, jsd}}` against the held-out scans
    /// (COV and 1-NNA in %).
    pub metrics: serde_json::Value,
    pub animation: AnimationSummary,
    pub inversion: inversion::InversionSummary,
    pub stages_run: Vec<&'static str>,
    /// Every file of the report, relative to `out`.
    pub files: Vec<String>,
}

#[derive(Debug, Serialize)]
pub struct GanSummary {
    pub maps: usize,
    pub resolution: usize,
    pub steps: u64,
    pub g_loss: f64,
    pub d_loss: f64,
    pub seconds: f64,
}

#[derive(Debug, Serialize)]
pub struct AnimationSummary {
    /// The GAN sample animated (its head is `heads/sample-NNNNN/`).
    pub sample: usize,
    pub frames: usize,
    pub dense_vertices: usize,
    pub seconds: f64,
}

impl crate::cli::Report for DemoSummary {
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
    let out = &args.out;
    let start = std::time::Instant::now();
    // Each stage writes into its own folder, replaced whole on a re-run.
    let mut output = output::DemoOutput::claim(out, args.overwrite)?;
    let data = output.stage("data")?;
    write_dataset(&SynthArgs {
        count: settings.subjects,
        out: data.clone(),
        seed: settings.seed,
        expressions: 1,
        pixel_mm: 1.5,
        noise_mm: 0.2,
        dense_levels: settings.truth_levels(),
        model: ModelArg {
            model: settings.model.clone(),
            coarse: false,
        },
        json: false,
    })
    .context("synthesising the dataset")?;

    let registrations = output.stage("registrations")?;
    let options = RegisterOptions {
        registration: RegistrationConfig {
            stage1: StageConfig {
                iterations: settings.stage1_iterations,
                ..StageConfig::paper_stage1()
            },
            stage2: StageConfig {
                iterations: settings.stage2_iterations,
                ..StageConfig::paper_stage2()
            },
            ..RegistrationConfig::default()
        },
        input_scale: 1.0,
        masks: StageMasks::Regions {
            file: data.join("regions.json"),
            stage1: ["scalp", "backside", "neck"].map(String::from).to_vec(),
            stage2_frozen: [
                "left_ear",
                "right_ear",
                "left_eyeball",
                "right_eyeball",
                "inner_mouth",
            ]
            .map(String::from)
            .to_vec(),
        },
        subdivision: settings.subdivision,
        layout: Some(data.join("template.obj")),
        map_resolution: settings.map_resolution,
        training_size: settings.gan_resolution,
        ..RegisterOptions::default()
    };
    let device = hc_geom::backend::cpu_autodiff();
    let registration =
        register_dataset(&data, &registrations, Shard::ALL, false, &options, &device)?;
    if registration.count("failed") > 0 {
        anyhow::bail!(
            "{} of {} demo scans failed to register (see {})",
            registration.count("failed"),
            registration.scans.len(),
            registrations.join("summary.json").display()
        );
    }

    // The training samples, one folder of maps.
    let maps_dir = output.stage("maps")?;
    for s in &registration.scans {
        let from = registrations
            .join(&s.subject)
            .join(&s.expression)
            .join("training_sample.npy");
        let to = maps_dir.join(format!("{}_{}.npy", s.subject, s.expression));
        let bytes = std::fs::read(&from).with_context(|| format!("reading {}", from.display()))?;
        hc_geom::io::write_atomic(&to, &bytes)?;
    }
    let gan = train_gan(&settings, &maps_dir, &output.stage("gan")?)?;
    let samples = output.stage("samples")?;
    let cpu = hc_geom::backend::device(hc_geom::backend::BackendKind::Cpu)?;
    let (maps, c, r) = generate(&out.join("gan"), settings.samples, 1.0, settings.seed, &cpu)?;
    write_maps(&maps, c, r, &samples)?;

    // Detailed heads on random identities: the GAN's maps, the PCA baseline's maps, and
    // the bare (pre-smoothed) templates of the same identities; then Table 1 against a
    // held-out synthetic set that nothing above has seen.
    let template = HeadTemplate::built_in(&settings.model, settings.subdivision, &cpu)?;
    let ours = template.apply(&maps, c, r, settings.seed, &output.stage("heads")?, &cpu)?;
    let dataset = MapDataset::load(&maps_dir)?;
    let components = dataset.len().saturating_sub(1).clamp(1, 16);
    let pca_maps = pca_maps(&dataset, components, settings.samples, settings.seed)?;
    let pca = template.apply(
        &pca_maps,
        dataset.channels,
        dataset.resolution,
        settings.seed,
        &output.stage("pca_heads")?,
        &cpu,
    )?;
    let animation = animate(
        &settings,
        &template,
        &maps,
        c,
        r,
        output.stage("animation")?,
        &cpu,
    )?;

    let heldout = output.stage("heldout")?;
    write_dataset(&SynthArgs {
        count: settings.subjects.max(2),
        out: heldout.clone(),
        seed: settings.seed.wrapping_add(1000),
        expressions: 1,
        pixel_mm: 1.5,
        noise_mm: 0.2,
        dense_levels: settings.truth_levels(),
        model: ModelArg {
            model: settings.model.clone(),
            coarse: false,
        },
        json: false,
    })
    .context("synthesising the held-out set")?;
    let inversion = inversion::run(
        &output.stage("inversion")?,
        &inversion::InversionOptions {
            root: out,
            run: &out.join("gan"),
            maps: &maps_dir,
            data: &data,
            heldout: &heldout,
            observed_fraction: 0.3,
            map_steps: settings.inversion_steps,
            points_steps: if settings.point_inversion {
                settings.inversion_steps
            } else {
                0
            },
            map_scale: f64::from(hc_optim::detail::DetailConfig::default().working_scale),
            seed: settings.seed,
        },
    )?;
    let eval = heads::evaluate(
        &heldout,
        &ours,
        &pca,
        settings.eval_points,
        &out.join("eval"),
    )?;

    let mut summary = DemoSummary {
        out: out.clone(),
        settings,
        seconds: 0.0,
        registration,
        gan,
        metrics: metrics_json(&eval),
        animation,
        inversion,
        stages_run: vec![
            "synthetic dataset (procedural heads, multi-view scans)",
            "two-stage registration",
            "UV offset maps and training samples",
            "StyleGAN2 training",
            "map sampling",
            "detailed heads on random identities (GAN and PCA maps, template baseline)",
            "animation of a sampled head through an expression sequence",
            "inversion: a UV map seen on 30% of its texels completed",
            "evaluation against held-out scans (MMD, COV, 1-NNA, JSD)",
        ],
        files: Vec::new(),
    };
    if summary.inversion.points.is_some() {
        summary.stages_run.insert(
            summary.stages_run.len() - 1,
            "inversion: the front half of a held-out scan completed to a head",
        );
    }
    summary.seconds = start.elapsed().as_secs_f64();
    summary.files = report::write_index(out, &summary)?;
    let json = serde_json::to_string_pretty(&summary)?;
    hc_geom::io::write_atomic(out.join("summary.json"), json.as_bytes())?;
    crate::cli::Report::print(&summary, args.json)
}

/// Animate sample 0's head (its map, its identity) into the stage folder `dir`.
fn animate(
    settings: &DemoSettings,
    template: &HeadTemplate,
    maps: &[Vec<f64>],
    c: usize,
    r: usize,
    dir: PathBuf,
    device: &burn::tensor::Device,
) -> anyhow::Result<AnimationSummary> {
    let start = std::time::Instant::now();
    let bar = ProgressBar::new(settings.frames as u64).with_style(
        ProgressStyle::with_template("animate {bar:40} {pos}/{len} frames [{elapsed} < {eta}]")
            .map_err(|e| anyhow::anyhow!("progress style: {e}"))?,
    );
    let frames = template.animate(
        &maps[0],
        c,
        r,
        settings.seed,
        0,
        settings.frames,
        2.0,
        ANIMATION_FRAME_SIZE,
        &dir,
        device,
        &mut |t| bar.set_position(t as u64 + 1),
    );
    bar.finish_and_clear();
    let frames = frames.context("animating sample 0")?;
    Ok(AnimationSummary {
        sample: 0,
        frames: frames.len(),
        dense_vertices: frames.first().map_or(0, TriMesh::num_vertices),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Side of each frame of `animation/strip.png`.
pub const ANIMATION_FRAME_SIZE: u32 = 192;

/// A small StyleGAN2 (config F's structure, narrow layers) on the training samples.
fn train_gan(settings: &DemoSettings, maps: &Path, run: &Path) -> anyhow::Result<GanSummary> {
    let data = MapDataset::load(maps).with_context(|| format!("reading {}", maps.display()))?;
    let paper = settings.profile == Profile::Paper;
    let g = GeneratorConfig::new()
        .with_z_dim(if paper { 512 } else { 64 })
        .with_w_dim(if paper { 512 } else { 64 })
        .with_mapping_layers(if paper { 4 } else { 2 })
        .with_resolution(data.resolution)
        .with_channels(data.channels)
        .with_channel_base(if paper { 16384 } else { 512 })
        .with_channel_max(if paper { 512 } else { 64 });
    let config = TrainConfig::for_generator(g)
        .with_batch(if paper { 8 } else { 4 })
        .with_kimg(settings.gan_kimg)
        .with_seed(settings.seed)
        .with_sample_every(0)
        .with_checkpoint_every(u64::MAX); // one checkpoint, at the end
    config.validate()?;
    let bar = ProgressBar::new(config.total_steps()).with_style(
        ProgressStyle::with_template("train {bar:40} {pos}/{len} G {msg} [{elapsed} < {eta}]")
            .map_err(|e| anyhow::anyhow!("progress style: {e}"))?,
    );
    let device = hc_geom::backend::cpu_autodiff();
    let start = std::time::Instant::now();
    let mut last = None;
    let t = train_on(config, &data, run, false, &device, &mut |p: &Progress| {
        bar.set_position(p.stats.step);
        bar.set_message(format!("{:.3} D {:.3}", p.stats.g_loss, p.stats.d_loss));
        last = Some(p.stats);
    })?;
    bar.finish_and_clear();
    let stats = last.unwrap_or_default();
    Ok(GanSummary {
        maps: data.len(),
        resolution: data.resolution,
        steps: t.step,
        g_loss: stats.g_loss,
        d_loss: stats.d_loss,
        seconds: start.elapsed().as_secs_f64(),
    })
}
