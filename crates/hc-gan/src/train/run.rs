//! The run loop behind `headcraft train` / `headcraft generate`.

use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor};

use super::config::TrainConfig;
use super::trainer::{StepStats, Trainer, sample, stream};
use crate::checkpoint;
use crate::dataset::{MapDataset, Normalization};
use crate::error::{GanError, Result};
use crate::rng::{step_rng, to_f64_vec};

/// What the progress callback sees after each step.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    pub stats: StepStats,
    pub total_steps: u64,
    /// Real images per second over the last step.
    pub images_per_s: f64,
}

/// `RUN/normalization.json`.
pub fn normalization_path(run: &Path) -> PathBuf {
    run.join("normalization.json")
}

/// Write a sample grid PNG (8-bit grey per channel, channels side by side, maps in rows);
/// each channel is scaled by its own min/max over the grid.
///
/// `maps`: `[N, C, R, R]`.
pub fn write_grid_png(maps: Tensor<4>, path: &Path) -> Result<()> {
    let [n, c, r, _] = maps.dims();
    write_grid_png_values(&to_f64_vec(maps)?, n, c, r, path)
}

/// [`write_grid_png`] from host values `[n·c·r·r]`.
pub fn write_grid_png_values(v: &[f64], n: usize, c: usize, r: usize, path: &Path) -> Result<()> {
    if v.len() != n * c * r * r {
        return Err(GanError::Shape(format!(
            "grid of {n}×{c}×{r}² needs {} values, got {}",
            n * c * r * r,
            v.len()
        )));
    }
    let (w, h) = (c * r, n * r);
    let mut px = vec![0u8; w * h];
    for ch in 0..c {
        let vals = (0..n).flat_map(|i| {
            let o = (i * c + ch) * r * r;
            v[o..o + r * r].iter().copied()
        });
        let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        let span = (hi - lo).max(1e-12);
        for i in 0..n {
            for y in 0..r {
                for x in 0..r {
                    let val = v[((i * c + ch) * r + y) * r + x];
                    px[(i * r + y) * w + ch * r + x] = (255.0 * (val - lo) / span).round() as u8;
                }
            }
        }
    }
    let mut bytes = Vec::new();
    image::write_buffer_with_format(
        &mut std::io::Cursor::new(&mut bytes),
        &px,
        w as u32,
        h as u32,
        image::ExtendedColorType::L8,
        image::ImageFormat::Png,
    )
    .map_err(|e| GanError::format(path, e.to_string()))?;
    hc_geom::io::write_atomic(path, &bytes)?;
    Ok(())
}

/// Train (or, with `resume`, continue) the run in `run_dir` on the maps of `data_dir`
/// until `config.kimg`. Checkpoints every `checkpoint_every` steps and at the end; on
/// divergence returns [`GanError::Diverged`] and leaves the last good checkpoint current.
/// `progress` is called after every step.
pub fn train(
    config: TrainConfig,
    data_dir: &Path,
    run_dir: &Path,
    resume: bool,
    device: &Device,
    mut progress: impl FnMut(&Progress),
) -> Result<Trainer> {
    let data = MapDataset::load(data_dir)?;
    train_on(config, &data, run_dir, resume, device, &mut progress)
}

/// [`train`] on maps already in memory.
pub fn train_on(
    config: TrainConfig,
    data: &MapDataset,
    run_dir: &Path,
    resume: bool,
    device: &Device,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Trainer> {
    let g = &config.generator;
    if data.channels != g.channels || data.resolution != g.resolution {
        return Err(GanError::Config(format!(
            "the data are {}×{}² maps but the generator makes {}×{}²",
            data.channels, data.resolution, g.channels, g.resolution
        )));
    }
    let mut t = if resume && checkpoint::latest(run_dir)?.is_some() {
        let t = checkpoint::resume(run_dir, device)?;
        if t.config != config {
            return Err(GanError::Config(format!(
                "--resume: {} holds a run with a different configuration",
                run_dir.display()
            )));
        }
        t
    } else {
        checkpoint::save_config(run_dir, &config)?;
        Trainer::new(config, device)?
    };
    data.normalization.save(&normalization_path(run_dir))?;
    let total = t.config.total_steps();
    while t.step < total {
        let start = std::time::Instant::now();
        let mut rng = step_rng(t.config.seed, t.step, stream::DATA);
        let reals = data.batch(
            &mut rng,
            t.config.batch,
            t.config.mirror,
            &t.config.x_offset_channels,
            device,
        );
        let stats = t.step(reals)?;
        let secs = start.elapsed().as_secs_f64().max(1e-9);
        progress(&Progress {
            stats,
            total_steps: total,
            images_per_s: t.config.batch as f64 / secs,
        });
        let every = t.config.sample_every;
        if every > 0 && t.step.is_multiple_of(every) {
            let grid = t.sample(8, 1.0, t.config.seed);
            write_grid_png(
                grid,
                &run_dir
                    .join("samples")
                    .join(format!("step-{:08}.png", t.step)),
            )?;
        }
        if t.step.is_multiple_of(t.config.checkpoint_every.max(1)) || t.step == total {
            checkpoint::save(run_dir, &t)?;
        }
    }
    Ok(t)
}

/// `count` maps from a run's EMA generator with truncation `psi`, denormalised to raw
/// displacements, as `[count][C·R·R]` plus `(C, R)`.
pub fn generate(
    run_dir: &Path,
    count: usize,
    psi: f64,
    seed: u64,
    device: &Device,
) -> Result<(Vec<Vec<f64>>, usize, usize)> {
    let (g, config) = checkpoint::load_generator(run_dir, device)?;
    let (c, r) = (config.generator.channels, config.generator.resolution);
    let norm = Normalization::load_for(&normalization_path(run_dir), c)?;
    let maps = sample(&g, count, psi, seed, device);
    let flat = to_f64_vec(maps)?;
    let per = c * r * r;
    let maps = flat
        .chunks(per)
        .map(|m| {
            let mut m = m.to_vec();
            norm.denormalize(&mut m, r * r).map(|()| m)
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((maps, c, r))
}

/// Write generated maps as `.npy` files `[C, R, R]` (f32) with one PNG preview each
/// (`map-00000.npy`, `map-00000.png`, …) plus a grid of all (`preview.png`), into `out`.
/// Every file is written atomically. Returns the paths, maps first, then previews, then
/// the grid.
pub fn write_maps(maps: &[Vec<f64>], c: usize, r: usize, out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).map_err(|e| GanError::io(out, e))?;
    let mut paths = Vec::new();
    for (i, m) in maps.iter().enumerate() {
        let p = out.join(format!("map-{i:05}.npy"));
        let a =
            ndarray::ArrayD::from_shape_vec(vec![c, r, r], m.iter().map(|&v| v as f32).collect())
                .map_err(|e| GanError::Shape(e.to_string()))?;
        hc_geom::io::write_npy(&p, &a)?;
        paths.push(p);
    }
    for (i, m) in maps.iter().enumerate() {
        let p = out.join(format!("map-{i:05}.png"));
        write_grid_png_values(m, 1, c, r, &p)?;
        paths.push(p);
    }
    let flat: Vec<f64> = maps.iter().flatten().copied().collect();
    let p = out.join("preview.png");
    write_grid_png_values(&flat, maps.len(), c, r, &p)?;
    paths.push(p);
    Ok(paths)
}
