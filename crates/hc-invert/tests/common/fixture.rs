//! The trained-generator fixture shared by `examples/train_fixture.rs` (which makes it) and
//! `tests/inversion.rs` (which inverts it): the blob distribution, the training config, and
//! a content hash of the committed weights.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::Tensor;
use hc_gan::train::TrainConfig;
use hc_gan::{Generator, GeneratorConfig};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Resolution and channels of the fixture's maps.
pub const RES: usize = 16;
pub const CHANNELS: usize = 3;
/// Training steps (batch 8) of the committed fixture.
pub const STEPS: u64 = 1500;
/// FNV-1a 64 of the committed `g_ema.bpk` (printed by the example).
pub const G_EMA_FNV1A: u64 = 0xbd0f_a662_a144_e237;

/// `crates/hc-invert/tests/data/blobs16`: a run folder (`config.json`, `latest.json`,
/// `normalization.json`, `checkpoints/step-…/g_ema.bpk`) that `checkpoint::load_generator`
/// and `headcraft invert --run` read.
pub fn fixture_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/blobs16")
}

/// Smooth random blobs, `[n][C·R·R]`: one Gaussian bump of random centre and width per
/// map, weighted per channel by (1, ½, −¾) — a 3-parameter distribution a tiny GAN learns
/// (as in hc-gan's training tests).
pub fn blobs(n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = StdRng::seed_from_u64(seed);
    let r = RES as f64;
    (0..n)
        .map(|_| {
            let (cx, cy) = (
                rng.random_range(0.25 * r..0.75 * r),
                rng.random_range(0.25 * r..0.75 * r),
            );
            let s: f64 = rng.random_range(r / 8.0..r / 4.0);
            let mut m = Vec::with_capacity(CHANNELS * RES * RES);
            for k in [1.0, 0.5, -0.75] {
                for y in 0..RES {
                    for x in 0..RES {
                        let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                        m.push(k * (-d2 / (2.0 * s * s)).exp());
                    }
                }
            }
            m
        })
        .collect()
}

/// The training maps (256 blobs, seed 1).
pub fn training_maps() -> Vec<Vec<f64>> {
    blobs(256, 1)
}

/// 16², 3 channels, 16 feature maps, z = w = 16, 2 mapping layers.
pub fn generator_config() -> GeneratorConfig {
    GeneratorConfig::new()
        .with_z_dim(16)
        .with_w_dim(16)
        .with_mapping_layers(2)
        .with_resolution(RES)
        .with_channels(CHANNELS)
        .with_channel_base(16 * RES)
        .with_channel_max(16)
}

/// Batch 8, lazy R1 every 4 steps, EMA ramp-up 0.05 (as hc-gan's MMD test), seed 3.
pub fn train_config() -> TrainConfig {
    TrainConfig::for_generator(generator_config())
        .with_batch(8)
        .with_r1_interval(4)
        .with_seed(3)
        .with_ema_rampup(Some(0.05))
        .with_kimg(STEPS as f64 * 8.0 / 1000.0)
        .with_checkpoint_every(STEPS)
        .with_sample_every(0)
}

/// FNV-1a, 64 bits.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

/// FNV-1a over the little-endian f32 bits of every float parameter and buffer of `g`, in
/// visiting order. (The `.bpk` file itself is not reproducible: burn records random
/// parameter ids in it.)
pub fn weights_hash(g: &Generator) -> u64 {
    struct Bytes(Vec<u8>);
    impl ModuleVisitor for Bytes {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            let v = hc_gan::rng::to_f64_vec(p.val()).expect("parameter readback");
            for x in v {
                self.0.extend_from_slice(&(x as f32).to_le_bytes());
            }
        }
    }
    let mut b = Bytes(Vec::new());
    g.visit(&mut b);
    fnv1a(&b.0)
}
