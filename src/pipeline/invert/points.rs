//! The 3D route: the latent fitted straight to a partial point cloud through the
//! template (`hc_invert::points`).

use std::path::Path;

use anyhow::{Context, bail};
use burn::tensor::Device;
use hc_geom::io::read_point_cloud;
use hc_geom::uv::UvMap;
use hc_invert::{MapLayout, PointsConfig, Schedule, invert_points};

use crate::pipeline::run_format::to_run_format;

use super::outputs::{write_array, write_csv, write_latent, write_mesh_outputs};
use super::{InvertOptions, InvertSummary, Inverted, Loaded};

/// Fit the run to the points of `path` through the loaded template into `out`.
pub(super) fn invert_cloud(
    options: &InvertOptions,
    path: &Path,
    run: &Loaded,
    out: &Path,
    device: &Device,
) -> anyhow::Result<Inverted> {
    let c = run.channels;
    let template = run
        .template
        .as_ref()
        .context("the 3D route needs a template")?;
    let cloud = read_point_cloud(path)?;
    if cloud.points.is_empty() {
        bail!("{}: the point cloud is empty", path.display());
    }
    let layout = MapLayout::for_channels(c);
    let uv_channels = if layout == MapLayout::Halves {
        c / 2
    } else {
        c
    };
    if uv_channels != 3 {
        bail!(
            "the run's maps have {c} channels: the 3D route needs 3 (or 6 in the training layout)"
        );
    }
    let cfg = PointsConfig {
        steps: options.steps,
        space: options.space,
        term: options.term,
        prior_weight: options.prior,
        optimize_noise: options.optimize_noise,
        noise_weight: options.noise_weight,
        map_scale: options.map_scale,
        schedule: Schedule {
            learning_rate: options.learning_rate,
            ..Schedule::default()
        },
        w_avg_samples: options.w_avg_samples,
        seed: options.seed,
    };
    let fit = invert_points(
        &run.generator,
        &run.norm,
        layout,
        template,
        &cloud.points,
        &cfg,
        device,
    )
    .with_context(|| format!("fitting to {}", path.display()))?;
    let mut files = write_mesh_outputs(out, &fit.mesh, &fit.map, fit.map_dims)?;
    // The generated map in the run's own format too (the training layout for 6 channels).
    let f = out.join("map.npy");
    let [uc, h, w] = fit.map_dims;
    let own = to_run_format(&UvMap::from_f64(uc, h, w, &fit.map)?, c)?.to_f64();
    write_array(&f, &[c, h, own.len() / (c * h)], &own)?;
    files.push(f);
    let f = out.join("latent.npy");
    write_latent(&f, &fit.ws)?;
    files.push(f);
    let f = out.join("loss.csv");
    write_csv(
        &f,
        "step,total,data,prior,noise,learning_rate",
        fit.history.iter().map(|s| {
            format!(
                "{},{},{},{},{},{}",
                s.step, s.total, s.data, s.prior, s.noise, s.learning_rate
            )
        }),
    )?;
    files.push(f);
    let summary = InvertSummary {
        route: "points",
        out: out.to_path_buf(),
        steps: options.steps,
        space: options.space,
        noise_optimized: fit.noise_optimized,
        error_observed: fit.distance_after,
        error_observed_start: Some(fit.distance_before),
        error_hidden: None,
        error_all: None,
        error_mean_map: None,
        mean_map: None,
        error_region_observed: None,
        region_fraction: None,
        observed_fraction: None,
        final_loss: fit.history.last().map_or(f64::NAN, |s| s.total),
        files,
    };
    Ok(Inverted {
        summary,
        map: own,
        objective: fit.history.iter().map(|s| s.total).collect(),
        head: Some(fit.mesh),
    })
}
