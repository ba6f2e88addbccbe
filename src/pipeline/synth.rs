//! A synthetic dataset in the NPHM layout, with ground truth: the work of `headcraft synth`
//! and of the demo's data stages.

use std::path::{Path, PathBuf};

use anyhow::Context;
use burn::tensor::Device;
use hc_geom::TriMesh;
use hc_optim::head::{AnyHeadModel, HeadModel, HeadModelSpec};
use hc_optim::synth::{
    DetailSpec, HairStyle, ParamValues, ScannerConfig, SubjectSpec, SynthConfig, Synthesizer,
    SyntheticScan, random_expression, random_identity,
};
use serde::Serialize;

use super::OptionOutOfRange;
use super::fit::{FitOptions, fit_scan, write_fitted_head};
use super::output::NewOutput;
use super::progress::{ProgressSink, Quiet};

/// What to synthesise.
#[derive(Clone, Debug)]
pub struct SynthOptions {
    /// Number of subjects (≥ 1).
    pub count: usize,
    /// Output folder (new or empty): `<out>/<subject>/<expression>/`, plus `template.obj`,
    /// `regions.json` and `dataset.json` at its root.
    pub out: PathBuf,
    /// Seed of every random choice.
    pub seed: u64,
    /// Scans per subject (≥ 1): a neutral one, then random expressions.
    pub expressions: usize,
    /// Pixel pitch of the virtual scanner's range cameras, millimetres (0.2–20).
    pub pixel_mm: f32,
    /// Depth noise (standard deviation), millimetres (0–10).
    pub noise_mm: f32,
    /// Butterfly levels from the coarse head to the dense ground truth (0–3).
    pub dense_levels: u32,
    pub model: HeadModelSpec,
    /// Where each scan's `flame.ply` (the coarse head registration starts from) comes from.
    pub coarse: CoarseHeads,
}

/// The coarse head a synthetic scan ships with as `flame.ply`. The true one is always
/// written as `gt_flame.ply`, for evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoarseHeads {
    /// The model fitted to the scan and its noisy landmarks (`fit`'s defaults with
    /// `iterations` surface iterations), as a real dataset's FLAME fits are made.
    Fitted { iterations: usize },
    /// The ground truth itself: an oracle, for ablations only.
    Truth,
    /// No `flame.ply`: a set that serves only as an evaluation reference (its ground truth),
    /// never registered, so no fit is spent on it (see [`add_coarse_head`] to ready one scan).
    Omitted,
}

impl CoarseHeads {
    /// `fit`'s default schedule.
    pub const FITTED: CoarseHeads = CoarseHeads::Fitted { iterations: 200 };
}

impl SynthOptions {
    /// Every field within its documented range.
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        if self.count == 0 {
            return OptionOutOfRange::err("count", "at least 1", 0);
        }
        if self.expressions == 0 {
            return OptionOutOfRange::err("expressions", "at least 1", 0);
        }
        if !(self.pixel_mm.is_finite() && (0.2..=20.0).contains(&self.pixel_mm)) {
            return OptionOutOfRange::err("pixel_mm", "in 0.2..=20", self.pixel_mm);
        }
        if !(self.noise_mm.is_finite() && (0.0..=10.0).contains(&self.noise_mm)) {
            return OptionOutOfRange::err("noise_mm", "in 0..=10", self.noise_mm);
        }
        if self.dense_levels > 3 {
            return OptionOutOfRange::err("dense_levels", "in 0..=3", self.dense_levels);
        }
        if let CoarseHeads::Fitted { iterations } = self.coarse
            && !(1..=100_000).contains(&iterations)
        {
            return OptionOutOfRange::err("fit_iterations", "in 1..=100000", iterations);
        }
        Ok(())
    }
}

/// What a synthesis wrote (also written as `dataset.json`).
#[derive(Debug, Serialize)]
pub struct SynthSummary {
    pub out: PathBuf,
    pub subjects: usize,
    pub scans: usize,
    pub model: HeadModelSpec,
    pub config: SynthConfig,
    pub coarse: CoarseHeads,
    pub seed: u64,
    /// `<subject>/<expression>` of every scan.
    pub samples: Vec<String>,
    pub mean_scan_vertices: f64,
}

/// Validate `options`, write the dataset (each scan with its coarse head, see
/// [`CoarseHeads`]) into a hidden sibling staging folder and rename it
/// into place: a failure leaves no partial dataset behind, and an existing non-empty folder
/// is refused, never replaced. Progress: the scans at level 0.
pub fn write_dataset(
    options: &SynthOptions,
    device: &Device,
    progress: &dyn ProgressSink,
) -> anyhow::Result<SynthSummary> {
    write_dataset_with(options, device, progress, &mut |_| Ok(()))
}

/// One scan of a dataset as it was written, while it is still in memory: what a caller
/// would otherwise read back from its leaf folder.
pub struct WrittenScan<'a> {
    /// `<subject>/<expression>`, as in [`SynthSummary::samples`].
    pub name: &'a str,
    /// Where the leaf folder is once the dataset is in place.
    pub leaf: &'a Path,
    /// The scan and its ground truth (`scan.ply`, `gt_flame.ply`, `gt_dense.ply`, …).
    pub synthetic: &'a SyntheticScan,
    /// The coarse head shipped as `flame.ply` (a fit, or the truth under the oracle);
    /// `None` under [`CoarseHeads::Omitted`].
    pub coarse: Option<&'a TriMesh>,
}

/// [`write_dataset`], handing every scan to `observe` right after it is written (in
/// [`SynthSummary::samples`] order), so a caller keeps what it needs without reading it
/// back.
pub fn write_dataset_with(
    options: &SynthOptions,
    device: &Device,
    progress: &dyn ProgressSink,
    observe: &mut dyn FnMut(&WrittenScan) -> anyhow::Result<()>,
) -> anyhow::Result<SynthSummary> {
    options.validate()?;
    let claimed = NewOutput::prepare(&options.out)?;
    let summary = generate(options, claimed.staging(), device, progress, observe)?;
    claimed.commit()?;
    Ok(summary)
}

/// The scanner and ground-truth settings of `options`.
fn synth_config(options: &SynthOptions) -> SynthConfig {
    SynthConfig {
        dense_levels: options.dense_levels,
        scanner: ScannerConfig {
            pixel: options.pixel_mm * 1e-3,
            noise_std: options.noise_mm * 1e-3,
            ..Default::default()
        },
        ..Default::default()
    }
}

fn generate(
    options: &SynthOptions,
    root: &Path,
    device: &Device,
    progress: &dyn ProgressSink,
    observe: &mut dyn FnMut(&WrittenScan) -> anyhow::Result<()>,
) -> anyhow::Result<SynthSummary> {
    let spec = options.model.clone();
    let model = super::load_model(&spec, device)?;
    let config = synth_config(options);
    let synth = Synthesizer::new(&model, device, config.clone())?;
    // The head's topology for later stages: the template with its UV layout, and its
    // FLAME-named regions (`headcraft register --regions DIR/regions.json`).
    hc_geom::io::write_obj(root.join("template.obj"), &model.template().mesh)?;
    model
        .template()
        .regions
        .save_json(root.join("regions.json"))?;
    let dims = model.dims();
    let prior = model.prior();
    let total = options.count * options.expressions;
    progress.start(0, "synth", total as u64);
    let mut samples = Vec::with_capacity(total);
    let mut vertices = 0usize;
    for s in 0..options.count {
        let subject = format!("subject_{s:03}");
        let subject_seed = options.seed.wrapping_mul(1_000_003).wrapping_add(s as u64);
        let shape = random_identity(dims, &prior, subject_seed);
        let detail = DetailSpec {
            hair: HairStyle::ALL[s % HairStyle::ALL.len()],
            beard: if s % 3 == 1 { 1.0 } else { 0.0 },
            fine_detail: 1.0,
            seed: subject_seed,
        };
        for e in 0..options.expressions {
            let expression = if e == 0 {
                "neutral".to_string()
            } else {
                format!("expression_{e:02}")
            };
            progress.advance(0, samples.len() as u64, &format!("{subject}/{expression}"));
            let scan_seed = subject_seed.wrapping_mul(31).wrapping_add(e as u64);
            let (psi, pose, translation) = random_expression(dims, &prior, scan_seed, e == 0);
            let subject_spec = SubjectSpec {
                params: ParamValues {
                    shape: shape.clone(),
                    expression: psi,
                    pose,
                    translation,
                },
                detail,
            };
            let sample = synth.synthesize(&subject_spec, scan_seed)?;
            vertices += sample.scan.mesh.num_vertices();
            let leaf = root.join(&subject).join(&expression);
            sample.write(&leaf, &subject, &expression, &config)?;
            let final_leaf = options.out.join(&subject).join(&expression);
            let coarse =
                write_coarse_head(&model, options.coarse, &sample, &leaf, &final_leaf, device)?;
            let name = format!("{subject}/{expression}");
            observe(&WrittenScan {
                name: &name,
                leaf: &final_leaf,
                synthetic: &sample,
                coarse: coarse.as_ref(),
            })?;
            samples.push(name);
        }
    }
    progress.finish(0);
    let summary = SynthSummary {
        out: options.out.clone(),
        subjects: options.count,
        scans: total,
        model: spec,
        config,
        coarse: options.coarse,
        seed: options.seed,
        samples,
        mean_scan_vertices: vertices as f64 / total as f64,
    };
    let json = serde_json::to_string_pretty(&summary)?;
    hc_geom::io::write_atomic(root.join("dataset.json"), json.as_bytes())?;
    Ok(summary)
}

/// The leaf's `flame.ply`: a fit to its `scan.ply` and `landmarks.npy` (with its
/// `fit.json`), a copy of `gt_flame.ply`, or nothing; returns that head. `final_leaf` is
/// where `leaf` will be once the dataset is in place (what `fit.json` records).
fn write_coarse_head(
    model: &AnyHeadModel,
    coarse: CoarseHeads,
    sample: &SyntheticScan,
    leaf: &Path,
    final_leaf: &Path,
    device: &Device,
) -> anyhow::Result<Option<TriMesh>> {
    match coarse {
        CoarseHeads::Truth => {
            copy_truth(leaf)?;
            Ok(Some(sample.coarse.clone()))
        }
        CoarseHeads::Fitted { iterations } => {
            fit_into(model, iterations, leaf, final_leaf, device).map(Some)
        }
        CoarseHeads::Omitted => Ok(None),
    }
}

/// Give one scan of a dataset written under [`CoarseHeads::Omitted`] the coarse head
/// `coarse` says (a fit of `model` to its `scan.ply` and `landmarks.npy`, with `fit.json`,
/// or the oracle's copy of `gt_flame.ply`) as its `flame.ply`, and return it: one scan of a
/// reference set made ready to register. A leaf that already has a `flame.ply` is refused,
/// and so is [`CoarseHeads::Omitted`] itself.
pub fn add_coarse_head(
    model: &HeadModelSpec,
    coarse: CoarseHeads,
    leaf: &Path,
    device: &Device,
) -> anyhow::Result<TriMesh> {
    let existing = leaf.join("flame.ply");
    if existing.exists() {
        anyhow::bail!(
            "{}: the scan already has a coarse head; refusing to replace it",
            existing.display()
        );
    }
    match coarse {
        CoarseHeads::Fitted { iterations } => {
            let model = super::load_model(model, device)?;
            fit_into(&model, iterations, leaf, leaf, device)
        }
        CoarseHeads::Truth => {
            copy_truth(leaf)?;
            Ok(hc_geom::io::read_mesh(leaf.join("gt_flame.ply"))?)
        }
        CoarseHeads::Omitted => anyhow::bail!(
            "{}: no coarse head to add (the coarse heads are omitted)",
            leaf.display()
        ),
    }
}

/// The oracle's coarse head: the leaf's `gt_flame.ply` copied to its `flame.ply`.
fn copy_truth(leaf: &Path) -> anyhow::Result<()> {
    let truth = std::fs::read(leaf.join("gt_flame.ply"))
        .with_context(|| format!("reading {}", leaf.join("gt_flame.ply").display()))?;
    hc_geom::io::write_atomic(leaf.join("flame.ply"), &truth)?;
    Ok(())
}

/// The fit behind [`CoarseHeads::Fitted`], written into `leaf` (to be found at `final_leaf`).
fn fit_into(
    model: &AnyHeadModel,
    iterations: usize,
    leaf: &Path,
    final_leaf: &Path,
    device: &Device,
) -> anyhow::Result<TriMesh> {
    let options = FitOptions {
        iterations,
        ..FitOptions::new(leaf.join("scan.ply"))
    };
    let mut fitted = fit_scan(model, &options, device, &Quiet)?;
    fitted.summary.scan = final_leaf.join("scan.ply");
    fitted.summary.out = final_leaf.to_path_buf();
    write_fitted_head(leaf, &fitted)?;
    Ok(fitted.fit.mesh)
}
