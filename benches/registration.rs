//! One stage-1 Adam iteration of the registration (`register_stage1_step`): the level-2
//! FLAME template (≈80K vertices; a subdivided icosphere of similar size without
//! `../shared`) against a 100K-point scan, with everything an iteration does — both k-d
//! searches, normals, pruned Chamfer + edge + Laplacian, backward, the Adam update.
//! `register_stage2_step` is the same for stage 2 (offsets along fixed normals);
//! `register_stage1_step_warm` is stage 1 with warm-started nearest-neighbour searches,
//! `register_stage{1,2}_step_tracked` the stages with tracked ones (`NearestSearch::Tracked`).
//! `register_short_two_stage` is one whole registration end to end on a small head (the
//! procedural head's 1,094-vertex version subdivided once, 4,358 vertices, against a
//! 20K-point scan, 30 + 30 iterations): fitter set-up, both stages and the final offsets.
//!
//! `cargo bench --bench registration`. Compare with the PyTorch + cKDTree reference
//! `registration_bench.py --variant ckdtree --subdiv 90` (81,002 vertices) run right after it
//! (`docs/benchmarks.md`).

mod common;

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::sampling::sample_surface;
use hc_optim::head::procedural::{ProceduralConfig, ProceduralHead};
use hc_optim::register::{NearestSearch, Registration, RegistrationConfig, Scan, StageConfig};

fn template() -> (TriMesh, &'static str) {
    let flame = hc_geom::testdata::flame_dir(env!("CARGO_MANIFEST_DIR"))
        .and_then(|dir| hc_geom::io::read_mesh(dir.join("flame_uv_mod.obj")).ok())
        .and_then(|m| hc_geom::subdiv::butterfly_uniform(&m, 2).ok());
    match flame {
        Some(s) => (s.mesh, "FLAME level 2"),
        None => {
            let sphere = hc_geom::mesh::primitives::icosphere(6)
                .map_positions(|p| p.normalize() * 0.1)
                .unwrap();
            (sphere, "icosphere level 6 (no FLAME data)")
        }
    }
}

/// `n` points on the template pushed out by up to ~10 mm on its upper 0.1 m ("hair").
fn scan(template: &TriMesh, n: usize) -> Scan {
    let samples = sample_surface(template, n, 7).unwrap();
    let top = template
        .positions()
        .iter()
        .fold(f32::MIN, |m, p| m.max(p.y));
    let points: Vec<Vec3> = samples
        .points
        .iter()
        .zip(&samples.normals)
        .map(|(p, n)| *p + *n * (0.01 * (1.0 - (top - p.y) / 0.1).clamp(0.0, 1.0)))
        .collect();
    Scan::from_points(points, samples.normals).unwrap()
}

fn bench_registration(c: &mut Criterion) {
    let (template, source) = template();
    let scan = scan(&template, 100_000);
    eprintln!(
        "register_stage*_step: {source}, {} vertices, 100K scan points",
        template.num_vertices()
    );
    let free = vec![true; template.num_vertices()];
    let device = common::device().autodiff();
    let config = RegistrationConfig::default();
    let registration = Registration::new(&template, &scan, &free, &free, &config, &device).unwrap();
    let mut group = c.benchmark_group("registration");
    group.sample_size(10);
    // The same iteration with nearest-neighbour searches warm-started from the previous
    // iteration's correspondences (`StageFitter::with_warm_start`), for the ratio.
    let mut warm = registration.stage1().unwrap().with_warm_start(true);
    group.bench_function("register_stage1_step_warm", |b| {
        b.iter(|| black_box(warm.step().unwrap()))
    });
    let mut stage1 = registration.stage1().unwrap();
    group.bench_function("register_stage1_step", |b| {
        b.iter(|| black_box(stage1.step().unwrap()))
    });
    let mut stage1_tracked = registration
        .stage1()
        .unwrap()
        .with_search(NearestSearch::Tracked);
    group.bench_function("register_stage1_step_tracked", |b| {
        b.iter(|| black_box(stage1_tracked.step().unwrap()))
    });
    let start = stage1.offsets().unwrap();
    let mut stage2 = registration
        .stage2(&start)
        .unwrap()
        .with_search(NearestSearch::Cold);
    group.bench_function("register_stage2_step", |b| {
        b.iter(|| black_box(stage2.step().unwrap()))
    });
    let mut stage2_tracked = registration
        .stage2(&start)
        .unwrap()
        .with_search(NearestSearch::Tracked);
    group.bench_function("register_stage2_step_tracked", |b| {
        b.iter(|| black_box(stage2_tracked.step().unwrap()))
    });
    group.finish();
}

fn bench_short_registration(c: &mut Criterion) {
    let coarse = ProceduralHead::build(ProceduralConfig::coarse())
        .unwrap()
        .template
        .mesh;
    let template = hc_geom::subdiv::butterfly_uniform(&coarse, 1).unwrap().mesh;
    let scan = scan(&template, 20_000);
    eprintln!(
        "register_short_two_stage: procedural-coarse level 1, {} vertices, 20K scan points, \
         30 + 30 iterations",
        template.num_vertices()
    );
    let free = vec![true; template.num_vertices()];
    let device = hc_geom::backend::cpu_autodiff();
    let config = RegistrationConfig {
        stage1: StageConfig {
            iterations: 30,
            ..StageConfig::paper_stage1()
        },
        stage2: StageConfig {
            iterations: 30,
            ..StageConfig::paper_stage2()
        },
        ..RegistrationConfig::default()
    };
    let mut group = c.benchmark_group("registration");
    group.sample_size(10);
    group.bench_function("register_short_two_stage", |b| {
        b.iter(|| {
            let registration =
                Registration::new(&template, &scan, &free, &free, &config, &device).unwrap();
            black_box(registration.run(|_, _| {}).unwrap().offsets)
        })
    });
    group.finish();
}

criterion_group!(benches, bench_registration, bench_short_registration);
criterion_main!(benches);
