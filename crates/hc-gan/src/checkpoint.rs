//! Checkpoints of a run, written so that a crash never leaves a half checkpoint current.
//!
//! ```text
//! RUN/config.json                    TrainConfig
//! RUN/checkpoints/step-00000123/     g.bpk d.bpk g_ema.bpk opt_g.bpk opt_d.bpk state.json
//! RUN/latest.json                    {"step": 123, "dir": "checkpoints/step-00000123"}
//! ```
//! A checkpoint directory is filled under a temporary name, renamed, and only then made
//! current by atomically replacing `latest.json`; older checkpoint directories (and
//! temporary ones a killed process left) are removed afterwards. A process killed at any
//! point therefore leaves `latest.json` naming a complete checkpoint. Modules and optimiser
//! states are burnpack records (parameter ids included, so Adam's moments find their
//! parameters again). A trainer whose weights hold NaN or ±∞ is never saved.

use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Tensor};

use crate::discriminator::Discriminator;
use crate::error::{GanError, Result};
use crate::generator::Generator;
use crate::train::optimizer::load_module_optimizer;
use crate::train::{TrainConfig, Trainer};

/// What `latest.json` holds.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Latest {
    pub step: u64,
    /// Relative to the run directory.
    pub dir: String,
    /// The trainer's running mean path length, for reading; resume restores it from
    /// [`Latest::pl_mean_bits`] when present.
    #[serde(default)]
    pub pl_mean: f64,
    /// The bits of `pl_mean` (`f64::to_bits`): a decimal in JSON does not always parse back
    /// to the same double, and a resumed run must continue bit for bit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pl_mean_bits: Option<u64>,
}

impl Latest {
    fn of(t: &Trainer, dir: String) -> Self {
        Latest {
            step: t.step,
            dir,
            pl_mean: t.pl_mean,
            pl_mean_bits: Some(t.pl_mean.to_bits()),
        }
    }

    /// The exact running mean path length.
    pub fn pl_mean(&self) -> f64 {
        self.pl_mean_bits.map_or(self.pl_mean, f64::from_bits)
    }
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

/// Load the training config of a run, validated ([`TrainConfig::validate`]) before
/// anything is sized from it; errors name the file.
pub fn load_config(run: &Path) -> Result<TrainConfig> {
    let path = config_path(run);
    let config: TrainConfig = read_json(&path)?;
    config
        .validate()
        .map_err(|e| GanError::format(&path, e.to_string()))?;
    Ok(config)
}

/// The current checkpoint of a run, if any.
pub fn latest(run: &Path) -> Result<Option<Latest>> {
    let p = run.join("latest.json");
    if !p.exists() {
        return Ok(None);
    }
    read_json(&p).map(Some)
}

/// The first parameter of `module` (by dotted module path) that holds a NaN or ±∞, if any.
pub fn first_non_finite<M: Module>(module: &M) -> Option<String> {
    let mut v = FiniteCheck::default();
    module.visit(&mut v);
    v.bad
}

#[derive(Default)]
struct FiniteCheck {
    path: Vec<String>,
    bad: Option<String>,
}

impl ModuleVisitor for FiniteCheck {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        if self.bad.is_some() {
            return;
        }
        // One parameter at a time on the host: the save reads them all back anyway.
        let finite =
            crate::rng::to_f64_vec(param.val()).is_ok_and(|v| v.iter().all(|x| x.is_finite()));
        if !finite {
            self.bad = Some(self.path.join("."));
        }
    }
}

/// [`GanError::Diverged`] when a weight of G, D or the EMA generator is NaN or ±∞ (the step
/// that made it is the last completed one, `t.step − 1`).
pub fn ensure_finite(t: &Trainer) -> Result<()> {
    let nets: [(&str, Option<String>); 3] = [
        ("generator", first_non_finite(&t.g)),
        ("discriminator", first_non_finite(&t.d)),
        ("EMA generator", first_non_finite(&t.g_ema)),
    ];
    for (net, bad) in nets {
        if let Some(param) = bad {
            return Err(GanError::Diverged {
                step: t.step.saturating_sub(1),
                reason: format!("the {net} weight {param} holds NaN or infinite values"),
            });
        }
    }
    Ok(())
}

/// Write the trainer's full state as the run's current checkpoint. Refuses (with
/// [`GanError::Diverged`]) a trainer whose weights are not finite, so the current
/// checkpoint stays the last good one.
pub fn save(run: &Path, t: &Trainer) -> Result<PathBuf> {
    ensure_finite(t)?;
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
        &Latest::of(t, format!("checkpoints/{name}")),
    )?;
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(|e| GanError::io(&dir, e))?;
    }
    std::fs::rename(&tmp, &dir).map_err(|e| GanError::io(&dir, e))?;
    write_json(
        &run.join("latest.json"),
        &Latest::of(t, format!("checkpoints/{name}")),
    )?;
    // Only now that the new one is current, drop the older checkpoints and the temporary
    // folders of saves that a killed process never finished (both only ever named by this
    // function; nothing else in `checkpoints/` is touched).
    if let Ok(entries) = std::fs::read_dir(&ckpts) {
        for e in entries.flatten() {
            let n = e.file_name().to_string_lossy().to_string();
            let older = n.starts_with("step-") && n != name;
            let unfinished = n.starts_with(".step-") && n.ends_with(".tmp");
            if (older || unfinished) && e.path().is_dir() {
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
    t.opt_g = load_module_optimizer(t.opt_g.clone(), &t.g, &p)?;
    let p = dir.join("opt_d.bpk");
    t.opt_d = load_module_optimizer(t.opt_d.clone(), &t.d, &p)?;
    t.step = l.step;
    t.pl_mean = l.pl_mean();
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

#[cfg(test)]
mod tests {
    use super::Latest;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    #[test]
    fn latest_keeps_the_running_mean_path_length_bit_for_bit() {
        let mut rng = StdRng::seed_from_u64(1);
        for _ in 0..20_000 {
            let v = rng.random::<f64>() * 10f64.powi(rng.random_range(-8..4));
            let l = Latest {
                step: 1,
                dir: "checkpoints/step-00000001".into(),
                pl_mean: v,
                pl_mean_bits: Some(v.to_bits()),
            };
            let text = serde_json::to_string_pretty(&l).unwrap();
            let back: Latest = serde_json::from_str(&text).unwrap();
            assert_eq!(back.pl_mean().to_bits(), v.to_bits(), "{v:e}");
        }
        // A `latest.json` without the bits still reads.
        let old: Latest = serde_json::from_str(
            r#"{"step": 3, "dir": "checkpoints/step-00000003", "pl_mean": 0.5}"#,
        )
        .unwrap();
        assert_eq!(old.pl_mean(), 0.5);
    }
}
