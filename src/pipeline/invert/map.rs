//! The map route: the projector completes a full or partial UV map.

use std::path::Path;

use anyhow::{Context, bail};
use burn::tensor::Device;
use hc_gan::dataset::Normalization;
use hc_gan::rng::tensor_from_f64;
use hc_gan::train::run::write_grid_png_values;
use hc_geom::uv::{WORKING_UNITS, read_map_with_holes};
use hc_invert::{MapTarget, hidden_error, project};

use super::outputs::{
    mean_map, mse, read_mask, write_array, write_head, write_latent, write_map_history,
};
use super::{InvertOptions, InvertSummary, Inverted, Loaded};

/// A target map read for the map routes: raw values, the observed mask and the projector's
/// target (normalised units).
pub(super) struct LoadedTarget {
    /// `[C·R·R]` in the data's units (non-finite = not in the file).
    pub raw: Vec<f64>,
    /// `[R·R]` (`mask_channels` = 1) or `[C·R·R]` 0/1 values.
    mask: Vec<f64>,
    mask_channels: usize,
    pub target: MapTarget,
}

impl LoadedTarget {
    /// Whether value `i` of `[C·R·R]` is observed.
    pub fn observed(&self, i: usize) -> bool {
        let hw = self.mask.len() / self.mask_channels;
        self.mask[if self.mask_channels == 1 { i % hw } else { i }] > 0.5
    }

    /// Whether value `i` is in the file but hidden by the mask: what a completion is scored on.
    fn hidden(&self, i: usize) -> bool {
        !self.observed(i) && self.raw[i].is_finite()
    }
}

/// Read `path` (and `mask_path`) as a `[c, r, r]` target in the run's units.
pub(super) fn load_target(
    path: &Path,
    mask_path: Option<&Path>,
    norm: &Normalization,
    c: usize,
    r: usize,
    device: &Device,
) -> anyhow::Result<LoadedTarget> {
    // The one map reader, in the run's units (working units: training samples, PNGs).
    let map = read_map_with_holes(path, WORKING_UNITS)?;
    let (mc, h, w, raw) = (map.channels(), map.height(), map.width(), map.to_f64());
    if (mc, h, w) != (c, r, r) {
        bail!(
            "{}: map is [{mc}, {h}, {w}], the run's generator makes [{c}, {r}, {r}]",
            path.display()
        );
    }
    let hw = r * r;
    let (mask_c, mut mask) = match mask_path {
        Some(p) => read_mask(p, c, r)?,
        None => (1, vec![1.0; hw]),
    };
    // Non-finite texels are unobserved: widen the mask to every channel if needed.
    if raw.iter().any(|v| !v.is_finite()) {
        if mask_c == 1 {
            mask = (0..c * hw).map(|i| mask[i % hw]).collect();
        }
        for (m, v) in mask.iter_mut().zip(&raw) {
            if !v.is_finite() {
                *m = 0.0;
            }
        }
    }
    let mc = mask.len() / hw;
    let mut normed: Vec<f64> = raw
        .iter()
        .map(|v| if v.is_finite() { *v } else { 0.0 })
        .collect();
    norm.normalize(&mut normed, hw)
        .with_context(|| format!("normalising {}", path.display()))?;
    let target = MapTarget::new(
        tensor_from_f64(normed, [1, c, r, r], device),
        Some(tensor_from_f64(mask.clone(), [1, mc, r, r], device)),
    )
    .with_context(|| format!("target {}", path.display()))?;
    Ok(LoadedTarget {
        raw,
        mask,
        mask_channels: mc,
        target,
    })
}

/// Complete `path` (observed where `mask_path` and the file say so) into `out`.
pub(super) fn invert_map(
    options: &InvertOptions,
    path: &Path,
    mask_path: Option<&Path>,
    run: &Loaded,
    out: &Path,
    device: &Device,
) -> anyhow::Result<Inverted> {
    let (c, r, norm) = (run.channels, run.resolution, &run.norm);
    let hw = r * r;
    let t = load_target(path, mask_path, norm, c, r, device)?;
    let observed = |i: usize| t.observed(i);
    let complete = (0..c * hw).all(observed);
    let hidden = (0..c * hw).any(|i| t.hidden(i));
    let cfg = options.project_config();
    let p = project(&run.generator, t.target.clone(), &cfg, device)?;
    let mut completed = p.map.clone();
    norm.denormalize(&mut completed, hw)?;
    let raw = &t.raw;

    let mut files = Vec::new();
    let f = out.join("map.npy");
    write_array(&f, &[c, r, r], &completed)?;
    files.push(f);
    let f = out.join("latent.npy");
    write_latent(&f, &p.ws)?;
    files.push(f);
    // Preview: target (unobserved texels blank), completed map.
    let shown: Vec<f64> = raw
        .iter()
        .enumerate()
        .map(|(i, &v)| if observed(i) { v } else { f64::NAN })
        .chain(completed.iter().copied())
        .collect();
    let f = out.join("preview.png");
    write_grid_png_values(&shown, 2, c, r, &f)?;
    files.push(f);
    let f = out.join("loss.csv");
    write_map_history(&f, &[("map", &p)])?;
    files.push(f);
    let head = write_head(&completed, run, options.map_scale, out, &mut files, device)?;

    let mean = if complete || hidden {
        Some(mean_map(options.data.as_deref(), norm, c, r)?)
    } else {
        None
    };
    let (error_all, error_mean_map) = match &mean {
        Some((m, _)) if complete => (
            Some(mse(&completed, raw, |_| true)),
            Some(mse(m, raw, |_| true)),
        ),
        _ => (None, None),
    };
    let error_hidden = match &mean {
        Some((m, _)) => hidden_error(&completed, m, raw, observed)?,
        None => None,
    };
    let seen = (0..c * hw).filter(|&i| observed(i)).count();
    let summary = InvertSummary {
        route: "map",
        out: out.to_path_buf(),
        steps: options.steps,
        space: options.space,
        noise_optimized: cfg.optimize_noise,
        error_observed: mse(&completed, raw, observed),
        error_observed_start: None,
        error_hidden,
        error_all,
        error_mean_map,
        mean_map: mean.map(|(_, source)| source),
        error_region_observed: None,
        region_fraction: None,
        observed_fraction: Some(seen as f64 / (c * hw) as f64),
        final_loss: p.history.last().map_or(f64::NAN, |s| s.total),
        files,
    };
    Ok(Inverted {
        summary,
        map: completed,
        head,
        objective: p.history.iter().map(|s| s.total).collect(),
    })
}
