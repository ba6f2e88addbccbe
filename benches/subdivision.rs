//! Modified Butterfly subdivision on the FLAME topology: running the scheme vs re-applying
//! its precomputed operator to new positions (what registration and animation do).
//!
//! Uses `../shared/data/flame` when present (`flame_uv_mod.obj` for the uniform level-2
//! bench, `sample_flame.ply` × 30 in working units for the adaptive HeadCraft setting);
//! otherwise a built-in sphere of similar size, so a fresh clone still benches.

use std::hint::black_box;
use std::path::Path;

use criterion::{Criterion, criterion_group, criterion_main};
use glam::{Vec2, Vec3};
use hc_geom::TriMesh;
use hc_geom::subdiv::{butterfly_adaptive, butterfly_uniform};

/// Minimal OBJ reader for `v`, `vt` and triangular `f v/vt[/vn]` lines (corner UVs kept).
fn read_obj(path: &Path) -> Option<TriMesh> {
    let text = std::fs::read_to_string(path).ok()?;
    let (mut p, mut t, mut f, mut uv) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for line in text.lines() {
        let mut it = line.split_whitespace();
        match it.next() {
            Some("v") => {
                let c: Vec<f32> = it.take(3).filter_map(|s| s.parse().ok()).collect();
                p.push(Vec3::from_slice(&c));
            }
            Some("vt") => {
                let c: Vec<f32> = it.take(2).filter_map(|s| s.parse().ok()).collect();
                t.push(Vec2::from_slice(&c));
            }
            Some("f") => {
                let mut vi = [0u32; 3];
                let mut ti = [Vec2::ZERO; 3];
                for (k, corner) in it.take(3).enumerate() {
                    let mut parts = corner.split('/');
                    vi[k] = parts.next()?.parse::<u32>().ok()? - 1;
                    let tix = parts.next()?.parse::<usize>().ok()? - 1;
                    ti[k] = *t.get(tix)?;
                }
                f.push(vi);
                uv.push(ti);
            }
            _ => {}
        }
    }
    TriMesh::new(p, f, Some(uv)).ok()
}

/// Minimal binary little-endian PLY reader (`float x y z`, `list uchar int` faces).
fn read_ply(path: &Path) -> Option<TriMesh> {
    let bytes = std::fs::read(path).ok()?;
    let end = b"end_header\n";
    let h = bytes.windows(end.len()).position(|w| w == end)? + end.len();
    let header = std::str::from_utf8(&bytes[..h]).ok()?;
    let count = |el: &str| -> Option<usize> {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {el} ")))?
            .trim()
            .parse()
            .ok()
    };
    let (nv, nf) = (count("vertex")?, count("face")?);
    let f32at = |o: usize| f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let u32at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let p = (0..nv)
        .map(|i| {
            let o = h + 12 * i;
            Vec3::new(f32at(o), f32at(o + 4), f32at(o + 8))
        })
        .collect();
    let o = h + 12 * nv;
    let f = (0..nf)
        .map(|i| {
            let o = o + 13 * i + 1;
            [u32at(o), u32at(o + 4), u32at(o + 8)]
        })
        .collect();
    TriMesh::new(p, f, None).ok()
}

/// A unit sphere with 2562 vertices (icosahedron, 3 Butterfly levels, projected, 1 more).
fn builtin_sphere() -> TriMesh {
    let ico = hc_geom::mesh::primitives::icosahedron();
    let s = butterfly_uniform(&ico, 3).unwrap().mesh;
    let s = s.map_positions(|p| p.normalize()).unwrap();
    butterfly_uniform(&s, 1).unwrap().mesh
}

fn flame_file(name: &str) -> Option<std::path::PathBuf> {
    Some(hc_geom::testdata::flame_dir(env!("CARGO_MANIFEST_DIR"))?.join(name))
}

/// New positions of the same topology (a smooth deformation), for operator re-application.
fn deformed(m: &TriMesh) -> Vec<Vec3> {
    m.positions()
        .iter()
        .map(|&p| p + Vec3::new((7.0 * p.y).sin(), (5.0 * p.z).cos(), (3.0 * p.x).sin()) * 1e-3)
        .collect()
}

fn bench_uniform(c: &mut Criterion) {
    let (mesh, source) = match flame_file("flame_uv_mod.obj").and_then(|p| read_obj(&p)) {
        Some(m) => (m, "FLAME template"),
        None => (builtin_sphere(), "built-in sphere"),
    };
    let s = butterfly_uniform(&mesh, 2).unwrap();
    eprintln!(
        "butterfly_level2_flame on {source}: {} -> {} vertices, operator nnz {}",
        mesh.num_vertices(),
        s.mesh.num_vertices(),
        s.operator.nnz()
    );
    let new_positions = deformed(&mesh);
    let mut g = c.benchmark_group("butterfly_level2_flame");
    g.sample_size(20);
    g.bench_function("butterfly_uniform", |b| {
        b.iter(|| butterfly_uniform(black_box(&mesh), 2).unwrap())
    });
    g.bench_function("operator_apply", |b| {
        b.iter(|| s.operator.apply(black_box(&new_positions)).unwrap())
    });
    g.finish();
}

fn bench_adaptive(c: &mut Criterion) {
    let (mesh, source) = match flame_file("sample_flame.ply").and_then(|p| read_ply(&p)) {
        Some(m) => (m.map_positions(|p| p * 30.0).unwrap(), "sample_flame x30"),
        // Radius 12: edges of about 0.9, like FLAME's in working units.
        None => (
            builtin_sphere().map_positions(|p| p * 12.0).unwrap(),
            "built-in sphere",
        ),
    };
    let s = butterfly_adaptive(&mesh, 0.2, 3).unwrap();
    eprintln!(
        "butterfly_adaptive_flame on {source}: {} -> {} vertices, operator nnz {}",
        mesh.num_vertices(),
        s.mesh.num_vertices(),
        s.operator.nnz()
    );
    let new_positions = deformed(&mesh);
    let mut g = c.benchmark_group("butterfly_adaptive_flame");
    g.sample_size(20);
    g.bench_function("butterfly_adaptive", |b| {
        b.iter(|| butterfly_adaptive(black_box(&mesh), 0.2, 3).unwrap())
    });
    g.bench_function("operator_apply", |b| {
        b.iter(|| s.operator.apply(black_box(&new_positions)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench_uniform, bench_adaptive);
criterion_main!(benches);
