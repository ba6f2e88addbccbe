//! `headcraft demo`: the main job on built-in data, as far as the pipeline exists.
//!
//! Today it runs: built-in head-sized template (Butterfly subdivision) → synthetic scan with
//! known hair displacements, noise and a hole → two-stage registration (vector offsets, then
//! offsets along the stage-1 normals) with the paper's losses and weights → evaluation against the ground truth → meshes, offsets, a
//! loss log and a loss-curve PNG in one folder. Later stages (UV baking, StyleGAN2, sampling,
//! inversion, metrics) join as their crates land; `summary.json` lists which ran.

mod scene;

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use glam::Vec3;
use hc_geom::io::{PlyEncoding, PointCloud, write_npy, write_obj, write_ply, write_point_cloud};
use hc_geom::spatial::MeshIndex;
use hc_optim::register::{Registration, RegistrationConfig, Scan, Stage, StageConfig};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Output folder (created; existing files are replaced atomically).
    #[arg(long, default_value = "demo-out")]
    pub out: PathBuf,
    /// Stage-1 Adam iterations (the paper uses 1000).
    #[arg(long, default_value_t = 300)]
    pub iterations: usize,
    /// Stage-2 Adam iterations (the paper uses 1000; 0 skips stage 2).
    #[arg(long, default_value_t = 300)]
    pub stage2_iterations: usize,
    /// Number of scan points sampled from the ground-truth surface.
    #[arg(long, default_value_t = 40_000)]
    pub scan_points: usize,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Surface error of a mesh's vertices against a reference surface (millimetres).
#[derive(Debug, Serialize)]
pub struct SurfaceError {
    pub mean_mm: f64,
    pub median_mm: f64,
    pub max_mm: f64,
}

#[derive(Debug, Serialize)]
pub struct DemoSummary {
    pub out: PathBuf,
    pub template_vertices: usize,
    pub scan_points: usize,
    pub iterations: usize,
    pub stage2_iterations: usize,
    /// First and last total loss of each stage (their weights differ, so they are kept apart).
    pub stage1_loss: [f64; 2],
    pub stage2_loss: [f64; 2],
    /// Template vertices (in the fitted region) to the ground-truth surface: before, after
    /// stage 1 and after stage 2.
    pub error_before: SurfaceError,
    pub error_stage1: SurfaceError,
    pub error_after: SurfaceError,
    pub stages_run: Vec<&'static str>,
    pub stages_pending: Vec<&'static str>,
    pub files: Vec<&'static str>,
}

impl crate::cli::Report for DemoSummary {
    fn text(&self) -> String {
        format!(
            "demo written to {}\n  template {} vertices, scan {} points, {} + {} iterations\n  \
             stage-1 loss {:.4} -> {:.4}\n  fitted-region error vs ground truth: mean {:.2} mm -> \
             {:.2} mm (stage 1) -> {:.2} mm (stage 2) \
             (median {:.2} -> {:.2}, max {:.2} -> {:.2})\n  pending stages: {}",
            self.out.display(),
            self.template_vertices,
            self.scan_points,
            self.iterations,
            self.stage2_iterations,
            self.stage1_loss[0],
            self.stage1_loss[1],
            self.error_before.mean_mm,
            self.error_stage1.mean_mm,
            self.error_after.mean_mm,
            self.error_before.median_mm,
            self.error_after.median_mm,
            self.error_before.max_mm,
            self.error_after.max_mm,
            self.stages_pending.join(", ")
        )
    }
}

/// The first and last total loss of a stage (zeros when it did not run).
fn first_last(stage: &Option<hc_optim::register::StageResult>) -> [f64; 2] {
    let h = stage.as_ref().map_or(&[][..], |s| &s.history[..]);
    [
        h.first().map_or(0.0, |r| r.total),
        h.last().map_or(0.0, |r| r.total),
    ]
}

fn surface_error(index: &MeshIndex, points: &[Vec3]) -> SurfaceError {
    let mut d: Vec<f64> = index
        .closest_points(points)
        .iter()
        .map(|c| (c.dist2 as f64).sqrt() * 1000.0)
        .collect();
    d.sort_by(f64::total_cmp);
    let n = d.len().max(1) as f64;
    SurfaceError {
        mean_mm: d.iter().sum::<f64>() / n,
        median_mm: d.get(d.len() / 2).copied().unwrap_or(0.0),
        max_mm: d.last().copied().unwrap_or(0.0),
    }
}

pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    if args.iterations == 0 || args.scan_points == 0 {
        anyhow::bail!("--iterations and --scan-points must be positive");
    }
    let out = &args.out;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let scene = scene::build(args.scan_points, args.seed)?;

    // The hair region moves (the paper's stage-1 mask); the lower face stays fixed.
    let free: Vec<bool> = scene
        .template
        .positions()
        .iter()
        .map(|p| p.z > 0.0)
        .collect();
    let config = RegistrationConfig {
        stage1: StageConfig {
            iterations: args.iterations,
            seed: args.seed,
            ..StageConfig::paper_stage1()
        },
        stage2: StageConfig {
            iterations: args.stage2_iterations,
            seed: args.seed ^ 1,
            ..StageConfig::paper_stage2()
        },
        ..RegistrationConfig::default()
    };
    let total = args.iterations + args.stage2_iterations;
    let bar = ProgressBar::new(total as u64).with_style(
        ProgressStyle::with_template("{prefix} {bar:40} {pos}/{len} loss {msg} [{elapsed}]")
            .map_err(|e| anyhow::anyhow!("progress style: {e}"))?,
    );
    let device = hc_geom::backend::cpu_autodiff();
    let scan = Scan::from_points(scene.scan_points.clone(), scene.scan_normals.clone())?;
    // Stage 2 may move every vertex: the built-in head has no ears or eyeballs to pin.
    let everywhere = vec![true; free.len()];
    let registration =
        Registration::new(&scene.template, &scan, &free, &everywhere, &config, &device)?;
    let fit = registration.run(|stage, r| {
        bar.set_prefix(match stage {
            Stage::One => "stage 1",
            Stage::Two => "stage 2",
        });
        bar.set_message(format!("{:.4}", r.total));
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    let stage1_mesh = match &fit.stage1 {
        Some(s) => scene.template.with_positions(
            scene
                .template
                .positions()
                .iter()
                .zip(&s.offsets)
                .map(|(p, d)| *p + *d)
                .collect(),
        )?,
        None => scene.template.clone(),
    };

    let gt_index = MeshIndex::build(&scene.ground_truth)?;
    let region = |m: &hc_geom::TriMesh| -> Vec<Vec3> {
        m.positions()
            .iter()
            .zip(&free)
            .filter(|(_, f)| **f)
            .map(|(p, _)| *p)
            .collect()
    };
    let error_before = surface_error(&gt_index, &region(&scene.template));
    let error_stage1 = surface_error(&gt_index, &region(&stage1_mesh));
    let error_after = surface_error(&gt_index, &region(&fit.registered));

    write_obj(out.join("template.obj"), &scene.template)?;
    write_ply(
        out.join("ground_truth.ply"),
        &scene.ground_truth,
        PlyEncoding::BinaryLittleEndian,
    )?;
    write_point_cloud(
        out.join("scan.ply"),
        &PointCloud::new(scene.scan_points.clone(), Some(scene.scan_normals.clone()))?,
    )?;
    write_ply(
        out.join("registered.ply"),
        &fit.registered,
        PlyEncoding::BinaryLittleEndian,
    )?;
    let flat: Vec<f32> = fit.offsets.iter().flat_map(|d| d.to_array()).collect();
    let offsets = ndarray::ArrayD::from_shape_vec(vec![fit.offsets.len(), 3], flat)
        .context("offsets array")?;
    write_npy(out.join("offsets.npy"), &offsets)?;
    crate::pipeline::register::write_loss_log(out, &fit)?;
    let config_toml = toml::to_string(&config).context("serialising the config")?;
    hc_geom::io::write_atomic(out.join("registration.toml"), config_toml.as_bytes())?;

    let summary = DemoSummary {
        out: out.clone(),
        template_vertices: scene.template.num_vertices(),
        scan_points: scene.scan_points.len(),
        iterations: args.iterations,
        stage2_iterations: args.stage2_iterations,
        stage1_loss: first_last(&fit.stage1),
        stage2_loss: first_last(&fit.stage2),
        error_before,
        error_stage1,
        error_after,
        stages_run: vec![
            "synthetic scan",
            "butterfly subdivision",
            "stage-1 registration",
            "stage-2 registration",
        ],
        stages_pending: vec![
            "procedural head model",
            "UV baking",
            "StyleGAN2 training",
            "sampling and animation",
            "inversion",
            "evaluation",
        ],
        files: vec![
            "template.obj",
            "ground_truth.ply",
            "scan.ply",
            "registered.ply",
            "offsets.npy",
            "loss.csv",
            "loss.png",
            "registration.toml",
            "summary.json",
        ],
    };
    let json = serde_json::to_string_pretty(&summary)?;
    hc_geom::io::write_atomic(out.join("summary.json"), json.as_bytes())?;
    crate::cli::Report::print(&summary, args.json)
}
