//! Checkpoints of a run, written so that a crash never leaves a half checkpoint current.
//!
//! ```text
//! RUN/config.json                    TrainConfig
//! RUN/checkpoints/step-00000123/     g.bpk d.bpk g_ema.bpk opt_g.bpk opt_d.bpk state.json
//! RUN/latest.json                    {"step": 123, "dir": "checkpoints/step-00000123"}
//! ```
//! A checkpoint directory is filled under a temporary name, renamed, and only then made
//! current by atomically replacing `latest.json`; older checkpoint directories are removed
//! afterwards. Modules and optimiser states are burnpack records (parameter ids included, so
//! Adam's moments find their parameters again).

use std::path::{Path, PathBuf};

use burn::module::Module;
use burn::tensor::Device;

use crate::discriminator::Discriminator;
use crate::error::{GanError, Result};
use crate::generator::Generator;
use crate::train::{TrainConfig, Trainer};

/// What `latest.json` holds.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Latest {
    pub step: u64,
    /// Relative to the run directory.
    pub dir: String,
    /// The trainer's running mean path length (restored on resume).
    #[serde(default)]
    pub pl_mean: f64,
}

fn record_err(path: &Path, e: impl std::fmt::Display) -> GanError {
    GanError::format(path, format!("checkpoint record: {e}"))
}

fn write_json<T: serde::Serialize>(path: &Path, value: &T) -> Result<()> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| GanError::format(path, format!("serialising: {e}")))?;
    hc_geom::io::write_atomic(path, text.as_bytes())?;
    Ok(())
}

fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = std::fs::read_to_string(path).map_err(|e| GanError::io(path, e))?;
    serde_json::from_str(&text).map_err(|e| GanError::format(path, e.to_string()))
}

/// `RUN/config.json`.
pub fn config_path(run: &Path) -> PathBuf {
    run.join("config.json")
}

/// Save the training config of a run (atomically).
pub fn save_config(run: &Path, config: &TrainConfig) -> Result<()> {
    write_json(&config_path(run), config)
}

/// Load the training config of a run.
pub fn load_config(run: &Path) -> Result<TrainConfig> {
    read_json(&config_path(run))
}

/// The current checkpoint of a run, if any.
pub fn latest(run: &Path) -> Result<Option<Latest>> {
    let p = run.join("latest.json");
    if !p.exists() {
        return Ok(None);
    }
    read_json(&p).map(Some)
}

/// Write the trainer's full state as the run's current checkpoint.
pub fn save(run: &Path, t: &Trainer) -> Result<PathBuf> {
    let name = format!("step-{:08}", t.step);
    let ckpts = run.join("checkpoints");
    let tmp = ckpts.join(format!(".{name}.tmp"));
    let dir = ckpts.join(&name);
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| GanError::io(&tmp, e))?;
    }
    std::fs::create_dir_all(&tmp).map_err(|e| GanError::io(&tmp, e))?;
    let p = tmp.join("g.bpk");
    t.g.clone().save_file(&p).map_err(|e| record_err(&p, e))?;
    let p = tmp.join("g_ema.bpk");
    t.g_ema
        .clone()
        .save_file(&p)
        .map_err(|e| record_err(&p, e))?;
    let p = tmp.join("d.bpk");
    t.d.clone().save_file(&p).map_err(|e| record_err(&p, e))?;
    let p = tmp.join("opt_g.bpk");
    t.opt_g.save(&p).map_err(|e| record_err(&p, e))?;
    let p = tmp.join("opt_d.bpk");
    t.opt_d.save(&p).map_err(|e| record_err(&p, e))?;
    write_json(
        &tmp.join("state.json"),
        &Latest {
            step: t.step,
            dir: format!("checkpoints/{name}"),
            pl_mean: t.pl_mean,
        },
    )?;
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(|e| GanError::io(&dir, e))?;
    }
    std::fs::rename(&tmp, &dir).map_err(|e| GanError::io(&dir, e))?;
    write_json(
        &run.join("latest.json"),
        &Latest {
            step: t.step,
            dir: format!("checkpoints/{name}"),
            pl_mean: t.pl_mean,
        },
    )?;
    // Only now that the new one is current, drop the older checkpoints.
    if let Ok(entries) = std::fs::read_dir(&ckpts) {
        for e in entries.flatten() {
            let n = e.file_name().to_string_lossy().to_string();
            if n.starts_with("step-") && n != name {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
    Ok(dir)
}

/// A trainer restored from the run's current checkpoint (config from `RUN/config.json`).
pub fn resume(run: &Path, device: &Device) -> Result<Trainer> {
    let config = load_config(run)?;
    let l = latest(run)?
        .ok_or_else(|| GanError::format(run.join("latest.json"), "no checkpoint to resume from"))?;
    let dir = run.join(&l.dir);
    let mut t = Trainer::new(config, device)?;
    let p = dir.join("g.bpk");
    t.g =
        t.g.clone()
            .try_load_file(&p)
            .map_err(|e| record_err(&p, e))?;
    let p = dir.join("g_ema.bpk");
    t.g_ema = t
        .g_ema
        .clone()
        .try_load_file(&p)
        .map_err(|e| record_err(&p, e))?;
    let p = dir.join("d.bpk");
    t.d =
        t.d.clone()
            .try_load_file(&p)
            .map_err(|e| record_err(&p, e))?;
    let p = dir.join("opt_g.bpk");
    t.opt_g = t.opt_g.clone().load(&p).map_err(|e| record_err(&p, e))?;
    let p = dir.join("opt_d.bpk");
    t.opt_d = t.opt_d.clone().load(&p).map_err(|e| record_err(&p, e))?;
    t.step = l.step;
    t.pl_mean = l.pl_mean;
    Ok(t)
}

/// The EMA generator of a run's current checkpoint, for generation.
pub fn load_generator(run: &Path, device: &Device) -> Result<(Generator, TrainConfig)> {
    let config = load_config(run)?;
    let l = latest(run)?
        .ok_or_else(|| GanError::format(run.join("latest.json"), "the run has no checkpoint"))?;
    let p = run.join(&l.dir).join("g_ema.bpk");
    let g = Generator::new(&config.generator, config.seed, device)?
        .try_load_file(&p)
        .map_err(|e| record_err(&p, e))?;
    Ok((g, config))
}

/// The discriminator of a run's current checkpoint.
pub fn load_discriminator(run: &Path, device: &Device) -> Result<Discriminator> {
    let config = load_config(run)?;
    let l = latest(run)?
        .ok_or_else(|| GanError::format(run.join("latest.json"), "the run has no checkpoint"))?;
    let p = run.join(&l.dir).join("d.bpk");
    Discriminator::new(&config.discriminator, config.seed.wrapping_add(1), device)?
        .try_load_file(&p)
        .map_err(|e| record_err(&p, e))
}
