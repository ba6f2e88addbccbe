//! The demo's last stages: detailed heads from the GAN's maps (and from the PCA baseline's)
//! on random identities of the procedural head, the template-only baseline on the same
//! identities, and the Table-1 metrics against a held-out synthetic set.

use std::path::Path;

use anyhow::Context;
use burn::tensor::Device;
use hc_geom::TriMesh;
use hc_geom::metrics::MetricOptions;
use hc_geom::uv::UvMap;
use hc_optim::detail::{DenseTemplate, DetailConfig};

use super::DemoSettings;
use crate::pipeline::baseline::identity_seed;
use crate::pipeline::eval::{EvalResult, evaluate_methods, load_mesh_folder, write_tables};
use crate::pipeline::sample::{
    LoadedHead, PreviewOptions, TemplateSpec, coarse_vertices, load_head, map_scale, sample_params,
    write_sample,
};

/// Detailed heads (`[count]`) and their pre-smoothed templates (the template-only
/// baseline on the same identities).
pub struct Heads {
    pub detailed: Vec<TriMesh>,
    pub templates: Vec<TriMesh>,
}

/// The procedural head the demo's dataset was made with, and its dense template.
pub struct HeadTemplate {
    head: LoadedHead,
    dense: DenseTemplate,
    config: DetailConfig,
}

impl HeadTemplate {
    pub fn new(settings: &DemoSettings, device: &Device) -> anyhow::Result<Self> {
        let spec = TemplateSpec {
            coarse: settings.coarse_head,
            ..TemplateSpec::default()
        };
        let head = load_head(&spec, device)?;
        let config = DetailConfig {
            subdivision: settings.subdivision,
            ..DetailConfig::default()
        };
        let dense = DenseTemplate::build(
            &head.mesh,
            &head.layout,
            &head.regions,
            &config.subdivision,
            config.working_scale,
        )
        .with_context(|| format!("the dense template of the {}", head.description))?;
        Ok(HeadTemplate {
            head,
            dense,
            config,
        })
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
            let map = UvMap::new(
                channels,
                resolution,
                resolution,
                m.iter().map(|&v| v as f32).collect(),
            )?;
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
}

/// Table 1 on the demo: `ours`, `pca` and `template` against the held-out scans' ground
/// truth (`heldout/<subject>/<expression>/gt_dense.ply`), written to `out`.
pub fn evaluate(
    heldout: &Path,
    ours: &Heads,
    pca: &Heads,
    points: usize,
    out: &Path,
) -> anyhow::Result<EvalResult> {
    let reference = load_mesh_folder(heldout, "gt_dense.ply")?;
    let methods = vec![
        ("ours".to_string(), ours.detailed.clone()),
        ("pca".to_string(), pca.detailed.clone()),
        ("template".to_string(), ours.templates.clone()),
    ];
    // 64³ rather than the paper's 512³: with a few heads of 10K points almost every
    // occupied 512³ voxel holds one point and JSD saturates near 1 for every method.
    let options = MetricOptions {
        points,
        jsd_resolution: 64,
        ..MetricOptions::default()
    };
    let result = evaluate_methods(&reference.meshes, &methods, options)?;
    write_tables(out, &result)?;
    Ok(result)
}
