//! What the inversion routes read and write besides the fit itself: the template, masks,
//! arrays, histories, renders, and the error measures of a completed map.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use glam::Vec3;
use hc_gan::dataset::{MapDataset, Normalization};
use hc_gan::rng::{tensor_from_f64, to_f64_vec};
use hc_geom::TriMesh;
use hc_geom::io::{read_mesh, write_atomic, write_mesh, write_npy, write_png};
use hc_geom::render::{OrthoView, render_shaded_views};
use hc_geom::uv::{UvMap, WORKING_UNITS, preview_map, read_map};
use hc_invert::{MapLayout, Projection, UvTemplate};
use ndarray::{ArrayD, IxDyn};

/// A dense template with face-corner UVs in the run's layout.
pub(super) fn read_template(path: &Path, device: &Device) -> anyhow::Result<UvTemplate> {
    let mesh = read_mesh(path)?;
    if mesh.corner_uvs().is_none() {
        bail!(
            "{}: the template has no face-corner UVs (vt)",
            path.display()
        );
    }
    UvTemplate::from_mesh(&mesh, device).with_context(|| format!("template {}", path.display()))
}

/// `[R·R]` or `[C·R·R]` 0/1 values from a mask file (a 16-bit PNG mask: black 0, white 1),
/// and its channel count.
pub(super) fn read_mask(path: &Path, c: usize, r: usize) -> anyhow::Result<(usize, Vec<f64>)> {
    let m = read_map(path, WORKING_UNITS)?;
    let (mc, h, w, v) = (m.channels(), m.height(), m.width(), m.to_f64());
    if h != r || w != r || (mc != 1 && mc != c) {
        bail!(
            "{}: mask is [{mc}, {h}, {w}], expected [1, {r}, {r}] or [{c}, {r}, {r}]",
            path.display()
        );
    }
    Ok((
        mc,
        v.iter()
            .map(|&x| if x >= 0.5 { 1.0 } else { 0.0 })
            .collect(),
    ))
}

/// Mean squared difference of `a` and `b` over the indices `keep` accepts (0 when none).
pub fn mse(a: &[f64], b: &[f64], keep: impl Fn(usize) -> bool) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for i in 0..a.len().min(b.len()) {
        if keep(i) {
            s += (a[i] - b[i]).powi(2);
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { s / n as f64 }
}

/// `v` as an f32 `.npy` array of `shape`.
pub(super) fn write_array(path: &Path, shape: &[usize], v: &[f64]) -> anyhow::Result<()> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), v.iter().map(|&x| x as f32).collect())?;
    write_npy(path, &a)?;
    Ok(())
}

pub(super) fn write_csv(
    path: &Path,
    header: &str,
    rows: impl Iterator<Item = String>,
) -> anyhow::Result<()> {
    let mut text = format!("{header}\n");
    rows.for_each(|r| {
        text += &r;
        text.push('\n');
    });
    write_atomic(path, text.as_bytes())?;
    Ok(())
}

/// Front, side and back views of `mesh`, shaded, side by side.
pub fn write_render(path: &Path, mesh: &TriMesh) -> anyhow::Result<()> {
    let views = [
        OrthoView::looking(-Vec3::Z, 256),
        OrthoView::looking(Vec3::X, 256),
        OrthoView::looking(Vec3::Z, 256),
    ];
    write_png(path, &render_shaded_views(mesh, &views)?)?;
    Ok(())
}

/// Sample a raw `[C, R, R]` map onto the template: the mesh and the `[3, H, W]` UV map.
fn apply_map(
    map: &[f64],
    c: usize,
    r: usize,
    norm: &Normalization,
    template: &UvTemplate,
    map_scale: f64,
    device: &Device,
) -> anyhow::Result<(TriMesh, Vec<f64>, [usize; 3])> {
    // `map` is raw: to_uv_map de-normalises, so pass the identity statistics.
    let identity = Normalization::identity(norm.channels())?;
    let t = tensor_from_f64(map.to_vec(), [1, c, r, r], device);
    let uv = MapLayout::for_channels(c).to_uv_map(t, &identity)?;
    let [_, uc, h, w] = uv.dims();
    if uc != 3 {
        bail!("the run's maps have {c} channels: a template takes 3 (or 6 in the training layout)");
    }
    let v = template.displaced(uv.clone() / map_scale)?;
    let mesh = template.with_positions(hc_geom::tensor::tensor_to_points(v)?)?;
    Ok((mesh, to_f64_vec(uv)?, [uc, h, w]))
}

/// With a template: the head of the raw map `map` (`[C·R·R]`) on it, its outputs
/// ([`write_mesh_outputs`]) written into `out` and appended to `files`.
pub(super) fn write_head(
    map: &[f64],
    run: &super::Loaded,
    map_scale: f64,
    out: &Path,
    files: &mut Vec<PathBuf>,
    device: &Device,
) -> anyhow::Result<Option<TriMesh>> {
    let Some(template) = &run.template else {
        return Ok(None);
    };
    let (c, r) = (run.channels, run.resolution);
    let (mesh, uv, dims) = apply_map(map, c, r, &run.norm, template, map_scale, device)?;
    files.extend(write_mesh_outputs(out, &mesh, &uv, dims)?);
    Ok(Some(mesh))
}

/// The latents `[N, w_dim]` as `.npy`.
pub(super) fn write_latent(path: &Path, ws: &[Vec<f64>]) -> anyhow::Result<()> {
    let flat: Vec<f64> = ws.iter().flatten().copied().collect();
    let width = ws.first().map_or(0, Vec::len);
    write_array(path, &[ws.len(), width], &flat)
}

/// The projector's per-step losses, one block per named fit.
pub(super) fn write_map_history(path: &Path, fits: &[(&str, &Projection)]) -> anyhow::Result<()> {
    let several = fits.len() > 1;
    let header = if several {
        "fit,step,total,data,noise,learning_rate"
    } else {
        "step,total,data,noise,learning_rate"
    };
    write_csv(
        path,
        header,
        fits.iter().flat_map(|(name, p)| {
            p.history.iter().map(move |s| {
                let row = format!(
                    "{},{},{},{},{}",
                    s.step, s.total, s.data, s.noise, s.learning_rate
                );
                if several {
                    format!("{name},{row}")
                } else {
                    row
                }
            })
        }),
    )
}

/// The per-texel mean map `[C·R·R]` of `ds` (raw units).
pub fn dataset_mean(ds: &MapDataset) -> anyhow::Result<Vec<f64>> {
    let hw = ds.resolution * ds.resolution;
    let n = ds.maps.len() as f64;
    let mut m: Vec<f64> = (0..ds.channels * hw)
        .map(|i| ds.maps.iter().map(|x| x[i]).sum::<f64>() / n)
        .collect();
    ds.normalization.denormalize(&mut m, hw)?;
    Ok(m)
}

/// The dataset's mean map `[C·R·R]` (raw units) and where it came from: the per-texel mean
/// of the maps in `data`, or the per-channel means of the run's normalisation.
pub fn mean_map(
    data: Option<&Path>,
    norm: &Normalization,
    c: usize,
    r: usize,
) -> anyhow::Result<(Vec<f64>, String)> {
    let hw = r * r;
    match data {
        Some(dir) => {
            let ds = MapDataset::load(dir)?;
            if (ds.channels, ds.resolution) != (c, r) {
                bail!(
                    "{}: maps are [{}, {r2}, {r2}], the run's are [{c}, {r}, {r}]",
                    dir.display(),
                    ds.channels,
                    r2 = ds.resolution
                );
            }
            Ok((
                dataset_mean(&ds)?,
                format!("per-texel mean of {}", dir.display()),
            ))
        }
        None => {
            let mut m = vec![0.0; c * hw];
            norm.denormalize(&mut m, hw)?;
            Ok((m, "per-channel means of normalization.json".into()))
        }
    }
}

/// The fitted head: `mesh.obj`, `render.png`, and its `[3, H, W]` UV map as `.npy` and a
/// preview PNG.
pub(super) fn write_mesh_outputs(
    out: &Path,
    mesh: &TriMesh,
    uv: &[f64],
    dims: [usize; 3],
) -> anyhow::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    let f = out.join("mesh.obj");
    write_mesh(&f, mesh)?;
    files.push(f);
    let f = out.join("render.png");
    write_render(&f, mesh)?;
    files.push(f);
    let f = out.join("uv_map.npy");
    write_array(&f, &dims, uv)?;
    files.push(f);
    let [c, h, w] = dims;
    let m = UvMap::from_f64(c, h, w, uv)?;
    let f = out.join("uv_map.png");
    write_png(&f, &preview_map(&m)?)?;
    files.push(f);
    Ok(files)
}
