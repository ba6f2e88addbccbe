//! `headcraft demo`: the main job on built-in data, no download.
//!
//! synthesise a dataset of realistic heads (the built-in ICT Face Model: random
//! identities) with known hair / beard / detail
//! displacements and scanner artefacts (`synth`) → two-stage registration of every scan
//! with the paper's losses (`register`) → UV offset maps in the head's face/scalp layout
//! and their 6-channel training samples → a short StyleGAN2 run on them (`train`) → new
//! maps sampled from it (`generate`) → detailed heads on random identities (`sample`), with
//! the PCA and template-only baselines → one sampled head animated through an expression
//! sequence (`animate`) → partial observations completed by inverting the generator, a UV
//! map seen on 30% of its texels and the front half of a held-out scan (`invert`) → Table 1
//! against held-out scans (`eval`) → one folder with an `index.html` report;
//! `summary.json` lists what ran.

mod heads;
mod inversion;
mod output;
mod report;

use std::path::{Path, PathBuf};

use anyhow::Context;
use hc_gan::GeneratorConfig;
use hc_gan::dataset::MapDataset;
use hc_gan::train::{Progress, TrainConfig, generate, train_on, write_maps};
use hc_geom::TriMesh;
use hc_geom::backend::OpenedDevice;
use hc_geom::subdiv::SubdivisionParams;
use serde::Serialize;

use crate::pipeline::baseline::pca_maps;
use crate::pipeline::dataset::Shard;
use crate::pipeline::eval::metrics_json;
use crate::pipeline::heads::HeadTemplate;
use crate::pipeline::progress::ProgressSink;
use crate::pipeline::register::{DatasetSummary, register_dataset, synthetic_dataset_options};
use crate::pipeline::synth::{
    CoarseHeads, SynthOptions, add_coarse_head, write_dataset, write_dataset_with,
};
use hc_optim::head::HeadModelSpec;

/// Settings presets: `fast` runs in minutes on 2 CPU cores; `paper` uses the paper's
/// iteration counts, the full head, 1024² maps and 256² training samples (for a GPU).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Profile {
    Fast,
    Paper,
}

/// The settings a run uses, after the profile and the flags.
#[derive(Clone, Debug, Serialize)]
pub struct DemoSettings {
    pub profile: Profile,
    pub subjects: usize,
    pub model: HeadModelSpec,
    pub stage1_iterations: usize,
    pub stage2_iterations: usize,
    pub subdivision: SubdivisionParams,
    pub map_resolution: usize,
    pub gan_resolution: usize,
    pub gan_kimg: f64,
    pub samples: usize,
    pub eval_points: usize,
    pub frames: usize,
    pub inversion_steps: usize,
    pub point_inversion: bool,
    /// Where the scans' coarse heads come from (fitted, or the oracle's ground truth).
    pub coarse: CoarseHeads,
    pub seed: u64,
}

impl DemoSettings {
    /// A dataset of one neutral scan per subject, as `headcraft synth` makes it by default.
    fn synth_options(&self, out: PathBuf, seed: u64) -> SynthOptions {
        SynthOptions {
            count: self.subjects,
            out,
            seed,
            expressions: 1,
            pixel_mm: 1.5,
            noise_mm: 0.2,
            dense_levels: self.truth_levels(),
            model: self.model.clone(),
            coarse: self.coarse,
        }
    }

    /// Butterfly levels of the synthetic scans' ground truth: finer than the procedural
    /// coarse head's registration template, as dense as the ICT head's (already 2.8× FLAME).
    fn truth_levels(&self) -> u32 {
        if matches!(self.model, HeadModelSpec::Procedural { coarse: true }) {
            2
        } else {
            1
        }
    }
}

/// What the demo reports (and writes as `summary.json`).
#[derive(Debug, Serialize)]
pub struct DemoSummary {
    pub out: PathBuf,
    pub settings: DemoSettings,
    /// The device every stage ran on, in words.
    pub device: String,
    pub seconds: f64,
    /// Per scan: status, times, final losses, and the mean distance to the ground-truth
    /// displaced surface before / after stage 1 / after stage 2 (mm).
    pub registration: DatasetSummary,
    pub gan: GanSummary,
    /// Table 1 on the demo: `{method: {mmd, cov, nna, jsd}}` against the held-out scans
    /// (COV and 1-NNA in %).
    pub metrics: serde_json::Value,
    pub animation: AnimationSummary,
    pub inversion: inversion::InversionSummary,
    pub stages_run: Vec<&'static str>,
    /// Every file of the report, relative to `out`.
    pub files: Vec<String>,
}

#[derive(Debug, Serialize)]
pub struct GanSummary {
    pub maps: usize,
    pub resolution: usize,
    pub steps: u64,
    pub g_loss: f64,
    pub d_loss: f64,
    pub seconds: f64,
}

#[derive(Debug, Serialize)]
pub struct AnimationSummary {
    /// The GAN sample animated (its head is `heads/sample-NNNNN/`).
    pub sample: usize,
    pub frames: usize,
    pub dense_vertices: usize,
    pub seconds: f64,
}

/// Run the whole chain with `settings` into `out` (new or empty, or a previous demo's with
/// `overwrite`: see [`output::DemoOutput`]) on `device` (without autodiff: the stages that
/// optimise add it); returns the summary it also writes.
pub fn run(
    settings: &DemoSettings,
    out: &Path,
    overwrite: bool,
    device: &OpenedDevice,
    progress: &dyn ProgressSink,
) -> anyhow::Result<DemoSummary> {
    let settings = settings.clone();
    let out = &out.to_path_buf();
    let start = std::time::Instant::now();
    // Each stage writes into its own folder, replaced whole on a re-run.
    let mut output = output::DemoOutput::claim(out, overwrite)?;
    let plain = device.device.clone();
    let autodiff = device.device.clone().autodiff();
    let data = output.stage("data")?;
    write_dataset(
        &settings.synth_options(data.clone(), settings.seed),
        &plain,
        progress,
    )
    .context("synthesising the dataset")?;

    let registrations = output.stage("registrations")?;
    let options = synthetic_dataset_options(
        &data,
        [settings.stage1_iterations, settings.stage2_iterations],
        settings.subdivision,
        settings.map_resolution,
        settings.gan_resolution,
    );
    let registration = register_dataset(
        &data,
        &registrations,
        Shard::ALL,
        false,
        &options,
        &autodiff,
        progress,
    )?;
    if registration.count("failed") > 0 {
        anyhow::bail!(
            "{} of {} demo scans failed to register (see {})",
            registration.count("failed"),
            registration.scans.len(),
            registrations.join("summary.json").display()
        );
    }

    // The training samples, one folder of maps, and the same maps in memory.
    let maps_dir = output.stage("maps")?;
    let dataset = training_maps(&registration, &maps_dir)?;
    let gan = train_gan(&settings, &dataset, &output.stage("gan")?, device, progress)?;
    let samples = output.stage("samples")?;
    let (maps, c, r) = generate(
        &out.join("gan"),
        settings.samples,
        1.0,
        settings.seed,
        &plain,
    )?;
    write_maps(&maps, c, r, &samples)?;

    // Detailed heads on random identities: the GAN's maps, the PCA baseline's maps, and
    // the bare (pre-smoothed) templates of the same identities; then Table 1 against a
    // held-out synthetic set that nothing above has seen.
    let template = HeadTemplate::built_in(&settings.model, settings.subdivision, &plain)?;
    let ours = template.apply(&maps, c, r, settings.seed, &output.stage("heads")?, &plain)?;
    let components = dataset.len().saturating_sub(1).clamp(1, 16);
    let pca_maps = pca_maps(&dataset, components, settings.samples, settings.seed)?;
    let pca = template.apply(
        &pca_maps,
        dataset.channels,
        dataset.resolution,
        settings.seed,
        &output.stage("pca_heads")?,
        &plain,
    )?;
    let animation = animate(
        &settings,
        &template,
        &maps,
        c,
        r,
        output.stage("animation")?,
        &plain,
        progress,
    )?;

    let heldout = output.stage("heldout")?;
    // The held-out set ships no coarse heads: only its first scan is registered (the UV
    // inversion's map) and inverted (the 3D route), so only that one is fitted, below.
    let heldout_options = SynthOptions {
        count: settings.subjects.max(2),
        coarse: CoarseHeads::Omitted,
        ..settings.synth_options(heldout.clone(), settings.seed.wrapping_add(1000))
    };
    // The held-out truths (Table 1's reference) and the first scan (the 3D inversion's
    // observation), kept as they are written, in the order of a `<subject>/<expression>`
    // folder walk (as `eval` reads a dataset).
    let mut reference: Vec<(String, TriMesh)> = Vec::new();
    let mut first_heldout: Option<(String, PathBuf, TriMesh, TriMesh)> = None;
    write_dataset_with(&heldout_options, &plain, progress, &mut |written| {
        reference.push((
            written.name.to_string(),
            written.synthetic.displaced.clone(),
        ));
        if first_heldout
            .as_ref()
            .is_none_or(|(name, ..)| written.name < name.as_str())
        {
            first_heldout = Some((
                written.name.to_string(),
                written.leaf.to_path_buf(),
                written.synthetic.scan.mesh.clone(),
                written.synthetic.displaced.clone(),
            ));
        }
        Ok(())
    })
    .context("synthesising the held-out set")?;
    reference.sort_by(|a, b| a.0.cmp(&b.0));
    let reference: Vec<TriMesh> = reference.into_iter().map(|(_, m)| m).collect();
    let (_, leaf, scan, truth) = first_heldout.context("the held-out set has no scan")?;
    // The held-out scan's coarse head as the training scans have theirs (fitted, or the
    // oracle's truth).
    let coarse = add_coarse_head(&settings.model, settings.coarse, &leaf, &plain)
        .context("the held-out scan's coarse head")?;
    let first_heldout_scan = inversion::HeldOutScan {
        leaf,
        scan,
        coarse,
        truth,
    };
    // One held-out scan registered like the training scans: the map the UV inversion
    // completes (never seen by the GAN or the PCA).
    let heldout_registrations = output.stage("heldout_registration")?;
    let first_heldout = Shard {
        index: 0,
        count: heldout_options.count,
    };
    let heldout_registration = register_dataset(
        &heldout,
        &heldout_registrations,
        first_heldout,
        false,
        &options,
        &autodiff,
        progress,
    )?;
    let (heldout_map, heldout_sample) = match heldout_registration.scans.first() {
        Some(s) if s.status == "ok" && s.training_sample.is_some() => (
            heldout_registrations
                .join(&s.subject)
                .join(&s.expression)
                .join("training_sample.npy"),
            s.training_sample.as_ref(),
        ),
        _ => anyhow::bail!(
            "the held-out scan failed to register (see {})",
            heldout_registrations.join("summary.json").display()
        ),
    };
    let inversion = inversion::run(
        &output.stage("inversion")?,
        &inversion::InversionOptions {
            root: out,
            device: &autodiff,
            run: &out.join("gan"),
            maps: &maps_dir,
            dataset: &dataset,
            target_map: &heldout_map,
            target: heldout_sample.context("the held-out scan's training sample")?,
            coarse_template: template.coarse(),
            heldout: &first_heldout_scan,
            observed_fraction: 0.3,
            map_steps: settings.inversion_steps,
            points_steps: if settings.point_inversion {
                settings.inversion_steps
            } else {
                0
            },
            map_scale: f64::from(hc_optim::detail::DetailConfig::default().working_scale),
            seed: settings.seed,
        },
        progress,
    )?;
    let eval = heads::evaluate(
        &reference,
        &ours,
        &pca,
        settings.eval_points,
        &out.join("eval"),
    )?;

    let mut summary = DemoSummary {
        out: out.clone(),
        settings,
        device: device.description.clone(),
        seconds: 0.0,
        registration,
        gan,
        metrics: metrics_json(&eval),
        animation,
        inversion,
        stages_run: vec![
            "synthetic dataset (procedural heads, multi-view scans)",
            "two-stage registration",
            "UV offset maps and training samples",
            "StyleGAN2 training",
            "map sampling",
            "detailed heads on random identities (GAN and PCA maps, template baseline)",
            "animation of a sampled head through an expression sequence",
            "inversion: a held-out UV map seen on 30% of its texels completed",
            "evaluation against held-out scans (MMD, COV, 1-NNA, JSD)",
        ],
        files: Vec::new(),
    };
    if summary.inversion.points.is_some() {
        summary.stages_run.insert(
            summary.stages_run.len() - 1,
            "inversion: the front half of a held-out scan completed to a head",
        );
    }
    summary.seconds = start.elapsed().as_secs_f64();
    summary.files = report::write_index(out, &summary)?;
    let json = serde_json::to_string_pretty(&summary)?;
    hc_geom::io::write_atomic(out.join("summary.json"), json.as_bytes())?;
    Ok(summary)
}

/// Animate sample 0's head (its map, its identity) into the stage folder `dir`.
fn animate(
    settings: &DemoSettings,
    template: &HeadTemplate,
    maps: &[Vec<f64>],
    c: usize,
    r: usize,
    dir: PathBuf,
    device: &burn::tensor::Device,
    progress: &dyn ProgressSink,
) -> anyhow::Result<AnimationSummary> {
    let start = std::time::Instant::now();
    progress.start(0, "animate", settings.frames as u64);
    let frames = template.animate(
        &maps[0],
        c,
        r,
        settings.seed,
        0,
        settings.frames,
        2.0,
        ANIMATION_FRAME_SIZE,
        &dir,
        device,
        &mut |t| progress.advance(0, t as u64 + 1, "frames"),
    );
    progress.finish(0);
    let frames = frames.context("animating sample 0")?;
    Ok(AnimationSummary {
        sample: 0,
        frames: frames.len(),
        dense_vertices: frames.first().map_or(0, TriMesh::num_vertices),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Side of each frame of `animation/strip.png`.
pub const ANIMATION_FRAME_SIZE: u32 = 192;

/// Each registered scan's training sample written into `dir` as `SUBJECT_EXPRESSION.npy`
/// (working units), and the same maps as the dataset `train --data DIR` reads (in file
/// name order), from the registration's returned samples.
fn training_maps(registration: &DatasetSummary, dir: &Path) -> anyhow::Result<MapDataset> {
    let mut named = Vec::with_capacity(registration.scans.len());
    for s in &registration.scans {
        let sample = s.training_sample.as_ref().with_context(|| {
            format!(
                "{}/{}: the registration made no training sample",
                s.subject, s.expression
            )
        })?;
        let name = format!("{}_{}.npy", s.subject, s.expression);
        hc_geom::uv::write_map(dir.join(&name), sample, hc_geom::uv::WORKING_UNITS)?;
        named.push((name, sample));
    }
    named.sort_by(|a, b| a.0.cmp(&b.0));
    let (c, r) = match named.first() {
        Some((_, m)) if m.height() == m.width() && m.height().is_power_of_two() => {
            (m.channels(), m.height())
        }
        _ => anyhow::bail!(
            "no square power-of-two training samples in {}",
            dir.display()
        ),
    };
    let maps = named.iter().map(|(_, m)| m.to_f64()).collect();
    Ok(MapDataset::from_raw(maps, c, r)?)
}

/// A small StyleGAN2 (config F's structure, narrow layers) on the training samples.
fn train_gan(
    settings: &DemoSettings,
    data: &MapDataset,
    run: &Path,
    device: &OpenedDevice,
    progress: &dyn ProgressSink,
) -> anyhow::Result<GanSummary> {
    let paper = settings.profile == Profile::Paper;
    let g = GeneratorConfig::new()
        .with_z_dim(if paper { 512 } else { 64 })
        .with_w_dim(if paper { 512 } else { 64 })
        .with_mapping_layers(if paper { 4 } else { 2 })
        .with_resolution(data.resolution)
        .with_channels(data.channels)
        .with_channel_base(if paper { 16384 } else { 512 })
        .with_channel_max(if paper { 512 } else { 64 });
    let config = TrainConfig::for_generator(g)
        .with_batch(if paper { 8 } else { 4 })
        .with_kimg(settings.gan_kimg)
        .with_seed(settings.seed)
        .with_sample_every(0)
        .with_checkpoint_every(u64::MAX) // one checkpoint, at the end
        .with_device(Some(device.description.clone()));
    config.validate()?;
    progress.start(0, "train", config.total_steps());
    let start = std::time::Instant::now();
    let mut last = None;
    let autodiff = device.device.clone().autodiff();
    let t = train_on(config, data, run, false, &autodiff, &mut |p: &Progress| {
        progress.advance(
            0,
            p.stats.step,
            &format!("G {:.3} D {:.3}", p.stats.g_loss, p.stats.d_loss),
        );
        last = Some(p.stats);
    })?;
    progress.finish(0);
    let stats = last.unwrap_or_default();
    Ok(GanSummary {
        maps: data.len(),
        resolution: data.resolution,
        steps: t.step,
        g_loss: stats.g_loss,
        d_loss: stats.d_loss,
        seconds: start.elapsed().as_secs_f64(),
    })
}
