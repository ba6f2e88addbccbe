//! `headcraft eval`: Table-1 metrics of methods' meshes against a reference set, and
//! `headcraft baseline`: the template-only and PCA baselines. The flags become
//! [`EvalOptions`] and the baselines' options; [`crate::pipeline::eval`] and
//! [`crate::pipeline::baseline`] do the work.

use std::path::PathBuf;

use super::model_arg::ModelArg;
use anyhow::bail;
use clap::{Args, Subcommand, ValueEnum};
use hc_geom::metrics::{CloudNormalization, MetricOptions};

use super::Report;
use super::device::DeviceArg;
use super::out_of_range;
use crate::pipeline::baseline::{
    BaselineHeads, BaselineSummary, PcaHeadsOptions, PcaMapsOptions, TemplateBaselineOptions,
    pca_head_baseline, pca_map_baseline, template_baseline,
};
use crate::pipeline::eval::{EvalOptions, EvalSummary, RunMethods, evaluate};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum CloudNormalizationArg {
    /// One similarity for all clouds: the reference set's unit sphere.
    Reference,
    /// Clouds as given, in the shared FLAME-metre frame.
    Metres,
    /// Each cloud in its own unit sphere (shape only).
    PerCloud,
}

impl From<CloudNormalizationArg> for CloudNormalization {
    fn from(n: CloudNormalizationArg) -> Self {
        match n {
            CloudNormalizationArg::Reference => CloudNormalization::Reference,
            CloudNormalizationArg::Metres => CloudNormalization::Metres,
            CloudNormalizationArg::PerCloud => CloudNormalization::PerCloud,
        }
    }
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    /// Reference meshes (held-out real scans): a folder of .obj/.ply, or an NPHM layout
    /// (`<subject>/<expression>/<--layout-file>`).
    #[arg(long)]
    pub real: PathBuf,
    /// A method's meshes as NAME=DIR (repeat: ours=DIR, pca=DIR, template=DIR).
    #[arg(
        long = "method",
        value_name = "NAME=DIR",
        required_unless_present = "run"
    )]
    pub methods: Vec<String>,
    /// A `headcraft train` run: `--count` maps (16 by default) are sampled from it and put
    /// on random identities of the head model (`ours`); the bare pre-smoothed heads of
    /// the same identities are `template`, and with `--pca-maps` the PCA baseline's maps on
    /// them are `pca`. The heads are kept in `OUT/heads/`.
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// The run's training maps, for the PCA baseline (with `--run`).
    #[arg(long, requires = "run")]
    pub pca_maps: Option<PathBuf>,
    /// With `--run`: truncation ψ of the sampled latents.
    #[arg(long, default_value_t = 1.0)]
    pub truncation: f64,
    /// With `--run`: the head model the samples are put on (the one `synth` scanned).
    #[command(flatten)]
    pub model: ModelArg,
    /// With `--run`: uniform Butterfly levels instead of HeadCraft's adaptive subdivision.
    #[arg(long)]
    pub dense_levels: Option<u32>,
    /// Training meshes: draws each generated head of the first method beside its nearest
    /// training sample (`nearest_training.png`, memorisation check).
    #[arg(long)]
    pub train: Option<PathBuf>,
    /// Meshes per set (the first N by name); all by default.
    #[arg(long)]
    pub count: Option<usize>,
    /// Output folder (must not exist or be empty).
    #[arg(long)]
    pub out: PathBuf,
    /// Points sampled per mesh.
    #[arg(long, default_value_t = 10_000)]
    pub points: usize,
    /// Seed of the surface sampling.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Frame the clouds are compared in.
    #[arg(long, value_enum, default_value = "reference")]
    pub normalization: CloudNormalizationArg,
    /// Voxels per side of the JSD occupancy grid (sparse).
    #[arg(long, default_value_t = 512)]
    pub jsd_resolution: u32,
    /// The mesh file of each scan folder when a folder is an NPHM layout.
    #[arg(long, default_value = "scan.ply")]
    pub layout_file: String,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

impl Report for EvalSummary {
    fn text(&self) -> String {
        let mut s = format!(
            "{} methods against {} reference meshes, written to {}",
            self.result.rows.len(),
            self.result.reference_count,
            self.out.display()
        );
        for r in &self.result.rows {
            let m = &r.metrics;
            s += &format!(
                "\n  {:<12} MMD {:.4e}  COV {:5.1} %  1-NNA {:5.1} %  JSD {:.4}",
                r.method,
                m.mmd,
                100.0 * m.cov,
                100.0 * m.nna,
                m.jsd
            );
        }
        s
    }
}

fn parse_method(spec: &str) -> anyhow::Result<(String, PathBuf)> {
    match spec.split_once('=') {
        Some((name, dir)) if !name.is_empty() && !dir.is_empty() => {
            if !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
            {
                bail!("--method {spec}: the name may hold letters, digits, '-' and '_' only");
            }
            Ok((name.to_string(), PathBuf::from(dir)))
        }
        _ => bail!("--method {spec}: expected NAME=DIR"),
    }
}

impl EvalArgs {
    /// The pipeline's options; a bad value is an error naming its flag.
    pub fn options(&self) -> anyhow::Result<EvalOptions> {
        let methods = self
            .methods
            .iter()
            .map(|s| parse_method(s))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let options = EvalOptions {
            real: self.real.clone(),
            methods,
            run: self.run.as_ref().map(|run| RunMethods {
                run: run.clone(),
                pca_maps: self.pca_maps.clone(),
                truncation: self.truncation,
                model: self.model.spec(),
                dense_levels: self.dense_levels,
            }),
            train: self.train.clone(),
            count: self.count,
            out: self.out.clone(),
            metrics: MetricOptions {
                points: self.points,
                seed: self.seed,
                normalization: self.normalization.into(),
                jsd_resolution: self.jsd_resolution,
            },
            layout_file: self.layout_file.clone(),
        };
        options.validate().map_err(|e| out_of_range(&e, &[]))?;
        Ok(options)
    }
}

pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let opened = args.device.open()?;
    let device = opened.device.clone();
    evaluate(&options, &device)?.print_on(args.json, &opened)
}

#[derive(Debug, Subcommand)]
pub enum BaselineCommand {
    /// Neutral template heads of random identities, subdivided, no displacement.
    Template(TemplateArgs),
    /// UV maps sampled from a PCA of a folder of training maps.
    Pca(PcaArgs),
    /// Template heads displaced by offsets sampled from a PCA of a dataset's per-vertex
    /// offsets (e.g. synth's gt_displacement.npy): PCA baseline meshes without UV sampling.
    PcaHeads(PcaHeadsArgs),
}

#[derive(Debug, Args)]
pub struct PcaHeadsArgs {
    /// Training dataset in the NPHM layout, one `--offsets-file` `[V, 3]` per scan folder.
    #[arg(long)]
    pub data: PathBuf,
    /// The per-vertex offsets file of each scan folder (dense template topology).
    #[arg(long, default_value = "gt_displacement.npy")]
    pub offsets_file: String,
    /// Number of heads.
    #[arg(long)]
    pub count: usize,
    /// Output folder (must not exist or be empty): `pca_000.obj`, …
    #[arg(long)]
    pub out: PathBuf,
    /// Identity and sampling seed (identities as `baseline template --seed`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Principal components kept.
    #[arg(long, default_value_t = 32)]
    pub components: usize,
    /// Butterfly levels of the dense template the offsets live on.
    #[arg(long, default_value_t = 2)]
    pub dense_levels: u32,
    #[command(flatten)]
    pub model: ModelArg,
    #[command(flatten)]
    pub device: DeviceArg,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct TemplateArgs {
    /// Number of heads.
    #[arg(long)]
    pub count: usize,
    /// Output folder (must not exist or be empty): `template_000.obj`, …
    #[arg(long)]
    pub out: PathBuf,
    /// Identity seed (identity i uses the seed `headcraft synth` gives subject i).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Butterfly levels (the detailed heads' density; `synth` defaults to 2).
    #[arg(long, default_value_t = 2)]
    pub dense_levels: u32,
    #[command(flatten)]
    pub model: ModelArg,
    #[command(flatten)]
    pub device: DeviceArg,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct PcaArgs {
    /// Training maps (.npy / 16-bit .png, as `headcraft train --data` reads them).
    #[arg(long)]
    pub maps: PathBuf,
    /// Number of maps.
    #[arg(long)]
    pub count: usize,
    /// Output folder (must not exist or be empty): `pca_000.npy`, … (`[C, R, R]` f32).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Principal components kept (at most the number of maps).
    #[arg(long, default_value_t = 32)]
    pub components: usize,
    #[arg(long)]
    pub json: bool,
}

impl Report for BaselineSummary {
    fn text(&self) -> String {
        format!(
            "{} {} baseline samples written to {}",
            self.files.len(),
            self.kind,
            self.out.display()
        )
    }
}

pub fn baseline(cmd: BaselineCommand) -> anyhow::Result<()> {
    let range = |e| out_of_range(&e, &[]);
    match cmd {
        BaselineCommand::Template(args) => {
            let options = TemplateBaselineOptions {
                heads: BaselineHeads {
                    count: args.count,
                    seed: args.seed,
                    dense_levels: args.dense_levels,
                    model: args.model.spec(),
                },
                out: args.out.clone(),
            };
            options.validate().map_err(range)?;
            let opened = args.device.open()?;
            let device = opened.device.clone();
            template_baseline(&options, &device)?.print_on(args.json, &opened)
        }
        BaselineCommand::Pca(args) => {
            let options = PcaMapsOptions {
                maps: args.maps.clone(),
                count: args.count,
                out: args.out.clone(),
                seed: args.seed,
                components: args.components,
            };
            options.validate().map_err(range)?;
            pca_map_baseline(&options)?.print(args.json)
        }
        BaselineCommand::PcaHeads(args) => {
            let options = PcaHeadsOptions {
                data: args.data.clone(),
                offsets_file: args.offsets_file.clone(),
                heads: BaselineHeads {
                    count: args.count,
                    seed: args.seed,
                    dense_levels: args.dense_levels,
                    model: args.model.spec(),
                },
                out: args.out.clone(),
                components: args.components,
            };
            options.validate().map_err(range)?;
            let opened = args.device.open()?;
            let device = opened.device.clone();
            pca_head_baseline(&options, &device)?.print_on(args.json, &opened)
        }
    }
}
