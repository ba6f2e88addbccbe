//! The demo's inversion stage: the trained generator completes partial observations
//! through [`crate::pipeline::invert`] (what `headcraft invert` runs), on both of its routes.
//!
//! * UV route: a held-out map (a held-out scan registered like the training scans) observed
//!   on a seeded random `observed_fraction` of its texels (the mask `[1, R, R]` covers every
//!   channel) → the projector's completed map. Scored by the MSE (data units) on the
//!   observed texels, the unobserved ones and all, against the per-texel mean of the
//!   training maps as the trivial completion.
//! * 3D route: the front half (`z` above the centre of its bounding box) of a held-out
//!   synthetic scan → `invert_points` on that subject's coarse head (its `flame.ply`, fitted
//!   to the scan unless the demo runs with the oracle's ground truth, in the template's UV
//!   layout) → the completed head, scored by the mean distance from the observed points and
//!   from the ground-truth displaced head (all of it, back and hair included) to the
//!   surface, against the bare coarse head.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use glam::Vec3;
use hc_gan::dataset::MapDataset;
use hc_gan::train::run::write_grid_png_values;
use hc_geom::TriMesh;
use hc_geom::io::{PlyEncoding, write_mesh, write_npy, write_ply};
use hc_geom::uv::UvMap;
use hc_invert::points::mean_point_distance;
use ndarray::{ArrayD, IxDyn};
use rand::{Rng, SeedableRng, rngs::StdRng};
use serde::Serialize;

use crate::pipeline::invert::{
    InvertOptions, InvertTarget, Inverted, dataset_mean, invert, mse, write_render,
};
use crate::pipeline::progress::ProgressSink;
use crate::report::{Series, line_plot_png};

/// What the inversion stage reports.
#[derive(Debug, Serialize)]
pub struct InversionSummary {
    pub uv: UvInversion,
    /// The 3D route (absent when `points_steps` is 0).
    pub points: Option<PointsInversion>,
}

/// The UV route's numbers (MSE in the maps' units: working units, 120 per FLAME metre).
#[derive(Debug, Serialize)]
pub struct UvInversion {
    /// The observed map, relative to the demo folder.
    pub target: String,
    pub observed_fraction: f64,
    pub steps: usize,
    /// `[C, R, R]` of the completed map.
    pub shape: [usize; 3],
    pub error_observed: f64,
    pub error_unobserved: f64,
    pub error_all: f64,
    pub mean_map_observed: f64,
    pub mean_map_unobserved: f64,
    pub mean_map_all: f64,
    pub final_loss: f64,
    pub seconds: f64,
}

/// The 3D route's numbers (mean point-to-surface distances, mm).
#[derive(Debug, Serialize)]
pub struct PointsInversion {
    /// The held-out scan, relative to the demo folder.
    pub scan: String,
    pub observed_points: usize,
    pub steps: usize,
    /// Observed points → the head at `w_avg` / the fitted head.
    pub observed_start_mm: f64,
    pub observed_mm: f64,
    /// Ground-truth displaced head (every vertex) → the bare coarse head / the fitted head.
    pub truth_bare_mm: f64,
    pub truth_mm: f64,
    pub final_loss: f64,
    pub seconds: f64,
}

/// Settings of the stage.
pub struct InversionOptions<'a> {
    /// The demo folder (paths in the summary are relative to it).
    pub root: &'a Path,
    /// Where the inversions run (with autodiff).
    pub device: &'a burn::tensor::Device,
    /// The trained run.
    pub run: &'a Path,
    /// The training maps' folder (the mean map is theirs) and the maps themselves.
    pub maps: &'a Path,
    pub dataset: &'a MapDataset,
    /// The UV route's target, a map none of the training maps is: its file and values.
    pub target_map: &'a Path,
    pub target: &'a UvMap,
    /// The head model's coarse template with its UV layout (what `synth` writes as
    /// `template.obj`).
    pub coarse_template: &'a TriMesh,
    /// The held-out scan the 3D route completes.
    pub heldout: &'a HeldOutScan,
    pub observed_fraction: f64,
    pub map_steps: usize,
    /// 0: skip the 3D route.
    pub points_steps: usize,
    /// Map units per template unit.
    pub map_scale: f64,
    pub seed: u64,
}

/// Run both routes into `out` (`out/uv/`, `out/points/`).
pub fn run(
    out: &Path,
    o: &InversionOptions,
    progress: &dyn ProgressSink,
) -> anyhow::Result<InversionSummary> {
    let uv = uv_route(&out.join("uv"), o, progress).context("inversion, UV route")?;
    let points = if o.points_steps > 0 {
        Some(points_route(&out.join("points"), o, progress).context("inversion, 3D route")?)
    } else {
        None
    };
    Ok(InversionSummary { uv, points })
}

/// One inversion of the run with the stage's seed, shown as a task of unknown length.
fn run_inversion(
    o: &InversionOptions,
    options: InvertOptions,
    what: &str,
    progress: &dyn ProgressSink,
) -> anyhow::Result<Inverted> {
    progress.start(0, "invert", 0);
    progress.advance(0, 0, what);
    let inverted = invert(
        &InvertOptions {
            map_scale: o.map_scale,
            seed: o.seed,
            ..options
        },
        o.device,
    );
    progress.finish(0);
    inverted
}

fn relative(root: &Path, p: &Path) -> String {
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}

fn write_f32(path: &Path, shape: &[usize], v: impl Iterator<Item = f64>) -> anyhow::Result<()> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), v.map(|x| x as f32).collect())?;
    write_npy(path, &a)?;
    Ok(())
}

/// The objective per step (`loss.csv`'s `total`) as `DIR/loss.png` (log scale).
fn plot_objective(dir: &Path, total: &[f64]) -> anyhow::Result<()> {
    line_plot_png(
        dir.join("loss.png"),
        &[Series {
            values: total,
            rgb: [200, 40, 40],
        }],
        400,
        200,
        true,
    )?;
    Ok(())
}

fn uv_route(
    out: &Path,
    o: &InversionOptions,
    progress: &dyn ProgressSink,
) -> anyhow::Result<UvInversion> {
    let start = std::time::Instant::now();
    // Inputs beside the inversion's own (staged) output folder.
    let inputs = out.with_file_name("uv_inputs");
    std::fs::create_dir_all(&inputs).with_context(|| format!("creating {}", inputs.display()))?;
    let source = o.target_map;
    let map = o.target;
    let (c, h, w, truth) = (map.channels(), map.height(), map.width(), map.to_f64());
    if h != w {
        bail!("{}: map is [{c}, {h}, {w}], not square", source.display());
    }
    let (r, hw) = (h, h * w);
    let mut rng = StdRng::seed_from_u64(o.seed ^ 0x1a7e_5eed);
    let mut mask: Vec<bool> = (0..hw)
        .map(|_| rng.random::<f64>() < o.observed_fraction)
        .collect();
    if !mask.iter().any(|&m| m) {
        mask[0] = true;
    }
    let target = inputs.join("target.npy");
    write_f32(&target, &[c, r, r], truth.iter().copied())?;
    let mask_path = inputs.join("mask.npy");
    write_f32(
        &mask_path,
        &[1, r, r],
        mask.iter().map(|&m| f64::from(u8::from(m))),
    )?;
    let template_path = inputs.join("template.obj");
    write_mesh(&template_path, o.coarse_template)?;
    let options = InvertOptions {
        template: Some(template_path),
        data: Some(o.maps.to_path_buf()),
        steps: o.map_steps,
        ..InvertOptions::new(
            o.run.to_path_buf(),
            InvertTarget::Map {
                map: target,
                mask: Some(mask_path),
            },
            out.to_path_buf(),
        )
    };
    let what = format!(
        "UV route: {:.0}% of a held-out map's texels, {} steps",
        100.0 * o.observed_fraction,
        o.map_steps
    );
    let Inverted {
        summary,
        map: completed,
        objective,
        ..
    } = run_inversion(o, options, &what, progress)?;
    if completed.len() != c * hw {
        bail!(
            "the completed map has {} values, the target [{c}, {r}, {r}]",
            completed.len()
        );
    }
    if (o.dataset.channels, o.dataset.resolution) != (c, r) {
        bail!(
            "{}: the training maps are [{}, {r2}, {r2}], the target [{c}, {r}, {r}]",
            o.maps.display(),
            o.dataset.channels,
            r2 = o.dataset.resolution
        );
    }
    let mean = dataset_mean(o.dataset)?;
    let seen = |i: usize| mask[i % hw];
    let fraction = mask.iter().filter(|&&m| m).count() as f64 / hw as f64;
    // Observed | completed | truth | mean map, one row each.
    let shown: Vec<f64> = (0..c * hw)
        .map(|i| if seen(i) { truth[i] } else { f64::NAN })
        .chain(completed.iter().copied())
        .chain(truth.iter().copied())
        .chain(mean.iter().copied())
        .collect();
    write_grid_png_values(&shown, 4, c, r, &out.join("comparison.png"))?;
    plot_objective(out, &objective)?;
    Ok(UvInversion {
        target: relative(o.root, source),
        observed_fraction: fraction,
        steps: o.map_steps,
        shape: [c, r, r],
        error_observed: mse(&completed, &truth, seen),
        error_unobserved: mse(&completed, &truth, |i| !seen(i)),
        error_all: mse(&completed, &truth, |_| true),
        mean_map_observed: mse(&mean, &truth, seen),
        mean_map_unobserved: mse(&mean, &truth, |i| !seen(i)),
        mean_map_all: mse(&mean, &truth, |_| true),
        final_loss: summary.final_loss,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// A held-out scan as `synth` wrote it: its leaf folder, the scan, the coarse head it
/// ships with (`flame.ply`, fitted) and its ground truth (`gt_dense.ply`).
pub struct HeldOutScan {
    pub leaf: PathBuf,
    pub scan: TriMesh,
    pub coarse: TriMesh,
    pub truth: TriMesh,
}

/// The faces of `mesh` whose three corners satisfy `keep`, on their own vertices.
fn sub_mesh(mesh: &TriMesh, keep: impl Fn(Vec3) -> bool) -> anyhow::Result<TriMesh> {
    let p = mesh.positions();
    let mut index = vec![u32::MAX; p.len()];
    let (mut positions, mut faces) = (Vec::new(), Vec::new());
    for f in mesh.faces() {
        if f.iter().all(|&v| keep(p[v as usize])) {
            faces.push(f.map(|v| {
                if index[v as usize] == u32::MAX {
                    index[v as usize] = positions.len() as u32;
                    positions.push(p[v as usize]);
                }
                index[v as usize]
            }));
        }
    }
    Ok(TriMesh::new(positions, faces, None)?)
}

fn points_route(
    out: &Path,
    o: &InversionOptions,
    progress: &dyn ProgressSink,
) -> anyhow::Result<PointsInversion> {
    let start = std::time::Instant::now();
    // Inputs beside the inversion's own (staged) output folder.
    let inputs = out.with_file_name("points_inputs");
    std::fs::create_dir_all(&inputs).with_context(|| format!("creating {}", inputs.display()))?;
    let HeldOutScan {
        leaf,
        scan,
        coarse,
        truth,
    } = o.heldout;
    let layout = o.coarse_template;
    if layout.faces() != coarse.faces() {
        bail!(
            "{}: the coarse head's faces differ from the head model's",
            leaf.join("flame.ply").display()
        );
    }
    // The subject's coarse head in the generator's UV layout.
    let template = coarse.with_corner_uvs(layout.corner_uvs().map(<[_]>::to_vec))?;
    let template_path = inputs.join("template.obj");
    write_mesh(&template_path, &template)?;
    let bounds = scan.bounding_box().context("the held-out scan is empty")?;
    let centre = 0.5 * (bounds.min.z + bounds.max.z);
    let observed = sub_mesh(&scan, |p| p.z > centre)?;
    if observed.num_vertices() == 0 {
        bail!("{}: no front half", leaf.join("scan.ply").display());
    }
    let observed_path = inputs.join("observed.ply");
    write_ply(&observed_path, &observed, PlyEncoding::BinaryLittleEndian)?;
    write_render(&inputs.join("observed.png"), &observed)?;
    write_render(&inputs.join("truth.png"), &truth)?;
    let options = InvertOptions {
        template: Some(template_path),
        steps: o.points_steps,
        ..InvertOptions::new(
            o.run.to_path_buf(),
            InvertTarget::Points {
                points: observed_path,
            },
            out.to_path_buf(),
        )
    };
    let what = format!(
        "3D route: front half of a held-out scan ({} points), {} steps",
        observed.num_vertices(),
        o.points_steps
    );
    let Inverted {
        summary,
        head,
        objective,
        ..
    } = run_inversion(o, options, &what, progress)?;
    plot_objective(out, &objective)?;
    let fitted = head.context("the 3D route returned no head")?;
    let mm = 1e3; // FLAME metres → mm
    Ok(PointsInversion {
        scan: relative(o.root, &leaf.join("scan.ply")),
        observed_points: observed.num_vertices(),
        steps: o.points_steps,
        observed_start_mm: mm * summary.error_observed_start.unwrap_or(f64::NAN),
        observed_mm: mm * summary.error_observed,
        truth_bare_mm: mm * mean_point_distance(&coarse, truth.positions())?,
        truth_mm: mm * mean_point_distance(&fitted, truth.positions())?,
        final_loss: summary.final_loss,
        seconds: start.elapsed().as_secs_f64(),
    })
}
