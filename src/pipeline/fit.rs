//! A head model fitted to one scan: the work of `headcraft fit`, and how `synth` gives its
//! scans fitted coarse heads (an NPHM-style dataset ships fitted, not true, FLAME heads).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::io::{PlyEncoding, read_mesh, write_atomic, write_ply, write_png};
use hc_geom::mesh::{CleanupReport, ScanCleanup};
use hc_geom::render::{OrthoView, render_shaded_views};
use hc_geom::spatial::MeshIndex;
use hc_optim::fit::{FitConfig, HeadFit, ScanLandmarks, fit_head, read_scan_landmarks};
use hc_optim::head::{AnyHeadModel, HeadModel, read_landmark_embedding};
use hc_optim::synth::{GroundTruthRecord, ParamValues};
use serde::Serialize;

use super::progress::ProgressSink;
use super::register::read_prepared_scan;

/// Which landmarks a fit uses.
#[derive(Clone, Debug, PartialEq)]
pub enum LandmarkSource {
    /// `landmarks.npy` beside the scan when there is one, else none.
    Beside,
    /// This file (`[K, 3]` `.npy`, metres; NaN rows missing).
    File(PathBuf),
    /// None: the rigid initialisation searches the pose (trimmed ICP from many rotations).
    Ignored,
}

/// Settings of one fit.
#[derive(Clone, Debug)]
pub struct FitOptions {
    /// A PLY or OBJ mesh or point set, in metres.
    pub scan: PathBuf,
    pub landmarks: LandmarkSource,
    /// Where each of the K landmarks lies on the model (`.npz` or `.json`); without it the
    /// landmarks are 68 (iBUG) or 51 (iBUG without the jaw contour).
    pub landmark_embedding: Option<PathBuf>,
    /// Adam iterations on landmarks only (skipped without landmarks).
    pub landmark_iterations: usize,
    /// Adam iterations with the surface terms.
    pub iterations: usize,
    /// Estimate a scale from the landmarks (scans not in metres).
    pub estimate_scale: bool,
    /// Model regions the surface terms use (empty: the whole head).
    pub regions: Vec<String>,
    /// Prepare the scan first (`hc_geom::mesh::clean`).
    pub scan_cleanup: bool,
}

impl FitOptions {
    /// `scan` with the CLI's defaults: its landmarks beside it, 100 + 200 iterations, the
    /// surface terms on the face (hair may cover scalp, ears and neck), scan preparation.
    pub fn new(scan: PathBuf) -> Self {
        FitOptions {
            scan,
            landmarks: LandmarkSource::Beside,
            landmark_embedding: None,
            landmark_iterations: 100,
            iterations: 200,
            estimate_scale: false,
            regions: vec!["face".into()],
            scan_cleanup: true,
        }
    }
}

/// Parameter errors against a `ground_truth.json` beside the scan.
#[derive(Debug, Serialize)]
pub struct GroundTruthErrors {
    pub shape_rms: f64,
    pub expression_rms: f64,
    pub pose_max_abs: f64,
    pub translation_mm: f64,
}

/// What a fit reports (and writes as `fit.json`).
#[derive(Debug, Serialize)]
pub struct FitSummary {
    pub scan: PathBuf,
    pub out: PathBuf,
    pub used_landmarks: bool,
    /// Landmark rows in the file, and how many were observed (not NaN).
    pub landmarks_given: usize,
    pub landmarks_observed: usize,
    pub scale: f32,
    pub iterations: usize,
    pub loss_first: f64,
    pub loss_last: f64,
    /// Scan vertices to the fitted head: median and 90th percentile, millimetres.
    pub scan_to_fit_median_mm: f64,
    pub scan_to_fit_p90_mm: f64,
    pub params: ParamValues,
    pub ground_truth_errors: Option<GroundTruthErrors>,
    /// What scan preparation removed (absent without it).
    pub scan_cleanup: Option<CleanupReport>,
}

/// A finished fit: the posed head and its summary.
pub struct Fitted {
    pub fit: HeadFit,
    pub summary: FitSummary,
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().max(1) as f64;
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / n).sqrt()
}

/// The landmark file `source` names for `scan`, if any.
fn landmark_path(scan: &Path, source: &LandmarkSource) -> Option<PathBuf> {
    match source {
        LandmarkSource::File(p) => Some(p.clone()),
        LandmarkSource::Beside => {
            let beside = scan.with_file_name("landmarks.npy");
            beside.is_file().then_some(beside)
        }
        LandmarkSource::Ignored => None,
    }
}

/// Fit `model` to `options.scan` on `device` (a CPU device: the fit's discrete queries run
/// there). Every input is read and checked before the optimisation starts; nothing is
/// written. Progress: the iterations at level 0.
pub fn fit_scan(
    model: &AnyHeadModel,
    options: &FitOptions,
    device: &Device,
    progress: &dyn ProgressSink,
) -> anyhow::Result<Fitted> {
    let scan_path = &options.scan;
    let (scan, scan_cleanup) = if options.scan_cleanup {
        let p = read_prepared_scan(scan_path, 1.0, &ScanCleanup::default())?;
        (p.mesh, Some(p.report))
    } else {
        (read_mesh(scan_path)?, None)
    };
    if scan.num_vertices() == 0 {
        bail!("{}: the scan has no vertices", scan_path.display());
    }
    let landmark_path = landmark_path(scan_path, &options.landmarks);
    if options.landmark_embedding.is_some() && landmark_path.is_none() {
        bail!("a landmark embedding needs landmarks (a file, or landmarks.npy beside the scan)");
    }
    let landmark_points = landmark_path
        .as_deref()
        .map(read_scan_landmarks)
        .transpose()?;
    let gt_path = scan_path.with_file_name("ground_truth.json");
    let ground_truth: Option<GroundTruthRecord> = if gt_path.is_file() {
        let text = std::fs::read_to_string(&gt_path)
            .with_context(|| format!("reading {}", gt_path.display()))?;
        Some(
            serde_json::from_str(&text)
                .with_context(|| format!("{}: not a ground-truth record", gt_path.display()))?,
        )
    } else {
        None
    };
    let landmarks = match (landmark_points, landmark_path.as_deref()) {
        (Some(points), Some(path)) => {
            let embedding = options
                .landmark_embedding
                .as_deref()
                .map(|p| read_landmark_embedding(p, model.template().mesh.faces()))
                .transpose()?;
            Some(
                ScanLandmarks::for_model(model, &points, embedding)
                    .with_context(|| format!("{}", path.display()))?,
            )
        }
        _ => None,
    };
    let config = FitConfig {
        landmark_iterations: if landmarks.is_some() {
            options.landmark_iterations
        } else {
            0
        },
        surface_iterations: options.iterations,
        estimate_scale: options.estimate_scale,
        surface_regions: options.regions.clone(),
        ..Default::default()
    };
    let total = config.landmark_iterations + config.surface_iterations;
    if total == 0 {
        bail!("no iterations to run (no surface iterations and no landmarks)");
    }
    progress.start(0, "fit", total as u64);
    let mut done = 0u64;
    let fit = fit_head(model, &scan, landmarks.as_ref(), &config, device, |r| {
        done += 1;
        progress.advance(0, done, &format!("loss {:.4}", r.total));
    });
    progress.finish(0);
    let fit = fit.with_context(|| format!("fitting {}", scan_path.display()))?;

    let (median, p90) = scan_to_fit_mm(&scan, &fit.mesh)?;
    let ground_truth_errors = ground_truth.and_then(|g| {
        let (gt, f) = (&g.spec.params, &fit.params);
        (gt.shape.len() == f.shape.len() && gt.expression.len() == f.expression.len()).then(|| {
            GroundTruthErrors {
                shape_rms: rms(&f.shape, &gt.shape),
                expression_rms: rms(&f.expression, &gt.expression),
                pose_max_abs: f
                    .pose
                    .iter()
                    .zip(&gt.pose)
                    .take(9)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max),
                translation_mm: rms(&f.translation, &gt.translation) * 3f64.sqrt() * 1e3,
            }
        })
    });
    let summary = FitSummary {
        scan: scan_path.clone(),
        out: PathBuf::new(),
        used_landmarks: landmarks.is_some(),
        landmarks_given: landmarks.as_ref().map_or(0, ScanLandmarks::given),
        landmarks_observed: landmarks.as_ref().map_or(0, |l| l.points().len()),
        scale: fit.scale,
        iterations: total,
        loss_first: fit.history.first().map_or(0.0, |r| r.total),
        loss_last: fit.history.last().map_or(0.0, |r| r.total),
        scan_to_fit_median_mm: median,
        scan_to_fit_p90_mm: p90,
        params: fit.params.clone(),
        ground_truth_errors,
        scan_cleanup,
    };
    Ok(Fitted { fit, summary })
}

/// Scan vertices → the fitted surface: median and 90th percentile, millimetres.
fn scan_to_fit_mm(scan: &TriMesh, fitted: &TriMesh) -> anyhow::Result<(f64, f64)> {
    let index = MeshIndex::build(fitted)?;
    let mut d: Vec<f64> = index
        .closest_points(scan.positions())
        .iter()
        .map(|c| (c.dist2 as f64).sqrt() * 1e3)
        .collect();
    d.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        d.get(((d.len().saturating_sub(1)) as f64 * q) as usize)
            .copied()
            .unwrap_or(0.0)
    };
    Ok((pct(0.5), pct(0.9)))
}

/// The fitted head as `flame.ply`, `fit.json`, `loss.csv` and `preview.png` in `dir` (each
/// written atomically). `dir` may be a staging folder: `fit.json` records `summary.out`,
/// which the caller sets to where the files will end up.
pub fn write_fit(dir: &Path, fitted: &Fitted) -> anyhow::Result<()> {
    write_fitted_head(dir, fitted)?;
    write_loss(&dir.join("loss.csv"), fitted)?;
    let preview = render_shaded_views(
        &fitted.fit.mesh,
        &[
            OrthoView::looking(-Vec3::Z, 256),
            OrthoView::looking(-Vec3::X, 256),
        ],
    )?;
    write_png(dir.join("preview.png"), &preview)?;
    Ok(())
}

/// `flame.ply` and `fit.json` in `dir`: what a dataset leaf holds of its fit (beside its
/// own `preview.png`).
pub fn write_fitted_head(dir: &Path, fitted: &Fitted) -> anyhow::Result<()> {
    write_ply(
        dir.join("flame.ply"),
        &fitted.fit.mesh,
        PlyEncoding::BinaryLittleEndian,
    )?;
    write_atomic(
        dir.join("fit.json"),
        serde_json::to_string_pretty(&fitted.summary)?.as_bytes(),
    )?;
    Ok(())
}

/// The per-iteration losses as CSV.
fn write_loss(path: &Path, fitted: &Fitted) -> anyhow::Result<()> {
    let mut csv = String::from("iteration,total,landmarks,scan_to_model,model_to_scan,prior\n");
    for r in &fitted.fit.history {
        csv += &format!(
            "{},{},{},{},{},{}\n",
            r.iteration, r.total, r.landmarks, r.scan_to_model, r.model_to_scan, r.prior
        );
    }
    write_atomic(path, csv.as_bytes())?;
    Ok(())
}
