//! StyleGAN2 training steps at the benchmark config of the PyTorch reference
//! `stylegan2_bench.py` (`docs/benchmarks.md`):
//! 64², 1 channel, z = w = 256, 8 mapping layers, channel_base 4096, channel_max 256, batch 8.
//!
//! - `sg2_g_step`: z → G (style mixing 0.9, random noise) → D → softplus(−D) → backward → Adam(G).
//! - `sg2_d_step`: fakes from G without gradients, softplus(D(fake)) + softplus(−D(real)) →
//!   backward → Adam(D).
//! - `sg2_d_step_r1`: the same plus the exact R1 penalty (γ = 4) on the reals.
//! - `sg2_g_step_pl`: `sg2_g_step` plus the exact path-length penalty (batch 4) through the
//!   hand-written `J_wᵀ y` (not in the PyTorch reference bench).
//!
//! - `sg2_g_step_fused`: `sg2_g_step` with the modulated convolutions in the grouped
//!   (`ModconvForm::Fused`) form instead of the default, for the ratio between the two.
//!
//! Compare with the PyTorch CPU reference run on the same machine (`stylegan2_bench.py`).

mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use hc_gan::GeneratorConfig;
use hc_gan::layers::modconv::ModconvForm;
use hc_gan::rng::normal_tensor;
use hc_gan::train::{TrainConfig, Trainer};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn bench(c: &mut Criterion) {
    let device = common::device().autodiff();
    let config = TrainConfig::for_generator(GeneratorConfig::benchmark())
        .with_batch(8)
        .with_lr_d(2e-3)
        // As the reference: both lr 2e-3, no lazy-regularisation rescaling.
        .with_lazy_adam_rescale(false);
    let mut t = Trainer::new(config, &device).unwrap();
    let reals = normal_tensor(&mut StdRng::seed_from_u64(123), [8, 1, 64, 64], &device) * 0.5;
    let mut group = c.benchmark_group("stylegan2");
    group.sample_size(10);
    group.bench_function("sg2_g_step", |b| b.iter(|| t.g_step(false).unwrap()));
    group.bench_function("sg2_g_step_pl", |b| b.iter(|| t.g_step(true).unwrap()));
    group.bench_function("sg2_d_step", |b| {
        b.iter(|| t.d_step(reals.clone(), false).unwrap())
    });
    group.bench_function("sg2_d_step_r1", |b| {
        b.iter(|| t.d_step(reals.clone(), true).unwrap())
    });
    t.g.synthesis = t.g.synthesis.clone().with_modconv(ModconvForm::Fused);
    group.bench_function("sg2_g_step_fused", |b| b.iter(|| t.g_step(false).unwrap()));
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
