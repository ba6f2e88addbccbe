//! The two baselines of HeadCraft's Table 1, sampled on the same random identities as the
//! method ("ours"):
//!
//! * **template only**: the parametric head of identity `i`, neutral, Butterfly-subdivided
//!   to the detailed heads' density, with no displacement ([`template_heads`]);
//! * **PCA over UV maps**: maps drawn from a Gaussian in the span of the training maps'
//!   principal components (hc-gan's [`Pca`]), in raw displacement units
//!   ([`pca_maps`]). They become meshes the way GAN maps do, through the sampling pipeline
//!   (`headcraft sample`: the map read at the template's UVs and applied to template `i`).
//!
//! Identity `i` of seed `s` is [`random_identity`] with [`identity_seed`]`(s, i)`, the
//! formula `headcraft synth` uses per subject, so every method that follows it samples the
//! same identities.

mod jobs;

pub use jobs::{
    BaselineHeads, BaselineSummary, PcaHeadsOptions, PcaMapsOptions, TemplateBaselineOptions,
    pca_head_baseline, pca_map_baseline, template_baseline,
};

use burn::tensor::Device;
use glam::Vec3;
use hc_gan::dataset::MapDataset;
use hc_gan::pca::Pca;
use hc_geom::TriMesh;
use hc_geom::subdiv::butterfly_uniform;
use hc_geom::tensor::tensor_to_f64;
use hc_optim::head::HeadModel;
use hc_optim::synth::{ParamValues, random_identity};
use rand::SeedableRng;
use rand::rngs::StdRng;

/// Seed of identity `i` of a run seeded `seed` (as `headcraft synth` seeds subject `i`).
pub fn identity_seed(seed: u64, i: usize) -> u64 {
    seed.wrapping_mul(1_000_003).wrapping_add(i as u64)
}

/// `count` neutral heads of `model` with identities `random_identity(dims,
/// identity_seed(seed, i))`, zero expression, pose and translation, subdivided `levels`
/// times (Butterfly; 0 keeps the model's mesh), `[count]` meshes of the (dense) template's
/// topology. FLAME metres.
pub fn template_heads<M: HeadModel>(
    model: &M,
    count: usize,
    seed: u64,
    levels: u32,
    device: &Device,
) -> anyhow::Result<Vec<TriMesh>> {
    let template = &model.template().mesh;
    let subdivision = match levels {
        0 => None,
        l => Some(butterfly_uniform(template, l)?),
    };
    let dims = model.dims();
    (0..count)
        .map(|i| {
            let mut values = ParamValues::zeros(dims);
            values.shape = random_identity(dims, &model.prior(), identity_seed(seed, i));
            let v = tensor_to_f64(model.vertices(&values.to_params(device))?)?;
            let coarse: Vec<Vec3> = v
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
                .collect();
            Ok(match &subdivision {
                Some(sub) => sub.mesh.with_positions(sub.operator.apply(&coarse)?)?,
                None => template.with_positions(coarse)?,
            })
        })
        .collect()
}

/// `count` maps from the PCA baseline of `dataset` (at most `components` principal
/// directions), seeded, each `[C·R·R]` in the dataset's raw units (denormalised).
pub fn pca_maps(
    dataset: &MapDataset,
    components: usize,
    count: usize,
    seed: u64,
) -> anyhow::Result<Vec<Vec<f64>>> {
    let pca = Pca::fit(&dataset.maps, components)?;
    let mut rng = StdRng::seed_from_u64(seed);
    let hw = dataset.resolution * dataset.resolution;
    let maps = pca
        .sample(&mut rng, count)
        .into_iter()
        .map(|mut m| dataset.normalization.denormalize(&mut m, hw).map(|()| m))
        .collect::<hc_gan::Result<Vec<_>>>()?;
    Ok(maps)
}

/// `count` offset fields `[V]` sampled from the PCA of `training` per-vertex offsets
/// (`[N][V]`, one topology; at most `components` directions), seeded.
///
/// The same Gaussian model as [`pca_maps`], on the dense template's vertices instead of
/// UV texels: a UV map is a linear resampling of the per-vertex field (bake, then sample at
/// the UVs), so both baselines span the same shapes up to that resampling. It gives
/// baseline meshes on data whose offsets are known per vertex (a synthetic dataset's
/// `gt_displacement.npy`, a registration's offsets) without the UV sampling pipeline.
///
/// Errors: fewer than 2 fields, fields of different lengths.
pub fn pca_vertex_offsets(
    training: &[Vec<Vec3>],
    components: usize,
    count: usize,
    seed: u64,
) -> anyhow::Result<Vec<Vec<Vec3>>> {
    let flat: Vec<Vec<f64>> = training
        .iter()
        .map(|f| f.iter().flat_map(|v| v.to_array().map(f64::from)).collect())
        .collect();
    let pca = Pca::fit(&flat, components)?;
    let mut rng = StdRng::seed_from_u64(seed);
    Ok(pca
        .sample(&mut rng, count)
        .into_iter()
        .map(|x| {
            x.chunks_exact(3)
                .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
                .collect()
        })
        .collect())
}

/// `heads[i]` moved by `offsets[i]` (per vertex). Errors: counts or vertex counts differ.
pub fn displace_heads(heads: &[TriMesh], offsets: &[Vec<Vec3>]) -> anyhow::Result<Vec<TriMesh>> {
    if heads.len() != offsets.len() {
        anyhow::bail!("{} heads but {} offset fields", heads.len(), offsets.len());
    }
    heads
        .iter()
        .zip(offsets)
        .map(|(h, d)| {
            if d.len() != h.num_vertices() {
                anyhow::bail!(
                    "an offset field has {} vertices, the head {}",
                    d.len(),
                    h.num_vertices()
                );
            }
            let moved = h.positions().iter().zip(d).map(|(p, o)| *p + *o).collect();
            Ok(h.with_positions(moved)?)
        })
        .collect()
}
