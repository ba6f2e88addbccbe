//! Loss benches: Chamfer forward+backward (both directions) at 10K×10K and 100K×100K, split
//! into search and graph, and the registration loss (Chamfer + edge + Laplacian) on a dense
//! ~80K-vertex mesh against 100K points.
//!
//! `cargo bench --bench losses`. Ids: `chamfer_10k`, `chamfer_100k` (search + graph, the
//! number to compare with the 60 ms goal), `chamfer_100k_search` (k-d tree build on the
//! moving side + both queries), `chamfer_100k_graph` (the tensor graph fwd+bwd with fixed
//! indices), `registration_80k`.

mod common;

use std::hint::black_box;

use burn::tensor::{DType, Device, Tensor};
use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use hc_geom::diff::{FaceIndices, UniformLaplacian, vertex_normals};
use hc_geom::loss::{
    ChamferCloud, ChamferOptions, ChamferTarget, Reduction, chamfer_distance, edge_loss_headcraft,
    laplacian_loss_headcraft,
};
use hc_geom::tensor::{indices_to_tensor, points_to_tensor};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Points on a noisy unit sphere (a scan-like distribution).
fn sphere_cloud(n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let v = Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            v.normalize_or(Vec3::X) * rng.random_range(0.98..1.02)
        })
        .collect()
}

/// A UV sphere with `nu × nv` vertices (no poles merged: a closed-enough dense mesh).
fn uv_sphere(nu: usize, nv: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let mut pos = Vec::with_capacity(nu * nv);
    for i in 0..nv {
        let th = std::f32::consts::PI * (i as f32 + 0.5) / nv as f32;
        for j in 0..nu {
            let ph = std::f32::consts::TAU * j as f32 / nu as f32;
            pos.push(Vec3::new(
                th.sin() * ph.cos(),
                th.sin() * ph.sin(),
                th.cos(),
            ));
        }
    }
    let id = |i: usize, j: usize| (i * nu + j % nu) as u32;
    let mut faces = Vec::new();
    for i in 0..nv - 1 {
        for j in 0..nu {
            faces.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            faces.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (pos, faces)
}

fn chamfer_step(target: &ChamferTarget, moving: &[Vec3], device: &Device) {
    let x = points_to_tensor(moving, device, DType::F32).require_grad();
    let out = target
        .chamfer(&ChamferCloud::single(x.clone()), &ChamferOptions::default())
        .unwrap();
    let grads = out.loss.unwrap().backward();
    black_box(x.grad(&grads));
}

fn bench_chamfer(c: &mut Criterion) {
    let device = common::device().autodiff();
    for (id, n) in [("chamfer_10k", 10_000usize), ("chamfer_100k", 100_000)] {
        let scan = sphere_cloud(n, 1);
        let moving = sphere_cloud(n, 2);
        let target = ChamferTarget::new(&scan, None, &device).unwrap();
        let mut group = c.benchmark_group("losses");
        group.sample_size(20);
        group.bench_function(id, |b| b.iter(|| chamfer_step(&target, &moving, &device)));
        if n == 100_000 {
            group.bench_function("chamfer_100k_search", |b| {
                b.iter(|| black_box(target.correspondences(&moving, Default::default()).unwrap()))
            });
            let (fwd, bwd) = target.correspondences(&moving, Default::default()).unwrap();
            let (fwd, bwd) = (fwd.unwrap(), bwd.unwrap());
            group.bench_function("chamfer_100k_graph", |b| {
                b.iter(|| {
                    let x = points_to_tensor(&moving, &device, DType::F32).require_grad();
                    let nx = indices_to_tensor(&fwd, &device).reshape([1, n]);
                    let ny = indices_to_tensor(&bwd, &device).reshape([1, n]);
                    let out = chamfer_distance(
                        &ChamferCloud::single(x.clone()),
                        target.cloud(),
                        Some(&nx),
                        Some(&ny),
                        &ChamferOptions::default(),
                    )
                    .unwrap();
                    black_box(x.grad(&out.loss.unwrap().backward()));
                })
            });
        }
        group.finish();
    }
}

/// The level-2 FLAME template (uniform Modified Butterfly ×2 of `flame_uv_mod.obj`, ≈80K
/// vertices) when `../shared/data/flame` is present, else a UV sphere of the same size.
fn registration_template() -> (Vec<Vec3>, Vec<[u32; 3]>, &'static str) {
    let flame = hc_geom::testdata::flame_dir(env!("CARGO_MANIFEST_DIR"))
        .and_then(|dir| std::fs::read_to_string(dir.join("flame_uv_mod.obj")).ok())
        .and_then(|text| {
            let (mut p, mut f) = (Vec::new(), Vec::new());
            for line in text.lines() {
                let mut it = line.split_whitespace();
                match it.next() {
                    Some("v") => {
                        let c: Vec<f32> = it.take(3).filter_map(|s| s.parse().ok()).collect();
                        p.push(Vec3::from_slice(&c));
                    }
                    Some("f") => {
                        let idx: Vec<u32> = it
                            .take(3)
                            .filter_map(|c| c.split('/').next()?.parse::<u32>().ok())
                            .collect();
                        f.push([idx[0] - 1, idx[1] - 1, idx[2] - 1]);
                    }
                    _ => {}
                }
            }
            let mesh = hc_geom::TriMesh::new(p, f, None).ok()?;
            hc_geom::subdiv::butterfly_uniform(&mesh, 2).ok()
        });
    match flame {
        Some(sub) => {
            let (p, f, _) = sub.mesh.into_parts();
            (p, f, "FLAME level 2")
        }
        // 283 × 283 = 80 089 vertices, the size of the level-2 FLAME template.
        None => {
            let (p, f) = uv_sphere(283, 283);
            (p, f, "UV sphere (no FLAME data)")
        }
    }
}

fn bench_registration(c: &mut Criterion) {
    let device = common::device().autodiff();
    let (template, faces, source) = registration_template();
    eprintln!(
        "registration_80k template: {source}, {} vertices, {} faces",
        template.len(),
        faces.len()
    );
    // The scan: 100K points near the template surface (random face points + noise).
    let mut rng = StdRng::seed_from_u64(3);
    let scale = template.iter().fold(0.0f32, |m, p| m.max(p.length()));
    let (scan, scan_normals): (Vec<Vec3>, Vec<Vec3>) = (0..100_000)
        .map(|_| {
            let f = faces[rng.random_range(0..faces.len())];
            let (u, w) = (rng.random_range(0.0..1.0f32), rng.random_range(0.0..1.0f32));
            let (u, w) = if u + w > 1.0 {
                (1.0 - u, 1.0 - w)
            } else {
                (u, w)
            };
            let [a, b, cc] = f.map(|i| template[i as usize]);
            let noise = Vec3::splat(rng.random_range(-0.005..0.005) * scale);
            let normal = (b - a).cross(cc - a).normalize_or(Vec3::Z);
            (a + u * (b - a) + w * (cc - a) + noise, normal)
        })
        .unzip();
    let v = template.len();
    let target = ChamferTarget::new(&scan, Some(&scan_normals), &device).unwrap();
    let fi = FaceIndices::new(v, &faces, &device).unwrap();
    let lap = UniformLaplacian::new(v, &faces, &device).unwrap();
    let base = points_to_tensor(&template, &device, DType::F32);
    let mut rng = StdRng::seed_from_u64(4);
    let offsets: Vec<Vec3> = (0..v)
        .map(|_| {
            Vec3::new(
                rng.random_range(-1e-3..1e-3),
                rng.random_range(-1e-3..1e-3),
                0.0,
            )
        })
        .collect();
    let options = ChamferOptions::headcraft(3.0, 1.0);
    let mut group = c.benchmark_group("losses");
    group.sample_size(10);
    group.bench_function("registration_80k", |b| {
        b.iter(|| {
            let d = points_to_tensor(&offsets, &device, DType::F32).require_grad();
            let x: Tensor<2> = base.clone() + d.clone();
            // HeadCraft prunes by the template's area-weighted vertex normals (differentiable).
            let normals = vertex_normals(&x, &fi, 1e-12);
            let cloud = ChamferCloud::single(x).with_normals(normals);
            let cham = target.chamfer(&cloud, &options).unwrap().loss.unwrap();
            let edge = edge_loss_headcraft(&d, &fi, Reduction::Mean).unwrap();
            let lapl = laplacian_loss_headcraft(&d, &lap, 1e-12).unwrap();
            let loss =
                cham.mul_scalar(2000.0) + edge.mul_scalar(200_000.0) + lapl.mul_scalar(10_000.0);
            black_box(d.grad(&loss.backward()));
        })
    });
    group.finish();
}

criterion_group!(benches, bench_chamfer, bench_registration);
criterion_main!(benches);
