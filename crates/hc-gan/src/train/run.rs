//! The run loop behind `headcraft train` / `headcraft generate`.

use std::path::{Path, PathBuf};

use burn::tensor::{Device, Tensor};

use super::config::TrainConfig;
use super::trainer::{StepStats, Trainer, sample_batched, stream};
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

/// `RUN/losses.csv`: one row per completed step (`step,g_loss,d_loss,r1,pl`; the
/// regularisers empty on the steps that skip them). A resumed run first cuts it back to the
/// checkpoint's step, so the file of a killed and resumed run equals an uninterrupted one's.
pub fn losses_path(run: &Path) -> PathBuf {
    run.join("losses.csv")
}

const LOSSES_HEADER: &str = "step,g_loss,d_loss,r1,pl\n";

/// Maps `generate` runs through the generator at once unless told otherwise: memory is
/// bounded by one batch, whatever the count.
pub const GENERATE_BATCH: usize = 8;

/// The most maps [`MapWriter`] puts in `preview.png` (the first ones): the grid is held in
/// memory until the end, so it is capped like the batches.
pub const PREVIEW_MAPS: usize = 64;

fn loss_row(s: &StepStats) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
    format!(
        "{},{},{},{},{}\n",
        s.step,
        s.g_loss,
        s.d_loss,
        opt(s.r1),
        opt(s.pl)
    )
}

/// Start `RUN/losses.csv` for a run at `step`: the header alone for a fresh run; for a
/// resumed one the rows up to `step` (later rows, and a row a kill cut short, are dropped:
/// those steps are trained again). Returns the file, open for appending.
fn open_losses(run: &Path, step: u64) -> Result<std::fs::File> {
    let path = losses_path(run);
    let mut text = String::from(LOSSES_HEADER);
    if step > 0
        && let Ok(old) = std::fs::read_to_string(&path)
    {
        for line in old.lines().skip(1) {
            let fields: Vec<&str> = line.split(',').collect();
            let row_step = fields.first().and_then(|f| f.parse::<u64>().ok());
            match row_step {
                Some(s) if fields.len() == 5 && s <= step => {
                    text += line;
                    text.push('\n');
                }
                _ => break,
            }
        }
    }
    hc_geom::io::write_atomic(&path, text.as_bytes())?;
    std::fs::OpenOptions::new()
        .append(true)
        .open(&path)
        .map_err(|e| GanError::io(&path, e))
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
/// divergence (a non-finite or exploding loss, or non-finite weights when a checkpoint or
/// sample grid is due) returns [`GanError::Diverged`] and leaves the last good checkpoint
/// current. Appends every step's losses to `RUN/losses.csv` ([`losses_path`]).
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
        let mut t = checkpoint::resume(run_dir, device)?;
        if !t.config.same_run(&config) {
            return Err(GanError::Config(format!(
                "--resume: {} holds a run with a different configuration",
                run_dir.display()
            )));
        }
        if t.config.device != config.device {
            t.config.device = config.device.clone();
            checkpoint::save_config(run_dir, &t.config)?;
        }
        t
    } else {
        checkpoint::save_config(run_dir, &config)?;
        Trainer::new(config, device)?
    };
    // Temporary files of writes that a killed process never finished (nothing of this
    // process is being written yet): only the run's own file names.
    let own = [
        "config.json",
        "latest.json",
        "losses.csv",
        "normalization.json",
    ];
    hc_geom::io::clear_stale_temporaries(run_dir, |n| own.contains(&n));
    hc_geom::io::clear_stale_temporaries(&run_dir.join("samples"), |n| {
        n.starts_with("step-") && n.ends_with(".png")
    });
    data.normalization.save(&normalization_path(run_dir))?;
    let mut losses = open_losses(run_dir, t.step)?;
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
        // One `write` per row: a kill leaves whole rows (and at worst one torn last row,
        // which the next resume drops).
        std::io::Write::write_all(&mut losses, loss_row(&stats).as_bytes())
            .map_err(|e| GanError::io(losses_path(run_dir), e))?;
        let secs = start.elapsed().as_secs_f64().max(1e-9);
        progress(&Progress {
            stats,
            total_steps: total,
            images_per_s: t.config.batch as f64 / secs,
        });
        let every = t.config.sample_every;
        let sample_due = every > 0 && t.step.is_multiple_of(every);
        let checkpoint_due =
            t.step.is_multiple_of(t.config.checkpoint_every.max(1)) || t.step == total;
        // A step can leave finite losses and non-finite weights (the losses are taken
        // before the update); the next step's losses would show it, but nothing is
        // written from such weights.
        if sample_due || checkpoint_due {
            checkpoint::ensure_finite(&t)?;
        }
        if sample_due {
            let grid = t.sample(8, 1.0, t.config.seed);
            write_grid_png(
                grid,
                &run_dir
                    .join("samples")
                    .join(format!("step-{:08}.png", t.step)),
            )?;
        }
        if checkpoint_due {
            checkpoint::save(run_dir, &t)?;
        }
    }
    Ok(t)
}

/// `count` maps from a run's EMA generator with truncation `psi`, denormalised to raw
/// displacements, as `[count][C·R·R]` plus `(C, R)`; run through the generator
/// [`GENERATE_BATCH`] at a time (the maps do not depend on the batch size).
pub fn generate(
    run_dir: &Path,
    count: usize,
    psi: f64,
    seed: u64,
    device: &Device,
) -> Result<(Vec<Vec<f64>>, usize, usize)> {
    let mut maps = Vec::with_capacity(count);
    let (c, r) = generate_each(run_dir, count, psi, seed, GENERATE_BATCH, device, |_, m| {
        maps.extend(m);
        Ok(())
    })?;
    Ok((maps, c, r))
}

/// [`generate`] in batches of at most `batch` maps, each handed to `each` (with the index of
/// its first map) as soon as it is made, so memory is bounded by one batch. Map `i` is the
/// same, bit for bit, for every batch size. Returns `(C, R)`.
pub fn generate_each(
    run_dir: &Path,
    count: usize,
    psi: f64,
    seed: u64,
    batch: usize,
    device: &Device,
    mut each: impl FnMut(usize, Vec<Vec<f64>>) -> Result<()>,
) -> Result<(usize, usize)> {
    if batch == 0 {
        return Err(GanError::Config(
            "the generation batch must be positive".into(),
        ));
    }
    let (g, config) = checkpoint::load_generator(run_dir, device)?;
    let (c, r) = (config.generator.channels, config.generator.resolution);
    let norm = Normalization::load_for(&normalization_path(run_dir), c)?;
    let per = c * r * r;
    sample_batched(&g, count, psi, seed, batch, device, &mut |first, maps| {
        let maps = to_f64_vec(maps)?
            .chunks(per)
            .map(|m| {
                let mut m = m.to_vec();
                norm.denormalize(&mut m, r * r).map(|()| m)
            })
            .collect::<Result<Vec<_>>>()?;
        each(first, maps)
    })?;
    Ok((c, r))
}

/// Writes generated maps one at a time as they come (`map-NNNNN.npy` `[C, R, R]` f32 and
/// `map-NNNNN.png`), keeping only the first [`PREVIEW_MAPS`] for `preview.png`, written by
/// [`MapWriter::finish`]. Every file is written atomically.
pub struct MapWriter {
    out: PathBuf,
    c: usize,
    r: usize,
    next: usize,
    npy: Vec<PathBuf>,
    png: Vec<PathBuf>,
    preview: Vec<f64>,
}

impl MapWriter {
    /// A writer into `out` (created) for maps of `c × r²`.
    pub fn new(out: &Path, c: usize, r: usize) -> Result<Self> {
        std::fs::create_dir_all(out).map_err(|e| GanError::io(out, e))?;
        Ok(MapWriter {
            out: out.to_path_buf(),
            c,
            r,
            next: 0,
            npy: Vec::new(),
            png: Vec::new(),
            preview: Vec::new(),
        })
    }

    /// Write the next map (`[C·R·R]`, raw units).
    pub fn push(&mut self, m: &[f64]) -> Result<()> {
        let (c, r, i) = (self.c, self.r, self.next);
        let p = self.out.join(format!("map-{i:05}.npy"));
        let a =
            ndarray::ArrayD::from_shape_vec(vec![c, r, r], m.iter().map(|&v| v as f32).collect())
                .map_err(|e| GanError::Shape(e.to_string()))?;
        hc_geom::io::write_npy(&p, &a)?;
        self.npy.push(p);
        let p = self.out.join(format!("map-{i:05}.png"));
        write_grid_png_values(m, 1, c, r, &p)?;
        self.png.push(p);
        if i < PREVIEW_MAPS {
            self.preview.extend_from_slice(m);
        }
        self.next += 1;
        Ok(())
    }

    /// Write `preview.png` and return every path: maps first, then previews, then the grid.
    pub fn finish(self) -> Result<Vec<PathBuf>> {
        let p = self.out.join("preview.png");
        let n = self.next.min(PREVIEW_MAPS);
        write_grid_png_values(&self.preview, n, self.c, self.r, &p)?;
        let mut paths = self.npy;
        paths.extend(self.png);
        paths.push(p);
        Ok(paths)
    }
}

/// Write generated maps as `.npy` files `[C, R, R]` (f32) with one PNG preview each
/// (`map-00000.npy`, `map-00000.png`, …) plus a grid of the first [`PREVIEW_MAPS`]
/// (`preview.png`), into `out`. Every file is written atomically. Returns the paths, maps
/// first, then previews, then the grid.
pub fn write_maps(maps: &[Vec<f64>], c: usize, r: usize, out: &Path) -> Result<Vec<PathBuf>> {
    let mut w = MapWriter::new(out, c, r)?;
    for m in maps {
        w.push(m)?;
    }
    w.finish()
}
