//! `headcraft animate`: one detailed head carried through an expression sequence. The
//! detail is built on the neutral head and carried by every frame's pose
//! (`hc_optim::detail::animate`).

use std::path::PathBuf;

use anyhow::{Context, bail};
use burn::tensor::Device;
use hc_optim::detail::animate::read_expression_sequence;
use hc_optim::detail::{Derivation, DetailedHead};
use serde::Serialize;

use super::detail::{DetailOptions, load_dense};
use super::run::read_head_map;
use super::{
    coarse_vertices, map_scale, sample_params, write_animation_frames, write_animation_previews,
    write_previews,
};
use crate::pipeline::OptionOutOfRange;
use crate::pipeline::output::NewOutput;
use crate::pipeline::progress::ProgressSink;

/// The head an animation carries.
#[derive(Clone, Debug)]
pub enum AnimateSource {
    /// Sample `index` of a run's EMA generator for the seed, at truncation ψ (finite).
    Run {
        run: PathBuf,
        index: usize,
        truncation: f64,
    },
    /// A map file (3 or 6 channels).
    Map(PathBuf),
}

/// The expressions of the frames.
#[derive(Clone, Debug)]
pub enum Expressions {
    /// Per-frame coefficients (`.npy` `[T, K]`).
    File(PathBuf),
    /// `frames` (≥ 1) generated frames through ±`amplitude` (finite): the model's
    /// blendshape performance, else random expressions (`pipeline::heads::performance`).
    Generated { frames: usize, amplitude: f64 },
}

/// The largest sample index of a run `animate` takes (it generates every sample up to it).
const MAX_INDEX: usize = 100_000;

/// What `animate` makes.
#[derive(Clone, Debug)]
pub struct AnimateOptions {
    pub source: AnimateSource,
    pub expressions: Expressions,
    pub seed: u64,
    /// Random identity (and jaw) from the head model's statistics.
    pub random_identity: bool,
    /// Head-model parameters (`ParamValues` JSON); the sequence replaces their expression.
    pub params: Option<PathBuf>,
    /// How each frame's dense vertices follow its coarse head.
    pub derivation: Derivation,
    /// Also write `animation.gif`.
    pub gif: bool,
    /// Output folder (new or empty; staged, then renamed into place).
    pub out: PathBuf,
    pub detail: DetailOptions,
}

impl AnimateOptions {
    /// Every number within its range.
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        if let Expressions::Generated { frames, amplitude } = self.expressions {
            if frames == 0 {
                return OptionOutOfRange::err("frames", "positive", frames);
            }
            if !amplitude.is_finite() {
                return OptionOutOfRange::err("amplitude", "finite", amplitude);
            }
        }
        if let AnimateSource::Run {
            truncation, index, ..
        } = self.source
        {
            if !truncation.is_finite() {
                return OptionOutOfRange::err("truncation", "finite", truncation);
            }
            // The run generates samples 0..=index.
            if index > MAX_INDEX {
                return OptionOutOfRange::err("index", "at most 100000", index);
            }
        }
        self.detail.validate()
    }
}

/// What `animate` wrote.
#[derive(Debug, Serialize)]
pub struct AnimateSummary {
    pub out: PathBuf,
    pub frames: usize,
    pub dense_vertices: usize,
    pub seam_jump_before_mm: f32,
    pub seam_jump_after_mm: f32,
    pub files: Vec<PathBuf>,
}

/// Animate `options` on `device`: `frame-TTTT.ply`, `expressions.npy`, `strip.png`
/// (optionally `animation.gif`) and the neutral head's previews, staged and renamed onto
/// `options.out`. Progress: the frames at level 0.
pub fn animate(
    options: &AnimateOptions,
    device: &Device,
    progress: &dyn ProgressSink,
) -> anyhow::Result<AnimateSummary> {
    options.validate()?;
    let mut config = options.detail.config();
    config.derivation = options.derivation;
    let run = match &options.source {
        AnimateSource::Run { run, .. } => Some(run.as_path()),
        AnimateSource::Map(_) => None,
    };
    let (head, dense) = load_dense(&options.detail, run, &config, device)?;
    let Some(model) = &head.model else {
        bail!(
            "{}: animation needs a head model's parameters (--model)",
            head.description
        );
    };
    let dims = hc_optim::head::HeadModel::dims(model);
    let map = match &options.source {
        AnimateSource::Run {
            run,
            index,
            truncation,
        } => {
            let (maps, c, r) =
                hc_gan::train::generate(run, index + 1, *truncation, options.seed, device)
                    .with_context(|| format!("generating from the run {}", run.display()))?;
            hc_geom::uv::UvMap::from_f64(c, r, r, &maps[*index])?
        }
        AnimateSource::Map(p) => read_head_map(p, config.working_scale)?,
    };
    let sequence = match &options.expressions {
        Expressions::File(p) => read_expression_sequence(p, dims.expression)?,
        Expressions::Generated { frames, amplitude } => {
            crate::pipeline::heads::performance(model, *frames, *amplitude, options.seed)
        }
    };
    let base = sample_params(
        &head,
        options.params.as_deref(),
        false,
        options.random_identity,
        options.seed,
    )?;
    let mut neutral = base.clone();
    neutral.expression.iter_mut().for_each(|x| *x = 0.0);
    let coarse = coarse_vertices(&head, &neutral, device)?;
    let scale = map_scale(&map, options.detail.map_scale, config.working_scale);
    let detailed = DetailedHead::new(dense, &coarse, &map, scale, &config)?;

    let claimed = NewOutput::prepare(&options.out)?;
    let staging = claimed.staging();
    progress.start(0, "animate", sequence.len() as u64);
    let meshes = write_animation_frames(
        staging,
        &head,
        &detailed,
        &base,
        &sequence,
        device,
        &mut |t| progress.advance(0, t as u64 + 1, "frames"),
    );
    progress.finish(0);
    let meshes = meshes?;
    let mut files =
        write_animation_previews(staging, &meshes, options.detail.preview.size, options.gif)?;
    files.extend(write_previews(
        staging,
        &detailed.mesh(detailed.detailed.clone())?,
        &options.detail.preview,
    )?);
    let files = files.iter().map(|f| claimed.final_path(f)).collect();
    claimed.commit()?;
    Ok(AnimateSummary {
        out: options.out.clone(),
        frames: sequence.len(),
        dense_vertices: detailed.detailed.len(),
        seam_jump_before_mm: 1e3 * detailed.seam.jump_before,
        seam_jump_after_mm: 1e3 * detailed.seam.jump_after,
        files,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_options_name_their_field() {
        let base = AnimateOptions {
            source: AnimateSource::Run {
                run: PathBuf::from("run"),
                index: 0,
                truncation: 1.0,
            },
            expressions: Expressions::Generated {
                frames: 4,
                amplitude: 2.0,
            },
            seed: 0,
            random_identity: false,
            params: None,
            derivation: Derivation::Subdivision,
            gif: false,
            out: PathBuf::from("out"),
            detail: DetailOptions::default(),
        };
        let field = |o: &AnimateOptions| o.validate().err().map(|e| e.option);
        assert_eq!(field(&base), None);
        let with = |source, expressions| AnimateOptions {
            source,
            expressions,
            ..base.clone()
        };
        let run = |index, truncation| AnimateSource::Run {
            run: PathBuf::from("run"),
            index,
            truncation,
        };
        let generated = |frames, amplitude| Expressions::Generated { frames, amplitude };
        assert_eq!(field(&with(run(0, 1.0), generated(0, 2.0))), Some("frames"));
        assert_eq!(
            field(&with(run(0, 1.0), generated(4, f64::INFINITY))),
            Some("amplitude")
        );
        assert_eq!(
            field(&with(run(0, f64::NAN), generated(4, 2.0))),
            Some("truncation")
        );
        // The run would generate every sample up to the index.
        assert_eq!(
            field(&with(run(MAX_INDEX + 1, 1.0), generated(4, 2.0))),
            Some("index")
        );
        assert_eq!(field(&with(run(MAX_INDEX, 1.0), generated(4, 2.0))), None);
        // A sequence file has no frame count to check.
        let file = Expressions::File(PathBuf::from("e.npy"));
        assert_eq!(field(&with(AnimateSource::Map("m.npy".into()), file)), None);
    }
}
