//! The region route (HeadCraft Fig. 8, right): two maps fitted, a UV region taken from the
//! second.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use hc_gan::train::run::write_grid_png_values;
use hc_geom::uv::{WORKING_UNITS, read_map};
use hc_invert::{MapLayout, transfer_region};

use super::map::load_target;
use super::outputs::{mse, write_array, write_head, write_latent, write_map_history};
use super::{InvertOptions, InvertSummary, Inverted, Loaded};
use crate::pipeline::run_format::mask_per_value;

/// The region mask as `[C·R·R]` 0/1 values: `[R, R]` (every channel), `[C, R, R]`, or for a
/// 6-channel training-layout run the UV square `[R, 2R]`, split into the two halves like
/// the maps.
fn read_region(path: &Path, c: usize, r: usize) -> anyhow::Result<Vec<f64>> {
    let m = read_map(path, WORKING_UNITS)?;
    let (mc, h, w, v) = (m.channels(), m.height(), m.width(), m.to_f64());
    let bin = |x: f64| if x >= 0.5 { 1.0 } else { 0.0 };
    let hw = r * r;
    if h == r && w == r && (mc == 1 || mc == c) {
        return Ok((0..c * hw)
            .map(|i| bin(v[if mc == 1 { i % hw } else { i }]))
            .collect());
    }
    if MapLayout::for_channels(c) == MapLayout::Halves && mc == 1 && h == r && w == 2 * r {
        // The UV square split into the training layout's halves, like the maps.
        return Ok(mask_per_value(&m, c)?.into_iter().map(bin).collect());
    }
    let uv = if MapLayout::for_channels(c) == MapLayout::Halves {
        format!(", or the UV square [{r}, {}]", 2 * r)
    } else {
        String::new()
    };
    bail!(
        "{}: region mask is [{mc}, {h}, {w}], expected [{r}, {r}], [{c}, {r}, {r}]{uv}",
        path.display()
    )
}

/// Fit `source` (a map and its optional mask) and `region` (a second map and the region to
/// take from it) into `out`.
pub(super) fn invert_region(
    options: &InvertOptions,
    source: (&Path, Option<&Path>),
    region: (&PathBuf, &PathBuf),
    run: &Loaded,
    out: &Path,
    device: &Device,
) -> anyhow::Result<Inverted> {
    let (c, r, norm) = (run.channels, run.resolution, &run.norm);
    let hw = r * r;
    let ((path, mask), (other_path, region_path)) = (source, region);
    let region = read_region(region_path, c, r)?;
    let source = load_target(path, mask, norm, c, r, device)?;
    let other = load_target(other_path, None, norm, c, r, device)?;
    let cfg = options.project_config();
    let tr = transfer_region(
        &run.generator,
        other.target.clone(),
        source.target.clone(),
        &region,
        &cfg,
        device,
    )
    .with_context(|| {
        format!(
            "transferring {} onto {}",
            other_path.display(),
            path.display()
        )
    })?;
    let raw_of = |m: &[f64]| -> anyhow::Result<Vec<f64>> {
        let mut m = m.to_vec();
        norm.denormalize(&mut m, hw)?;
        Ok(m)
    };
    let (blended, fit_source, fit_other) = (
        raw_of(&tr.map)?,
        raw_of(&tr.rest_source.map)?,
        raw_of(&tr.region_source.map)?,
    );
    let mut files = Vec::new();
    for (name, m) in [
        ("map.npy", &blended),
        ("fit_source.npy", &fit_source),
        ("fit_region.npy", &fit_other),
    ] {
        let f = out.join(name);
        write_array(&f, &[c, r, r], m)?;
        files.push(f);
    }
    for (name, p) in [
        ("latent_source.npy", &tr.rest_source),
        ("latent_region.npy", &tr.region_source),
    ] {
        let f = out.join(name);
        write_latent(&f, &p.ws)?;
        files.push(f);
    }
    // Preview: the source fit, the region fit, the transfer.
    let shown: Vec<f64> = fit_source
        .iter()
        .chain(&fit_other)
        .chain(&blended)
        .copied()
        .collect();
    let f = out.join("preview.png");
    write_grid_png_values(&shown, 3, c, r, &f)?;
    files.push(f);
    let f = out.join("loss.csv");
    write_map_history(
        &f,
        &[("source", &tr.rest_source), ("region", &tr.region_source)],
    )?;
    files.push(f);
    let head = write_head(&blended, run, options.map_scale, out, &mut files, device)?;
    let seen = (0..c * hw).filter(|&i| source.observed(i)).count();
    let summary = InvertSummary {
        route: "region",
        out: out.to_path_buf(),
        steps: options.steps,
        space: options.space,
        noise_optimized: cfg.optimize_noise,
        error_observed: mse(&fit_source, &source.raw, |i| source.observed(i)),
        error_observed_start: None,
        error_hidden: None,
        error_all: None,
        error_mean_map: None,
        mean_map: None,
        error_region_observed: Some(mse(&fit_other, &other.raw, |i| other.observed(i))),
        region_fraction: Some(region.iter().sum::<f64>() / region.len() as f64),
        observed_fraction: Some(seen as f64 / (c * hw) as f64),
        final_loss: tr.rest_source.history.last().map_or(f64::NAN, |s| s.total),
        files,
    };
    Ok(Inverted {
        summary,
        map: blended,
        head,
        objective: (tr.rest_source.history.iter())
            .chain(&tr.region_source.history)
            .map(|s| s.total)
            .collect(),
    })
}
