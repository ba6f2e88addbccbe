//! `headcraft register`: two-stage registration of an NPHM-layout dataset.

use std::path::PathBuf;

use anyhow::bail;
use clap::{Args, ValueEnum};
use hc_optim::register::{
    Convergence, DataTerm, NearestSearch, NormalOffsets, RegistrationConfig, StageRun, Stages,
};

use super::Report;
use super::device::DeviceArg;
use super::progress::Bars;
use crate::pipeline::dataset::Shard;
use crate::pipeline::register::{
    AlreadyRegistered, DatasetSummary, MAP_RESOLUTIONS, RegisterOptions, StageError, StageMasks,
    register_dataset,
};

#[derive(Debug, Args)]
pub struct RegisterArgs {
    /// Dataset root: `<subject>/<expression>/{scan.ply, flame.ply}`.
    #[arg(long)]
    pub data: PathBuf,
    /// Output root: `<subject>/<expression>/` per scan, and `summary.json`.
    #[arg(long)]
    pub out: PathBuf,
    /// Register only shard k of n (0-based), e.g. a Slurm array task.
    #[arg(long, default_value = "0/1")]
    pub shard: Shard,
    /// Skip scans already registered in OUT (without it, finished scans are an error).
    #[arg(long)]
    pub resume: bool,
    /// A TOML file of registration options (as written beside every output);
    /// the flags below override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// File units per FLAME metre (4 for NPHM; 1 for `headcraft synth`).
    #[arg(long)]
    pub input_scale: Option<f32>,
    /// Which stages run (the paper's Fig. 5 ablations).
    #[arg(long, value_enum)]
    pub stages: Option<StagesArg>,
    /// The data term.
    #[arg(long, value_enum)]
    pub data_term: Option<DataTermArg>,
    /// Stage 2's parametrisation: one scalar per vertex (paper) or per axis (official code).
    #[arg(long, value_enum)]
    pub normal_offsets: Option<NormalOffsetsArg>,
    /// Stage-1 iterations (paper: 1000).
    #[arg(long)]
    pub stage1_iterations: Option<usize>,
    /// Stage-2 iterations (paper: 1000).
    #[arg(long)]
    pub stage2_iterations: Option<usize>,
    /// `fixed`: every stage runs all its iterations (the paper). `converged`: a stage stops
    /// early once its loss and offsets settle (the default rule, or the config's).
    #[arg(long, value_enum)]
    pub schedule: Option<ScheduleArg>,
    /// Iterations between the convergence checks of both stages (with --schedule converged).
    #[arg(long, requires = "schedule")]
    pub converge_window: Option<usize>,
    /// Relative loss change over a window below which a stage may stop (both stages).
    #[arg(long, requires = "schedule")]
    pub converge_rel_tol: Option<f64>,
    /// Largest per-vertex offset change over a window below which a stage may stop
    /// (working units, 120 per metre; both stages).
    #[arg(long, requires = "schedule")]
    pub converge_offset_tol: Option<f64>,
    /// How the data term's nearest-neighbour searches carry over between iterations, in
    /// both stages (the same pairs every way; only the time differs). Default: cold in
    /// stage 1, tracked in stage 2 (`search` in each stage's config).
    #[arg(long, value_enum)]
    pub search: Option<SearchArg>,
    /// Run stage 1 this many subdivision passes before the dense template and prolongate
    /// its offsets by the remaining Butterfly passes (0: the paper, stage 1 on the dense
    /// template; at most the subdivision's passes − 1, i.e. 2 for HeadCraft's 3).
    #[arg(long)]
    pub coarse_to_fine: Option<u32>,
    /// Named vertex regions of the coarse head (JSON, e.g. flame_regions.json); without
    /// it every vertex moves in both stages.
    #[arg(long)]
    pub regions: Option<PathBuf>,
    /// Regions stage 1 moves (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "scalp,backside,neck")]
    pub stage1_regions: Vec<String>,
    /// Regions stage 2 keeps fixed (comma-separated).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "left_ear,right_ear,left_eyeball,right_eyeball,inner_mouth"
    )]
    pub stage2_frozen: Vec<String>,
    /// Regions inside the head that no scanner sees (comma-separated; empty: none): not
    /// pulled to the scan by the data term, still matched by scan points. Default: those of
    /// left_eyeball, right_eyeball, inner_mouth that the regions file has.
    #[arg(long, value_delimiter = ',')]
    pub unseen_regions: Option<Vec<String>>,
    /// Stage-1 UV mask (PNG, channel 0 ≥ 0.5 free; e.g.
    /// flame_uv_mask_stage1_allowed_no_face.png), read through --mask-layout.
    #[arg(long, requires_all = ["stage2_mask", "mask_layout"], conflicts_with = "regions")]
    pub stage1_mask: Option<PathBuf>,
    /// Stage-2 UV mask (PNG), read through --mask-layout.
    #[arg(long, requires_all = ["stage1_mask", "mask_layout"])]
    pub stage2_mask: Option<PathBuf>,
    /// The coarse head's layout the masks are drawn in (.npy face-corner UVs such as
    /// flame_triangle_uvs.npy, or an .obj with vt).
    #[arg(long)]
    pub mask_layout: Option<PathBuf>,
    /// Bake the offset map through this layout of the coarse head (.obj with vt on its
    /// topology, e.g. flame_uv_mod.obj or a synth dataset's template.obj; or .npy).
    #[arg(long)]
    pub layout: Option<PathBuf>,
    /// Offset-map resolution (official: 1024).
    #[arg(long)]
    pub map_resolution: Option<usize>,
    /// Register the scans as they are: no welding, face or outlier removal, no estimated
    /// normals (see `scan_cleanup` in the config for the single steps).
    #[arg(long)]
    pub no_scan_cleanup: bool,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print the summary as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum StagesArg {
    Both,
    Stage1Only,
    Stage2Only,
    WeakStage1,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ScheduleArg {
    Fixed,
    Converged,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SearchArg {
    /// Every iteration searches from scratch.
    Cold,
    /// Each query tries its previous pair first.
    Warm,
    /// Pairs certified from the previous searches, searched only where that fails.
    Tracked,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DataTermArg {
    Chamfer,
    PointToSurface,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum NormalOffsetsArg {
    Scalar,
    PerAxis,
}

impl RegisterArgs {
    /// The options: defaults, then `--config`, then the flags.
    fn options(&self) -> anyhow::Result<RegisterOptions> {
        let mut o = match &self.config {
            Some(path) => RegisterOptions::load(path)?,
            None => RegisterOptions::default(),
        };
        let r: &mut RegistrationConfig = &mut o.registration;
        if let Some(s) = self.stages {
            r.stages = match s {
                StagesArg::Both => Stages::Both,
                StagesArg::Stage1Only => Stages::Stage1Only,
                StagesArg::Stage2Only => Stages::Stage2Only,
                StagesArg::WeakStage1 => Stages::WeakStage1,
            };
        }
        if let Some(t) = self.data_term {
            r.data_term = match t {
                DataTermArg::Chamfer => DataTerm::Chamfer,
                DataTermArg::PointToSurface => DataTerm::PointToSurface,
            };
        }
        if let Some(k) = self.search {
            let search = match k {
                SearchArg::Cold => NearestSearch::Cold,
                SearchArg::Warm => NearestSearch::Warm,
                SearchArg::Tracked => NearestSearch::Tracked,
            };
            r.stage1.search = search;
            r.stage2.search = search;
        }
        if let Some(n) = self.normal_offsets {
            r.normal_offsets = match n {
                NormalOffsetsArg::Scalar => NormalOffsets::Scalar,
                NormalOffsetsArg::PerAxis => NormalOffsets::PerAxis,
            };
        }
        if let Some(n) = self.stage1_iterations {
            r.stage1.iterations = n;
        }
        if let Some(n) = self.stage2_iterations {
            r.stage2.iterations = n;
        }
        self.apply_schedule(r)?;
        if let Some(s) = self.input_scale {
            if !(s.is_finite() && s > 0.0) {
                bail!("--input-scale must be positive, got {s}");
            }
            o.input_scale = s;
        }
        if self.no_scan_cleanup {
            o.clean_scans = false;
        }
        if let Some(n) = self.coarse_to_fine {
            let passes = o.subdivision.passes();
            if n >= passes {
                bail!("--coarse-to-fine must be below the subdivision's {passes} passes, got {n}");
            }
            o.coarse_to_fine = n;
        }

        if let (Some(stage1), Some(stage2), Some(layout)) =
            (&self.stage1_mask, &self.stage2_mask, &self.mask_layout)
        {
            for f in [stage1, stage2, layout] {
                if !f.is_file() {
                    bail!("{}: no such file", f.display());
                }
            }
            o.masks = StageMasks::UvMasks {
                layout: layout.clone(),
                stage1: stage1.clone(),
                stage2: stage2.clone(),
            };
        }
        if let Some(layout) = &self.layout {
            if !layout.is_file() {
                bail!("{}: the layout file does not exist", layout.display());
            }
            o.layout = Some(layout.clone());
        }
        if let Some(r) = self.map_resolution {
            if !MAP_RESOLUTIONS.contains(&r) {
                bail!("--map-resolution must be within {MAP_RESOLUTIONS:?}, got {r}");
            }
            o.map_resolution = r;
        }
        if let Some(file) = &self.regions {
            if !file.is_file() {
                bail!("{}: the regions file does not exist", file.display());
            }
            o.masks = StageMasks::Regions {
                file: file.clone(),
                stage1: self.stage1_regions.clone(),
                stage2_frozen: self.stage2_frozen.clone(),
                unseen: self
                    .unseen_regions
                    .as_ref()
                    .map(|names| names.iter().filter(|r| !r.is_empty()).cloned().collect()),
            };
        }
        Ok(o)
    }
}

impl RegisterArgs {
    /// `--schedule` and the `--converge-*` tolerances on both stages' rules.
    fn apply_schedule(&self, r: &mut RegistrationConfig) -> anyhow::Result<()> {
        let tolerances = [
            ("--converge-window", self.converge_window.is_some()),
            ("--converge-rel-tol", self.converge_rel_tol.is_some()),
            ("--converge-offset-tol", self.converge_offset_tol.is_some()),
        ];
        match self.schedule {
            None => return Ok(()),
            Some(ScheduleArg::Fixed) => {
                if let Some((flag, _)) = tolerances.iter().find(|(_, given)| *given) {
                    bail!("{flag} needs --schedule converged, not fixed");
                }
                r.stage1.convergence = None;
                r.stage2.convergence = None;
                return Ok(());
            }
            Some(ScheduleArg::Converged) => {}
        }
        if let Some(w) = self.converge_window
            && w == 0
        {
            bail!("--converge-window must be at least 1, got 0");
        }
        for (flag, v) in [
            ("--converge-rel-tol", self.converge_rel_tol),
            ("--converge-offset-tol", self.converge_offset_tol),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v >= 0.0)
            {
                bail!("{flag} must be finite and non-negative, got {v}");
            }
        }
        for stage in [&mut r.stage1, &mut r.stage2] {
            let rule = stage.convergence.get_or_insert_with(Convergence::default);
            if let Some(w) = self.converge_window {
                rule.window = w;
            }
            if let Some(t) = self.converge_rel_tol {
                rule.rel_tol = t;
            }
            if let Some(t) = self.converge_offset_tol {
                rule.offset_tol = t;
            }
        }
        Ok(())
    }
}

/// `stage 1: 1000 iterations, 80.4 ms/it over 98589 vertices; stage 2: 230 of 1000
/// iterations (converged), 190.2 ms/it over 260862 vertices`, or `None` for a scan without stage records (failed, or skipped from an
/// older run).
fn throughput_line(stage1: Option<StageRun>, stage2: Option<StageRun>) -> Option<String> {
    let one = |name: &str, r: StageRun| {
        let count = if r.iterations == r.budget {
            format!("{} iterations", r.iterations)
        } else {
            format!("{} of {} iterations", r.iterations, r.budget)
        };
        let why = if r.converged { " (converged)" } else { "" };
        let over = if r.vertices > 0 {
            format!(" over {} vertices", r.vertices)
        } else {
            String::new()
        };
        format!(
            "{name}: {count}{why}, {:.1} ms/it{over}",
            r.ms_per_iteration
        )
    };
    let parts: Vec<String> = [("stage 1", stage1), ("stage 2", stage2)]
        .into_iter()
        .filter_map(|(name, r)| r.map(|r| one(name, r)))
        .collect();
    (!parts.is_empty()).then(|| parts.join("; "))
}

impl Report for DatasetSummary {
    fn text(&self) -> String {
        let mut t = String::from(
            "error mm: accuracy/completeness means against the ground truth, or ~ the median \
             scan-to-registration distance without one\n",
        );
        t += &format!(
            "{:<28} {:>8} {:>9} {:>15} {:>15} {:>15}\n",
            "scan", "status", "seconds", "initial", "stage1", "stage2"
        );
        let mm = |v: Option<StageError>| v.map_or("-".to_string(), |v| v.brief());
        for s in &self.scans {
            let e = s.error_mm;
            t += &format!(
                "{:<28} {:>8} {:>9.1} {:>15} {:>15} {:>15}\n",
                format!("{}/{}", s.subject, s.expression),
                s.status,
                s.seconds,
                mm(e.map(|e| e.initial)),
                mm(e.and_then(|e| e.stage1)),
                mm(e.and_then(|e| e.stage2)),
            );
            if let Some(line) = throughput_line(s.stage1_run, s.stage2_run) {
                t += &format!("  {line}\n");
            }
        }
        t += &format!(
            "{} ok, {} skipped, {} failed; outputs in {}",
            self.count("ok"),
            self.count("skipped"),
            self.count("failed"),
            self.out.display()
        );
        if let Some(rate) = self.scans_per_hour {
            t += &format!(
                "\n{rate:.1} scans per hour ({} registered in {:.1} s)",
                self.count("ok"),
                self.seconds
            );
        }
        t
    }
}

pub fn run(args: &RegisterArgs) -> anyhow::Result<()> {
    let options = args.options()?;
    let opened = args.device.open()?;
    let device = opened.device.clone().autodiff();
    let summary = register_dataset(
        &args.data,
        &args.out,
        args.shard,
        args.resume,
        &options,
        &device,
        &Bars::new(),
    )
    .map_err(|e| match e.downcast::<AlreadyRegistered>() {
        Ok(done) => {
            anyhow::anyhow!("{done}; pass --resume to skip them, or choose another output folder")
        }
        Err(e) => e,
    })?;
    summary.print_on(args.json, &opened)?;
    let failed = summary.count("failed");
    if failed > 0 {
        bail!(
            "{failed} of {} scans failed (messages in the summary)",
            summary.scans.len()
        );
    }
    Ok(())
}
