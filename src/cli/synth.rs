//! `headcraft synth`: a synthetic dataset in the NPHM layout, with ground truth.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;
use hc_optim::head::{HeadModel, HeadModelSpec};
use hc_optim::synth::{
    DetailSpec, HairStyle, ParamValues, ScannerConfig, SubjectSpec, SynthConfig, Synthesizer,
    random_expression, random_identity,
};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::Report;
use super::model_arg::ModelArg;

#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Number of subjects.
    #[arg(long)]
    pub count: usize,
    /// Output folder (must not exist or be empty): `<out>/<subject>/<expression>/`, plus
    /// `template.obj`, `regions.json` and `dataset.json` at its root.
    #[arg(long)]
    pub out: PathBuf,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Scans per subject: a neutral one, then random expressions.
    #[arg(long, default_value_t = 2)]
    pub expressions: usize,
    /// Pixel pitch of the virtual scanner's range cameras, millimetres.
    #[arg(long, default_value_t = 1.5)]
    pub pixel_mm: f32,
    /// Depth noise (standard deviation), millimetres.
    #[arg(long, default_value_t = 0.2)]
    pub noise_mm: f32,
    /// Butterfly levels from the coarse head to the dense ground truth (0–3).
    #[arg(long, default_value_t = 2)]
    pub dense_levels: u32,
    #[command(flatten)]
    pub model: ModelArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// What `synth` reports (and writes as `dataset.json`).
#[derive(Debug, Serialize)]
pub struct SynthSummary {
    pub out: PathBuf,
    pub subjects: usize,
    pub scans: usize,
    pub model: HeadModelSpec,
    pub config: SynthConfig,
    pub seed: u64,
    /// `<subject>/<expression>` of every scan.
    pub samples: Vec<String>,
    pub mean_scan_vertices: f64,
}

impl Report for SynthSummary {
    fn text(&self) -> String {
        format!(
            "{} scans of {} subjects written to {} (mean {:.0} scan vertices)",
            self.scans,
            self.subjects,
            self.out.display(),
            self.mean_scan_vertices
        )
    }
}

fn check(args: &SynthArgs) -> anyhow::Result<()> {
    if args.count == 0 || args.expressions == 0 {
        bail!("--count and --expressions must be at least 1");
    }
    if !(args.pixel_mm.is_finite() && (0.2..=20.0).contains(&args.pixel_mm)) {
        bail!("--pixel-mm must be in 0.2..=20, got {}", args.pixel_mm);
    }
    if !(args.noise_mm.is_finite() && (0.0..=10.0).contains(&args.noise_mm)) {
        bail!("--noise-mm must be in 0..=10, got {}", args.noise_mm);
    }
    if args.dense_levels > 3 {
        bail!("--dense-levels must be 0..=3, got {}", args.dense_levels);
    }
    if args.out.exists() {
        let empty = std::fs::read_dir(&args.out)
            .with_context(|| format!("reading {}", args.out.display()))?
            .next()
            .is_none();
        if !empty {
            bail!("{} exists and is not empty", args.out.display());
        }
    }
    Ok(())
}

pub fn run(args: &SynthArgs) -> anyhow::Result<()> {
    write_dataset(args)?.print(args.json)
}

/// Check `args`, write the dataset into a sibling staging folder and rename it into
/// place: a failure leaves no partial dataset behind.
pub fn write_dataset(args: &SynthArgs) -> anyhow::Result<SynthSummary> {
    check(args)?;
    let name = args
        .out
        .file_name()
        .with_context(|| format!("{} is not a folder path", args.out.display()))?;
    let parent = match args.out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let staging = parent.join(format!(
        ".{}.partial{}",
        name.to_string_lossy(),
        std::process::id()
    ));
    match generate(args, &staging) {
        Ok(summary) => {
            if args.out.exists() {
                std::fs::remove_dir(&args.out)
                    .with_context(|| format!("replacing the empty {}", args.out.display()))?;
            }
            std::fs::rename(&staging, &args.out)
                .with_context(|| format!("moving the dataset to {}", args.out.display()))?;
            Ok(summary)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            Err(e)
        }
    }
}

fn generate(args: &SynthArgs, root: &Path) -> anyhow::Result<SynthSummary> {
    let device = hc_geom::backend::device(hc_geom::backend::BackendKind::Cpu)?;
    let spec = args.model.spec();
    let model = args.model.load(&device)?;
    let config = SynthConfig {
        dense_levels: args.dense_levels,
        scanner: ScannerConfig {
            pixel: args.pixel_mm * 1e-3,
            noise_std: args.noise_mm * 1e-3,
            ..Default::default()
        },
        ..Default::default()
    };
    let synth = Synthesizer::new(&model, &device, config.clone())?;
    // The head's topology for later stages: the template with its UV layout, and its
    // FLAME-named regions (`headcraft register --regions DIR/regions.json`).
    hc_geom::io::write_obj(root.join("template.obj"), &model.template().mesh)?;
    model
        .template()
        .regions
        .save_json(root.join("regions.json"))?;
    let dims = model.dims();
    let prior = model.prior();
    let total = args.count * args.expressions;
    let bar = ProgressBar::new(total as u64).with_style(
        ProgressStyle::with_template("synth {bar:40} {pos}/{len} {msg} [{elapsed}]")
            .map_err(|e| anyhow::anyhow!("progress style: {e}"))?,
    );
    let mut samples = Vec::with_capacity(total);
    let mut vertices = 0usize;
    for s in 0..args.count {
        let subject = format!("subject_{s:03}");
        let subject_seed = args.seed.wrapping_mul(1_000_003).wrapping_add(s as u64);
        let shape = random_identity(dims, &prior, subject_seed);
        let detail = DetailSpec {
            hair: HairStyle::ALL[s % HairStyle::ALL.len()],
            beard: if s % 3 == 1 { 1.0 } else { 0.0 },
            fine_detail: 1.0,
            seed: subject_seed,
        };
        for e in 0..args.expressions {
            let expression = if e == 0 {
                "neutral".to_string()
            } else {
                format!("expression_{e:02}")
            };
            bar.set_message(format!("{subject}/{expression}"));
            let scan_seed = subject_seed.wrapping_mul(31).wrapping_add(e as u64);
            let (psi, pose, translation) = random_expression(dims, &prior, scan_seed, e == 0);
            let spec = SubjectSpec {
                params: ParamValues {
                    shape: shape.clone(),
                    expression: psi,
                    pose,
                    translation,
                },
                detail,
            };
            let sample = synth.synthesize(&spec, scan_seed)?;
            vertices += sample.scan.mesh.num_vertices();
            sample.write(
                &root.join(&subject).join(&expression),
                &subject,
                &expression,
                &config,
            )?;
            samples.push(format!("{subject}/{expression}"));
            bar.inc(1);
        }
    }
    bar.finish_and_clear();
    let summary = SynthSummary {
        out: args.out.clone(),
        subjects: args.count,
        scans: total,
        model: spec,
        config,
        seed: args.seed,
        samples,
        mean_scan_vertices: vertices as f64 / total as f64,
    };
    let json = serde_json::to_string_pretty(&summary)?;
    hc_geom::io::write_atomic(root.join("dataset.json"), json.as_bytes())?;
    Ok(summary)
}
