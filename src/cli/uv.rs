//! `headcraft uv bake`, `uv sample` and `uv preview`: the UV pipeline on files. The flags
//! become options of [`crate::pipeline::uv`], which does the work.

use std::path::PathBuf;

use anyhow::bail;
use clap::{Args, Subcommand};

use super::Report;
use super::device::DeviceArg;
use super::flag_named;
use crate::pipeline::uv::{
    BakeSummary, LayoutChoice, PreviewSource, PreviewSummary, UvBakeOptions, UvPreviewOptions,
    UvSampleOptions, UvSampleSummary, bake as bake_map, preview as preview_png,
    sample as sample_map,
};

#[derive(Debug, Subcommand)]
pub enum UvCommand {
    /// Bake the offset map REGISTERED − TEMPLATE (same topology) into a [3, R, R] map.
    Bake(BakeArgs),
    /// Sample a [3, H, W] offset map at the template's UVs: per-vertex offsets [V, 3].
    Sample(SampleArgs),
    /// A colour-coded PNG of a map (--map) or of a mesh's layout, islands and seams (--mesh).
    Preview(PreviewArgs),
}

/// Which layout: the template's own UVs (default), `custom` / `standard` (the FLAME layouts
/// from the reference data, found through `HEADCRAFT_FLAME_DIR` or `shared/data/flame`
/// beside the working directory or one of its ancestors), or a file (`.obj` with `vt`, or
/// `.npy` `[F, 3, 2]`).
const LAYOUT_HELP: &str =
    "custom | standard | LAYOUT.obj | LAYOUT.npy (default: the template's own face-corner UVs)";

#[derive(Debug, Args)]
pub struct BakeArgs {
    /// The registered mesh (OBJ or PLY), same topology as the template.
    #[arg(long)]
    pub mesh: PathBuf,
    /// The template mesh (OBJ or PLY).
    #[arg(long)]
    pub template: PathBuf,
    #[arg(long, help = LAYOUT_HELP)]
    pub layout: Option<String>,
    /// Map resolution (R × R texels).
    #[arg(long, default_value_t = 1024)]
    pub res: usize,
    /// Texels every UV island grows outward after rasterisation.
    #[arg(long, default_value_t = 8)]
    pub padding: u32,
    /// Output map: `.npy` (float32 [3, R, R], mesh units) or `.png` (16-bit, official
    /// encoding of `--working-scale`·value clipped to ±20).
    #[arg(long)]
    pub out: PathBuf,
    /// Working units per mesh unit for the 16-bit PNG encoding (120 for FLAME metres).
    #[arg(long, default_value_t = 120.0)]
    pub working_scale: f32,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct SampleArgs {
    /// The template mesh whose vertices are sampled.
    #[arg(long)]
    pub template: PathBuf,
    /// A [3, H, W] offset map (`.npy`, or a 16-bit `.png` decoded with --working-scale).
    #[arg(long)]
    pub map: PathBuf,
    #[arg(long, help = LAYOUT_HELP)]
    pub layout: Option<String>,
    /// Where to write the per-vertex offsets, float32 `.npy` [V, 3].
    #[arg(long)]
    pub out: PathBuf,
    /// Working units per mesh unit of a `.png` map.
    #[arg(long, default_value_t = 120.0)]
    pub working_scale: f32,
    #[command(flatten)]
    pub device: DeviceArg,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct PreviewArgs {
    /// A map to show (`.npy` or 16-bit `.png`): channels 0–2 as RGB, zero = mid-grey.
    #[arg(long, conflicts_with = "mesh", required_unless_present = "mesh")]
    pub map: Option<PathBuf>,
    /// A mesh whose layout to show: islands coloured, seams and borders red.
    #[arg(long)]
    pub mesh: Option<PathBuf>,
    #[arg(long, help = LAYOUT_HELP, requires = "mesh")]
    pub layout: Option<String>,
    /// Resolution of a layout preview.
    #[arg(long, default_value_t = 1024)]
    pub res: usize,
    /// Output 8-bit RGB PNG.
    #[arg(long)]
    pub out: PathBuf,
    /// Print a JSON summary instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(cmd: UvCommand) -> anyhow::Result<()> {
    match cmd {
        UvCommand::Bake(args) => bake(&args),
        UvCommand::Sample(args) => sample(&args),
        UvCommand::Preview(args) => preview(&args),
    }
}

impl Report for BakeSummary {
    fn text(&self) -> String {
        format!(
            "{} [{}, {}, {}]: {:.1}% of texels covered ({:.1}% after padding), {} faces \
             excluded, max |offset| {:.6}, {} seam vertices (max difference across a seam {:.3e}), \
             {} faces overlapping in UV, {} vertices reading foreign texels",
            self.output.display(),
            self.shape[0],
            self.shape[1],
            self.shape[2],
            100.0 * self.covered_fraction,
            100.0 * self.filled_fraction,
            self.excluded_faces,
            self.max_abs_offset,
            self.seam_vertices,
            self.seam_max_difference,
            self.overlapping_faces,
            self.vertices_reading_foreign_texels
        )
    }
}

fn bake(args: &BakeArgs) -> anyhow::Result<()> {
    let options = UvBakeOptions {
        mesh: args.mesh.clone(),
        template: args.template.clone(),
        layout: LayoutChoice::parse(args.layout.as_deref()),
        res: args.res,
        padding: args.padding,
        out: args.out.clone(),
        working_scale: args.working_scale,
    };
    bake_map(&options)
        .map_err(|e| flag_named(e, &[]))?
        .print(args.json)
}

impl Report for UvSampleSummary {
    fn text(&self) -> String {
        format!(
            "{}: offsets of {} vertices ({} on seams, averaged over their UV copies), max |offset| {:.6}",
            self.output.display(),
            self.vertices,
            self.seam_vertices,
            self.max_abs_offset
        )
    }
}

fn sample(args: &SampleArgs) -> anyhow::Result<()> {
    let options = UvSampleOptions {
        template: args.template.clone(),
        map: args.map.clone(),
        layout: LayoutChoice::parse(args.layout.as_deref()),
        out: args.out.clone(),
        working_scale: args.working_scale,
    };
    let opened = args.device.open()?;
    let dev = opened.device.clone();
    sample_map(&options, &dev)?.print_on(args.json, &opened)
}

impl Report for PreviewSummary {
    fn text(&self) -> String {
        let seams = self
            .seam_vertices
            .map_or(String::new(), |s| format!(", {s} seam vertices"));
        format!(
            "{} ({}x{}){}",
            self.output.display(),
            self.width,
            self.height,
            seams
        )
    }
}

fn preview(args: &PreviewArgs) -> anyhow::Result<()> {
    let source = match (&args.map, &args.mesh) {
        (Some(map), None) => PreviewSource::Map(map.clone()),
        (None, Some(mesh)) => PreviewSource::Layout {
            mesh: mesh.clone(),
            layout: LayoutChoice::parse(args.layout.as_deref()),
            res: args.res,
        },
        _ => bail!("give exactly one of --map MAP or --mesh MESH"),
    };
    let options = UvPreviewOptions {
        source,
        out: args.out.clone(),
    };
    preview_png(&options)
        .map_err(|e| flag_named(e, &[]))?
        .print(args.json)
}
