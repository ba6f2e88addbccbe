//! `headcraft uv bake`, `uv sample` and `uv preview`: the UV pipeline on files.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::{Args, Subcommand};
use hc_geom::TriMesh;
use hc_geom::io::{read_mesh, write_npy, write_png};
use hc_geom::uv::{
    BakeOptions, SEAM_TOLERANCE, UvLayout, UvMap, bake_offset_map, map_to_tensor, preview_layout,
    preview_map, read_layout_npy, read_layout_obj, read_map, sample_bilinear, seam_report,
    seam_vertices, vertex_corner_uvs, write_map,
};
use ndarray::{ArrayD, IxDyn};
use serde::Serialize;

use super::device::DeviceArg;
use super::Report;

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

/// The layout `spec` names, checked against `mesh` (read from `mesh_path`).
fn resolve_layout(
    spec: Option<&str>,
    mesh: &TriMesh,
    mesh_path: &Path,
) -> anyhow::Result<UvLayout> {
    let from_file = |path: &Path| -> anyhow::Result<UvLayout> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase());
        let layout = match ext.as_deref() {
            Some("obj") => {
                let (layout, faces) = read_layout_obj(path)?;
                if faces != mesh.faces() {
                    bail!(
                        "{}: its faces differ from those of {} (a layout must share the mesh's topology)",
                        path.display(),
                        mesh_path.display()
                    );
                }
                layout
            }
            Some("npy") => read_layout_npy(path)?,
            _ => bail!(
                "{}: unknown layout file; expected .obj (with vt) or .npy [F, 3, 2]",
                path.display()
            ),
        };
        layout
            .check_topology(mesh.num_vertices(), mesh.faces())
            .with_context(|| format!("{} does not fit {}", path.display(), mesh_path.display()))?;
        Ok(layout)
    };
    let flame = |file: &str| -> anyhow::Result<PathBuf> {
        let cwd = std::env::current_dir().context("current directory")?;
        match hc_geom::testdata::flame_dir(&cwd) {
            Some(dir) => Ok(dir.join(file)),
            None => bail!(
                "the FLAME layouts need the reference data ({file}): set HEADCRAFT_FLAME_DIR \
                 or run beside shared/data/flame"
            ),
        }
    };
    match spec {
        None => UvLayout::from_mesh(mesh).with_context(|| {
            format!(
                "{}: no face-corner UVs; write it as OBJ with vt or pass --layout",
                mesh_path.display()
            )
        }),
        Some("custom") => from_file(&flame("flame_uv_mod.obj")?),
        Some("standard") => from_file(&flame("flame_triangle_uvs.npy")?),
        Some(path) => from_file(Path::new(path)),
    }
}

/// What `uv bake` reports.
#[derive(Debug, Serialize)]
pub struct BakeSummary {
    pub output: PathBuf,
    pub shape: [usize; 3],
    pub covered_fraction: f64,
    pub filled_fraction: f64,
    pub excluded_faces: usize,
    pub max_abs_offset: f32,
    pub seam_vertices: usize,
    pub seam_max_difference: f32,
    /// Seam vertices not compared because a UV copy lies outside the map.
    pub seam_vertices_outside_map: usize,
    /// Faces that overlap another face in UV space (their values are lost where they do).
    pub overlapping_faces: usize,
    /// Vertices whose bilinear lookups read another island's or an overlap's texels.
    pub vertices_reading_foreign_texels: usize,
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
    if args.res == 0 || args.res > hc_geom::uv::raster::MAX_SIDE {
        bail!(
            "--res must be 1 to {}, got {}",
            hc_geom::uv::raster::MAX_SIDE,
            args.res
        );
    }
    let template = read_mesh(&args.template)?;
    let registered = read_mesh(&args.mesh)?;
    let layout = resolve_layout(args.layout.as_deref(), &template, &args.template)?;
    let baked = bake_offset_map(
        &template,
        &registered,
        &layout,
        &BakeOptions::square(args.res, args.padding),
    )
    .with_context(|| format!("{} vs {}", args.mesh.display(), args.template.display()))?;
    let foreign = baked.vertices_reading_foreign_texels(template.num_vertices());
    let seams = seam_report(
        &baked.map,
        template.num_vertices(),
        template.faces(),
        &layout,
        Some(&foreign),
    )?;
    // `.npy` in mesh units, `.png` in the official working units.
    write_map(&args.out, &baked.map, args.working_scale)?;
    let n = baked.covered.len() as f64;
    let frac = |m: &[bool]| m.iter().filter(|c| **c).count() as f64 / n;
    BakeSummary {
        output: args.out.clone(),
        shape: baked.map.shape(),
        covered_fraction: frac(&baked.covered),
        filled_fraction: frac(&baked.filled),
        excluded_faces: layout.num_excluded(),
        max_abs_offset: baked.map.data().iter().fold(0.0, |m, v| m.max(v.abs())),
        seam_vertices: seams.seam_vertices,
        seam_max_difference: seams.max_difference,
        seam_vertices_outside_map: seams.outside_map,
        overlapping_faces: baked.overlapped_faces.len(),
        vertices_reading_foreign_texels: foreign.iter().filter(|f| **f).count(),
    }
    .print(args.json)
}

/// What `uv sample` reports.
#[derive(Debug, Serialize)]
pub struct SampleSummary {
    pub output: PathBuf,
    pub vertices: usize,
    pub seam_vertices: usize,
    pub max_abs_offset: f32,
}

impl Report for SampleSummary {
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

fn read_offset_map(path: &Path, working_scale: f32) -> anyhow::Result<UvMap> {
    let map = read_map(path, working_scale)?;
    if map.channels() != 3 {
        bail!(
            "{}: an offset map has shape [3, H, W], found {:?}",
            path.display(),
            map.shape()
        );
    }
    Ok(map)
}

fn sample(args: &SampleArgs) -> anyhow::Result<()> {
    let opened = args.device.open()?;
    let template = read_mesh(&args.template)?;
    let map = read_offset_map(&args.map, args.working_scale)?;
    let layout = resolve_layout(args.layout.as_deref(), &template, &args.template)?;
    let (nv, faces) = (template.num_vertices(), template.faces());
    let copies = vertex_corner_uvs(nv, faces, &layout, SEAM_TOLERANCE)?;
    // Every distinct corner UV is one sample of the differentiable sampler (here on the
    // chosen device without autodiff); a vertex's offset is the mean over its copies.
    let points: Vec<f64> = copies
        .iter()
        .flatten()
        .flat_map(|uv| [uv.x as f64, uv.y as f64])
        .collect();
    let mut offsets = vec![0.0f32; nv * 3];
    if !points.is_empty() {
        let dev = opened.device.clone();
        let n = points.len() / 2;
        let dtype = hc_geom::backend::default_float_dtype(&dev);
        let uv = hc_geom::tensor::floats_to_tensor(points, [n, 2], &dev, dtype);
        let samples = sample_bilinear(map_to_tensor(&map, &dev), uv)?;
        let s = hc_geom::tensor::tensor_to_f32(samples)?;
        let mut k = 0;
        for (v, list) in copies.iter().enumerate() {
            for _ in list {
                for c in 0..3 {
                    offsets[v * 3 + c] += s[k * 3 + c] / list.len() as f32;
                }
                k += 1;
            }
        }
    }
    let seams = seam_vertices(nv, faces, &layout, SEAM_TOLERANCE)?;
    let max_abs = offsets.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let array = ArrayD::from_shape_vec(IxDyn(&[nv, 3]), offsets)?;
    write_npy(&args.out, &array)?;
    SampleSummary {
        output: args.out.clone(),
        vertices: nv,
        seam_vertices: seams.iter().filter(|s| **s).count(),
        max_abs_offset: max_abs,
    }
    .print_on(args.json, &opened)
}

/// What `uv preview` reports.
#[derive(Debug, Serialize)]
pub struct PreviewSummary {
    pub output: PathBuf,
    pub width: u32,
    pub height: u32,
    pub seam_vertices: Option<usize>,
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
    let (image, seam_count) = match (&args.map, &args.mesh) {
        (Some(map), None) => (preview_map(&read_map(map, 120.0)?)?, None),
        (None, Some(path)) => {
            if args.res == 0 || args.res > hc_geom::uv::raster::MAX_SIDE {
                bail!("--res must be 1 to {}", hc_geom::uv::raster::MAX_SIDE);
            }
            let mesh = read_mesh(path)?;
            let layout = resolve_layout(args.layout.as_deref(), &mesh, path)?;
            let seams = seam_vertices(mesh.num_vertices(), mesh.faces(), &layout, SEAM_TOLERANCE)?;
            (
                preview_layout(
                    mesh.num_vertices(),
                    mesh.faces(),
                    &layout,
                    args.res,
                    args.res,
                )?,
                Some(seams.iter().filter(|s| **s).count()),
            )
        }
        _ => bail!("give exactly one of --map MAP or --mesh MESH"),
    };
    write_png(&args.out, &image)?;
    PreviewSummary {
        output: args.out.clone(),
        width: image.width,
        height: image.height,
        seam_vertices: seam_count,
    }
    .print(args.json)
}
