//! `headcraft eval`: Table 1 of methods' mesh folders (and of heads sampled from a trained
//! run) against a reference folder, written as tables, figures and the nearest training
//! sample of each generated head.

use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::tensor::Device;
use hc_geom::TriMesh;
use hc_geom::io::write_atomic;
use hc_geom::metrics::MetricOptions;
use hc_geom::subdiv::SubdivisionParams;
use hc_optim::head::HeadModelSpec;
use serde::Serialize;

use super::{
    EvalResult, MeshSet, evaluate_methods, load_mesh_folder, nearest_training_samples, pair_figure,
    write_tables,
};
use crate::pipeline::OptionOutOfRange;
use crate::pipeline::baseline::pca_maps;
use crate::pipeline::heads::HeadTemplate;
use crate::pipeline::output::NewOutput;

/// Methods sampled from a trained run: `ours` (its maps on random identities of `model`),
/// `pca` (with `pca_maps`: the PCA baseline of those training maps on the same
/// identities) and `template` (the bare pre-smoothed heads of the same identities).
#[derive(Clone, Debug)]
pub struct RunMethods {
    pub run: PathBuf,
    /// The run's training maps, for the PCA baseline.
    pub pca_maps: Option<PathBuf>,
    /// Truncation ψ of the sampled latents (finite).
    pub truncation: f64,
    /// The head model the samples are put on.
    pub model: HeadModelSpec,
    /// Uniform Butterfly levels instead of HeadCraft's adaptive subdivision.
    pub dense_levels: Option<u32>,
}

/// What `eval` scores.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    /// Reference meshes: a folder of `.obj`/`.ply`, or an NPHM layout.
    pub real: PathBuf,
    /// Methods' mesh folders by name.
    pub methods: Vec<(String, PathBuf)>,
    /// Methods sampled from a run (before `methods` in the table); their heads are kept in
    /// `out/heads/`.
    pub run: Option<RunMethods>,
    /// Training meshes: each head of the first method beside its nearest one.
    pub train: Option<PathBuf>,
    /// Meshes per set (≥ 1; the first N by name; a run's heads: 16 by default).
    pub count: Option<usize>,
    /// Output folder (new or empty; staged, then renamed into place).
    pub out: PathBuf,
    /// Points per cloud (1–10⁶), seed (also of the run's samples), normalisation, JSD grid
    /// (1–4096).
    pub metrics: MetricOptions,
    /// The mesh file of each scan folder when a folder is an NPHM layout.
    pub layout_file: String,
}

impl EvalOptions {
    /// Every number within its range.
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        if self.count == Some(0) {
            return OptionOutOfRange::err("count", "at least 1", 0);
        }
        let points = self.metrics.points;
        if points == 0 || points > 1_000_000 {
            return OptionOutOfRange::err("points", "in 1..=1000000", points);
        }
        let jsd = self.metrics.jsd_resolution;
        if !(1..=4096).contains(&jsd) {
            return OptionOutOfRange::err("jsd_resolution", "in 1..=4096", jsd);
        }
        if let Some(r) = &self.run
            && !r.truncation.is_finite()
        {
            return OptionOutOfRange::err("truncation", "finite", r.truncation);
        }
        Ok(())
    }
}

/// What `eval` reports: the output folder and everything [`evaluate_methods`] computed.
#[derive(Debug, Serialize)]
pub struct EvalSummary {
    pub out: PathBuf,
    #[serde(flatten)]
    pub result: EvalResult,
}

/// Score `options` on `device` (the run's sampling): every input is read before anything
/// is written; the tables, figures and heads are staged and renamed onto `options.out`.
pub fn evaluate(options: &EvalOptions, device: &Device) -> anyhow::Result<EvalSummary> {
    options.validate()?;
    NewOutput::check(&options.out)?;
    let count = options.count;
    let real = load_mesh_folder(&options.real, &options.layout_file)?
        .take(count, &options.real.display().to_string())?;
    let mut methods: Vec<(String, MeshSet)> = Vec::new();
    for (name, dir) in &options.methods {
        let set = load_mesh_folder(dir, &options.layout_file)?
            .take(count, &format!("method {name} ({})", dir.display()))?;
        methods.push((name.clone(), set));
    }
    let train = match &options.train {
        Some(dir) => Some(load_mesh_folder(dir, &options.layout_file)?),
        None => None,
    };
    NewOutput::write_with(&options.out, |claimed| {
        let dir = claimed.staging();
        let mut pairs: Vec<(String, Vec<TriMesh>)> = match &options.run {
            Some(run) => sample_run(run, options, &dir.join("heads"), device)?,
            None => Vec::new(),
        };
        pairs.extend(methods.iter().map(|(n, s)| (n.clone(), s.meshes.clone())));
        let result = evaluate_methods(&real.meshes, &pairs, options.metrics)?;
        write_tables(dir, &result)?;
        if let Some(train) = &train {
            let names: Vec<String> = match methods.iter().find(|(name, _)| *name == pairs[0].0) {
                Some((_, set)) => set.names.clone(),
                None => (0..pairs[0].1.len())
                    .map(|i| format!("{}/sample-{i:05}", pairs[0].0))
                    .collect(),
            };
            write_nearest_training(dir, &pairs[0], &names, train, &options.metrics)?;
        }
        Ok(EvalSummary {
            out: options.out.clone(),
            result,
        })
    })
}

/// The methods of `run`, their heads written to `heads`.
fn sample_run(
    run: &RunMethods,
    options: &EvalOptions,
    heads: &Path,
    device: &Device,
) -> anyhow::Result<Vec<(String, Vec<TriMesh>)>> {
    let seed = options.metrics.seed;
    let subdivision = match run.dense_levels {
        Some(levels) => SubdivisionParams::Uniform { levels },
        None => SubdivisionParams::HEADCRAFT,
    };
    let template = HeadTemplate::built_in(&run.model, subdivision, device)?;
    let count = options.count.unwrap_or(16);
    let (maps, c, r) = hc_gan::train::generate(&run.run, count, run.truncation, seed, device)
        .with_context(|| format!("generating from the run {}", run.run.display()))?;
    let ours = template.apply(&maps, c, r, seed, &heads.join("ours"), device)?;
    let mut out = vec![("ours".to_string(), ours.detailed)];
    if let Some(dir) = &run.pca_maps {
        let data = hc_gan::dataset::MapDataset::load(dir)
            .with_context(|| format!("reading the PCA training maps in {}", dir.display()))?;
        let components = data.len().saturating_sub(1).clamp(1, 32);
        let maps = pca_maps(&data, components, count, seed)?;
        let pca = template.apply(
            &maps,
            data.channels,
            data.resolution,
            seed,
            &heads.join("pca"),
            device,
        )?;
        out.push(("pca".to_string(), pca.detailed));
    }
    out.push(("template".to_string(), ours.templates));
    Ok(out)
}

/// `nearest_training.png` (the first four heads of `method` beside their nearest training
/// meshes) and `nearest_training.json` (every head's) into `dir`.
fn write_nearest_training(
    dir: &Path,
    (name, generated): &(String, Vec<TriMesh>),
    names: &[String],
    train: &MeshSet,
    metrics: &MetricOptions,
) -> anyhow::Result<()> {
    let shown = generated.len().min(4);
    let nearest = nearest_training_samples(generated, &train.meshes, metrics.points, metrics.seed)?;
    let figure_pairs: Vec<_> = (0..shown)
        .map(|i| (&generated[i], &train.meshes[nearest[i].0]))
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
                "generated": names[i],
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
    Ok(())
}
