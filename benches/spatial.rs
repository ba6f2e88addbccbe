//! Spatial-query kernels: nearest neighbours (kiddo vs obvhs vs brute force) and closest
//! points / rays on dense meshes (BVH vs brute force).
//!
//! `cargo bench --bench spatial`. Every parallel kernel runs on the same 2-thread rayon
//! pool (the CI machine class), so medians of the brute-force 1K benches × 100 compare
//! per query with the 100K ones.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{Vec3, Vec3A};
use hc_geom::TriMesh;
use hc_geom::sampling::sample_surface;
use hc_geom::spatial::obvhs::BvhBuildParams;
use hc_geom::spatial::obvhs::aabb::Aabb;
use hc_geom::spatial::obvhs::bvh2::{Bvh2, builder::build_bvh2};
use hc_geom::spatial::{MeshIndex, Neighbor, PointIndex, bvh_nearest, point_triangle_dist2};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rayon::prelude::*;

fn random_points(n: usize, seed: u64) -> Vec<Vec3> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n)
        .map(|_| Vec3::new(rng.random(), rng.random(), rng.random()))
        .collect()
}

/// The obvhs alternative to [`PointIndex`], kept here only to measure it: a BVH2 over the
/// points' degenerate boxes, searched by hc-geom's branch and bound ([`bvh_nearest`]).
struct ObvhsPointIndex {
    bvh: Bvh2,
    /// Points in BVH slot order (leaves read contiguous memory).
    points: Vec<Vec3>,
}

impl ObvhsPointIndex {
    fn build(points: &[Vec3]) -> Self {
        let aabbs: Vec<Aabb> = points
            .iter()
            .map(|&p| Aabb::from_point(Vec3A::from(p)))
            .collect();
        let bvh = build_bvh2(
            &aabbs,
            BvhBuildParams::medium_build(),
            &mut Duration::default(),
        );
        let points = bvh
            .primitive_indices
            .iter()
            .map(|&i| points[i as usize])
            .collect();
        ObvhsPointIndex { bvh, points }
    }

    fn nearest(&self, q: Vec3) -> Neighbor {
        let (slot, dist2) = bvh_nearest(&self.bvh, q, f32::INFINITY, |s, _| {
            (self.points[s as usize] - q).length_squared()
        })
        .expect("non-empty");
        Neighbor {
            index: self.bvh.primitive_indices[slot as usize],
            dist2,
        }
    }
}

fn brute_nearest(points: &[Vec3], q: Vec3) -> Neighbor {
    let mut best = Neighbor {
        index: 0,
        dist2: f32::INFINITY,
    };
    for (i, p) in points.iter().enumerate() {
        let d2 = (*p - q).length_squared();
        if d2 < best.dist2 {
            best = Neighbor {
                index: i as u32,
                dist2: d2,
            };
        }
    }
    best
}

/// A closed UV sphere of radius 1 with `(rings − 1)·segments + 2` vertices.
fn uv_sphere(rings: usize, segments: usize) -> TriMesh {
    let mut positions = vec![Vec3::Z];
    for i in 1..rings {
        let theta = std::f32::consts::PI * i as f32 / rings as f32;
        for j in 0..segments {
            let phi = std::f32::consts::TAU * j as f32 / segments as f32;
            positions.push(Vec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ));
        }
    }
    positions.push(-Vec3::Z);
    let south = positions.len() as u32 - 1;
    let ring = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    let mut faces = Vec::new();
    for j in 0..segments {
        faces.push([0, ring(1, j), ring(1, j + 1)]);
        faces.push([south, ring(rings - 1, j + 1), ring(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segments {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j + 1),
                ring(i + 1, j),
            );
            faces.push([a, d, c]);
            faces.push([a, c, b]);
        }
    }
    TriMesh::new(positions, faces, None).expect("valid sphere")
}

/// `n` points within ±`offset` of the surface along the normal (area-uniform).
fn near_surface(mesh: &TriMesh, n: usize, offset: f32, seed: u64) -> Vec<Vec3> {
    let s = sample_surface(mesh, n, seed).expect("sampleable");
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5eed);
    s.points
        .iter()
        .zip(&s.normals)
        .map(|(p, nrm)| *p + rng.random_range(-offset..offset) * *nrm)
        .collect()
}

fn brute_closest(mesh: &TriMesh, q: Vec3) -> f32 {
    (0..mesh.num_faces())
        .map(|f| {
            let [a, b, c] = mesh.triangle(f);
            point_triangle_dist2(q, a, b, c)
        })
        .fold(f32::INFINITY, f32::min)
}

fn flame_template() -> Option<TriMesh> {
    let dir = hc_geom::testdata::flame_dir(env!("CARGO_MANIFEST_DIR"))?;
    hc_geom::io::read_obj(dir.join("flame_uv_mod.obj")).ok()
}

fn pool() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("thread pool")
}

fn nearest_neighbours(c: &mut Criterion) {
    let pool = pool();
    let points = random_points(100_000, 1);
    let queries = random_points(100_000, 2);
    let kiddo = PointIndex::build(&points).expect("cloud");
    let obvhs = pool.install(|| ObvhsPointIndex::build(&points));

    // Same answers (distances; ties may pick different indices) before timing anything.
    for q in queries.iter().take(2000) {
        let (a, b, r) = (
            kiddo.nearest(*q),
            obvhs.nearest(*q),
            brute_nearest(&points, *q),
        );
        let tol = 1e-6 * r.dist2.max(f32::MIN_POSITIVE);
        assert!((a.dist2 - r.dist2).abs() <= tol && (b.dist2 - r.dist2).abs() <= tol);
    }

    let mut g = c.benchmark_group("nearest_neighbours");
    g.sample_size(20);
    g.bench_function("nn_100k_kiddo", |b| {
        b.iter(|| pool.install(|| black_box(kiddo.nearest_batch(black_box(&queries)))))
    });
    g.bench_function("nn_100k_obvhs", |b| {
        b.iter(|| {
            pool.install(|| {
                let out: Vec<Neighbor> = queries.par_iter().map(|&q| obvhs.nearest(q)).collect();
                black_box(out)
            })
        })
    });
    g.sample_size(10);
    g.bench_function("nn_brute_1k", |b| {
        b.iter(|| {
            pool.install(|| {
                let out: Vec<Neighbor> = queries[..1000]
                    .par_iter()
                    .map(|&q| brute_nearest(&points, q))
                    .collect();
                black_box(out)
            })
        })
    });
    g.bench_function("nn_build_100k_kiddo", |b| {
        b.iter(|| pool.install(|| black_box(PointIndex::build(black_box(&points)).expect("cloud"))))
    });
    g.bench_function("nn_build_100k_obvhs", |b| {
        b.iter(|| pool.install(|| black_box(ObvhsPointIndex::build(black_box(&points)))))
    });
    g.finish();
}

fn closest_points(c: &mut Criterion) {
    let pool = pool();
    let sphere = uv_sphere(200, 400); // 79,602 vertices, 159,200 faces
    let queries = near_surface(&sphere, 100_000, 0.05, 3);
    let index = pool.install(|| MeshIndex::build(&sphere).expect("mesh"));
    for q in queries.iter().take(20) {
        let brute = brute_closest(&sphere, *q);
        assert!((index.closest_point(*q).dist2 - brute).abs() <= 1e-6 * (1.0 + brute));
    }

    let mut g = c.benchmark_group("closest_points");
    g.sample_size(10);
    g.bench_function("closest_point_100k", |b| {
        b.iter(|| pool.install(|| black_box(index.closest_points(black_box(&queries)))))
    });
    g.bench_function("closest_point_brute_1k", |b| {
        b.iter(|| {
            pool.install(|| {
                let out: Vec<f32> = queries[..1000]
                    .par_iter()
                    .map(|&q| brute_closest(&sphere, q))
                    .collect();
                black_box(out)
            })
        })
    });
    g.bench_function("mesh_index_build_160k_faces", |b| {
        b.iter(|| pool.install(|| black_box(MeshIndex::build(black_box(&sphere)).expect("mesh"))))
    });
    // Rays from outside through random points near the surface.
    let rays: Vec<(Vec3, Vec3)> = queries
        .iter()
        .map(|&q| (3.0 * q.normalize(), q - 3.0 * q.normalize()))
        .collect();
    g.bench_function("raycast_100k", |b| {
        b.iter(|| pool.install(|| black_box(index.raycast_batch(black_box(&rays), f32::INFINITY))))
    });

    // The registration's configuration: 100K points near the level-2 FLAME template (~80K vertices).
    if let Some(flame) = flame_template()
        .and_then(|m| hc_geom::subdiv::butterfly_uniform(&m, 2).ok())
        .map(|s| s.mesh)
    {
        let index = MeshIndex::build(&flame).expect("FLAME");
        let scale = flame
            .bounding_box()
            .map_or(0.1, |bb| bb.size().max_element());
        let queries = near_surface(&flame, 100_000, 0.01 * scale, 4);
        g.bench_function("closest_point_100k_flame_level2", |b| {
            b.iter(|| pool.install(|| black_box(index.closest_points(black_box(&queries)))))
        });
    } else {
        eprintln!("closest_point_100k_flame_level2 skipped: ../shared/data/flame not found");
    }
    g.finish();
}

criterion_group!(benches, nearest_neighbours, closest_points);
criterion_main!(benches);
