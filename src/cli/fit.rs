//! `headcraft fit`: fit a head model to a scan (the FLAME fit of the pipeline).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;
use glam::Vec3;
use hc_geom::backend::{BackendKind, device};
use hc_geom::io::{PlyEncoding, read_mesh, write_atomic, write_ply, write_png};
use hc_geom::mesh::{CleanupReport, ScanCleanup};
use hc_geom::render::{OrthoView, render_shaded_views};
use hc_geom::spatial::MeshIndex;
use hc_optim::fit::{FitConfig, ScanLandmarks, fit_head, read_scan_landmarks};
use hc_optim::head::{HeadModel, read_landmark_embedding};
use hc_optim::synth::{GroundTruthRecord, ParamValues};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::Report;
use super::model_arg::ModelArg;
use crate::pipeline::register::read_prepared_scan;

#[derive(Debug, Args)]
pub struct FitArgs {
    /// The scan: a PLY or OBJ mesh or point set, in metres.
    #[arg(long)]
    pub scan: PathBuf,
    /// Output folder: `flame.ply` (the fitted head), `fit.json`, `loss.csv`, `preview.png`.
    #[arg(long)]
    pub out: PathBuf,
    /// Landmarks `[K, 3]` (.npy, metres) on the scan, a row of NaN for each one not
    /// observed: 68 (iBUG), 51 (iBUG without the jaw contour) or, with
    /// --landmark-embedding, any K. Default: `landmarks.npy` beside the scan, if there is one.
    #[arg(long)]
    pub landmarks: Option<PathBuf>,
    /// Where each of the K landmarks lies on the model: `.npz` (`lmk_faces_idx`,
    /// `lmk_bary_coords`, as FLAME's static embedding) or `.json` (`faces`, `barycentrics`).
    #[arg(long)]
    pub landmark_embedding: Option<PathBuf>,
    /// Ignore landmarks (initialise by trimmed ICP from many rotations).
    #[arg(long, conflicts_with_all = ["landmarks", "landmark_embedding"])]
    pub no_landmarks: bool,
    /// Adam iterations on landmarks only.
    #[arg(long, default_value_t = 100)]
    pub landmark_iterations: usize,
    /// Adam iterations with the surface terms.
    #[arg(long, default_value_t = 200)]
    pub iterations: usize,
    /// Estimate a scale from the landmarks (for scans not in metres).
    #[arg(long)]
    pub estimate_scale: bool,
    /// Model regions the surface terms use, comma-separated (`all`: the whole head). The
    /// default ignores scalp, ears and neck, which hair may cover.
    #[arg(long, default_value = "face")]
    pub regions: String,
    #[command(flatten)]
    pub model: ModelArg,
    /// Fit the scan as it is, without preparing it first (welding, dropping degenerate,
    /// non-manifold and long-edge faces, small components, isolated vertices, outliers).
    #[arg(long)]
    pub no_scan_cleanup: bool,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Parameter errors against a `ground_truth.json` beside the scan.
#[derive(Debug, Serialize)]
pub struct GroundTruthErrors {
    pub shape_rms: f64,
    pub expression_rms: f64,
    pub pose_max_abs: f64,
    pub translation_mm: f64,
}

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
    /// What scan preparation removed (absent with --no-scan-cleanup).
    pub scan_cleanup: Option<CleanupReport>,
}

impl Report for FitSummary {
    fn text(&self) -> String {
        let gt = self.ground_truth_errors.as_ref().map_or(String::new(), |g| {
            format!(
                "\n  vs ground truth: identity RMS {:.3}, expression RMS {:.3}, pose max {:.4} rad, \
                 translation {:.2} mm",
                g.shape_rms, g.expression_rms, g.pose_max_abs, g.translation_mm
            )
        });
        format!(
            "fitted {} -> {}\n  loss {:.4} -> {:.4} over {} iterations{}\n  scan to fit: median \
             {:.2} mm, 90% {:.2} mm{gt}",
            self.scan.display(),
            self.out.display(),
            self.loss_first,
            self.loss_last,
            self.iterations,
            if self.used_landmarks {
                format!(
                    " (landmark init, {} of {} observed)",
                    self.landmarks_observed, self.landmarks_given
                )
            } else {
                " (ICP init)".to_string()
            },
            self.scan_to_fit_median_mm,
            self.scan_to_fit_p90_mm
        )
    }
}

fn rms(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().max(1) as f64;
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / n).sqrt()
}

pub fn run(args: &FitArgs) -> anyhow::Result<()> {
    // Read and check every input before anything is written.
    let (scan, scan_cleanup) = if args.no_scan_cleanup {
        (read_mesh(&args.scan)?, None)
    } else {
        let p = read_prepared_scan(&args.scan, 1.0, &ScanCleanup::default())?;
        (p.mesh, Some(p.report))
    };
    if scan.num_vertices() == 0 {
        bail!("{}: the scan has no vertices", args.scan.display());
    }
    let beside = args.scan.with_file_name("landmarks.npy");
    let landmark_path = match (&args.landmarks, args.no_landmarks) {
        (Some(p), _) => Some(p.clone()),
        (None, false) if beside.is_file() => Some(beside),
        _ => None,
    };
    if args.landmark_embedding.is_some() && landmark_path.is_none() {
        bail!(
            "--landmark-embedding needs landmarks (--landmarks, or landmarks.npy beside the scan)"
        );
    }
    let landmark_points = landmark_path
        .as_deref()
        .map(read_scan_landmarks)
        .transpose()?;
    let gt_path = args.scan.with_file_name("ground_truth.json");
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

    let dev = device(BackendKind::Cpu)?;
    let model = args.model.load(&dev)?;
    let landmarks = match landmark_points {
        Some(points) => {
            let embedding = args
                .landmark_embedding
                .as_deref()
                .map(|p| read_landmark_embedding(p, model.template().mesh.faces()))
                .transpose()?;
            let path = landmark_path.as_deref().unwrap_or(Path::new("landmarks"));
            Some(
                ScanLandmarks::for_model(&model, &points, embedding)
                    .with_context(|| format!("{}", path.display()))?,
            )
        }
        None => None,
    };
    let config = FitConfig {
        landmark_iterations: if landmarks.is_some() {
            args.landmark_iterations
        } else {
            0
        },
        surface_iterations: args.iterations,
        estimate_scale: args.estimate_scale,
        surface_regions: match args.regions.trim() {
            "all" | "" => Vec::new(),
            list => list.split(',').map(|r| r.trim().to_string()).collect(),
        },
        ..Default::default()
    };
    let total = config.landmark_iterations + config.surface_iterations;
    if total == 0 {
        bail!("no iterations to run (--iterations 0 without landmarks)");
    }
    let bar = ProgressBar::new(total as u64).with_style(
        ProgressStyle::with_template("fit {bar:40} {pos}/{len} loss {msg} [{elapsed}]")
            .map_err(|e| anyhow::anyhow!("progress style: {e}"))?,
    );
    let fit = fit_head(&model, &scan, landmarks.as_ref(), &config, &dev, |r| {
        bar.set_message(format!("{:.4}", r.total));
        bar.inc(1);
    })
    .with_context(|| format!("fitting {}", args.scan.display()))?;
    bar.finish_and_clear();

    let index = MeshIndex::build(&fit.mesh)?;
    let mut d: Vec<f64> = index
        .closest_points(scan.positions())
        .iter()
        .map(|c| (c.dist2 as f64).sqrt() * 1e3)
        .collect();
    d.sort_by(f64::total_cmp);
    let pct = |q: f64| {
        d.get(((d.len() - 1) as f64 * q) as usize)
            .copied()
            .unwrap_or(0.0)
    };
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

    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    write_ply(
        out.join("flame.ply"),
        &fit.mesh,
        PlyEncoding::BinaryLittleEndian,
    )?;
    let mut csv = String::from("iteration,total,landmarks,scan_to_model,model_to_scan,prior\n");
    for r in &fit.history {
        csv += &format!(
            "{},{},{},{},{},{}\n",
            r.iteration, r.total, r.landmarks, r.scan_to_model, r.model_to_scan, r.prior
        );
    }
    write_atomic(out.join("loss.csv"), csv.as_bytes())?;
    let preview = render_shaded_views(
        &fit.mesh,
        &[
            OrthoView::looking(-Vec3::Z, 256),
            OrthoView::looking(-Vec3::X, 256),
        ],
    )?;
    write_png(out.join("preview.png"), &preview)?;
    let summary = FitSummary {
        scan: args.scan.clone(),
        out: out.clone(),
        used_landmarks: landmarks.is_some(),
        landmarks_given: landmarks.as_ref().map_or(0, ScanLandmarks::given),
        landmarks_observed: landmarks.as_ref().map_or(0, |l| l.points().len()),
        scale: fit.scale,
        iterations: total,
        loss_first: fit.history.first().map_or(0.0, |r| r.total),
        loss_last: fit.history.last().map_or(0.0, |r| r.total),
        scan_to_fit_median_mm: pct(0.5),
        scan_to_fit_p90_mm: pct(0.9),
        params: fit.params,
        ground_truth_errors,
        scan_cleanup,
    };
    write_atomic(
        out.join("fit.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    summary.print(args.json)
}
