//! `headcraft baseline`: the baselines' samples written as files for `eval` (template-only
//! heads, PCA maps, PCA-displaced heads).

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use burn::tensor::Device;
use hc_geom::TriMesh;
use hc_optim::head::HeadModelSpec;
use ndarray::{ArrayD, IxDyn};
use serde::Serialize;

use super::{displace_heads, pca_maps, pca_vertex_offsets, template_heads};
use crate::pipeline::output::NewOutput;
use crate::pipeline::{OptionOutOfRange, load_model};

/// Neutral template heads of random identities (identity `i` as `synth`'s subject `i`),
/// subdivided, no displacement: the template-only baseline, and what the PCA-heads
/// baseline displaces.
#[derive(Clone, Debug)]
pub struct BaselineHeads {
    /// Heads (≥ 1).
    pub count: usize,
    /// Identity seed.
    pub seed: u64,
    /// Butterfly levels (0–3).
    pub dense_levels: u32,
    pub model: HeadModelSpec,
}

impl BaselineHeads {
    fn validate(&self) -> Result<(), OptionOutOfRange> {
        if self.count == 0 {
            return OptionOutOfRange::err("count", "at least 1", 0);
        }
        if self.dense_levels > 3 {
            return OptionOutOfRange::err("dense_levels", "in 0..=3", self.dense_levels);
        }
        Ok(())
    }

    /// [`template_heads`] of the model on `device`.
    fn make(&self, device: &Device) -> anyhow::Result<Vec<TriMesh>> {
        let model = load_model(&self.model, device)?;
        template_heads(&model, self.count, self.seed, self.dense_levels, device)
    }
}

/// The template-only baseline.
#[derive(Clone, Debug)]
pub struct TemplateBaselineOptions {
    pub heads: BaselineHeads,
    /// Output folder (new or empty): `template_000.obj`, …
    pub out: PathBuf,
}

/// UV maps sampled from a PCA of a folder of training maps.
#[derive(Clone, Debug)]
pub struct PcaMapsOptions {
    /// Training maps, as `train` reads them.
    pub maps: PathBuf,
    /// Maps (≥ 1).
    pub count: usize,
    /// Output folder (new or empty): `pca_000.npy`, … (`[C, R, R]` f32).
    pub out: PathBuf,
    pub seed: u64,
    /// Principal components kept (≥ 1; at most the number of maps).
    pub components: usize,
}

/// Template heads displaced by offsets sampled from a PCA of a dataset's per-vertex
/// offsets: PCA baseline meshes without UV sampling (the heads' seed also seeds the
/// sampling).
#[derive(Clone, Debug)]
pub struct PcaHeadsOptions {
    /// Training dataset in the NPHM layout, one `offsets_file` `[V, 3]` per scan folder (on
    /// the dense template of `heads.dense_levels`).
    pub data: PathBuf,
    pub offsets_file: String,
    pub heads: BaselineHeads,
    /// Output folder (new or empty): `pca_000.obj`, …
    pub out: PathBuf,
    /// Principal components kept (≥ 1).
    pub components: usize,
}

fn check_components(components: usize) -> Result<(), OptionOutOfRange> {
    if components == 0 {
        return OptionOutOfRange::err("components", "at least 1", 0);
    }
    Ok(())
}

impl TemplateBaselineOptions {
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        self.heads.validate()
    }
}

impl PcaMapsOptions {
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        if self.count == 0 {
            return OptionOutOfRange::err("count", "at least 1", 0);
        }
        check_components(self.components)
    }
}

impl PcaHeadsOptions {
    pub fn validate(&self) -> Result<(), OptionOutOfRange> {
        self.heads.validate()?;
        check_components(self.components)
    }
}

/// What a baseline wrote.
#[derive(Debug, Serialize)]
pub struct BaselineSummary {
    pub out: PathBuf,
    pub kind: &'static str,
    pub files: Vec<String>,
}

/// The template-only baseline on `device`.
pub fn template_baseline(
    options: &TemplateBaselineOptions,
    device: &Device,
) -> anyhow::Result<BaselineSummary> {
    options.validate()?;
    NewOutput::check(&options.out)?;
    let heads = options.heads.make(device)?;
    write_heads(&options.out, "template", "template", &heads)
}

/// The PCA baseline's maps.
pub fn pca_map_baseline(options: &PcaMapsOptions) -> anyhow::Result<BaselineSummary> {
    options.validate()?;
    NewOutput::check(&options.out)?;
    let dataset = hc_gan::dataset::MapDataset::load(&options.maps)?;
    let maps = pca_maps(&dataset, options.components, options.count, options.seed)?;
    let (c, r) = (dataset.channels, dataset.resolution);
    NewOutput::write_with(&options.out, |claimed| {
        let mut files = Vec::new();
        for (i, m) in maps.iter().enumerate() {
            let name = format!("pca_{i:03}.npy");
            let values: Vec<f32> = m.iter().map(|v| *v as f32).collect();
            let array = ArrayD::from_shape_vec(IxDyn(&[c, r, r]), values)?;
            hc_geom::io::write_npy(claimed.staging().join(&name), &array)?;
            files.push(name);
        }
        Ok(BaselineSummary {
            out: options.out.clone(),
            kind: "pca",
            files,
        })
    })
}

/// The PCA baseline over per-vertex offsets, on `device`.
pub fn pca_head_baseline(
    options: &PcaHeadsOptions,
    device: &Device,
) -> anyhow::Result<BaselineSummary> {
    options.validate()?;
    NewOutput::check(&options.out)?;
    let training = read_offsets(&options.data, &options.offsets_file)?;
    let spec = &options.heads;
    let heads = spec.make(device)?;
    let offsets = pca_vertex_offsets(&training, options.components, spec.count, spec.seed)?;
    let heads = displace_heads(&heads, &offsets).with_context(|| {
        format!(
            "{} against {} dense levels",
            options.offsets_file, spec.dense_levels
        )
    })?;
    write_heads(&options.out, "pca", "pca-heads", &heads)
}

/// Every scan folder's `offsets_file` (`[V, 3]`) under the dataset `data` (≥ 2 of them).
fn read_offsets(data: &Path, offsets_file: &str) -> anyhow::Result<Vec<Vec<glam::Vec3>>> {
    let scans = crate::pipeline::dataset::discover_scans(data)?;
    let mut training = Vec::new();
    for scan in &scans {
        let path = scan.dir.join(offsets_file);
        if !path.is_file() {
            continue;
        }
        let a = hc_geom::io::read_npy_f32(&path)?;
        if a.ndim() != 2 || a.shape()[1] != 3 {
            bail!(
                "{}: expected [V, 3] offsets, got {:?}",
                path.display(),
                a.shape()
            );
        }
        let v: Vec<f32> = a.iter().copied().collect();
        training.push(
            v.chunks_exact(3)
                .map(|c| glam::Vec3::new(c[0], c[1], c[2]))
                .collect::<Vec<_>>(),
        );
    }
    if training.len() < 2 {
        bail!(
            "{}: {} scan folders hold {}; the PCA needs at least 2",
            data.display(),
            training.len(),
            offsets_file
        );
    }
    Ok(training)
}

/// `heads` as `PREFIX_NNN.obj` in the new folder `out`.
fn write_heads(
    out: &Path,
    prefix: &str,
    kind: &'static str,
    heads: &[TriMesh],
) -> anyhow::Result<BaselineSummary> {
    NewOutput::write_with(out, |claimed| {
        let mut files = Vec::new();
        for (i, h) in heads.iter().enumerate() {
            let name = format!("{prefix}_{i:03}.obj");
            hc_geom::io::write_obj(claimed.staging().join(&name), h)?;
            files.push(name);
        }
        Ok(BaselineSummary {
            out: out.to_path_buf(),
            kind,
            files,
        })
    })
}
