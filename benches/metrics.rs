//! Distribution-metric kernels: the pairwise Chamfer matrix of two sets of 32 clouds of 10K
//! points (the cost of MMD/COV, `|A|·|B|` Chamfers on k-d trees built once), the self
//! matrix a 1-NNA needs, and the sparse 512³ occupancy JSD.
//!
//! `cargo bench --bench metrics -- --warm-up-time 1 --measurement-time 5`.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use hc_geom::mesh::primitives::icosphere;
use hc_geom::metrics::{
    GridBox, IndexedCloud, occupancy_jsd, pairwise_chamfer, sample_clouds, self_chamfer,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// `n` clouds of `points` samples of random ellipsoids (the unit sphere scaled per axis).
fn clouds(n: usize, points: usize, seed: u64) -> Vec<Vec<Vec3>> {
    let sphere = icosphere(4);
    let mut rng = StdRng::seed_from_u64(seed);
    let meshes: Vec<_> = (0..n)
        .map(|_| {
            let s = Vec3::new(
                rng.random_range(0.7..1.0),
                rng.random_range(0.7..1.0),
                rng.random_range(0.7..1.0),
            );
            sphere.map_positions(|p| p * s).unwrap()
        })
        .collect();
    sample_clouds(&meshes, points, seed).unwrap()
}

fn bench_metrics(c: &mut Criterion) {
    let a = clouds(32, 10_000, 1);
    let b = clouds(32, 10_000, 2);
    let ia: Vec<IndexedCloud> = a.iter().map(|c| IndexedCloud::new(c).unwrap()).collect();
    let ib: Vec<IndexedCloud> = b.iter().map(|c| IndexedCloud::new(c).unwrap()).collect();
    let mut group = c.benchmark_group("metrics");
    group.sample_size(10);
    group.bench_function("pairwise_chamfer_32x32_10k", |bench| {
        bench.iter(|| black_box(pairwise_chamfer(&ia, &ib).unwrap()))
    });
    group.bench_function("self_chamfer_32_10k", |bench| {
        bench.iter(|| black_box(self_chamfer(&ia).unwrap()))
    });
    group.bench_function("index_32_clouds_10k", |bench| {
        bench.iter(|| {
            black_box(
                a.iter()
                    .map(|c| IndexedCloud::new(c).unwrap())
                    .collect::<Vec<_>>(),
            )
        })
    });
    let grid = GridBox::unit(512).unwrap();
    group.bench_function("occupancy_jsd_512_32x10k", |bench| {
        bench.iter(|| black_box(occupancy_jsd(&a, &b, &grid).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, bench_metrics);
criterion_main!(benches);
