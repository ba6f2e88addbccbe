//! `headcraft bench table1`: HeadCraft's Table 1 (Sec. 4.1) measured end to end on
//! built-in data, with intervals.
//!
//! A training set and a disjoint held-out reference set of synthetic heads are written
//! (`synth`, different seeds: different identities, detail and scans). The training scans
//! are registered from their *fitted* coarse heads (`register`), their training samples
//! become the map dataset, StyleGAN2 is trained on it (`train`), and heads are built on
//! random identities from its samples (`ours`), from a PCA fitted to the same maps
//! (`pca`), and with no detail at all (`template`) — the same identities for all three.
//! Each method's heads are scored against the reference set's true displaced heads
//! (MMD-CD, COV-CD, 1-NNA-CD, JSD; PointFlow's definitions) with a bootstrap over the
//! reference set and, with several seeds, over the training runs: percentile intervals per
//! method and paired intervals of `ours − pca`.
//!
//! The control `truth` repeats training and sampling on the scans' ground-truth maps (no
//! registration), so the two error sources (registration, generative model) separate.
//! The reference set never enters training, PCA fitting or any baseline.

mod maps;
mod output;
mod report;
mod score;

pub use report::table_markdown;
pub use score::{Goal, MethodInterval, PairedDifference, Table, TableRow};

use std::path::{Path, PathBuf};

use anyhow::Context;
use hc_geom::backend::OpenedDevice;
use hc_geom::metrics::{MetricOptions, ReferenceSet};
use hc_geom::subdiv::SubdivisionParams;
use hc_optim::head::HeadModelSpec;
use serde::{Deserialize, Serialize};

use super::OptionOutOfRange;
use super::baseline::pca_maps;
use super::eval::load_mesh_folder;
use super::gan::{TrainOptions, TrainSummary, train};
use super::heads::HeadTemplate;
use super::progress::ProgressSink;
use super::register::{DatasetSummary, register_dataset, synthetic_dataset_options};
use super::synth::{CoarseHeads, SynthOptions};
use crate::pipeline::dataset::Shard;

/// The StyleGAN2 settings of a Table-1 run (stylegan2-ada-pytorch's names; the paper's
/// config F where the CPU profile does not say otherwise).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GanSettings {
    /// Thousands of real maps shown to the discriminator.
    pub kimg: f64,
    pub batch: usize,
    /// z and w size (the paper: 512).
    pub latent: usize,
    /// Mapping-network depth (the paper: 8 in StyleGAN2, 4 in HeadCraft's config).
    pub mapping_layers: usize,
    /// Channels at resolution r: min(channel_base / r, channel_max).
    pub channel_base: usize,
    pub channel_max: usize,
    /// R1 weight γ (small data wants a small γ).
    pub r1_gamma: f64,
    /// Path-length regularisation weight (0 disables it).
    pub pl_weight: f64,
    pub lr_g: f64,
    pub lr_d: f64,
    /// x-mirroring augmentation (each half tile flipped, x offsets negated).
    pub mirror: bool,
}

impl GanSettings {
    /// What the CPU profile trains: a narrow config-F network.
    pub fn cpu() -> Self {
        GanSettings {
            kimg: 4.0,
            batch: 8,
            latent: 64,
            mapping_layers: 2,
            channel_base: 1024,
            channel_max: 64,
            r1_gamma: 1.0,
            pl_weight: 0.0,
            lr_g: 2e-3,
            lr_d: 1e-3,
            mirror: false,
        }
    }

    /// `train`'s options for the maps in `data`, run folder `out`, `seed` (resuming a
    /// checkpoint there: a killed Table-1 run continues).
    fn train_options(&self, data: PathBuf, out: PathBuf, seed: u64) -> TrainOptions {
        TrainOptions {
            kimg: self.kimg,
            batch: self.batch,
            latent: self.latent,
            mapping_layers: self.mapping_layers,
            channel_base: self.channel_base,
            channel_max: self.channel_max,
            r1_gamma: self.r1_gamma,
            pl_weight: self.pl_weight,
            lr_g: Some(self.lr_g),
            lr_d: Some(self.lr_d),
            mirror: self.mirror,
            checkpoint_every: 250,
            sample_every: 0,
            seed,
            resume: true,
            ..TrainOptions::new(data, out)
        }
    }
}

/// Everything a Table-1 run depends on (recorded in `options.json`; a resumed run must
/// match it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table1Options {
    pub model: HeadModelSpec,
    /// Training subjects (one neutral scan each).
    pub train_subjects: usize,
    /// Held-out reference subjects (≥ 2; the paper: the NPHM test split).
    pub reference_subjects: usize,
    /// Pixel pitch of the virtual scanner, millimetres (0.2–20): the scans' density.
    pub scan_pixel_mm: f32,
    /// Uniform Butterfly levels from the coarse head to the dense ground truth and to the
    /// registration template (one value keeps the ground-truth control's topology equal).
    pub dense_levels: u32,
    pub stage1_iterations: usize,
    pub stage2_iterations: usize,
    /// Where the training scans' coarse heads come from (fitted; the oracle only for
    /// ablations).
    pub coarse: CoarseHeads,
    /// Side of the baked offset maps.
    pub map_resolution: usize,
    /// Side of the 6-channel training samples (a power of two).
    pub gan_resolution: usize,
    pub gan: GanSettings,
    /// Heads built per method and seed (the paper: as many as the reference set).
    pub samples: usize,
    /// Points per head for the metrics (the paper: 10,000).
    pub eval_points: usize,
    /// JSD grid side (the paper: 512; a few heads of 10K points saturate it).
    pub jsd_resolution: u32,
    /// Bootstrap resamples of the reference set.
    pub resamples: usize,
    /// Coverage of the reported intervals.
    pub level: f64,
    /// Training seeds: the GAN is trained, and every method sampled, once per seed.
    pub seeds: usize,
    /// Also train and score on the ground-truth maps (the control).
    pub truth_control: bool,
    /// Seed of the data and the first training run.
    pub seed: u64,
}

impl Table1Options {
    /// The profile sized for 2 CPU cores: the coarse procedural head (1,094 vertices, one
    /// Butterfly level to 4,342) and 3 mm scans, so that fitting, registering and training
    /// fit in well under 90 minutes. `--model ict` runs the same protocol on the
    /// realistic head (98K dense vertices at one level: several minutes per scan).
    pub fn cpu() -> Self {
        Table1Options {
            model: HeadModelSpec::Procedural { coarse: true },
            train_subjects: 16,
            reference_subjects: 12,
            scan_pixel_mm: 3.0,
            dense_levels: 1,
            stage1_iterations: 150,
            stage2_iterations: 100,
            coarse: CoarseHeads::Fitted { iterations: 100 },
            map_resolution: 128,
            gan_resolution: 32,
            gan: GanSettings::cpu(),
            samples: 12,
            eval_points: 10_000,
            jsd_resolution: 64,
            resamples: 1000,
            level: 0.95,
            seeds: 1,
            truth_control: true,
            seed: 0,
        }
    }

    /// A profile small enough for a test: 3 + 2 subjects, a few steps of everything.
    pub fn tiny() -> Self {
        Table1Options {
            model: HeadModelSpec::Procedural { coarse: true },
            train_subjects: 3,
            reference_subjects: 2,
            scan_pixel_mm: 3.0,
            dense_levels: 1,
            stage1_iterations: 4,
            stage2_iterations: 4,
            coarse: CoarseHeads::Fitted { iterations: 5 },
            map_resolution: 32,
            gan_resolution: 8,
            gan: GanSettings {
                kimg: 0.016,
                batch: 2,
                latent: 16,
                mapping_layers: 1,
                channel_base: 64,
                channel_max: 8,
                ..GanSettings::cpu()
            },
            samples: 3,
            eval_points: 200,
            jsd_resolution: 16,
            resamples: 20,
            level: 0.9,
            seeds: 1,
            truth_control: true,
            seed: 0,
        }
    }

    /// Every field within its range.
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        let positive = [
            ("train_subjects", self.train_subjects),
            ("samples", self.samples),
            ("eval_points", self.eval_points),
            ("resamples", self.resamples),
            ("seeds", self.seeds),
        ];
        for (name, v) in positive {
            if v == 0 {
                return OptionOutOfRange::err(name, "at least 1", v);
            }
        }
        if self.train_subjects < 2 {
            return OptionOutOfRange::err(
                "train_subjects",
                "at least 2 (PCA needs two maps)",
                self.train_subjects,
            );
        }
        if !(2..=10_000).contains(&self.reference_subjects) {
            return OptionOutOfRange::err(
                "reference_subjects",
                "in 2..=10000",
                self.reference_subjects,
            );
        }
        if self.train_subjects > 10_000 || self.samples > 10_000 || self.seeds > 100 {
            return OptionOutOfRange::err(
                "train_subjects",
                "at most 10000 (samples at most 10000, seeds at most 100)",
                self.train_subjects.max(self.samples),
            );
        }
        if self.eval_points > 1_000_000 {
            return OptionOutOfRange::err("eval_points", "at most 1000000", self.eval_points);
        }
        if self.resamples > 100_000 {
            return OptionOutOfRange::err("resamples", "at most 100000", self.resamples);
        }
        if !(self.scan_pixel_mm.is_finite() && (0.2..=20.0).contains(&self.scan_pixel_mm)) {
            return OptionOutOfRange::err("scan_pixel_mm", "in 0.2..=20", self.scan_pixel_mm);
        }
        if !(1..=3).contains(&self.dense_levels) {
            return OptionOutOfRange::err("dense_levels", "in 1..=3", self.dense_levels);
        }
        if let CoarseHeads::Fitted { iterations } = self.coarse
            && !(1..=100_000).contains(&iterations)
        {
            return OptionOutOfRange::err("fit_iterations", "in 1..=100000", iterations);
        }
        if !(self.level > 0.0 && self.level < 1.0) {
            return OptionOutOfRange::err("level", "in (0, 1)", self.level);
        }
        if !(self.gan_resolution.is_power_of_two() && (8..=1024).contains(&self.gan_resolution)) {
            return OptionOutOfRange::err(
                "gan_resolution",
                "a power of two in 8..=1024",
                self.gan_resolution,
            );
        }
        if !(16..=4096).contains(&self.map_resolution) {
            return OptionOutOfRange::err("map_resolution", "in 16..=4096", self.map_resolution);
        }
        if !(1..=1024).contains(&self.jsd_resolution) {
            return OptionOutOfRange::err("jsd_resolution", "in 1..=1024", self.jsd_resolution);
        }
        let g = &self.gan;
        if !(g.kimg.is_finite() && g.kimg > 0.0 && g.kimg <= 1e6) {
            return OptionOutOfRange::err("gan_kimg", "positive (at most 1e6)", g.kimg);
        }
        for (name, lr) in [("gan_lr_g", g.lr_g), ("gan_lr_d", g.lr_d)] {
            if !(lr.is_finite() && lr > 0.0) {
                return OptionOutOfRange::err(name, "positive and finite", lr);
            }
        }
        if !(g.r1_gamma.is_finite() && g.r1_gamma >= 0.0) {
            return OptionOutOfRange::err("gan_r1_gamma", "finite and ≥ 0", g.r1_gamma);
        }
        if !(1..=hc_gan::train::config::MAX_BATCH).contains(&g.batch) {
            return OptionOutOfRange::err("gan_batch", "in 1..=1024", g.batch);
        }
        Ok(())
    }

    fn synth(&self, out: PathBuf, count: usize, seed: u64, coarse: CoarseHeads) -> SynthOptions {
        SynthOptions {
            count,
            out,
            seed,
            expressions: 1,
            pixel_mm: self.scan_pixel_mm,
            noise_mm: 0.2,
            dense_levels: self.dense_levels,
            model: self.model.clone(),
            coarse,
        }
    }

    /// Seed of the reference set: far from every training seed, so no subject repeats.
    fn reference_seed(&self) -> u64 {
        self.seed.wrapping_add(0x7AB1_E000_0000)
    }
}

/// One trained model (a map source and a seed) and its timing.
#[derive(Debug, Serialize)]
pub struct TrainedRun {
    pub source: String,
    pub seed: u64,
    pub run: TrainSummary,
}

/// What a Table-1 run reports (and writes as `summary.json`).
#[derive(Debug, Serialize)]
pub struct Table1Summary {
    pub out: PathBuf,
    pub options: Table1Options,
    pub device: String,
    pub seconds: f64,
    /// Seconds per stage: synthesis, registration, maps, training, heads, scoring.
    pub stage_seconds: Vec<(String, f64)>,
    pub registration: DatasetSummary,
    pub runs: Vec<TrainedRun>,
    /// One table per map source (`registered`, and `truth` with the control).
    pub tables: Vec<Table>,
    /// Training and reference subjects share no ground-truth head (checked vertex by
    /// vertex) and the reference set was never read by training or PCA.
    pub disjoint: bool,
    /// Files written, relative to `out`.
    pub files: Vec<String>,
}

/// Run the Table-1 protocol of `options` into `out` (new or empty; with `resume`, a
/// previous run's folder with the same options, whose finished stages are kept: datasets,
/// registrations, training checkpoints) on `device`.
pub fn run(
    options: &Table1Options,
    out: &Path,
    resume: bool,
    device: &OpenedDevice,
    progress: &dyn ProgressSink,
) -> anyhow::Result<Table1Summary> {
    options.validate()?;
    let start = std::time::Instant::now();
    let mut stages = Vec::new();
    let mut lap = {
        let mut last = std::time::Instant::now();
        move |name: &str, stages: &mut Vec<(String, f64)>| {
            stages.push((name.to_string(), last.elapsed().as_secs_f64()));
            last = std::time::Instant::now();
        }
    };
    let root = output::Table1Output::claim(out, options, resume)?;
    let plain = device.device.clone();
    let autodiff = device.device.clone().autodiff();

    // The two datasets; the reference set's coarse heads are never used (only its true
    // displaced heads are), so they are not fitted.
    let train_data = root.dataset(
        "train_data",
        &options.synth(
            out.join("train_data"),
            options.train_subjects,
            options.seed,
            options.coarse,
        ),
        &plain,
        progress,
    )?;
    let reference_data = root.dataset(
        "reference_data",
        &options.synth(
            out.join("reference_data"),
            options.reference_subjects,
            options.reference_seed(),
            // The reference is only ever compared with: no coarse heads to fit or to leak.
            CoarseHeads::Omitted,
        ),
        &plain,
        progress,
    )?;
    let training_truth = load_mesh_folder(&train_data, "gt_dense.ply")?;
    let reference = load_mesh_folder(&reference_data, "gt_dense.ply")?;
    maps::check_disjoint(&training_truth.meshes, &reference.meshes)?;
    lap("synthesis", &mut stages);

    let subdivision = SubdivisionParams::Uniform {
        levels: options.dense_levels,
    };
    let register_options = synthetic_dataset_options(
        &train_data,
        [options.stage1_iterations, options.stage2_iterations],
        subdivision,
        options.map_resolution,
        options.gan_resolution,
    );
    let registrations = out.join("registrations");
    let registration = register_dataset(
        &train_data,
        &registrations,
        Shard::ALL,
        true,
        &register_options,
        &autodiff,
        progress,
    )?;
    if registration.count("failed") > 0 {
        anyhow::bail!(
            "{} of {} training scans failed to register (see {})",
            registration.count("failed"),
            registration.scans.len(),
            registrations.join("summary.json").display()
        );
    }
    lap("registration", &mut stages);

    let mut sources = vec![(
        "registered",
        maps::registered_maps(&registration, &root.fresh("maps/registered")?)?,
    )];
    if options.truth_control {
        sources.push((
            "truth",
            maps::truth_maps(&train_data, &register_options, &root.fresh("maps/truth")?)?,
        ));
    }
    lap("maps", &mut stages);

    let template = HeadTemplate::built_in(&options.model, subdivision, &plain)?;
    let metric_options = MetricOptions {
        points: options.eval_points,
        jsd_resolution: options.jsd_resolution,
        ..MetricOptions::default()
    };
    let reference_set = ReferenceSet::from_meshes(&reference.meshes, metric_options)
        .context("the reference set")?;
    let resamples = score::resamples(reference_set.len(), options.resamples, options.seed);
    let mut runs = Vec::new();
    let mut tables = Vec::new();
    let (mut train_seconds, mut head_seconds, mut score_seconds) = (0.0, 0.0, 0.0);
    for (source, (maps_dir, dataset)) in &sources {
        let mut scored = score::Scores::default();
        for k in 0..options.seeds {
            let seed = options.seed.wrapping_add(k as u64);
            let t = std::time::Instant::now();
            let run_dir = out.join("runs").join(format!("{source}-seed{k}"));
            let summary = train(
                &options
                    .gan
                    .train_options(maps_dir.clone(), run_dir.clone(), seed),
                device,
                progress,
            )
            .with_context(|| format!("training on the {source} maps (seed {k})"))?;
            runs.push(TrainedRun {
                source: source.to_string(),
                seed,
                run: summary,
            });
            train_seconds += t.elapsed().as_secs_f64();

            let t = std::time::Instant::now();
            let heads_dir = root.fresh(&format!("heads/{source}-seed{k}"))?;
            let (ours_maps, c, r) =
                hc_gan::train::generate(&run_dir, options.samples, 1.0, seed, &plain)?;
            let components = dataset.len().saturating_sub(1).clamp(1, 16);
            let pca = pca_maps(dataset, components, options.samples, seed)?;
            let ours = template.apply(&ours_maps, c, r, seed, &heads_dir.join("ours"), &plain)?;
            let pca_heads = template.apply(&pca, c, r, seed, &heads_dir.join("pca"), &plain)?;
            head_seconds += t.elapsed().as_secs_f64();

            let t = std::time::Instant::now();
            let methods = [
                ("ours", &ours.detailed),
                ("pca", &pca_heads.detailed),
                ("template", &ours.templates),
            ];
            for (name, meshes) in methods {
                let measured = reference_set
                    .measure_meshes(meshes)
                    .with_context(|| format!("scoring {name} ({source}, seed {k})"))?;
                scored.push(name, &reference_set, &measured, &resamples)?;
            }
            score_seconds += t.elapsed().as_secs_f64();
            if k == 0 {
                report::write_figures(
                    &out.join("figures").join(*source),
                    &report::FigureInputs {
                        ours: &ours,
                        pca: &pca_heads,
                        ours_maps: &ours_maps,
                        training: dataset,
                        channels: c,
                        resolution: r,
                        seed,
                        template: &template,
                        scratch: &heads_dir.join("nearest_training"),
                        device: &plain,
                    },
                )?;
            }
        }
        tables.push(scored.table(
            source,
            dataset.len(),
            reference_set.len(),
            options.samples,
            options.seeds,
            options.level,
        )?);
    }
    stages.push(("training".into(), train_seconds));
    stages.push(("heads".into(), head_seconds));
    stages.push(("scoring".into(), score_seconds));

    let mut summary = Table1Summary {
        out: out.to_path_buf(),
        options: options.clone(),
        device: device.description.clone(),
        seconds: start.elapsed().as_secs_f64(),
        stage_seconds: stages,
        registration,
        runs,
        tables,
        disjoint: true,
        files: Vec::new(),
    };
    summary.files = report::write_tables(out, &summary)?;
    summary.seconds = start.elapsed().as_secs_f64();
    let json = serde_json::to_string_pretty(&summary)?;
    hc_geom::io::write_atomic(out.join("summary.json"), json.as_bytes())?;
    Ok(summary)
}
