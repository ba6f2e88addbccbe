//! UV kernels: baking the level-2 template into 256² and 1024² maps, and the differentiable
//! sampler at 100K points (forward + backward).
//!
//! `cargo bench --bench uv`. Uses the level-2 FLAME template in the custom layout when
//! `../shared/data/flame` (or `HEADCRAFT_FLAME_DIR`) is there, else a level-6 icosphere
//! (81,920 faces, about the same size) with a two-island seam layout. Before timing, it
//! prints the linear-field round-trip figures at 1024² (the check the unit tests run at
//! smaller sizes).

mod common;

use std::hint::black_box;

use burn::tensor::Tensor;
use criterion::{Criterion, criterion_group, criterion_main};
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::mesh::primitives::{hemisphere_uvs, icosphere};
use hc_geom::uv::{
    BakeOptions, SEAM_TOLERANCE, UvLayout, bake_offset_map, map_to_tensor, sample_bilinear,
    sample_vertex_values, seam_report, seam_vertices, vertex_corner_uvs,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn pool() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("thread pool")
}

fn template() -> (String, TriMesh) {
    let flame = hc_geom::testdata::flame_dir(env!("CARGO_MANIFEST_DIR"))
        .and_then(|d| hc_geom::io::read_obj(d.join("flame_uv_mod.obj")).ok())
        .and_then(|m| hc_geom::subdiv::butterfly_uniform(&m, 2).ok())
        .map(|s| s.mesh);
    match flame {
        Some(m) => ("flame_level2".into(), m),
        None => {
            eprintln!("FLAME data not found: benching a level-6 icosphere instead");
            let m = icosphere(6);
            let uvs = hemisphere_uvs(&m);
            ("icosphere6".into(), m.with_corner_uvs(Some(uvs)).unwrap())
        }
    }
}

/// The linear-field check at full size: bake 1.1·T − T, sample at every vertex's UVs.
fn report_linear_field(name: &str, mesh: &TriMesh, layout: &UvLayout, res: usize) {
    let scaled = mesh.map_positions(|p| p * 1.1).unwrap();
    let baked = bake_offset_map(mesh, &scaled, layout, &BakeOptions::square(res, 8)).unwrap();
    let nv = mesh.num_vertices();
    let got = sample_vertex_values(&baked.map, nv, mesh.faces(), layout).unwrap();
    let seams = seam_vertices(nv, mesh.faces(), layout, SEAM_TOLERANCE).unwrap();
    let copies = vertex_corner_uvs(nv, mesh.faces(), layout, SEAM_TOLERANCE).unwrap();
    let foreign = baked.vertices_reading_foreign_texels(nv);
    let (mut away, mut seam, mut outside) = (Vec::new(), Vec::new(), 0);
    let n_foreign = foreign.iter().filter(|f| **f).count();
    for v in 0..nv {
        if foreign[v] {
            continue;
        }
        if copies[v]
            .iter()
            .any(|uv| uv.x < 0.0 || uv.x > 1.0 || uv.y < 0.0 || uv.y > 1.0)
        {
            outside += 1;
            continue;
        }
        let want = mesh.positions()[v] * 0.1;
        let g = Vec3::new(got[3 * v], got[3 * v + 1], got[3 * v + 2]);
        let rel = (g - want).length() / want.length().max(1e-12);
        if seams[v] {
            seam.push(rel)
        } else {
            away.push(rel)
        }
    }
    away.sort_by(f32::total_cmp);
    seam.sort_by(f32::total_cmp);
    let r = seam_report(&baked.map, nv, mesh.faces(), layout, Some(&foreign)).unwrap();
    let pct = |v: &[f32], q: f64| {
        v.get(((v.len() as f64 - 1.0) * q) as usize)
            .copied()
            .unwrap_or(0.0)
    };
    eprintln!(
        "linear field {name} {res}²: relative error away from seams median {:.2e} p99 {:.2e} \
         max {:.2e} ({} vertices); at seams median {:.2e} max {:.2e} ({} vertices); \
         {outside} vertices with UVs outside the map and {n_foreign} reading foreign texels \
         (UV overlaps) skipped; seam copies after padding \
         differ by max {:.2e} (mean {:.2e}; {} seam vertices with a copy outside the map not compared) in units of offsets up to {:.2e}",
        pct(&away, 0.5),
        pct(&away, 0.99),
        pct(&away, 1.0),
        away.len(),
        pct(&seam, 0.5),
        pct(&seam, 1.0),
        seam.len(),
        r.max_difference,
        r.mean_difference,
        r.outside_map,
        baked.map.data().iter().fold(0.0f32, |m, v| m.max(v.abs())),
    );
}

fn baking(c: &mut Criterion) {
    let pool = pool();
    let (name, mesh) = template();
    let layout = UvLayout::from_mesh(&mesh).unwrap();
    pool.install(|| report_linear_field(&name, &mesh, &layout, 1024));
    let scaled = mesh.map_positions(|p| p * 1.1).unwrap();
    let mut g = c.benchmark_group("uv_bake");
    g.sample_size(10);
    for res in [256, 1024] {
        g.bench_function(format!("bake_{name}_{res}"), |b| {
            b.iter(|| {
                pool.install(|| {
                    black_box(
                        bake_offset_map(&mesh, &scaled, &layout, &BakeOptions::square(res, 8))
                            .unwrap(),
                    )
                })
            })
        });
    }
    g.finish();
}

fn sampling(c: &mut Criterion) {
    let pool = pool();
    let dev = common::device().autodiff();
    let mut rng = StdRng::seed_from_u64(5);
    let n = 100_000;
    let (h, w) = (256, 256);
    let map_vals: Vec<f32> = (0..3 * h * w)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let map = hc_geom::uv::UvMap::new(3, h, w, map_vals).unwrap();
    let uv_vals: Vec<f32> = (0..2 * n).map(|_| rng.random()).collect();
    let weights: Vec<f32> = (0..3 * n).map(|_| rng.random_range(-1.0..1.0)).collect();
    let uv = Tensor::<2>::from_data(burn::tensor::TensorData::new(uv_vals, [n, 2]), &dev);
    let wt = Tensor::<3>::from_data(burn::tensor::TensorData::new(weights, [1, n, 3]), &dev);
    let map_t = map_to_tensor(&map, &dev);
    let mut g = c.benchmark_group("uv_sample");
    g.sample_size(20);
    g.bench_function("sample_100k_fwd_bwd_3x256x256", |b| {
        b.iter(|| {
            pool.install(|| {
                let m = map_t.clone().require_grad();
                let u = uv.clone().require_grad();
                let s = sample_bilinear(m.clone(), u.clone()).unwrap();
                let grads = (s * wt.clone()).sum().backward();
                black_box((m.grad(&grads), u.grad(&grads)))
            })
        })
    });
    g.finish();
}

criterion_group!(benches, baking, sampling);
criterion_main!(benches);
