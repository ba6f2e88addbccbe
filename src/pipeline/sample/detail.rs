//! The template, post-processing and preview settings `sample` and `animate` share.

use std::path::Path;

use hc_geom::subdiv::SubdivisionParams;
use hc_optim::detail::{DenseTemplate, DetailConfig};

use super::{LoadedHead, PreviewOptions, TemplateSpec, load_head};
use crate::pipeline::OptionOutOfRange;

/// How maps become detailed heads, and how they are previewed. [`DetailOptions::default`]
/// is the official post-processing with 4 views of 256².
#[derive(Clone, Debug)]
pub struct DetailOptions {
    /// The coarse template the maps belong to (resolved against the run's
    /// `template.json` by [`TemplateSpec::resolve`]).
    pub template: TemplateSpec,
    /// Uniform Butterfly levels (1–3) instead of HeadCraft's adaptive subdivision.
    pub levels: Option<u32>,
    /// Rings the seam band is dilated by.
    pub seam_rings: usize,
    /// Laplacian iterations on the seam band (0: off).
    pub seam_iterations: usize,
    /// Smooth only the offsets on the seam band (the official code smooths positions).
    pub seam_offsets_only: bool,
    /// The region pre-smoothing of the dense template.
    pub presmooth: bool,
    /// The light smoothing of the face half of the map.
    pub face_smoothing: bool,
    /// Side of the reassembled 3-channel map (default: twice a 6-channel map's side).
    pub map_resolution: Option<usize>,
    /// Mesh units per map unit (positive; default: [`super::map_scale`]'s rule).
    pub map_scale: Option<f32>,
    /// Previews (`size` in 1–4096).
    pub preview: PreviewOptions,
}

impl Default for DetailOptions {
    fn default() -> Self {
        DetailOptions {
            template: TemplateSpec::default(),
            levels: None,
            seam_rings: 10,
            seam_iterations: 10,
            seam_offsets_only: false,
            presmooth: true,
            face_smoothing: true,
            map_resolution: None,
            map_scale: None,
            preview: PreviewOptions {
                views: 4,
                size: 256,
            },
        }
    }
}

impl DetailOptions {
    /// Every number within its range.
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        let size = self.preview.size;
        if size == 0 || size > 4096 {
            return OptionOutOfRange::err("size", "in 1..=4096", size);
        }
        if let Some(s) = self.map_scale
            && !(s.is_finite() && s > 0.0)
        {
            return OptionOutOfRange::err("map_scale", "positive", s);
        }
        if let Some(l) = self.levels
            && !(1..=3).contains(&l)
        {
            return OptionOutOfRange::err("levels", "1..=3", l);
        }
        Ok(())
    }

    /// The detail configuration these options select.
    pub fn config(&self) -> DetailConfig {
        let mut c = DetailConfig {
            seam_rings: self.seam_rings,
            seam_iterations: self.seam_iterations,
            seam_smooth_offsets: self.seam_offsets_only,
            smooth_face: self.face_smoothing,
            map_resolution: self.map_resolution,
            ..DetailConfig::default()
        };
        if let Some(levels) = self.levels {
            c.subdivision = SubdivisionParams::Uniform { levels };
        }
        if !self.presmooth {
            c.presmooth.clear();
        }
        c
    }
}

/// The template of `options` for `run` (see [`TemplateSpec::resolve`]), loaded, and its
/// dense template under `config`.
pub fn load_dense(
    options: &DetailOptions,
    run: Option<&Path>,
    config: &DetailConfig,
    device: &burn::tensor::Device,
) -> anyhow::Result<(LoadedHead, DenseTemplate)> {
    let head = load_head(&TemplateSpec::resolve(&options.template, run)?, device)?;
    let dense = head.dense(config)?;
    Ok((head, dense))
}
