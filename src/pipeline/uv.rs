//! `headcraft uv bake`, `uv sample` and `uv preview`: the UV pipeline on files.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use hc_geom::TriMesh;
use hc_geom::io::{read_mesh, write_npy, write_png};
use hc_geom::uv::{
    BakeOptions, SEAM_TOLERANCE, UvLayout, UvMap, bake_offset_map, map_to_tensor, preview_layout,
    preview_map, read_layout_npy, read_layout_obj, read_map, sample_bilinear, seam_report,
    seam_vertices, vertex_corner_uvs, write_map,
};
use ndarray::{ArrayD, IxDyn};
use serde::Serialize;

use super::OptionOutOfRange;

/// Which UV layout a mesh is read in.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LayoutChoice {
    /// The mesh's own face-corner UVs.
    Own,
    /// FLAME's custom layout (`flame_uv_mod.obj` of the reference data).
    FlameCustom,
    /// FLAME's standard layout (`flame_triangle_uvs.npy` of the reference data).
    FlameStandard,
    /// A file: `.obj` with `vt` (the mesh's faces) or `.npy` `[F, 3, 2]`.
    File(PathBuf),
}

impl LayoutChoice {
    /// `custom`, `standard`, a path, or none (the mesh's own).
    pub fn parse(spec: Option<&str>) -> Self {
        match spec {
            None => LayoutChoice::Own,
            Some("custom") => LayoutChoice::FlameCustom,
            Some("standard") => LayoutChoice::FlameStandard,
            Some(path) => LayoutChoice::File(PathBuf::from(path)),
        }
    }

    /// The layout, checked against `mesh` (read from `mesh_path`). The FLAME layouts are
    /// found through `HEADCRAFT_FLAME_DIR` or `shared/data/flame` beside the working
    /// directory or one of its ancestors.
    pub fn resolve(&self, mesh: &TriMesh, mesh_path: &Path) -> anyhow::Result<UvLayout> {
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
        match self {
            LayoutChoice::Own => UvLayout::from_mesh(mesh).with_context(|| {
                format!(
                    "{}: no face-corner UVs; write it as OBJ with vt or pass --layout",
                    mesh_path.display()
                )
            }),
            LayoutChoice::FlameCustom => layout_file(&flame("flame_uv_mod.obj")?, mesh, mesh_path),
            LayoutChoice::FlameStandard => {
                layout_file(&flame("flame_triangle_uvs.npy")?, mesh, mesh_path)
            }
            LayoutChoice::File(path) => layout_file(path, mesh, mesh_path),
        }
    }
}

/// A layout file checked against `mesh` (read from `mesh_path`).
fn layout_file(path: &Path, mesh: &TriMesh, mesh_path: &Path) -> anyhow::Result<UvLayout> {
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
}

/// The rasteriser's largest side, as [`OptionOutOfRange`] states it.
const RES_RANGE: &str = "in 1..=16384";

/// A map side within the rasteriser's limit.
fn check_resolution(resolution: usize) -> Result<(), OptionOutOfRange> {
    if resolution == 0 || resolution > hc_geom::uv::raster::MAX_SIDE {
        return OptionOutOfRange::err("res", RES_RANGE, resolution);
    }
    Ok(())
}

/// `uv bake`: the offset map `mesh − template` (same topology).
#[derive(Clone, Debug)]
pub struct UvBakeOptions {
    pub mesh: PathBuf,
    pub template: PathBuf,
    pub layout: LayoutChoice,
    /// Map side (R × R texels; 1 to the rasteriser's limit).
    pub res: usize,
    /// Texels every UV island grows outward after rasterisation.
    pub padding: u32,
    /// `.npy` (float32 `[3, R, R]`, mesh units) or `.png` (16-bit, official encoding).
    pub out: PathBuf,
    /// Working units per mesh unit for the 16-bit PNG encoding.
    pub working_scale: f32,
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

/// Bake `options`.
pub fn bake(options: &UvBakeOptions) -> anyhow::Result<BakeSummary> {
    check_resolution(options.res)?;
    let template = read_mesh(&options.template)?;
    let registered = read_mesh(&options.mesh)?;
    let layout = options.layout.resolve(&template, &options.template)?;
    let baked = bake_offset_map(
        &template,
        &registered,
        &layout,
        &BakeOptions::square(options.res, options.padding),
    )
    .with_context(|| {
        format!(
            "{} vs {}",
            options.mesh.display(),
            options.template.display()
        )
    })?;
    let foreign = baked.vertices_reading_foreign_texels(template.num_vertices());
    let seams = seam_report(
        &baked.map,
        template.num_vertices(),
        template.faces(),
        &layout,
        Some(&foreign),
    )?;
    // `.npy` in mesh units, `.png` in the official working units.
    write_map(&options.out, &baked.map, options.working_scale)?;
    let n = baked.covered.len() as f64;
    let frac = |m: &[bool]| m.iter().filter(|c| **c).count() as f64 / n;
    Ok(BakeSummary {
        output: options.out.clone(),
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
    })
}

/// `uv sample`: a `[3, H, W]` offset map at a template's UVs.
#[derive(Clone, Debug)]
pub struct UvSampleOptions {
    pub template: PathBuf,
    /// `.npy`, or a 16-bit `.png` decoded with `working_scale`.
    pub map: PathBuf,
    pub layout: LayoutChoice,
    /// The per-vertex offsets, float32 `.npy` `[V, 3]`.
    pub out: PathBuf,
    pub working_scale: f32,
}

/// What `uv sample` reports.
#[derive(Debug, Serialize)]
pub struct UvSampleSummary {
    pub output: PathBuf,
    pub vertices: usize,
    pub seam_vertices: usize,
    pub max_abs_offset: f32,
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

/// Sample `options` with the differentiable sampler on `device` (no autodiff needed): a
/// vertex's offset is the mean over its distinct corner UVs (seam copies).
pub fn sample(options: &UvSampleOptions, device: &Device) -> anyhow::Result<UvSampleSummary> {
    let template = read_mesh(&options.template)?;
    let map = read_offset_map(&options.map, options.working_scale)?;
    let layout = options.layout.resolve(&template, &options.template)?;
    let (nv, faces) = (template.num_vertices(), template.faces());
    let copies = vertex_corner_uvs(nv, faces, &layout, SEAM_TOLERANCE)?;
    let points: Vec<f64> = copies
        .iter()
        .flatten()
        .flat_map(|uv| [uv.x as f64, uv.y as f64])
        .collect();
    let mut offsets = vec![0.0f32; nv * 3];
    if !points.is_empty() {
        let n = points.len() / 2;
        let dtype = hc_geom::backend::default_float_dtype(device);
        let uv = hc_geom::tensor::floats_to_tensor(points, [n, 2], device, dtype);
        let samples = sample_bilinear(map_to_tensor(&map, device), uv)?;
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
    write_npy(&options.out, &array)?;
    Ok(UvSampleSummary {
        output: options.out.clone(),
        vertices: nv,
        seam_vertices: seams.iter().filter(|s| **s).count(),
        max_abs_offset: max_abs,
    })
}

/// What `uv preview` shows.
#[derive(Clone, Debug)]
pub enum PreviewSource {
    /// A map (`.npy` or 16-bit `.png`): channels 0–2 as RGB, zero mid-grey.
    Map(PathBuf),
    /// A mesh's layout at `res` × `res`: islands coloured, seams and borders red.
    Layout {
        mesh: PathBuf,
        layout: LayoutChoice,
        res: usize,
    },
}

/// `uv preview`: an 8-bit RGB PNG.
#[derive(Clone, Debug)]
pub struct UvPreviewOptions {
    pub source: PreviewSource,
    pub out: PathBuf,
}

/// What `uv preview` reports.
#[derive(Debug, Serialize)]
pub struct PreviewSummary {
    pub output: PathBuf,
    pub width: u32,
    pub height: u32,
    pub seam_vertices: Option<usize>,
}

/// Draw `options`.
pub fn preview(options: &UvPreviewOptions) -> anyhow::Result<PreviewSummary> {
    let (image, seam_count) = match &options.source {
        PreviewSource::Map(map) => (preview_map(&read_map(map, 120.0)?)?, None),
        PreviewSource::Layout { mesh, layout, res } => {
            check_resolution(*res)?;
            let path = mesh;
            let mesh = read_mesh(path)?;
            let layout = layout.resolve(&mesh, path)?;
            let seams = seam_vertices(mesh.num_vertices(), mesh.faces(), &layout, SEAM_TOLERANCE)?;
            (
                preview_layout(mesh.num_vertices(), mesh.faces(), &layout, *res, *res)?,
                Some(seams.iter().filter(|s| **s).count()),
            )
        }
    };
    write_png(&options.out, &image)?;
    Ok(PreviewSummary {
        output: options.out.clone(),
        width: image.width,
        height: image.height,
        seam_vertices: seam_count,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_stated_range_is_the_rasteriser_limit() {
        let max = hc_geom::uv::raster::MAX_SIDE;
        assert_eq!(super::RES_RANGE, format!("in 1..={max}"));
        assert!(super::check_resolution(max).is_ok());
        assert!(super::check_resolution(max + 1).is_err());
        assert!(super::check_resolution(0).is_err());
    }
}
