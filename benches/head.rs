//! The procedural head and the synthetic-data pipeline: building the head, the BVH
//! self-intersection check, one synthetic scan (dense level-2 head, 1.5 mm range images
//! from 27 views), and head-model fit iterations.
//!
//! `cargo bench --bench head`.

mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hc_geom::spatial::self_intersections;
use hc_optim::fit::{FitConfig, ScanLandmarks, fit_head};
use hc_optim::head::{HeadModel, ProceduralConfig, ProceduralHead, ProceduralModel};
use hc_optim::synth::{
    DetailSpec, HairStyle, ParamValues, ScannerConfig, SubjectSpec, SynthConfig, Synthesizer,
    random_expression, random_identity,
};

fn spec(model: &ProceduralModel) -> SubjectSpec {
    let dims = model.dims();
    let (expression, pose, translation) = random_expression(dims, &model.prior(), 2, false);
    SubjectSpec {
        params: ParamValues {
            shape: random_identity(dims, &model.prior(), 1),
            expression,
            pose,
            translation,
        },
        detail: DetailSpec {
            hair: HairStyle::Curly,
            beard: 1.0,
            fine_detail: 1.0,
            seed: 1,
        },
    }
}

fn bench_head(c: &mut Criterion) {
    let mut g = c.benchmark_group("head");
    g.sample_size(10);
    g.bench_function("procedural_head_build_5k", |b| {
        b.iter(|| black_box(ProceduralHead::build(ProceduralConfig::default()).unwrap()))
    });
    let head = ProceduralHead::build(ProceduralConfig::default()).unwrap();
    g.bench_function("self_intersections_10k_faces", |b| {
        b.iter(|| black_box(self_intersections(&head.template.mesh).unwrap()))
    });
    let dev = common::device();
    let model = ProceduralModel::from_head(head, &dev).unwrap();
    let synth = Synthesizer::new(&model, &dev, SynthConfig::default()).unwrap();
    let s = spec(&model);
    g.bench_function("synthetic_scan_dense_l2_1p5mm", |b| {
        b.iter(|| black_box(synth.synthesize(&s, 3).unwrap()))
    });
    let quick = Synthesizer::new(
        &model,
        &dev,
        SynthConfig {
            dense_levels: 1,
            scanner: ScannerConfig {
                pixel: 0.003,
                ..Default::default()
            },
            ..Default::default()
        },
    )
    .unwrap();
    let sample = quick.synthesize(&s, 3).unwrap();
    let cfg = FitConfig {
        landmark_iterations: 0,
        surface_iterations: 10,
        ..Default::default()
    };
    let landmarks = ScanLandmarks::all_of(&model, &sample.landmarks).unwrap();
    g.bench_function("fit_10_surface_iterations_5k_head_8k_samples", |b| {
        b.iter(|| {
            black_box(
                fit_head(
                    &model,
                    &sample.scan.mesh,
                    Some(&landmarks),
                    &cfg,
                    &dev,
                    |_| {},
                )
                .unwrap(),
            )
        })
    });
    g.finish();
}

criterion_group!(benches, bench_head);
criterion_main!(benches);
