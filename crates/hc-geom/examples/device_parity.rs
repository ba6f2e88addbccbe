//! The losses, normals, Laplacians and the UV sampler on the GPU backend against the CPU
//! one: values and gradients of each on the same inputs, max relative difference printed
//! per kernel; exits non-zero past 1e-4 (f32 on both sides).
//!
//! `cargo run --release -p hc-geom --features wgpu --example device_parity`
//! (any wgpu adapter: a GPU, or Mesa's lavapipe software Vulkan on a CPU-only machine).

use burn::tensor::{DType, Device, Tensor};
use glam::{Vec2, Vec3};
use hc_geom::backend::{BackendKind, device};
use hc_geom::diff::{FaceIndices, UniformLaplacian, vertex_normals};
use hc_geom::loss::{
    ChamferCloud, ChamferOptions, ChamferTarget, Reduction, edge_loss_headcraft,
    laplacian_loss_headcraft,
};
use hc_geom::mesh::primitives::icosphere;
use hc_geom::tensor::{floats_to_tensor, points_to_tensor, tensor_to_f64};
use hc_geom::uv::sample_bilinear;

/// `(value, gradient)` of one kernel's scalar on `device`.
type Kernel = fn(&Device) -> (Vec<f64>, Vec<f64>);

fn mesh() -> hc_geom::TriMesh {
    icosphere(3)
        .map_positions(|p| p * (1.0 + 0.1 * (3.0 * p.x).sin()))
        .unwrap()
}

fn input(dev: &Device) -> Tensor<2> {
    points_to_tensor(mesh().positions(), dev, DType::F32).require_grad()
}

fn grad_of(x: &Tensor<2>, y: Tensor<1>) -> (Vec<f64>, Vec<f64>) {
    let value = tensor_to_f64(y.clone().detach()).unwrap();
    let g = x.grad(&y.backward()).unwrap();
    (value, tensor_to_f64(g).unwrap())
}

fn chamfer(dev: &Device) -> (Vec<f64>, Vec<f64>) {
    let scan: Vec<Vec3> = icosphere(4).positions().iter().map(|p| *p * 1.05).collect();
    let target = ChamferTarget::new(&scan, Some(&scan), dev).unwrap();
    let x = input(dev);
    let m = mesh();
    let fi = FaceIndices::new(m.num_vertices(), m.faces(), dev).unwrap();
    let n = vertex_normals(&x.clone().detach(), &fi, 1e-12);
    let cloud = ChamferCloud::single(x.clone()).with_normals(n);
    let y = target
        .chamfer(&cloud, &ChamferOptions::headcraft(0.5, 1.0))
        .unwrap()
        .loss
        .unwrap();
    grad_of(&x, y)
}

fn edge(dev: &Device) -> (Vec<f64>, Vec<f64>) {
    let m = mesh();
    let fi = FaceIndices::new(m.num_vertices(), m.faces(), dev).unwrap();
    let x = input(dev);
    let y = edge_loss_headcraft(&x, &fi, Reduction::Mean).unwrap();
    grad_of(&x, y)
}

fn laplacian(dev: &Device) -> (Vec<f64>, Vec<f64>) {
    let m = mesh();
    let lap = UniformLaplacian::new(m.num_vertices(), m.faces(), dev).unwrap();
    let x = input(dev);
    let y = laplacian_loss_headcraft(&x, &lap, 1e-12).unwrap();
    grad_of(&x, y)
}

fn normals(dev: &Device) -> (Vec<f64>, Vec<f64>) {
    let m = mesh();
    let fi = FaceIndices::new(m.num_vertices(), m.faces(), dev).unwrap();
    let x = input(dev);
    let w = points_to_tensor(
        &vec![Vec3::new(0.3, -0.7, 0.2); m.num_vertices()],
        dev,
        DType::F32,
    );
    let y = (vertex_normals(&x, &fi, 1e-12) * w).sum();
    grad_of(&x, y)
}

fn uv_sampler(dev: &Device) -> (Vec<f64>, Vec<f64>) {
    let (h, w) = (32, 48);
    let values: Vec<f64> = (0..3 * h * w)
        .map(|i| ((i * 7919) % 101) as f64 / 101.0)
        .collect();
    let map = floats_to_tensor(values, [1, 3, h, w], dev, DType::F32).require_grad();
    let uvs: Vec<Vec2> = (0..200)
        .map(|i| Vec2::new((i as f32 * 0.618).fract(), (i as f32 * 0.377).fract()))
        .collect();
    let uv = floats_to_tensor(
        uvs.iter().flat_map(|u| [u.x as f64, u.y as f64]).collect(),
        [uvs.len(), 2],
        dev,
        DType::F32,
    );
    let y = sample_bilinear(map.clone(), uv)
        .unwrap()
        .powi_scalar(2)
        .sum();
    let value = tensor_to_f64(y.clone().detach()).unwrap();
    let g = map.grad(&y.backward()).unwrap();
    (value, tensor_to_f64(g).unwrap())
}

fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-12);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / scale)
        .fold(0.0, f64::max)
}

fn main() {
    let cpu = device(BackendKind::Cpu).unwrap().autodiff();
    let gpu = match device(BackendKind::Wgpu) {
        Ok(d) => d.autodiff(),
        Err(e) => {
            eprintln!("device_parity: {e}");
            std::process::exit(2);
        }
    };
    let kernels: [(&str, Kernel); 5] = [
        ("chamfer (pruned, both directions)", chamfer),
        ("edge_loss_headcraft", edge),
        ("laplacian_loss_headcraft", laplacian),
        ("vertex_normals", normals),
        ("uv sample_bilinear (grad w.r.t. map)", uv_sampler),
    ];
    let mut worst = 0.0f64;
    for (name, k) in kernels {
        let (vc, gc) = k(&cpu);
        let (vg, gg) = k(&gpu);
        let (dv, dg) = (max_rel(&vc, &vg), max_rel(&gc, &gg));
        println!(
            "{name:40} value {:.6e} rel diff {dv:.2e}, gradient rel diff {dg:.2e}",
            vc[0]
        );
        worst = worst.max(dv).max(dg);
    }
    println!("worst relative difference {worst:.2e}");
    if worst > 1e-4 {
        std::process::exit(1);
    }
}
