//! Synthetic FLAME-format models for the head-model tests.
#![allow(dead_code)]

use std::path::Path;

use glam::{Vec2, Vec3};
use hc_optim::head::FlameArrays;
use ndarray::{Array, ArrayD, IxDyn};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// Joint support radii as fractions of the template's bounding-box diagonal (the root
/// has global support).
const SUPPORT: [f32; 5] = [0.0, 0.35, 0.3, 0.12, 0.12];

/// A synthetic model: the arrays plus which vertices each joint influences.
pub struct Synthetic {
    pub arrays: FlameArrays,
    pub positions: Vec<Vec3>,
    pub faces: Vec<[u32; 3]>,
    /// `weights[i][k]`.
    pub weights: Vec<[f64; 5]>,
    pub joints: Vec<Vec3>,
}

/// A UV sphere of `rings × segments` vertices plus two poles, radius 0.1 (FLAME-like
/// metres), y up, face towards +z.
pub fn small_template(rings: usize, segments: usize) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let r = 0.1f32;
    let mut p = vec![Vec3::new(0.0, r, 0.0)];
    for i in 1..=rings {
        let phi = std::f32::consts::PI * i as f32 / (rings + 1) as f32;
        for j in 0..segments {
            let th = 2.0 * std::f32::consts::PI * j as f32 / segments as f32;
            p.push(Vec3::new(
                r * phi.sin() * th.sin(),
                r * phi.cos(),
                r * phi.sin() * th.cos(),
            ));
        }
    }
    p.push(Vec3::new(0.0, -r, 0.0));
    let south = (p.len() - 1) as u32;
    let at = |i: usize, j: usize| (1 + (i - 1) * segments + j % segments) as u32;
    let mut f = Vec::new();
    for j in 0..segments {
        f.push([0, at(1, j), at(1, j + 1)]);
        f.push([at(rings, j), south, at(rings, j + 1)]);
    }
    for i in 1..rings {
        for j in 0..segments {
            f.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            f.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    (p, f)
}

/// FLAME template positions, faces and face-corner UVs from `flame_uv_mod.obj`.
pub fn load_obj(path: &Path) -> (Vec<Vec3>, Vec<[u32; 3]>, Vec<[Vec2; 3]>) {
    let mesh = hc_geom::io::read_obj(path).unwrap();
    let uvs = mesh
        .corner_uvs()
        .expect("flame_uv_mod.obj has face-corner UVs")
        .to_vec();
    (mesh.positions().to_vec(), mesh.faces().to_vec(), uvs)
}

fn arr(values: Vec<f64>, shape: &[usize]) -> ArrayD<f64> {
    Array::from_shape_vec(IxDyn(shape), values).unwrap()
}

/// A FLAME-format model on `positions`/`faces`: joints are averages of coordinate-defined
/// regions (global: all; neck: bottom; jaw: lower front; eyes: upper front left/right),
/// skinning weights fall off linearly with distance to the joint with compact support
/// (plus a global share), shape/expression bases are random, pose correctives are random
/// on each joint's support only, and `n_landmarks` landmarks sit on random faces.
pub fn synthetic(
    positions: &[Vec3],
    faces: &[[u32; 3]],
    n_shape: usize,
    n_expr: usize,
    n_landmarks: usize,
    seed: u64,
) -> Synthetic {
    let mut rng = StdRng::seed_from_u64(seed);
    let nv = positions.len();
    let (lo, hi) = positions.iter().fold(
        (Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)),
        |(a, b), p| (a.min(*p), b.max(*p)),
    );
    let size = hi - lo;
    let rel = |p: &Vec3| (*p - lo) / size; // in [0, 1]³
    let regions: [Box<dyn Fn(Vec3) -> bool>; 5] = [
        Box::new(|_| true),
        Box::new(|q| q.y < 0.25),
        Box::new(|q| q.y < 0.45 && q.y > 0.2 && q.z > 0.6),
        Box::new(|q| q.y > 0.55 && q.z > 0.6 && q.x > 0.55),
        Box::new(|q| q.y > 0.55 && q.z > 0.6 && q.x < 0.45),
    ];
    let mut j_reg = vec![0.0f64; 5 * nv];
    let mut joints = Vec::new();
    for (k, inside) in regions.iter().enumerate() {
        let members: Vec<usize> = (0..nv).filter(|&i| inside(rel(&positions[i]))).collect();
        assert!(!members.is_empty(), "region {k} is empty");
        let mut c = Vec3::ZERO;
        for &i in &members {
            j_reg[k * nv + i] = 1.0 / members.len() as f64;
            c += positions[i];
        }
        joints.push(c / members.len() as f32);
    }
    let diag = size.length();
    let mut weights = Vec::with_capacity(nv);
    for p in positions {
        let mut w = [0.2f64, 0.0, 0.0, 0.0, 0.0];
        for k in 1..5 {
            w[k] = ((SUPPORT[k] * diag - p.distance(joints[k])) / diag).max(0.0) as f64;
        }
        let s: f64 = w.iter().sum();
        weights.push(w.map(|x| x / s));
    }
    let mut shapedirs = Vec::with_capacity(nv * 3 * (n_shape + n_expr));
    for _ in 0..nv * 3 * (n_shape + n_expr) {
        shapedirs.push(rng.random_range(-0.01..0.01));
    }
    let mut posedirs = vec![0.0; nv * 3 * 36];
    for (i, w) in weights.iter().enumerate() {
        for c in 0..3 {
            for p in 0..36 {
                if w[1 + p / 9] > 0.0 {
                    posedirs[(i * 3 + c) * 36 + p] = rng.random_range(-0.005..0.005);
                }
            }
        }
    }
    let v_template: Vec<f64> = positions
        .iter()
        .flat_map(|p| [p.x as f64, p.y as f64, p.z as f64])
        .collect();
    let f: Vec<i64> = faces.iter().flatten().map(|&i| i as i64).collect();
    let mut lmk_f = Vec::new();
    let mut lmk_b = Vec::new();
    for _ in 0..n_landmarks {
        lmk_f.push(rng.random_range(0..faces.len()) as i64);
        let (a, b): (f64, f64) = (rng.random_range(0.0..1.0), rng.random_range(0.0..1.0));
        let (a, b) = if a + b > 1.0 {
            (1.0 - a, 1.0 - b)
        } else {
            (a, b)
        };
        lmk_b.extend([a, b, 1.0 - a - b]);
    }
    let arrays = FlameArrays {
        v_template: arr(v_template, &[nv, 3]),
        shapedirs: arr(shapedirs, &[nv, 3, n_shape + n_expr]),
        posedirs: arr(posedirs, &[nv, 3, 36]),
        j_regressor: arr(j_reg, &[5, nv]),
        weights: arr(weights.iter().flatten().copied().collect(), &[nv, 5]),
        kintree_table: Array::from_shape_vec(IxDyn(&[2, 5]), vec![-1, 0, 1, 1, 1, 0, 1, 2, 3, 4])
            .unwrap(),
        f: Array::from_shape_vec(IxDyn(&[faces.len(), 3]), f).unwrap(),
        lmk_faces_idx: (n_landmarks > 0)
            .then(|| Array::from_shape_vec(IxDyn(&[n_landmarks]), lmk_f).unwrap()),
        lmk_bary_coords: (n_landmarks > 0).then(|| arr(lmk_b, &[n_landmarks, 3])),
    };
    Synthetic {
        arrays,
        positions: positions.to_vec(),
        faces: faces.to_vec(),
        weights,
        joints,
    }
}
