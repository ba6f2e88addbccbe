//! One latent-inversion step at the benchmark config of the PyTorch reference
//! `inversion_bench.py` (`docs/benchmarks.md`): the randomly initialised 64², 1-channel
//! StyleGAN2 generator (z = w = 256, 8 mapping layers, channel_base 4096, channel_max 256),
//! frozen, fixed noise; W+ from `w_avg` (10 000 mapped z); target G(z) for a random z; a
//! fixed random 30 % mask; masked MSE; Adam lr 0.01.
//!
//! `invert_step`: synthesis forward, masked MSE, backward to the latent, Adam, loss read back
//! (as the reference's `loss.item()`). Compare with the PyTorch reference on the same machine.
//! `invert_step_fused`: the same with the modulated convolutions in the grouped
//! (`ModconvForm::Fused`) form instead of the default, for the ratio between the two.

mod common;

use burn::module::Module;
use criterion::{Criterion, criterion_group, criterion_main};
use hc_gan::layers::modconv::ModconvForm;
use hc_gan::rng::{normal_tensor, tensor_from_f64};
use hc_gan::{Generator, GeneratorConfig, NoiseMode};
use hc_invert::{LatentSpace, MapLoss, MapTarget, ProjectConfig, Projector, Schedule};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("invert");
    group.sample_size(20);
    for (id, form) in [
        ("invert_step", ModconvForm::default()),
        ("invert_step_fused", ModconvForm::Fused),
    ] {
        let mut p = projector(form);
        for _ in 0..5 {
            p.step().unwrap();
        }
        group.bench_function(id, |b| b.iter(|| p.step().unwrap()));
    }
    group.finish();
}

/// The benchmark projector over a generator whose modulated convolutions use `form`.
fn projector(form: ModconvForm) -> Projector {
    let device = common::device().autodiff();
    let mut g = Generator::new(&GeneratorConfig::benchmark(), 0, &device)
        .unwrap()
        .no_grad();
    g.synthesis = g.synthesis.with_modconv(form);
    let mut rng = StdRng::seed_from_u64(1);
    let z = normal_tensor(&mut rng, [1, 256], &device);
    let target = g.synthesis.forward(
        g.mapping.forward_ws(z, 1.0, None),
        NoiseMode::Const,
        &mut rng,
    );
    let r = 64;
    let mask: Vec<f64> = (0..r * r)
        .map(|_| if rng.random::<f64>() < 0.3 { 1.0 } else { 0.0 })
        .collect();
    let mask = tensor_from_f64(mask, [1, 1, r, r], &device);
    let config = ProjectConfig {
        steps: usize::MAX / 2,
        space: LatentSpace::WPlus,
        optimize_noise: false,
        loss: MapLoss::L2,
        schedule: Schedule::constant(0.01),
        w_avg_samples: 10_000,
        ..ProjectConfig::default()
    };
    Projector::new(
        &g,
        MapTarget::new(target.detach(), Some(mask)).unwrap(),
        &config,
        &device,
    )
    .unwrap()
}

criterion_group!(benches, bench);
criterion_main!(benches);
