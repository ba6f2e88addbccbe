//! `headcraft eval`: Table-1 metrics of methods' meshes against a reference set, and
//! `headcraft baseline`: the template-only and PCA baselines.

use std::path::{Path, PathBuf};

use super::model_arg::ModelArg;
use anyhow::{Context, bail};
use clap::{Args, Subcommand, ValueEnum};
use hc_geom::io::write_atomic;
use hc_geom::metrics::{CloudNormalization, MetricOptions};
use ndarray::{ArrayD, IxDyn};
use serde::Serialize;

use super::device::DeviceArg;
use super::Report;
use crate::pipeline::baseline::{displace_heads, pca_maps, pca_vertex_offsets, template_heads};
use crate::pipeline::eval::{
    EvalResult, MeshSet, evaluate_methods, load_mesh_folder, nearest_training_samples, pair_figure,
    write_tables,
};
use crate::pipeline::heads::HeadTemplate;
use hc_geom::subdiv::SubdivisionParams;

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

#[derive(Debug, Serialize)]
pub struct EvalSummary {
    pub out: PathBuf,
    #[serde(flatten)]
    pub result: EvalResult,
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

/// The folder `out` must not exist or be empty; returns a hidden sibling staging folder.
pub(crate) fn staging_for(out: &Path) -> anyhow::Result<PathBuf> {
    if out.exists() {
        let empty = std::fs::read_dir(out)
            .with_context(|| format!("reading {}", out.display()))?
            .next()
            .is_none();
        if !empty {
            bail!("{} exists and is not empty", out.display());
        }
    }
    let name = out
        .file_name()
        .with_context(|| format!("{} is not a folder path", out.display()))?;
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok(parent.join(format!(
        ".{}.partial{}",
        name.to_string_lossy(),
        std::process::id()
    )))
}

/// Run `write` into a staging folder, then rename it to `out`: a failure leaves nothing.
pub(crate) fn staged<T>(
    out: &Path,
    write: impl FnOnce(&Path) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let staging = staging_for(out)?;
    let result = std::fs::create_dir_all(&staging)
        .with_context(|| format!("creating {}", staging.display()))
        .and_then(|_| write(&staging));
    match result {
        Ok(v) => {
            if out.exists() {
                std::fs::remove_dir(out)
                    .with_context(|| format!("replacing the empty {}", out.display()))?;
            }
            std::fs::rename(&staging, out)
                .with_context(|| format!("moving the results to {}", out.display()))?;
            Ok(v)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&staging);
            Err(e)
        }
    }
}

/// The `--run` methods: `ours` (the run's maps on random identities), `pca` (with
/// `--pca-maps`) and `template` (the bare heads of the same identities), written to `heads`.
fn run_methods(
    args: &EvalArgs,
    run: &Path,
    heads: &Path,
) -> anyhow::Result<Vec<(String, Vec<hc_geom::TriMesh>)>> {
    if !args.truncation.is_finite() {
        bail!("--truncation must be finite, got {}", args.truncation);
    }
    let opened = args.device.open()?;
    let device = opened.device.clone();
    let subdivision = match args.dense_levels {
        Some(levels) => SubdivisionParams::Uniform { levels },
        None => SubdivisionParams::HEADCRAFT,
    };
    let template = HeadTemplate::built_in(&args.model.spec(), subdivision, &device)?;
    let count = args.count.unwrap_or(16);
    let (maps, c, r) = hc_gan::train::generate(run, count, args.truncation, args.seed, &device)
        .with_context(|| format!("generating from the run {}", run.display()))?;
    let ours = template.apply(&maps, c, r, args.seed, &heads.join("ours"), &device)?;
    let mut out = vec![("ours".to_string(), ours.detailed)];
    if let Some(dir) = &args.pca_maps {
        let data = hc_gan::dataset::MapDataset::load(dir)
            .with_context(|| format!("reading the PCA training maps in {}", dir.display()))?;
        let components = data.len().saturating_sub(1).clamp(1, 32);
        let maps = pca_maps(&data, components, count, args.seed)?;
        let pca = template.apply(
            &maps,
            data.channels,
            data.resolution,
            args.seed,
            &heads.join("pca"),
            &device,
        )?;
        out.push(("pca".to_string(), pca.detailed));
    }
    out.push(("template".to_string(), ours.templates));
    Ok(out)
}

pub fn run(args: &EvalArgs) -> anyhow::Result<()> {
    if args.count == Some(0) {
        bail!("--count must be at least 1");
    }
    if args.points == 0 || args.points > 1_000_000 {
        bail!("--points must be in 1..=1000000, got {}", args.points);
    }
    if !(1..=4096).contains(&args.jsd_resolution) {
        bail!(
            "--jsd-resolution must be in 1..=4096, got {}",
            args.jsd_resolution
        );
    }
    let specs = args
        .methods
        .iter()
        .map(|s| parse_method(s))
        .collect::<anyhow::Result<Vec<_>>>()?;
    staging_for(&args.out)?;
    let real = load_mesh_folder(&args.real, &args.layout_file)?.take(args.count, "--real")?;
    let mut methods: Vec<(String, MeshSet)> = Vec::new();
    for (name, dir) in specs {
        let set = load_mesh_folder(&dir, &args.layout_file)?
            .take(args.count, &format!("--method {name}"))?;
        methods.push((name, set));
    }
    let train = match &args.train {
        Some(dir) => Some(load_mesh_folder(dir, &args.layout_file)?),
        None => None,
    };
    let options = MetricOptions {
        points: args.points,
        seed: args.seed,
        normalization: args.normalization.into(),
        jsd_resolution: args.jsd_resolution,
    };
    let summary = staged(&args.out, |dir| {
        let mut pairs: Vec<(String, Vec<hc_geom::TriMesh>)> = match &args.run {
            Some(run) => run_methods(args, run, &dir.join("heads"))?,
            None => Vec::new(),
        };
        pairs.extend(methods.iter().map(|(n, s)| (n.clone(), s.meshes.clone())));
        let names: Vec<Vec<String>> = pairs
            .iter()
            .map(|(n, m)| match methods.iter().find(|(name, _)| name == n) {
                Some((_, set)) => set.names.clone(),
                None => (0..m.len()).map(|i| format!("{n}/sample-{i:05}")).collect(),
            })
            .collect();
        let result = evaluate_methods(&real.meshes, &pairs, options)?;
        write_tables(dir, &result)?;
        if let Some(train) = &train {
            let ((name, first), first_names) = (&pairs[0], &names[0]);
            let shown = first.len().min(4);
            let nearest = nearest_training_samples(first, &train.meshes, args.points, args.seed)?;
            let figure_pairs: Vec<_> = (0..shown)
                .map(|i| (&first[i], &train.meshes[nearest[i].0]))
                .collect();
            hc_geom::io::write_png(
                dir.join("nearest_training.png"),
                &pair_figure(&figure_pairs, 160)?,
            )?;
            let listing: Vec<_> = nearest
                .iter()
                .enumerate()
                .map(|(i, (j, d))| {
                    serde_json::json!({
                        "generated": first_names[i],
                        "nearest_training": train.names[*j],
                        "chamfer_m2": d,
                    })
                })
                .collect();
            let json = serde_json::json!({ "method": name, "pairs": listing });
            write_atomic(
                dir.join("nearest_training.json"),
                serde_json::to_string_pretty(&json)?.as_bytes(),
            )?;
        }
        Ok(EvalSummary {
            out: args.out.clone(),
            result: result.clone(),
        })
    })?;
    summary.print_on(args.json, &opened)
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

#[derive(Debug, Serialize)]
pub struct BaselineSummary {
    pub out: PathBuf,
    pub kind: &'static str,
    pub files: Vec<String>,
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
    match cmd {
        BaselineCommand::PcaHeads(args) => pca_heads(&args),
        BaselineCommand::Template(args) => {
            if args.count == 0 || args.dense_levels > 3 {
                bail!("--count must be at least 1 and --dense-levels 0..=3");
            }
            staging_for(&args.out)?;
            let opened = args.device.open()?;
            let device = opened.device.clone();
            let model = args.model.load(&device)?;
            let heads = template_heads(&model, args.count, args.seed, args.dense_levels, &device)?;
            let summary = write_heads(&args.out, "template", "template", &heads)?;
            summary.print_on(args.json, &opened)
        }
        BaselineCommand::Pca(args) => {
            if args.count == 0 || args.components == 0 {
                bail!("--count and --components must be at least 1");
            }
            staging_for(&args.out)?;
            let dataset = hc_gan::dataset::MapDataset::load(&args.maps)?;
            let maps = pca_maps(&dataset, args.components, args.count, args.seed)?;
            let (c, r) = (dataset.channels, dataset.resolution);
            let summary = staged(&args.out, |dir| {
                let mut files = Vec::new();
                for (i, m) in maps.iter().enumerate() {
                    let name = format!("pca_{i:03}.npy");
                    let values: Vec<f32> = m.iter().map(|v| *v as f32).collect();
                    let array = ArrayD::from_shape_vec(IxDyn(&[c, r, r]), values)?;
                    hc_geom::io::write_npy(dir.join(&name), &array)?;
                    files.push(name);
                }
                Ok(BaselineSummary {
                    out: args.out.clone(),
                    kind: "pca",
                    files,
                })
            })?;
            summary.print(args.json)
        }
    }
}

fn write_heads(
    out: &Path,
    prefix: &str,
    kind: &'static str,
    heads: &[hc_geom::TriMesh],
) -> anyhow::Result<BaselineSummary> {
    staged(out, |dir| {
        let mut files = Vec::new();
        for (i, h) in heads.iter().enumerate() {
            let name = format!("{prefix}_{i:03}.obj");
            hc_geom::io::write_obj(dir.join(&name), h)?;
            files.push(name);
        }
        Ok(BaselineSummary {
            out: out.to_path_buf(),
            kind,
            files,
        })
    })
}

fn pca_heads(args: &PcaHeadsArgs) -> anyhow::Result<()> {
    if args.count == 0 || args.components == 0 || args.dense_levels > 3 {
        bail!("--count and --components must be at least 1 and --dense-levels 0..=3");
    }
    staging_for(&args.out)?;
    let scans = crate::pipeline::dataset::discover_scans(&args.data)?;
    let mut training = Vec::new();
    for scan in &scans {
        let path = scan.dir.join(&args.offsets_file);
        if !path.is_file() {
            continue;
        }
        let a = hc_geom::io::read_npy_f32(&path)?;
        if a.ndim() != 2 || a.shape()[1] != 3 {
            bail!(
                "{}: expected [V, 3] offsets, got {:?}",
                path.display(),
                a.shape()
            );
        }
        let v: Vec<f32> = a.iter().copied().collect();
        training.push(
            v.chunks_exact(3)
                .map(|c| glam::Vec3::new(c[0], c[1], c[2]))
                .collect::<Vec<_>>(),
        );
    }
    if training.len() < 2 {
        bail!(
            "{}: {} scan folders hold {}; the PCA needs at least 2",
            args.data.display(),
            training.len(),
            args.offsets_file
        );
    }
    let opened = args.device.open()?;
    let device = opened.device.clone();
    let model = args.model.load(&device)?;
    let heads = template_heads(&model, args.count, args.seed, args.dense_levels, &device)?;
    let offsets = pca_vertex_offsets(&training, args.components, args.count, args.seed)?;
    let heads = displace_heads(&heads, &offsets).with_context(|| {
        format!(
            "{} against --dense-levels {}",
            args.offsets_file, args.dense_levels
        )
    })?;
    write_heads(&args.out, "pca", "pca-heads", &heads)?.print_on(args.json, &opened)
}
