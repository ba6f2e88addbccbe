//! `headcraft register`: the two-stage registration over an NPHM-layout dataset.
//!
//! Per scan: read `scan.ply` and the fitted coarse head `flame.ply` (file units →
//! FLAME metres by `input_scale`), subdivide the head (Butterfly, in working units as the
//! official code does), build the stage masks, register, and write
//! `OUT/<subject>/<expression>/` — staged in a hidden folder and renamed into place, so a
//! folder that exists is complete. A scan that fails is recorded and the run goes on.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, bail};
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::io::{
    Image, PlyEncoding, read_mesh, read_mesh_soup, read_png, read_point_cloud, write_npy,
    write_ply, write_png,
};
use hc_geom::mesh::{
    CleanupReport, PreparedScan, ScanCleanup, VertexRegions, prepare_points, prepare_soup,
};
use hc_geom::metrics::{
    CoveredDistance, ReferenceSurface, TwoWayError, covered_scan_distance, two_way_error,
};
use hc_geom::render::{OrthoView, render_shaded_views};
use hc_geom::subdiv::{SubdivisionParams, subdivide};
use hc_geom::uv::{
    BakeOptions, UvLayout, UvMap, WORKING_UNITS, bake_offset_map, preview_map, read_layout_npy,
    read_layout_obj, subdivide_with_parents, to_training_sample, transfer_layout,
    vertex_mask_from_uv_mask, write_map,
};
use hc_optim::register::{
    LossRecord, Registration, RegistrationConfig, Scan, Stage, StageConfig, StageRun, UnfoldReport,
    WindowCheck, flipped_faces,
};
use serde::{Deserialize, Serialize};

use super::dataset::{ScanEntry, Shard, discover_scans};
use super::output::{NewOutput, OutputError};
use super::progress::ProgressSink;
use crate::report::{Series, line_plot_png};

/// Which vertices each stage may move.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "kebab-case")]
pub enum StageMasks {
    /// Every vertex moves in both stages.
    Everywhere,
    /// Named vertex regions of the coarse template (e.g. `flame_regions.json`), carried to
    /// the dense mesh through the subdivision: stage 1 moves `stage1`; stage 2 moves
    /// everything but `stage2_frozen`; `unseen` (parts inside the head) are no sources of
    /// the data term's template → scan direction (`Registration::with_unseen`): these
    /// regions (each must exist), or by default those of [`unseen_regions`] the file has.
    Regions {
        file: PathBuf,
        stage1: Vec<String>,
        stage2_frozen: Vec<String>,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        unseen: Option<Vec<String>>,
    },
    /// The official route: UV mask images (channel 0 ≥ 0.5 is free) read at each coarse
    /// vertex's UVs in `layout` (a `.npy` of face-corner UVs or an `.obj` with `vt` on the
    /// coarse topology, e.g. the standard FLAME layout), carried to the dense mesh.
    UvMasks {
        layout: PathBuf,
        stage1: PathBuf,
        stage2: PathBuf,
    },
}

/// The parts of a head inside it, which no scanner sees: the eyeballs and the mouth's
/// inside (`hc_optim::head::model::HIDDEN_REGIONS`).
pub fn unseen_regions() -> Vec<String> {
    hc_optim::head::model::HIDDEN_REGIONS
        .map(String::from)
        .to_vec()
}

/// Everything a dataset registration needs besides the data.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RegisterOptions {
    pub registration: RegistrationConfig,
    /// Subdivision of the coarse head, thresholds in working units. Default: HeadCraft's
    /// adaptive Butterfly (3 passes, edges > 0.2).
    pub subdivision: SubdivisionParams,
    /// File units per FLAME metre: 1 for `headcraft synth` output, 4 for NPHM.
    pub input_scale: f32,
    pub masks: StageMasks,
    /// The coarse head's UV layout for the offset map (`.obj` with `vt` on its topology,
    /// e.g. `flame_uv_mod.obj` or a synth dataset's `template.obj`; or a `.npy` of
    /// face-corner UVs). Without it no map is baked.
    pub layout: Option<PathBuf>,
    /// Offset-map resolution (official: 1024) and the padding in texels.
    pub map_resolution: usize,
    pub map_padding: u32,
    /// Side of the 6-channel training sample (official: 256).
    pub training_size: usize,
    /// Clean each scan before registering it ([`prepare_soup`], [`prepare_points`]; a
    /// point cloud without normals gets estimated ones). Off: `--no-scan-cleanup`.
    #[serde(default = "yes")]
    pub clean_scans: bool,
    /// The cleanup steps and thresholds.
    #[serde(default)]
    pub scan_cleanup: ScanCleanup,
    /// Scan points farther than this (mm, FLAME scale) from the registration count as
    /// not covered by it in [`StageError::scan`].
    #[serde(default = "default_coverage_cap_mm")]
    pub coverage_cap_mm: f64,
    /// Run stage 1 this many subdivision passes before the dense template, then prolongate
    /// its offsets by the remaining Butterfly passes
    /// ([`Registration::with_coarse_stage1`]); 0 (the paper): stage 1 on the dense
    /// template. At most the subdivision's passes − 1.
    #[serde(default)]
    pub coarse_to_fine: u32,
}

fn yes() -> bool {
    true
}

fn default_coverage_cap_mm() -> f64 {
    10.0
}

impl Default for RegisterOptions {
    fn default() -> Self {
        RegisterOptions {
            registration: RegistrationConfig::default(),
            subdivision: SubdivisionParams::HEADCRAFT,
            input_scale: 1.0,
            masks: StageMasks::Everywhere,
            layout: None,
            map_resolution: 1024,
            map_padding: 8,
            training_size: 256,
            clean_scans: true,
            scan_cleanup: ScanCleanup::default(),
            coverage_cap_mm: default_coverage_cap_mm(),
            coarse_to_fine: 0,
        }
    }
}

/// Offset-map resolutions a registration bakes (`--map-resolution` and the config's
/// `map_resolution`): the official 1024 and room either side, bounded so that a corrupted
/// config cannot ask for an unbounded map.
pub const MAP_RESOLUTIONS: std::ops::RangeInclusive<usize> = 16..=4096;

impl RegisterOptions {
    /// Read a registration config (`--config`, TOML; the `registration.toml` every output
    /// keeps) and [`RegisterOptions::validate`] it; errors name the file.
    pub fn load(path: &Path) -> anyhow::Result<RegisterOptions> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let options = toml::from_str::<RegisterOptions>(&text)
            .with_context(|| format!("{}: not a registration config", path.display()))?;
        options
            .validate()
            .with_context(|| format!("{}: invalid registration config", path.display()))?;
        Ok(options)
    }

    /// Every number within what a registration can run with: the same bounds as the
    /// command-line flags, finite positive scales, finite non-negative weights and
    /// thresholds. Checked where a config is read, before anything is sized from it.
    pub fn validate(&self) -> anyhow::Result<()> {
        if !(self.input_scale.is_finite() && self.input_scale > 0.0) {
            bail!("input_scale must be positive, got {}", self.input_scale);
        }
        if !MAP_RESOLUTIONS.contains(&self.map_resolution) {
            bail!(
                "map_resolution must be within {MAP_RESOLUTIONS:?}, got {}",
                self.map_resolution
            );
        }
        // The training sample is resampled from the map, so it may be finer than the map.
        if !(1..=*MAP_RESOLUTIONS.end()).contains(&self.training_size) {
            bail!(
                "training_size must be within 1..={}, got {}",
                MAP_RESOLUTIONS.end(),
                self.training_size
            );
        }
        if self.map_padding as usize > self.map_resolution {
            bail!(
                "map_padding {} exceeds the map resolution {}",
                self.map_padding,
                self.map_resolution
            );
        }
        if self.coarse_to_fine > 0 {
            self.subdivision
                .split(self.coarse_to_fine)
                .context("coarse_to_fine")?;
        }
        self.registration.validate()?;
        self.scan_cleanup.validate().context("scan_cleanup")?;
        Ok(())
    }
}

/// The error of the template before registration and after each stage (mm, FLAME scale).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct ErrorMm {
    pub initial: StageError,
    pub stage1: Option<StageError>,
    pub stage2: Option<StageError>,
}

/// One registration's error against the ground truth, when there is one, and against
/// the scan (mm, FLAME scale).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct StageError {
    /// Against the ground-truth displaced surface (`gt_dense.ply` beside the scan, as
    /// `headcraft synth` writes it): accuracy (registration vertices → truth),
    /// completeness (truth vertices → registration), mean, median and p90, and the mean
    /// angle between the registration's vertex normals and the truth's at the closest
    /// points ([`two_way_error`]).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub truth: Option<TwoWayError>,
    /// Cleaned scan points → registration over the region the registration covers: points
    /// whose closest registration point is on no boundary of it and at most
    /// [`RegisterOptions::coverage_cap_mm`] away ([`covered_scan_distance`]).
    pub scan: CoveredDistance,
}

impl StageError {
    /// Accuracy and completeness means as `a/c`, or `~m` (the scan → registration median)
    /// without ground truth.
    pub fn brief(&self) -> String {
        match (&self.truth, &self.scan.stats) {
            (Some(t), _) => format!("{:.3}/{:.3}", t.accuracy.mean, t.completeness.mean),
            (None, Some(s)) => format!("~{:.3}", s.median),
            (None, None) => "-".into(),
        }
    }
}

/// One scan's line in `summary.json` (also `result.json` in its output folder).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct ScanReport {
    pub subject: String,
    pub expression: String,
    /// `ok`, `failed` or `skipped` (finished by an earlier run).
    pub status: String,
    pub seconds: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dense_vertices: Option<usize>,
    /// Dense vertices stage 1 / stage 2 may move.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub free_vertices: Option<[usize; 2]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage1_final: Option<LossRecord>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage2_final: Option<LossRecord>,
    /// Stage 1's iterations run (fewer than its budget when its convergence rule stopped
    /// it) and mean time per iteration.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub stage1_run: Option<StageRun>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub stage2_run: Option<StageRun>,
    /// Stage 1's convergence-rule window checks: the loss and offset change at every
    /// check (absent on the fixed schedule).
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub stage1_checks: Vec<WindowCheck>,
    #[serde(skip_serializing_if = "Vec::is_empty", default)]
    pub stage2_checks: Vec<WindowCheck>,
    /// The fold-over repair after each stage: faces flipped before and after, vertices
    /// moved back (absent with `unfold_rounds = 0`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub stage1_unfold: Option<UnfoldReport>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub stage2_unfold: Option<UnfoldReport>,
    /// Faces whose normal points against the template's (spikes fold faces over).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flipped_face_fraction: Option<f64>,
    /// Largest offset at a vertex that both stages freeze (must be exactly 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_frozen_offset: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_mm: Option<ErrorMm>,
    /// What scan preparation removed (absent with `--no-scan-cleanup`).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub scan_cleanup: Option<CleanupReport>,
    /// The scan's training sample (`training_sample.npy`, working units) when this run
    /// made it, for callers that go on with it; not part of the JSON.
    #[serde(skip)]
    pub training_sample: Option<UvMap>,
}

/// The files every finished scan folder holds.
pub const SCAN_OUTPUTS: &[&str] = &[
    "registered.ply",
    "template_dense.ply",
    "displacements.npy",
    "loss.csv",
    "loss.png",
    "renders.png",
    "registration.toml",
    "result.json",
];

/// The files a scan folder also holds when a UV layout is given.
pub const MAP_OUTPUTS: &[&str] = &[
    "offset_map.npy",
    "offset_map.png",
    "offset_map_coverage.png",
    "training_sample.npy",
    "offset_map_preview.png",
];

/// Register one scan folder; returns the report and writes the outputs into `dest`
/// (staged, then renamed).
pub fn register_scan(
    entry: &ScanEntry,
    dest: &Path,
    options: &RegisterOptions,
    device: &burn::tensor::Device,
    mut progress: impl FnMut(Stage, &LossRecord),
) -> anyhow::Result<ScanReport> {
    let start = Instant::now();
    let to_metres = 1.0 / options.input_scale;
    let coarse = read_mesh(entry.dir.join("flame.ply"))?.map_positions(|p| p * to_metres)?;
    let cleanup = options.clean_scans.then_some(&options.scan_cleanup);
    let (scan, scan_cleanup) = read_scan(&entry.dir.join("scan.ply"), to_metres, cleanup)?;
    let DenseTemplate {
        subdivision: dense,
        template,
        layout: dense_layout,
    } = dense_template(&coarse, options)
        .with_context(|| format!("subdividing {}", entry.dir.join("flame.ply").display()))?;
    let (free1, free2, unseen) = stage_masks(
        &options.masks,
        &dense.operator,
        &coarse,
        template.num_vertices(),
    )?;
    let registration = Registration::new(
        &template,
        &scan,
        &free1,
        &free2,
        &options.registration,
        device,
    )?
    .with_unseen(&unseen)?;
    let registration = match coarse_stage1_level(&coarse, &template, options)? {
        Some((level, prolongation)) => {
            registration.with_coarse_stage1(&level, prolongation, &scan)?
        }
        None => registration,
    };
    let result = registration.run(&mut progress)?;

    let gt = entry.dir.join("gt_dense.ply");
    let truth = if gt.is_file() {
        let mesh = read_mesh(&gt)?.map_positions(|p| p * to_metres)?;
        Some(ReferenceSurface::new(mesh).with_context(|| format!("{}", gt.display()))?)
    } else {
        None
    };
    let stage_error = |offsets: &[Vec3]| -> anyhow::Result<StageError> {
        let mesh = template.displaced(offsets)?;
        let truth = match &truth {
            Some(t) => Some(two_way_error(&mesh, t)?.scaled(1000.0)),
            None => None,
        };
        let cap = options.coverage_cap_mm / 1000.0;
        let scan = covered_scan_distance(&scan.points, &mesh, cap)?.scaled(1000.0);
        Ok(StageError { truth, scan })
    };
    let error_mm = Some(ErrorMm {
        initial: stage_error(&vec![Vec3::ZERO; template.num_vertices()])?,
        stage1: result
            .stage1
            .as_ref()
            .map(|r| stage_error(&r.offsets))
            .transpose()?,
        stage2: result
            .stage2
            .as_ref()
            .map(|r| stage_error(&r.offsets))
            .transpose()?,
    });
    let frozen_max = free1
        .iter()
        .zip(&free2)
        .zip(&result.offsets)
        .filter(|((a, b), _)| !**a && !**b)
        .map(|(_, d)| d.length() as f64)
        .fold(0.0, f64::max);
    let report = ScanReport {
        subject: entry.subject.clone(),
        expression: entry.expression.clone(),
        status: "ok".into(),
        seconds: start.elapsed().as_secs_f64(),
        message: None,
        dense_vertices: Some(template.num_vertices()),
        free_vertices: Some([
            free1.iter().filter(|f| **f).count(),
            free2.iter().filter(|f| **f).count(),
        ]),
        stage1_final: result
            .stage1
            .as_ref()
            .and_then(|r| r.history.last().copied()),
        stage2_final: result
            .stage2
            .as_ref()
            .and_then(|r| r.history.last().copied()),
        stage1_run: result.stage1.as_ref().map(|r| r.run),
        stage2_run: result.stage2.as_ref().map(|r| r.run),
        stage1_unfold: result.stage1.as_ref().and_then(|r| r.unfold),
        stage2_unfold: result.stage2.as_ref().and_then(|r| r.unfold),
        stage1_checks: result
            .stage1
            .as_ref()
            .map(|r| r.checks.clone())
            .unwrap_or_default(),
        stage2_checks: result
            .stage2
            .as_ref()
            .map(|r| r.checks.clone())
            .unwrap_or_default(),
        flipped_face_fraction: Some(
            flipped_faces(&template, &result.offsets)?.len() as f64
                / template.num_faces().max(1) as f64,
        ),
        max_frozen_offset: Some(frozen_max),
        error_mm,
        scan_cleanup,
        training_sample: None,
    };

    // A folder at `dest` was not made by a registration (ours always hold `result.json`
    // and are skipped or refused before this): it is left alone.
    let not_ours = |e: OutputError| match e {
        OutputError::NotEmpty(_) | OutputError::NotAFolder(_) | OutputError::Appeared(_) => {
            anyhow::anyhow!("{}: {}", dest.display(), NOT_A_REGISTRATION)
        }
        e => e.into(),
    };
    let claimed = NewOutput::prepare(dest).map_err(not_ours)?;
    let staging = claimed.staging();
    let back = |m: &TriMesh| m.map_positions(|p| p * options.input_scale);
    let enc = PlyEncoding::BinaryLittleEndian;
    write_ply(
        staging.join("registered.ply"),
        &back(&result.registered)?,
        enc,
    )?;
    write_ply(staging.join("template_dense.ply"), &back(&template)?, enc)?;
    let flat: Vec<f32> = result
        .offsets
        .iter()
        .flat_map(|d| (*d * options.input_scale).to_array())
        .collect();
    let arr = ndarray::ArrayD::from_shape_vec(vec![result.offsets.len(), 3], flat)?;
    write_npy(staging.join("displacements.npy"), &arr)?;
    write_loss_log(staging, &result)?;
    write_renders(&staging.join("renders.png"), &template, &result.registered)?;
    let training_sample = match &dense_layout {
        Some(layout) => Some(write_offset_map(
            staging,
            &template,
            &result.registered,
            layout,
            options,
        )?),
        None => None,
    };
    let toml = toml::to_string(options).context("serialising the options")?;
    hc_geom::io::write_atomic(staging.join("registration.toml"), toml.as_bytes())?;
    let json = serde_json::to_string_pretty(&report)?;
    hc_geom::io::write_atomic(staging.join("result.json"), json.as_bytes())?;
    claimed.commit().map_err(not_ours)?;
    Ok(ScanReport {
        training_sample,
        ..report
    })
}

/// The options a synthetic dataset in `data` (as `synth` writes it) is registered with by
/// `demo` and `bench table1`: the paper's two stages with `iterations` Adam steps each, its
/// masks from `data/regions.json` (stage 1 moves the scalp, back and neck; stage 2 freezes
/// the ears, eyeballs and inner mouth), the dataset's `template.obj` layout, offset maps of
/// `map_resolution`² and training samples of `training_size`².
pub fn synthetic_dataset_options(
    data: &Path,
    iterations: [usize; 2],
    subdivision: SubdivisionParams,
    map_resolution: usize,
    training_size: usize,
) -> RegisterOptions {
    RegisterOptions {
        registration: RegistrationConfig {
            stage1: StageConfig {
                iterations: iterations[0],
                ..StageConfig::paper_stage1()
            },
            stage2: StageConfig {
                iterations: iterations[1],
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
            unseen: None,
        },
        subdivision,
        layout: Some(data.join("template.obj")),
        map_resolution,
        training_size,
        ..RegisterOptions::default()
    }
}

/// The dense template a registration of `coarse` (FLAME metres) starts from.
pub struct DenseTemplate {
    /// The subdivision (in working units) and its operator.
    pub subdivision: hc_geom::subdiv::Subdivision,
    /// Its mesh in FLAME metres, without face-corner UVs.
    pub template: TriMesh,
    /// The UV layout carried to it, when `options.layout` names one.
    pub layout: Option<UvLayout>,
}

/// `coarse` subdivided as `options.subdivision` says (in working units, where HeadCraft's
/// adaptive thresholds are set) and `options.layout` carried onto the result.
pub fn dense_template(
    coarse: &TriMesh,
    options: &RegisterOptions,
) -> anyhow::Result<DenseTemplate> {
    let s = options.registration.working_scale;
    let (subdivision, parents) =
        subdivide_with_parents(&coarse.map_positions(|p| p * s)?, &options.subdivision)?;
    let template = subdivision
        .mesh
        .map_positions(|p| p / s)?
        .with_corner_uvs(None)?;
    let layout = match &options.layout {
        Some(path) => {
            let coarse_layout = read_coarse_layout(path, coarse)?;
            Some(transfer_layout(&parents, coarse.faces(), &coarse_layout)?)
        }
        None => None,
    };
    Ok(DenseTemplate {
        subdivision,
        template,
        layout,
    })
}

/// The coarser level stage 1 runs on when `options.coarse_to_fine` > 0: `coarse` (FLAME
/// metres) subdivided `coarse_to_fine` passes short of `options.subdivision` (in FLAME
/// metres), and the Butterfly operator of the remaining passes, which carries it to
/// `template`. Errors when the cut is out of range or the levels do not nest.
pub fn coarse_stage1_level(
    coarse: &TriMesh,
    template: &TriMesh,
    options: &RegisterOptions,
) -> anyhow::Result<Option<(TriMesh, hc_geom::subdiv::SubdivisionOperator)>> {
    if options.coarse_to_fine == 0 {
        return Ok(None);
    }
    let (head, tail) = options
        .subdivision
        .split(options.coarse_to_fine)
        .context("coarse_to_fine")?;
    let s = options.registration.working_scale;
    let level = subdivide(&coarse.map_positions(|p| p * s)?, &head)?;
    let fine = subdivide(&level.mesh, &tail)?;
    if fine.mesh.faces() != template.faces() {
        anyhow::bail!(
            "coarse_to_fine: the subdivision cut {} passes early does not nest in the dense \
             template ({} faces refined against {})",
            options.coarse_to_fine,
            fine.mesh.num_faces(),
            template.num_faces()
        );
    }
    Ok(Some((
        level.mesh.map_positions(|p| p / s)?.with_corner_uvs(None)?,
        fine.operator,
    )))
}

/// The training sample (`[6, S, S]`, working units) a perfect registration of the
/// synthetic scan in `dir` would bake: its true displaced surface `gt_dense.ply` over the
/// dense template of its true coarse head `gt_flame.ply`. This is the ground-truth map of
/// the scan, for controls that separate registration error from generative error; it
/// needs `options.layout` and a subdivision that reproduces the synthesis' dense topology
/// (uniform Butterfly with the dataset's dense levels).
pub fn truth_training_sample(dir: &Path, options: &RegisterOptions) -> anyhow::Result<UvMap> {
    let to_metres = 1.0 / options.input_scale;
    let coarse_path = dir.join("gt_flame.ply");
    let dense_path = dir.join("gt_dense.ply");
    let coarse = read_mesh(&coarse_path)?.map_positions(|p| p * to_metres)?;
    let truth = read_mesh(&dense_path)?.map_positions(|p| p * to_metres)?;
    let dense = dense_template(&coarse, options)
        .with_context(|| format!("subdividing {}", coarse_path.display()))?;
    let layout = dense
        .layout
        .as_ref()
        .context("a ground-truth map needs the registration's UV layout")?;
    if truth.faces() != dense.template.faces() {
        bail!(
            "{}: its topology ({} vertices) is not the dense template's ({} vertices); \
             subdivide as the dataset was synthesised (uniform, its dense levels)",
            dense_path.display(),
            truth.num_vertices(),
            dense.template.num_vertices()
        );
    }
    Ok(bake_training_sample(&dense.template, &truth, layout, options)?.1)
}

/// The offset map of `registered` over `template` through `layout` (FLAME metres) and its
/// `[6, S, S]` training sample in working units.
fn bake_training_sample(
    template: &TriMesh,
    registered: &TriMesh,
    layout: &UvLayout,
    options: &RegisterOptions,
) -> anyhow::Result<(hc_geom::uv::Baked, UvMap)> {
    let baked = bake_offset_map(
        template,
        registered,
        layout,
        &BakeOptions::square(options.map_resolution, options.map_padding),
    )?;
    let working = baked.map.clone().scaled(options.registration.working_scale);
    let sample = to_training_sample(&working, options.training_size)?;
    Ok((baked, sample))
}

/// A scan file as a mesh (its faces kept for point-to-surface) or, when it has no faces,
/// as a point cloud (normals required unless `cleanup` estimates them), in FLAME metres;
/// cleaned by `cleanup` when given, with its report.
fn read_scan(
    path: &Path,
    to_metres: f32,
    cleanup: Option<&ScanCleanup>,
) -> anyhow::Result<(Scan, Option<CleanupReport>)> {
    let Some(cleanup) = cleanup else {
        return Ok((read_scan_as_is(path, to_metres)?, None));
    };
    let context = || format!("{}", path.display());
    let prepared = read_prepared_scan(path, to_metres, cleanup)?;
    let report = prepared.report;
    let scan = if prepared.mesh.num_faces() > 0 {
        Scan::from_mesh(prepared.mesh)
    } else {
        Scan::from_points(prepared.mesh.into_parts().0, prepared.normals)
    };
    Ok((scan.with_context(context)?, Some(report)))
}

/// Read a scan file (mesh, or point set with or without normals) scaled by `to_metres`
/// and prepare it ([`prepare_soup`], [`prepare_points`]: normals estimated for a point set
/// that has none).
pub fn read_prepared_scan(
    path: &Path,
    to_metres: f32,
    cleanup: &ScanCleanup,
) -> anyhow::Result<PreparedScan> {
    let context = || format!("{}", path.display());
    Ok(match read_mesh_soup(path) {
        Ok(soup) if !soup.faces.is_empty() => {
            let points: Vec<Vec3> = soup.positions.iter().map(|p| *p * to_metres).collect();
            prepare_soup(&points, &soup.faces, None, cleanup).with_context(context)?
        }
        _ => {
            let cloud = read_point_cloud(path)?;
            if cloud.normals.is_none() && !cleanup.estimate_normals {
                bail!(
                    "{}: a scan without faces needs per-point normals",
                    path.display()
                );
            }
            let points: Vec<Vec3> = cloud.points.iter().map(|p| *p * to_metres).collect();
            prepare_points(&points, cloud.normals.as_deref(), cleanup).with_context(context)?
        }
    })
}

/// [`read_scan`] without cleanup.
fn read_scan_as_is(path: &Path, to_metres: f32) -> anyhow::Result<Scan> {
    match read_mesh(path) {
        Ok(mesh) if mesh.num_faces() > 0 => {
            Ok(Scan::from_mesh(mesh.map_positions(|p| p * to_metres)?)
                .with_context(|| format!("{}", path.display()))?)
        }
        _ => {
            let cloud = read_point_cloud(path)?;
            let normals = cloud.normals.with_context(|| {
                format!(
                    "{}: a scan without faces needs per-point normals",
                    path.display()
                )
            })?;
            let points = cloud.points.iter().map(|p| *p * to_metres).collect();
            Ok(
                Scan::from_points(points, normals)
                    .with_context(|| format!("{}", path.display()))?,
            )
        }
    }
}

/// A layout of the coarse head from `.obj` `vt` (faces must match) or `.npy` corner UVs.
pub fn read_coarse_layout(path: &Path, coarse: &TriMesh) -> anyhow::Result<UvLayout> {
    let is_obj = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("obj"));
    let layout = if is_obj {
        let (layout, faces) = read_layout_obj(path)?;
        if faces != coarse.faces() {
            bail!(
                "{}: its faces are not the coarse head's ({} vs {} faces)",
                path.display(),
                faces.len(),
                coarse.num_faces()
            );
        }
        layout
    } else {
        read_layout_npy(path)?
    };
    layout
        .check_topology(coarse.num_vertices(), coarse.faces())
        .with_context(|| format!("{}", path.display()))?;
    Ok(layout)
}

/// Per dense vertex: free in stage 1, free in stage 2, unseen (no source of the data term's
/// template → scan direction).
fn stage_masks(
    masks: &StageMasks,
    operator: &hc_geom::subdiv::SubdivisionOperator,
    coarse: &TriMesh,
    v: usize,
) -> anyhow::Result<(Vec<bool>, Vec<bool>, Vec<bool>)> {
    match masks {
        StageMasks::Everywhere => Ok((vec![true; v], vec![true; v], vec![false; v])),
        StageMasks::UvMasks {
            layout,
            stage1,
            stage2,
        } => {
            let layout = read_coarse_layout(layout, coarse)?;
            let nc = coarse.num_vertices();
            let mut regions = VertexRegions::default();
            for (name, png) in [("stage1", stage1), ("stage2", stage2)] {
                let image = read_png(png)?;
                let free = vertex_mask_from_uv_mask(&image, 0, 0.5, nc, coarse.faces(), &layout)
                    .with_context(|| format!("{}", png.display()))?;
                let ids = (0..nc as u32).filter(|&i| free[i as usize]).collect();
                regions.insert(name, ids);
            }
            let dense = operator.carry_regions(&regions)?;
            Ok((
                dense.mask(&["stage1"], v)?,
                dense.mask(&["stage2"], v)?,
                vec![false; v],
            ))
        }
        StageMasks::Regions {
            file,
            stage1,
            stage2_frozen,
            unseen,
        } => {
            let coarse = VertexRegions::load_json(file, operator.num_coarse())?;
            let dense = operator.carry_regions(&coarse)?;
            let mask = |names: &[String]| -> anyhow::Result<Vec<bool>> {
                let names: Vec<&str> = names.iter().map(String::as_str).collect();
                dense
                    .mask(&names, v)
                    .with_context(|| format!("{}", file.display()))
            };
            let frozen = mask(stage2_frozen)?;
            let unseen = match unseen {
                Some(names) => names.clone(),
                None => unseen_regions()
                    .into_iter()
                    .filter(|name| coarse.get(name).is_some())
                    .collect(),
            };
            Ok((
                mask(stage1)?,
                frozen.iter().map(|f| !f).collect(),
                mask(&unseen)?,
            ))
        }
    }
}

/// The offset map (registered − template, FLAME metres) through the dense `layout`: `.npy`,
/// the official 16-bit PNG (working units, ±20), its coverage, the `[6, S, S]` training
/// sample (working units, as the released registrations store them; returned) and a
/// preview.
fn write_offset_map(
    dir: &Path,
    template: &TriMesh,
    registered: &TriMesh,
    layout: &UvLayout,
    options: &RegisterOptions,
) -> anyhow::Result<UvMap> {
    let r = options.map_resolution;
    let (baked, sample) = bake_training_sample(template, registered, layout, options)?;
    let ws = options.registration.working_scale;
    // The `.npy` in mesh units (FLAME metres), the PNG in the official working units.
    write_map(dir.join("offset_map.npy"), &baked.map, ws)?;
    write_map(dir.join("offset_map.png"), &baked.map, ws)?;
    let coverage: Vec<u16> = baked
        .covered
        .iter()
        .map(|&c| if c { 255 } else { 0 })
        .collect();
    write_png(
        dir.join("offset_map_coverage.png"),
        &Image::new(r as u32, r as u32, 1, 8, coverage)?,
    )?;
    write_map(dir.join("training_sample.npy"), &sample, WORKING_UNITS)?;
    write_png(
        dir.join("offset_map_preview.png"),
        &preview_map(&baked.map)?,
    )?;
    Ok(sample)
}

/// Front and side renders of the template (top row) and the registration (bottom row).
fn write_renders(path: &Path, template: &TriMesh, registered: &TriMesh) -> anyhow::Result<()> {
    let views = [
        OrthoView::looking(-Vec3::Z, 256),
        OrthoView::looking(Vec3::X, 256),
        OrthoView::looking(Vec3::Z, 256),
    ];
    let rows = [
        render_shaded_views(template, &views)?,
        render_shaded_views(registered, &views)?,
    ];
    let (w, h) = (rows[0].width, rows[0].height + rows[1].height);
    let data: Vec<u16> = rows.iter().flat_map(|r| r.data.iter().copied()).collect();
    write_png(path, &Image::new(w, h, 1, 8, data)?)?;
    Ok(())
}

/// `loss.csv` (one row per iteration of each stage) and `loss.png` (total, data, edge and
/// Laplacian terms over both stages, log scale; the stage-2 weights differ, so the curves
/// jump where it starts).
pub fn write_loss_log(
    dir: &Path,
    result: &hc_optim::register::RegistrationResult,
) -> anyhow::Result<()> {
    let mut csv = String::from("stage,iteration,total,chamfer,edge,laplacian\n");
    let mut history = Vec::new();
    for (stage, r) in [(1, &result.stage1), (2, &result.stage2)] {
        for r in r.iter().flat_map(|s| &s.history) {
            csv += &format!(
                "{stage},{},{},{},{},{}\n",
                r.iteration, r.total, r.chamfer, r.edge, r.laplacian
            );
            history.push(*r);
        }
    }
    hc_geom::io::write_atomic(dir.join("loss.csv"), csv.as_bytes())?;
    let col = |f: fn(&LossRecord) -> f64| -> Vec<f64> { history.iter().map(f).collect() };
    let curves = [
        (col(|r| r.total), [0, 0, 0]),
        (col(|r| r.chamfer), [200, 40, 40]),
        (col(|r| r.edge), [40, 120, 200]),
        (col(|r| r.laplacian), [40, 160, 60]),
    ];
    let series: Vec<Series> = curves
        .iter()
        .map(|(values, rgb)| Series { values, rgb: *rgb })
        .collect();
    line_plot_png(dir.join("loss.png"), &series, 640, 360, true)?;
    Ok(())
}

/// The whole run's summary (`summary.json`, or `summary-k-of-n.json` for a shard).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct DatasetSummary {
    pub data: PathBuf,
    pub out: PathBuf,
    pub shard: String,
    pub scans: Vec<ScanReport>,
    /// Wall time of the run, seconds (discovery, every scan, the summary's preparation).
    #[serde(default)]
    pub seconds: f64,
    /// Scans registered (`ok`) per hour of [`Self::seconds`]; absent when the run
    /// registered none.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub scans_per_hour: Option<f64>,
}

impl DatasetSummary {
    pub fn count(&self, status: &str) -> usize {
        self.scans.iter().filter(|s| s.status == status).count()
    }
}

/// `registered` scans in `seconds`, per hour; `None` without any, or without time.
pub fn scans_per_hour(registered: usize, seconds: f64) -> Option<f64> {
    (registered > 0 && seconds > 0.0).then(|| registered as f64 * 3600.0 / seconds)
}

/// Why a scan's output folder that holds no `result.json` is not replaced.
const NOT_A_REGISTRATION: &str = "exists but holds no result.json, so it is not a finished \
     registration; it is left untouched (move it away to register this scan)";

/// What became of the hidden staging folders (`.EXPRESSION.partial-PID`) of this shard's
/// scans found at the start of a run.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StaleStaging {
    /// Left by a process that is gone, holding only files a registration writes: removed.
    pub removed: Vec<PathBuf>,
    /// Of a running process (another shard or run), or holding files a registration
    /// does not write: kept, and never read.
    pub kept: Vec<PathBuf>,
}

/// The process id in a staging folder name `.{expression}.partial-PID`, if it is one.
fn staging_pid(name: &str, expression: &str) -> Option<u32> {
    let pid = name.strip_prefix('.')?.strip_prefix(expression)?;
    let pid = pid.strip_prefix(".partial-")?;
    // Only digits: `u32::from_str` would also take a leading `+`.
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Whether every entry of `dir` is a plain file a registration writes into its staging
/// folder: an output ([`SCAN_OUTPUTS`], [`MAP_OUTPUTS`]) or the temporary name of one
/// being written atomically (`.NAME.tmpPID`).
fn holds_only_scan_outputs(dir: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return false;
    };
    let known = |n: &str| SCAN_OUTPUTS.contains(&n) || MAP_OUTPUTS.contains(&n);
    entries.into_iter().all(|e| {
        let Ok(e) = e else { return false };
        let name = e.file_name().to_string_lossy().into_owned();
        let temporary = hc_geom::io::temporary_target(&name).is_some_and(|(n, _)| known(n));
        let is_file = e.file_type().is_ok_and(|t| t.is_file());
        is_file && (known(&name) || temporary)
    })
}

/// Clear the staging folders that killed runs left beside the output folders of `entries`:
/// one whose process is gone (or is this process's id, reused: this run has staged
/// nothing yet) and that holds only registration outputs is removed; any other is kept.
/// Nothing but `.EXPRESSION.partial-PID` folders of these scans is looked at.
pub fn clear_stale_staging(out: &Path, entries: &[ScanEntry]) -> StaleStaging {
    let mut stale = StaleStaging::default();
    let me = std::process::id();
    let mut seen = std::collections::HashSet::new();
    for e in entries {
        let parent = out.join(&e.subject);
        let Ok(listing) = std::fs::read_dir(&parent) else {
            continue;
        };
        for item in listing.flatten() {
            let name = item.file_name().to_string_lossy().into_owned();
            let Some(pid) = staging_pid(&name, &e.expression) else {
                continue;
            };
            let path = item.path();
            if !seen.insert(path.clone()) || !item.file_type().is_ok_and(|t| t.is_dir()) {
                continue;
            }
            let gone = pid == me || !hc_geom::io::process_may_run(pid);
            if gone && holds_only_scan_outputs(&path) && std::fs::remove_dir_all(&path).is_ok() {
                stale.removed.push(path);
            } else {
                stale.kept.push(path);
            }
        }
    }
    stale
}

/// A shard's output folder already holds finished registrations and the caller did not
/// ask to resume.
#[derive(Debug, thiserror::Error)]
#[error("{}: {count} scan(s) of this shard are already registered there", out.display())]
pub struct AlreadyRegistered {
    pub out: PathBuf,
    pub count: usize,
}

/// Register this shard's scans of `data` into `out`. Finished scans (their folder has a
/// `result.json`) are skipped with `resume` and refused without it ([`AlreadyRegistered`]);
/// a failing scan is reported and the others go on; a scan whose output folder exists
/// without a `result.json` fails and the folder is left as it is. Staging folders that
/// killed runs left are cleared first ([`clear_stale_staging`]). Progress: the scans at
/// level 0, one scan's iterations at level 1. Writes the summary and returns it.
pub fn register_dataset(
    data: &Path,
    out: &Path,
    shard: Shard,
    resume: bool,
    options: &RegisterOptions,
    device: &burn::tensor::Device,
    progress: &dyn ProgressSink,
) -> anyhow::Result<DatasetSummary> {
    let run_start = Instant::now();
    options.validate()?;
    let entries = shard.select(&discover_scans(data)?);
    let dest = |e: &ScanEntry| out.join(&e.subject).join(&e.expression);
    let finished: Vec<bool> = entries
        .iter()
        .map(|e| dest(e).join("result.json").is_file())
        .collect();
    if !resume && finished.iter().any(|f| *f) {
        return Err(AlreadyRegistered {
            out: out.to_path_buf(),
            count: finished.iter().filter(|f| **f).count(),
        }
        .into());
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let stale = clear_stale_staging(out, &entries);
    for p in &stale.removed {
        progress.note(&format!(
            "removed {}: staged by a run that was stopped",
            p.display()
        ));
    }
    for p in &stale.kept {
        progress.note(&format!(
            "left {} alone: its process is running or it holds other files",
            p.display()
        ));
    }
    progress.start(0, "scans", entries.len() as u64);
    let (one, two) = options.registration.runs();
    let iterations = one as usize * options.registration.stage1.iterations
        + two as usize * options.registration.stage2.iterations;
    let mut reports = Vec::with_capacity(entries.len());
    for (k, (entry, done)) in entries.iter().zip(finished).enumerate() {
        progress.advance(0, k as u64, &entry.id());
        let report = if done {
            skipped(entry, &dest(entry))
        } else if dest(entry).exists() {
            let message = format!("{}: {NOT_A_REGISTRATION}", dest(entry).display());
            progress.note(&format!("{}: failed: {message}", entry.id()));
            ScanReport {
                subject: entry.subject.clone(),
                expression: entry.expression.clone(),
                status: "failed".into(),
                message: Some(message),
                ..ScanReport::default()
            }
        } else {
            progress.start(1, "stage 1", iterations as u64);
            let t = Instant::now();
            let mut step = 0u64;
            let mut current = Stage::One;
            let report = register_scan(entry, &dest(entry), options, device, |stage, r| {
                if stage != current {
                    current = stage;
                    progress.start(1, "stage 2", iterations as u64);
                }
                step += 1;
                progress.advance(1, step, &format!("loss {:.4}", r.total));
            });
            progress.finish(1);
            report.unwrap_or_else(|e| {
                let message = format!("{:#}", e);
                progress.note(&format!("{}: failed: {message}", entry.id()));
                ScanReport {
                    subject: entry.subject.clone(),
                    expression: entry.expression.clone(),
                    status: "failed".into(),
                    seconds: t.elapsed().as_secs_f64(),
                    message: Some(message),
                    ..ScanReport::default()
                }
            })
        };
        reports.push(report);
    }
    progress.advance(0, entries.len() as u64, "");
    progress.finish(0);
    let seconds = run_start.elapsed().as_secs_f64();
    let registered = reports.iter().filter(|r| r.status == "ok").count();
    let summary = DatasetSummary {
        data: data.to_path_buf(),
        out: out.to_path_buf(),
        shard: format!("{}/{}", shard.index, shard.count),
        scans: reports,
        seconds,
        scans_per_hour: scans_per_hour(registered, seconds),
    };
    let name = if shard.count == 1 {
        "summary.json".to_string()
    } else {
        format!("summary-{}-of-{}.json", shard.index, shard.count)
    };
    let json = serde_json::to_string_pretty(&summary)?;
    hc_geom::io::write_atomic(out.join(name), json.as_bytes())?;
    Ok(summary)
}

/// A finished scan's earlier report, marked skipped.
fn skipped(entry: &ScanEntry, dest: &Path) -> ScanReport {
    let earlier = std::fs::read_to_string(dest.join("result.json"))
        .ok()
        .and_then(|s| serde_json::from_str::<ScanReport>(&s).ok());
    let mut r = earlier.unwrap_or(ScanReport {
        subject: entry.subject.clone(),
        expression: entry.expression.clone(),
        ..ScanReport::default()
    });
    r.status = "skipped".into();
    r
}
