//! `headcraft sample` / `headcraft animate`: generated UV maps → detailed heads → previews.
//! The jobs: [`sample`] ([`SampleOptions`]) and [`animate`] ([`AnimateOptions`]), sharing
//! [`DetailOptions`]; below, the template resolution and the writers they are made of.
//!
//! Which template the maps belong to: the flags `--template` (+ `--layout`, `--regions`),
//! else the run folder's `template.json` (`{"template": …, "layout": …, "regions": …}`,
//! paths relative to the run), else a built-in head model (`--model`: the ICT Face Model
//! by default). Only a head model has parameters, so random identities and animation
//! need one; a template file is used as it is.

mod animate;
mod detail;
mod nearest;
mod run;

use super::output::NewOutput;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::io::{Image, PlyEncoding, read_mesh, write_atomic, write_ply, write_png};
use hc_geom::mesh::VertexRegions;
use hc_geom::render::{
    OrthoView, circle_views, depth_image, hstack, render_depth, render_metallic,
};
use hc_geom::uv::{UvLayout, UvMap, WORKING_UNITS, write_map};
use hc_optim::detail::animate::{ParamValues, model_vertices};
use hc_optim::detail::{DenseTemplate, DetailConfig, DetailedHead, HeadStatistics, random_params};
use hc_optim::head::{AnyHeadModel, HeadModel, HeadModelSpec};
use serde::{Deserialize, Serialize};

pub use animate::{AnimateOptions, AnimateSource, AnimateSummary, Expressions, animate};
pub use detail::{DetailOptions, load_dense};
pub use nearest::TrainingMaps;
pub use run::{SampleOptions, SampleSource, SampleSummary, read_head_map, sample};

/// Which coarse template (and layout, regions) the maps belong to.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct TemplateSpec {
    /// A coarse mesh (`.obj` with `vt`, or `.ply` with `layout`); none: the head model.
    pub template: Option<PathBuf>,
    /// The head model used without a template file.
    #[serde(default)]
    pub model: HeadModelSpec,
    /// Its UV layout (`.obj` with `vt` on its faces, or `.npy` corner UVs).
    pub layout: Option<PathBuf>,
    /// Its named vertex regions (`regions.json`); default: `regions.json` beside it.
    pub regions: Option<PathBuf>,
    /// Shorthand for the model `procedural-coarse` (1,094 vertices).
    #[serde(default)]
    pub coarse: bool,
    /// Parameter statistics random heads are drawn from (`HeadStatistics` JSON);
    /// default: the model's.
    #[serde(default)]
    pub statistics: Option<PathBuf>,
}

impl TemplateSpec {
    /// The flags when they name a template, else `RUN/template.json` when it exists
    /// (its relative paths resolved against the run), else the flags (procedural head).
    pub fn resolve(flags: &TemplateSpec, run: Option<&Path>) -> anyhow::Result<TemplateSpec> {
        if flags.template.is_some() {
            return Ok(flags.clone());
        }
        let Some(run) = run else {
            return Ok(flags.clone());
        };
        let record = run.join("template.json");
        if !record.is_file() {
            return Ok(flags.clone());
        }
        let text = std::fs::read_to_string(&record)
            .with_context(|| format!("reading {}", record.display()))?;
        let mut spec: TemplateSpec = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a template record", record.display()))?;
        let abs = |p: Option<PathBuf>| p.map(|p| if p.is_relative() { run.join(p) } else { p });
        spec.template = abs(spec.template);
        spec.layout = abs(spec.layout);
        spec.regions = abs(spec.regions);
        spec.statistics = flags.statistics.clone().or(abs(spec.statistics));
        spec.coarse |= flags.coarse;
        Ok(spec)
    }
}

/// A coarse head ready for sampling.
pub struct LoadedHead {
    pub mesh: TriMesh,
    pub layout: UvLayout,
    pub regions: VertexRegions,
    /// The parametric model (none for a template file).
    pub model: Option<AnyHeadModel>,
    /// What random heads are drawn from.
    pub statistics: HeadStatistics,
    pub description: String,
}

impl LoadedHead {
    /// The dense template of the head under `config` (its subdivision and working scale).
    pub fn dense(&self, config: &DetailConfig) -> anyhow::Result<DenseTemplate> {
        DenseTemplate::build(
            &self.mesh,
            &self.layout,
            &self.regions,
            &config.subdivision,
            config.working_scale,
        )
        .with_context(|| format!("building the dense template of the {}", self.description))
    }
}

/// Load the template `spec` names.
pub fn load_head(spec: &TemplateSpec, device: &Device) -> anyhow::Result<LoadedHead> {
    let statistics = match &spec.statistics {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            Some(
                serde_json::from_str(&text)
                    .with_context(|| format!("{}: not a statistics file", p.display()))?,
            )
        }
        None => None,
    };
    match &spec.template {
        None => {
            let model_spec = if spec.coarse {
                HeadModelSpec::Procedural { coarse: true }
            } else {
                spec.model.clone()
            };
            let model = super::load_model(&model_spec, device)?;
            let t = model.template().clone();
            let statistics =
                statistics.unwrap_or_else(|| HeadStatistics::for_prior(&model.prior()));
            Ok(LoadedHead {
                layout: UvLayout::from_mesh(&t.mesh)?,
                mesh: t.mesh,
                regions: t.regions,
                model: Some(model),
                statistics,
                description: format!("head model `{model_spec}`"),
            })
        }
        Some(path) => {
            let mesh = read_mesh(path)?;
            let layout = match &spec.layout {
                Some(l) => super::register::read_coarse_layout(l, &mesh)?,
                None => UvLayout::from_mesh(&mesh).with_context(|| {
                    format!("{}: the template has no UVs; pass --layout", path.display())
                })?,
            };
            let regions_path = spec.regions.clone().or_else(|| {
                let p = path.with_file_name("regions.json");
                p.is_file().then_some(p)
            });
            let regions = match &regions_path {
                Some(r) => VertexRegions::load_json(r, mesh.num_vertices())?,
                None => VertexRegions::default(),
            };
            Ok(LoadedHead {
                mesh,
                layout,
                regions,
                model: None,
                statistics: statistics.unwrap_or_else(HeadStatistics::procedural),
                description: path.display().to_string(),
            })
        }
    }
}

/// How previews are rendered.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct PreviewOptions {
    /// Viewpoints on the circle (0: no previews).
    pub views: usize,
    /// Side of each view in pixels.
    pub size: u32,
}

/// Write `mesh` as metal from `views` viewpoints on a circle (`preview.png`) and its front
/// depth map (`depth.png`, 16-bit, nearest brightest) into `dir`.
pub fn write_previews(
    dir: &Path,
    mesh: &TriMesh,
    options: &PreviewOptions,
) -> anyhow::Result<Vec<PathBuf>> {
    if options.views == 0 {
        return Ok(vec![]);
    }
    let views = circle_views(options.views, options.size, 10f32.to_radians());
    let images = views
        .iter()
        .map(|v| render_metallic(mesh, v))
        .collect::<hc_geom::Result<Vec<_>>>()?;
    let preview = dir.join("preview.png");
    write_png(&preview, &hstack(&images)?)?;
    let front = OrthoView::looking(Vec3::NEG_Z, options.size);
    let depth = render_depth(mesh, &front)?;
    let depth_png = dir.join("depth.png");
    write_png(
        &depth_png,
        &depth_image(&depth, options.size, options.size)?,
    )?;
    Ok(vec![preview, depth_png])
}

/// Map units → mesh units: `explicit`, else 1/`working_scale` for a 6-channel training
/// sample (working units, as `headcraft register` writes them) and 1 for a 3-channel
/// offset map (FLAME metres).
pub fn map_scale(map: &UvMap, explicit: Option<f32>, working_scale: f32) -> f32 {
    explicit.unwrap_or(if map.channels() == 6 {
        1.0 / working_scale
    } else {
        1.0
    })
}

/// One generated head, as `sample` reports it.
#[derive(Clone, Debug, Serialize)]
pub struct HeadReport {
    pub dir: PathBuf,
    pub dense_vertices: usize,
    pub seam_jump_before_mm: f32,
    pub seam_jump_after_mm: f32,
    pub seam_band_vertices: usize,
    pub seam_template_moved_mm: f32,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub missing_regions: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub nearest: Option<Nearest>,
    pub files: Vec<PathBuf>,
}

impl HeadReport {
    /// The report with its paths as they are once `claimed` is committed (a head written
    /// into a staging folder names its final place).
    pub fn relocated(self, claimed: &NewOutput) -> HeadReport {
        HeadReport {
            dir: claimed.final_path(&self.dir),
            files: self.files.iter().map(|f| claimed.final_path(f)).collect(),
            ..self
        }
    }
}

/// The training map nearest to a sample by L2 over the scalp half (Fig. 4).
#[derive(Clone, Debug, Serialize)]
pub struct Nearest {
    pub file: PathBuf,
    pub distance: f64,
}

/// Build the detailed head of `map` on `coarse` (the template's topology) and write it into
/// the new folder `dest` (staged, then renamed; an existing non-empty folder is refused,
/// never replaced): `map.npy`, `head.ply`, `template.ply` (the pre-smoothed dense
/// template), `params.json` when given, previews.
#[allow(clippy::too_many_arguments)]
pub fn write_sample(
    dest: &Path,
    dense: &DenseTemplate,
    coarse: &[Vec3],
    map: &UvMap,
    scale: f32,
    config: &DetailConfig,
    params: Option<&ParamValues>,
    preview: &PreviewOptions,
) -> anyhow::Result<(DetailedHead, HeadReport)> {
    NewOutput::check(dest)?;
    let head = DetailedHead::new(dense.clone(), coarse, map, scale, config)?;
    let claimed = NewOutput::prepare(dest)?;
    let staging = claimed.staging();
    let enc = PlyEncoding::BinaryLittleEndian;
    write_map(staging.join("map.npy"), map, WORKING_UNITS)?;
    let mesh = head.mesh(head.detailed.clone())?;
    write_ply(staging.join("head.ply"), &mesh, enc)?;
    write_ply(
        staging.join("template.ply"),
        &head.mesh(head.neutral.clone())?,
        enc,
    )?;
    if let Some(p) = params {
        write_atomic(
            staging.join("params.json"),
            serde_json::to_string_pretty(p)?.as_bytes(),
        )?;
    }
    write_previews(staging, &mesh, preview)?;
    let mut files: Vec<PathBuf> = std::fs::read_dir(staging)
        .with_context(|| format!("reading {}", staging.display()))?
        .flatten()
        .map(|e| dest.join(e.file_name()))
        .collect();
    files.sort();
    claimed.commit()?;
    let report = HeadReport {
        dir: dest.to_path_buf(),
        dense_vertices: head.detailed.len(),
        seam_jump_before_mm: 1e3 * head.seam.jump_before,
        seam_jump_after_mm: 1e3 * head.seam.jump_after,
        seam_band_vertices: head.seam.band_vertices,
        seam_template_moved_mm: 1e3 * head.seam.template_moved,
        missing_regions: head.missing_regions.clone(),
        nearest: None,
        files,
    };
    Ok((head, report))
}

/// Coarse vertices for `params` on the head's model (the template itself when there is no
/// model and the parameters are all zero).
pub fn coarse_vertices(
    head: &LoadedHead,
    params: &ParamValues,
    device: &Device,
) -> anyhow::Result<Vec<Vec3>> {
    match &head.model {
        Some(m) => Ok(model_vertices(m, params, device)?),
        None => {
            let zero = params
                .shape
                .iter()
                .chain(&params.expression)
                .chain(&params.pose)
                .chain(&params.translation)
                .all(|x| *x == 0.0);
            if !zero {
                bail!(
                    "{}: a template file has no parametric model; random identities, \
                     expressions and animation need a head model (--model)",
                    head.description
                );
            }
            Ok(head.mesh.positions().to_vec())
        }
    }
}

/// Parameters for sample `i`: read from `file` (a `ParamValues` JSON), or drawn from the
/// model's statistics (identity only with `random_identity`), or all zero without a model.
pub fn sample_params(
    head: &LoadedHead,
    file: Option<&Path>,
    random: bool,
    random_identity: bool,
    seed: u64,
) -> anyhow::Result<ParamValues> {
    let dims = match &head.model {
        Some(m) => m.dims(),
        None => hc_optim::head::ParamDims {
            shape: 0,
            expression: 0,
            joints: 0,
        },
    };
    if let Some(f) = file {
        let text =
            std::fs::read_to_string(f).with_context(|| format!("reading {}", f.display()))?;
        let p: ParamValues = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a parameter file", f.display()))?;
        if p.shape.len() != dims.shape
            || p.expression.len() != dims.expression
            || p.pose.len() != 3 * dims.joints
            || p.translation.len() != 3
        {
            bail!(
                "{}: parameters of widths {}/{}/{}/{}, the model takes {}/{}/{}/3",
                f.display(),
                p.shape.len(),
                p.expression.len(),
                p.pose.len(),
                p.translation.len(),
                dims.shape,
                dims.expression,
                3 * dims.joints
            );
        }
        return Ok(p);
    }
    if (random || random_identity) && head.model.is_some() {
        return Ok(random_params(dims, &head.statistics, random_identity, seed));
    }
    Ok(ParamValues::zeros(dims))
}

/// The frames of `detailed` posed by `base` with each expression of `sequence`
/// (`[T][E]`): `frame-TTTT.ply` per frame and `expressions.npy` `[T, E]` into `dir`;
/// `on_frame(t)` after each. Returns the frames (one topology: the dense template's).
pub fn write_animation_frames(
    dir: &Path,
    head: &LoadedHead,
    detailed: &DetailedHead,
    base: &ParamValues,
    sequence: &[Vec<f64>],
    device: &Device,
    on_frame: &mut dyn FnMut(usize),
) -> anyhow::Result<Vec<TriMesh>> {
    let mut meshes = Vec::with_capacity(sequence.len());
    for (t, e) in sequence.iter().enumerate() {
        let mut p = base.clone();
        p.expression = e.clone();
        let posed = detailed.pose(&coarse_vertices(head, &p, device)?)?;
        let mesh = detailed.mesh(posed)?;
        write_ply(
            dir.join(format!("frame-{t:04}.ply")),
            &mesh,
            PlyEncoding::BinaryLittleEndian,
        )?;
        meshes.push(mesh);
        on_frame(t);
    }
    let width = sequence.first().map_or(0, Vec::len);
    let flat: Vec<f64> = sequence.iter().flatten().copied().collect();
    let arr = ndarray::ArrayD::from_shape_vec(vec![sequence.len(), width], flat)?;
    hc_geom::io::write_npy(dir.join("expressions.npy"), &arr)?;
    Ok(meshes)
}

/// Front views of `frames` side by side (`strip.png`) and, with `gif`, an animated GIF
/// (`animation.gif`, 10 fps) into `dir`.
pub fn write_animation_previews(
    dir: &Path,
    frames: &[TriMesh],
    size: u32,
    gif: bool,
) -> anyhow::Result<Vec<PathBuf>> {
    // One framing for every frame: the neutral frame's bounding sphere is not reused by
    // `render_metallic`, so frames are rendered as they are (heads barely change extent).
    let view = OrthoView::looking(Vec3::new(-0.35, -0.1, -1.0), size);
    let images = frames
        .iter()
        .map(|m| render_metallic(m, &view))
        .collect::<hc_geom::Result<Vec<Image>>>()?;
    let strip = dir.join("strip.png");
    write_png(&strip, &hstack(&images)?)?;
    let mut out = vec![strip];
    if gif {
        let mut bytes = Vec::new();
        {
            let mut enc = ::gif::Encoder::new(&mut bytes, size as u16, size as u16, &[])
                .context("starting the GIF")?;
            enc.set_repeat(::gif::Repeat::Infinite)
                .context("writing the GIF")?;
            for im in &images {
                let rgb: Vec<u8> = im.data.iter().map(|&v| v as u8).collect();
                let mut frame = ::gif::Frame::from_rgb_speed(size as u16, size as u16, &rgb, 10);
                frame.delay = 10;
                enc.write_frame(&frame).context("writing the GIF")?;
            }
        }
        let path = dir.join("animation.gif");
        write_atomic(&path, &bytes)?;
        out.push(path);
    }
    Ok(out)
}
