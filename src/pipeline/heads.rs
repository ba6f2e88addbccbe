//! Detailed heads from many maps on random identities of one head template: the step that
//! turns a GAN run's (or a baseline's) maps into meshes for evaluation and reports.

use std::path::Path;

use anyhow::Context;
use burn::tensor::Device;
use hc_geom::TriMesh;
use hc_geom::subdiv::SubdivisionParams;
use hc_geom::uv::UvMap;
use hc_optim::detail::{
    DenseTemplate, DetailConfig, DetailedHead, blendshape_sequence, expression_sequence,
};
use hc_optim::head::{HeadModel, HeadModelSpec};

use super::baseline::identity_seed;
use super::sample::{
    LoadedHead, PreviewOptions, TemplateSpec, coarse_vertices, load_head, map_scale, sample_params,
    write_animation_frames, write_animation_previews, write_sample,
};

/// An animation's expressions: the smile / jaw / blink performance on a model with
/// named blendshapes (`amplitude` capped at a weight of 1), else the paper's generated
/// sequence through `±amplitude`.
pub fn performance(
    model: &dyn HeadModel,
    frames: usize,
    amplitude: f64,
    seed: u64,
) -> Vec<Vec<f64>> {
    blendshape_sequence(&model.expression_names(), frames, amplitude)
        .unwrap_or_else(|| expression_sequence(model.dims().expression, frames, amplitude, seed))
}

/// Detailed heads (`[count]`) and their pre-smoothed templates (the template-only
/// baseline on the same identities).
pub struct Heads {
    pub detailed: Vec<TriMesh>,
    pub templates: Vec<TriMesh>,
}

/// A head template ready to take maps: the loaded head, its dense template, the detail
/// configuration.
pub struct HeadTemplate {
    head: LoadedHead,
    dense: DenseTemplate,
    config: DetailConfig,
}

impl HeadTemplate {
    /// A built-in head model subdivided by `subdivision`, with the official
    /// post-processing otherwise.
    pub fn built_in(
        model: &HeadModelSpec,
        subdivision: SubdivisionParams,
        device: &Device,
    ) -> anyhow::Result<Self> {
        let spec = TemplateSpec {
            model: model.clone(),
            ..TemplateSpec::default()
        };
        let head = load_head(&spec, device)?;
        let config = DetailConfig {
            subdivision,
            ..DetailConfig::default()
        };
        let dense = head.dense(&config)?;
        Ok(HeadTemplate {
            head,
            dense,
            config,
        })
    }

    /// The coarse template (with its UV layout) the maps are applied to.
    pub fn coarse(&self) -> &hc_geom::TriMesh {
        &self.head.mesh
    }

    /// `maps` (`[count][C·R·R]`, raw units: 6-channel training samples in working units)
    /// applied to identities `identity_seed(seed, i)`, written to `out/sample-NNNNN/`.
    pub fn apply(
        &self,
        maps: &[Vec<f64>],
        channels: usize,
        resolution: usize,
        seed: u64,
        out: &Path,
        device: &Device,
    ) -> anyhow::Result<Heads> {
        let preview = PreviewOptions {
            views: 4,
            size: 256,
        };
        let mut heads = Heads {
            detailed: Vec::new(),
            templates: Vec::new(),
        };
        for (i, m) in maps.iter().enumerate() {
            let map = UvMap::from_f64(channels, resolution, resolution, m)?;
            let params = sample_params(&self.head, None, false, true, identity_seed(seed, i))?;
            let coarse = coarse_vertices(&self.head, &params, device)?;
            let scale = map_scale(&map, None, self.config.working_scale);
            let dest = out.join(format!("sample-{i:05}"));
            let (head, _) = write_sample(
                &dest,
                &self.dense,
                &coarse,
                &map,
                scale,
                &self.config,
                Some(&params),
                &preview,
            )
            .with_context(|| format!("writing {}", dest.display()))?;
            heads.detailed.push(head.mesh(head.detailed.clone())?);
            heads.templates.push(head.mesh(head.neutral.clone())?);
        }
        Ok(heads)
    }

    /// Animate the head of `map` (`[C·R·R]`, as in [`HeadTemplate::apply`]) on identity
    /// `identity_seed(seed, index)` (sample `index` of `apply`) through a generated
    /// expression sequence of `frames` frames (`expression_sequence`, ±`amplitude`), as
    /// `headcraft animate` does: the detail is built on the neutral head and carried by
    /// every frame's pose. Writes `frame-TTTT.ply`, `expressions.npy` and `strip.png` (front
    /// metallic views of `size`² side by side) into `out`; `on_frame(t)` after each frame.
    #[allow(clippy::too_many_arguments)]
    pub fn animate(
        &self,
        map: &[f64],
        channels: usize,
        resolution: usize,
        seed: u64,
        index: usize,
        frames: usize,
        amplitude: f64,
        size: u32,
        out: &Path,
        device: &Device,
        on_frame: &mut dyn FnMut(usize),
    ) -> anyhow::Result<Vec<TriMesh>> {
        let Some(model) = &self.head.model else {
            anyhow::bail!(
                "{}: animation needs a head model's parameters (--model)",
                self.head.description
            );
        };
        let map = UvMap::from_f64(channels, resolution, resolution, map)?;
        let seed_i = identity_seed(seed, index);
        let base = sample_params(&self.head, None, false, true, seed_i)?;
        let mut neutral = base.clone();
        neutral.expression.iter_mut().for_each(|x| *x = 0.0);
        let coarse = coarse_vertices(&self.head, &neutral, device)?;
        let scale = map_scale(&map, None, self.config.working_scale);
        let detailed = DetailedHead::new(self.dense.clone(), &coarse, &map, scale, &self.config)?;
        let sequence = performance(model, frames, amplitude, seed_i);
        let meshes = write_animation_frames(
            out, &self.head, &detailed, &base, &sequence, device, on_frame,
        )?;
        write_animation_previews(out, &meshes, size, false)?;
        Ok(meshes)
    }
}
