//! f64 property tests: for every differentiable operator and loss, the autodiff gradient
//! equals central differences of the *true* function (nearest neighbours and closest faces
//! recomputed by brute force at every evaluation), relative error < 1e-6 away from kinks.
//!
//! Every device in this binary comes from `cpu_f64_autodiff()` (device settings are per
//! process and fixed by the first tensor).

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use hc_geom::backend::cpu_f64_autodiff;
use hc_geom::diff::{
    CotanLaplacian, FaceIndices, UniformLaplacian, face_areas, face_normals, laplacian_smooth,
    mass_matrix_barycentric, vertex_normals,
};
use hc_geom::gradcheck::{Difference, GradCheckOptions, check_gradient, f64_tensor};
use hc_geom::loss::{
    ChamferCloud, ChamferDirection, ChamferOptions, FacePairs, MeshEdges, Reduction,
    chamfer_distance, edge_length_loss, edge_loss_headcraft, geman_mcclure, laplacian_loss_cotan,
    laplacian_loss_headcraft, laplacian_loss_uniform, normal_consistency_loss,
    point_to_fixed_surface_distance, samples_to_moving_surface_distance,
};
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const TOL: f64 = 1e-6;

fn dev() -> Device {
    cpu_f64_autodiff().unwrap()
}

/// A jittered `k × k` grid over the unit square lifted to a random height field, split
/// into triangles (consistently oriented); values row-major `[V·3]`.
fn random_grid(k: usize, seed: u64) -> (Vec<f64>, Vec<[u32; 3]>) {
    let mut rng = StdRng::seed_from_u64(seed);
    let h = 1.0 / (k - 1) as f64;
    let mut pos = Vec::with_capacity(k * k * 3);
    for r in 0..k {
        for c in 0..k {
            pos.push(c as f64 * h + rng.random_range(-0.2..0.2) * h);
            pos.push(r as f64 * h + rng.random_range(-0.2..0.2) * h);
            pos.push(rng.random_range(-0.3..0.3) * h);
        }
    }
    (pos, grid_faces(k))
}

fn grid_faces(k: usize) -> Vec<[u32; 3]> {
    let mut faces = Vec::new();
    for r in 0..k - 1 {
        for c in 0..k - 1 {
            let i = (r * k + c) as u32;
            let (a, b, d, e) = (i, i + 1, i + k as u32, i + k as u32 + 1);
            faces.push([a, b, e]);
            faces.push([a, e, d]);
        }
    }
    faces
}

fn random_cloud(n: usize, rng: &mut StdRng) -> Vec<f64> {
    (0..n * 3).map(|_| rng.random_range(-1.0..1.0)).collect()
}

fn vals(t: Tensor<2>) -> Vec<f64> {
    t.into_data().try_into_vec_as::<f64>().unwrap()
}

/// Brute-force nearest neighbour in f64: for each row of `a` the index of the closest row
/// of `b`, and the squared distance.
fn brute_nn(a: &[f64], b: &[f64]) -> Vec<(usize, f64)> {
    a.chunks_exact(3)
        .map(|p| {
            b.chunks_exact(3)
                .enumerate()
                .map(|(j, q)| (j, (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>()))
                .min_by(|x, y| x.1.total_cmp(&y.1))
                .unwrap()
        })
        .collect()
}

fn int_tensor<const D: usize>(v: Vec<i64>, shape: [usize; D], dev: &Device) -> Tensor<D, Int> {
    Tensor::from_data(TensorData::new(v, shape), dev)
}

fn nn_tensor(a: &Tensor<2>, b: &Tensor<2>) -> Tensor<2, Int> {
    let nn = brute_nn(&vals(a.clone()), &vals(b.clone()));
    let n = nn.len();
    int_tensor(
        nn.into_iter().map(|(j, _)| j as i64).collect(),
        [1, n],
        &a.device(),
    )
}

/// True when no point of `a` has two candidates of `b` within `gap` of its minimum (the
/// nearest neighbour is locally constant, so the function is smooth at this input).
fn nn_well_separated(a: &[f64], b: &[f64], gap: f64) -> bool {
    a.chunks_exact(3).all(|p| {
        let mut d: Vec<f64> = b
            .chunks_exact(3)
            .map(|q| (0..3).map(|k| (p[k] - q[k]).powi(2)).sum::<f64>())
            .collect();
        d.sort_by(f64::total_cmp);
        d.len() < 2 || d[1] - d[0] > gap
    })
}

fn rand_vec(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

/// The autodiff gradient against Ridders-extrapolated central differences (from a step of
/// 1e-3, a few hundredths of the grid spacing): near-kink inputs — a vertex whose ‖Δx‖ is
/// 0.02 while ∂Δx/∂x is ~30 — are strongly curved there, and a single fixed step (even
/// Richardson's two) leaves ~1e-5 truncation. Relative errors are against
/// `max(|a|, |n|, 1e-6, 1e-4·max|∇f|)`: rounding in `f(x ± h)` is ~1e-16·|f|/h for every
/// coordinate (measured: 3e-10 absolute on a −2.3e-4 component of a gradient whose largest
/// component is O(1), with |f| ~ 100).
fn ridders_check<const D: usize>(
    f: impl Fn(Tensor<D>) -> Tensor<1>,
    x: &Tensor<D>,
) -> Result<(), String> {
    let options = GradCheckOptions {
        eps: 1e-4,
        difference: Difference::RIDDERS,
        rel_floor: 1e-6,
        scale_floor: 1e-4,
        ..GradCheckOptions::default()
    };
    check_gradient(f, x, &options).unwrap().within(TOL)
}

macro_rules! check {
    ($f:expr, $x:expr) => {{
        let r = ridders_check($f, $x);
        prop_assert!(r.is_ok(), "{}", r.unwrap_err());
    }};
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 6,
        // Fixed so CI checks the same inputs every run. With Ridders' differences and the
        // closest-feature guards, ≥ 60 random cases of every test passed (2026-12-15); edit
        // `cases` and `rng_seed` here to repeat that.
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x4843_7261_6674),
        ..ProptestConfig::default()
    })]

    #[test]
    fn normals_areas_and_mass_match_finite_differences(seed in any::<u64>()) {
        let d = dev();
        let (pos, faces) = random_grid(4, seed);
        let (v, f) = (pos.len() / 3, faces.len());
        let fi = FaceIndices::new(v, &faces, &d).unwrap();
        let x = f64_tensor(pos, [v, 3], &d);
        let wf = f64_tensor(rand_vec(f * 3, seed ^ 1), [f, 3], &d);
        let wv = f64_tensor(rand_vec(v * 3, seed ^ 2), [v, 3], &d);
        let wa = f64_tensor(rand_vec(f, seed ^ 3), [f], &d);
        let wm = f64_tensor(rand_vec(v, seed ^ 4), [v], &d);
        check!(|x| (face_normals(&x, &fi, 1e-12) * wf.clone()).sum(), &x);
        check!(|x| (vertex_normals(&x, &fi, 1e-12) * wv.clone()).sum(), &x);
        check!(|x| (face_areas(&x, &fi, 1e-12) * wa.clone()).sum(), &x);
        check!(|x| (mass_matrix_barycentric(&x, &fi, 1e-12) * wm.clone()).sum(), &x);
    }

    #[test]
    fn laplacians_and_smoothing_match_finite_differences(seed in any::<u64>()) {
        let d = dev();
        let (pos, faces) = random_grid(4, seed);
        let v = pos.len() / 3;
        let uni = UniformLaplacian::new(v, &faces, &d).unwrap();
        let cot = CotanLaplacian::new(v, &faces, 1e-12, &d).unwrap();
        let x = f64_tensor(pos.clone(), [v, 3], &d);
        let w = f64_tensor(rand_vec(v * 3, seed ^ 5), [v, 3], &d);
        let offsets = f64_tensor(rand_vec(v * 3, seed ^ 6), [v, 3], &d);
        check!(|x| (uni.apply(&x).unwrap() * w.clone()).sum(), &x);
        check!(|x| (cot.laplace_beltrami(&x, &x).unwrap() * w.clone()).sum(), &x);
        check!(|x| (laplacian_smooth(&x, &uni, 0.5, 3).unwrap() * w.clone()).sum(), &x);
        // Cotangent loss on offsets: gradient w.r.t. the offsets and w.r.t. the positions.
        check!(|o| laplacian_loss_cotan(&x, &o, &cot, Reduction::Mean, 1e-12).unwrap(), &offsets);
        check!(|p| laplacian_loss_cotan(&p, &offsets, &cot, Reduction::Sum, 1e-12).unwrap(), &x);
        check!(|p| laplacian_loss_cotan(&p, &p, &cot, Reduction::Mean, 1e-12).unwrap(), &x);
        check!(|o| laplacian_loss_headcraft(&o, &uni, 1e-12).unwrap(), &offsets);
        check!(|o| laplacian_loss_uniform(&o, &uni, Reduction::Mean, 1e-12).unwrap(), &offsets);
    }

    #[test]
    fn edge_and_normal_consistency_losses_match_finite_differences(seed in any::<u64>()) {
        let d = dev();
        let (pos, faces) = random_grid(4, seed);
        let v = pos.len() / 3;
        let fi = FaceIndices::new(v, &faces, &d).unwrap();
        let edges = MeshEdges::new(v, &faces, &d).unwrap();
        let pairs = FacePairs::new(v, &faces, &d).unwrap();
        let x = f64_tensor(pos, [v, 3], &d);
        let offsets = f64_tensor(rand_vec(v * 3, seed ^ 7), [v, 3], &d);
        let we = f64_tensor(rand_vec(edges.num_edges(), seed ^ 8).iter().map(|a| a.abs()).collect(), [edges.num_edges()], &d);
        check!(|o| edge_loss_headcraft(&o, &fi, Reduction::Mean).unwrap(), &offsets);
        check!(|x| edge_length_loss(&x, &edges, 0.0, None, Reduction::Mean, 1e-12).unwrap(), &x);
        check!(|x| edge_length_loss(&x, &edges, 0.2, Some(we.clone()), Reduction::Sum, 1e-12).unwrap(), &x);
        check!(|x| normal_consistency_loss(&x, &pairs, Reduction::Mean, 1e-12).unwrap(), &x);
    }

    /// Chamfer with the nearest neighbours recomputed by brute force at every evaluation:
    /// the autodiff gradient through fixed indices is the gradient of the true function.
    #[test]
    fn chamfer_matches_finite_differences_of_the_true_function(
        seed in any::<u64>(),
        squared in any::<bool>(),
        direction in prop_oneof![Just(ChamferDirection::Both), Just(ChamferDirection::XToY), Just(ChamferDirection::YToX)],
        weighted in any::<bool>(),
        normals in any::<bool>(),
    ) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let (px, py) = (random_cloud(9, &mut rng), random_cloud(12, &mut rng));
        prop_assume!(nn_well_separated(&px, &py, 1e-3) && nn_well_separated(&py, &px, 1e-3));
        let y = f64_tensor(py, [12, 3], &d);
        let x = f64_tensor(px, [9, 3], &d);
        let nx = f64_tensor(random_cloud(9, &mut rng), [9, 3], &d);
        let ny = f64_tensor(random_cloud(12, &mut rng), [12, 3], &d);
        let wx = f64_tensor((0..9).map(|_| rng.random_range(0.1..2.0)).collect(), [9], &d);
        let options = ChamferOptions { direction, squared, normal_term: normals, ..Default::default() };
        let f = |x: Tensor<2>| {
            let mut cx = ChamferCloud::single(x.clone());
            let mut cy = ChamferCloud::single(y.clone());
            if weighted { cx = cx.with_weights(wx.clone()); }
            if normals {
                // Normals of x move with x (a differentiable function of it) to exercise
                // the cosine term's gradient.
                cx = cx.with_normals(nx.clone() + x.clone().mul_scalar(0.3));
                cy = cy.with_normals(ny.clone());
            }
            let out = chamfer_distance(&cx, &cy, Some(&nn_tensor(&x, &y)), Some(&nn_tensor(&y, &x)), &options).unwrap();
            let l = out.loss.unwrap();
            match out.loss_normals { Some(n) => l + n, None => l }
        };
        check!(f, &x);
    }

    /// Pruning by distance and by normals: away from the thresholds the pruned Chamfer's
    /// gradient is the gradient of the pruned function.
    #[test]
    fn pruned_chamfer_matches_finite_differences(seed in any::<u64>()) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let (px, py) = (random_cloud(10, &mut rng), random_cloud(10, &mut rng));
        prop_assume!(nn_well_separated(&px, &py, 1e-3) && nn_well_separated(&py, &px, 1e-3));
        // Thresholds in the middle of the widest gap of the observed values, so small
        // perturbations do not flip a decision.
        let mut d2: Vec<f64> = brute_nn(&px, &py).into_iter().chain(brute_nn(&py, &px)).map(|(_, v)| v).collect();
        d2.sort_by(f64::total_cmp);
        let (gap_at, _) = d2.windows(2).enumerate().map(|(i, w)| (i, w[1] - w[0])).max_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        let thr = 0.5 * (d2[gap_at] + d2[gap_at + 1]);
        let nx = f64_tensor(random_cloud(10, &mut rng), [10, 3], &d);
        let ny = f64_tensor(random_cloud(10, &mut rng), [10, 3], &d);
        let y = f64_tensor(py, [10, 3], &d);
        let x = f64_tensor(px, [10, 3], &d);
        let options = ChamferOptions::headcraft(thr, 0.6);
        // Normal deviations 1 − |cos| of every pair in both directions, for the kink check.
        let deviations = |xv: &[f64], yv: &[f64]| -> Vec<f64> {
            let (a, b) = (vals(nx.clone()), vals(ny.clone()));
            let cos_dev = |p: &[f64], q: &[f64]| {
                let dot: f64 = (0..3).map(|k| p[k] * q[k]).sum();
                let n = (p.iter().map(|v| v * v).sum::<f64>() * q.iter().map(|v| v * v).sum::<f64>()).sqrt();
                1.0 - (dot / n).abs()
            };
            let fwd = brute_nn(xv, yv).into_iter().enumerate().map(|(i, (j, _))| cos_dev(&a[i * 3..i * 3 + 3], &b[j * 3..j * 3 + 3]));
            let bwd = brute_nn(yv, xv).into_iter().enumerate().map(|(j, (i, _))| cos_dev(&b[j * 3..j * 3 + 3], &a[i * 3..i * 3 + 3]));
            fwd.chain(bwd).collect()
        };
        let dev_of = |x: &Tensor<2>| deviations(&vals(x.clone()), &vals(y.clone()));
        prop_assume!(dev_of(&x).iter().all(|v| (v - 0.6).abs() > 1e-3));
        let f = |x: Tensor<2>| {
            let cx = ChamferCloud::single(x.clone()).with_normals(nx.clone());
            let cy = ChamferCloud::single(y.clone()).with_normals(ny.clone());
            chamfer_distance(&cx, &cy, Some(&nn_tensor(&x, &y)), Some(&nn_tensor(&y, &x)), &options).unwrap().loss.unwrap()
        };
        check!(f, &x);
    }

    /// Batched clouds of different lengths: gradient w.r.t. the padded batch.
    #[test]
    fn batched_chamfer_matches_finite_differences(seed in any::<u64>()) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let (lx, ly) = (vec![7usize, 5], vec![6usize, 8]);
        let px = random_cloud(2 * 7, &mut rng);
        let py = random_cloud(2 * 8, &mut rng);
        let ok = (0..2).all(|b| {
            let a = &px[b * 21..b * 21 + lx[b] * 3];
            let c = &py[b * 24..b * 24 + ly[b] * 3];
            nn_well_separated(a, c, 1e-3) && nn_well_separated(c, a, 1e-3)
        });
        prop_assume!(ok);
        let y = f64_tensor(py.clone(), [2, 8, 3], &d);
        let x = f64_tensor(px, [2, 7, 3], &d);
        let nn = |a: &[f64], an: usize, la: &[usize], c: &[f64], cn: usize, lc: &[usize]| -> Tensor<2, Int> {
            let mut v = vec![0i64; 2 * an];
            for b in 0..2 {
                let r = brute_nn(&a[b * an * 3..(b * an + la[b]) * 3], &c[b * cn * 3..(b * cn + lc[b]) * 3]);
                for (i, (j, _)) in r.into_iter().enumerate() { v[b * an + i] = j as i64; }
            }
            int_tensor(v, [2, an], &d)
        };
        let f = |x: Tensor<3>| {
            let pxv = x.clone().into_data().try_into_vec_as::<f64>().unwrap();
            let cx = ChamferCloud::batch(x.clone(), Some(lx.clone()));
            let cy = ChamferCloud::batch(y.clone(), Some(ly.clone()));
            let nx = nn(&pxv, 7, &lx, &py, 8, &ly);
            let ny = nn(&py, 8, &ly, &pxv, 7, &lx);
            chamfer_distance(&cx, &cy, Some(&nx), Some(&ny), &ChamferOptions::default()).unwrap().loss.unwrap()
        };
        check!(f, &x);
    }

    /// Moving points to a fixed mesh: autodiff through the (constant) closest points equals
    /// finite differences of the true squared distance to the surface.
    #[test]
    fn point_to_fixed_surface_matches_finite_differences(seed in any::<u64>()) {
        let d = dev();
        let (pos, faces) = random_grid(3, seed);
        let mut rng = StdRng::seed_from_u64(seed ^ 9);
        let pts: Vec<f64> = (0..6).flat_map(|_| [rng.random_range(0.0..1.0), rng.random_range(0.0..1.0), rng.random_range(-0.5..0.5)]).collect();
        prop_assume!(closest_feature_stable(&pts, &pos, &faces, true, 1e-3));
        let x = f64_tensor(pts, [6, 3], &d);
        let f = |x: Tensor<2>| {
            let xv = vals(x.clone());
            let closest: Vec<f64> = xv.chunks_exact(3).flat_map(|p| closest_on_mesh(p, &pos, &faces).1).collect();
            let c = f64_tensor(closest, [6, 3], &d);
            point_to_fixed_surface_distance(&x, &c, None, Reduction::Sum).unwrap()
        };
        check!(f, &x);
    }

    /// Fixed samples to a moving mesh through closest face + barycentrics (recomputed at
    /// every evaluation): gradient w.r.t. the vertices.
    #[test]
    fn samples_to_moving_surface_matches_finite_differences(seed in any::<u64>()) {
        let d = dev();
        let (pos, faces) = random_grid(3, seed);
        let v = pos.len() / 3;
        let fi = FaceIndices::new(v, &faces, &d).unwrap();
        let mut rng = StdRng::seed_from_u64(seed ^ 10);
        let samples: Vec<f64> = (0..8).flat_map(|_| [rng.random_range(0.05..0.95), rng.random_range(0.05..0.95), rng.random_range(-0.5..0.5)]).collect();
        let s = f64_tensor(samples.clone(), [8, 3], &d);
        let x = f64_tensor(pos, [v, 3], &d);
        // Skip inputs where a sample is nearly equidistant to two faces (a kink).
        let f = |x: Tensor<2>| {
            let xv = vals(x.clone());
            let (ids, bary): (Vec<i64>, Vec<[f64; 3]>) = samples.chunks_exact(3).map(|p| {
                let (fid, _, b) = closest_on_mesh(p, &xv, &faces);
                (fid as i64, b)
            }).unzip();
            let ids = int_tensor(ids, [8], &d);
            let bary = f64_tensor(bary.concat(), [8, 3], &d);
            samples_to_moving_surface_distance(&s, &x, &fi, &ids, &bary, None, Reduction::Mean).unwrap()
        };
        prop_assume!(samples.chunks_exact(3).all(|p| closest_gap(p, &vals(x.clone()), &faces) > 1e-4));
        prop_assume!(closest_feature_stable(&samples, &vals(x.clone()), &faces, false, 1e-3));
        check!(f, &x);
    }

    /// The Geman–McClure kernel of squared point-to-point distances, weighted and not,
    /// w.r.t. the points; and its value is bounded by c² and equals d² to first order.
    #[test]
    fn geman_mcclure_matches_finite_differences(seed in any::<u64>(), scale in 0.05f64..2.0) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let (a, b) = (random_cloud(10, &mut rng), random_cloud(10, &mut rng));
        let target = f64_tensor(b, [10, 3], &d);
        let w = f64_tensor((0..10).map(|_| rng.random_range(0.0..2.0)).collect(), [10], &d);
        let x = f64_tensor(a, [10, 3], &d);
        let d2 = |x: Tensor<2>| (x - target.clone()).powi_scalar(2).sum_dim(1).reshape([10]);
        check!(|x| geman_mcclure(d2(x), scale, None, Reduction::Mean).unwrap(), &x);
        check!(|x| geman_mcclure(d2(x), scale, Some(w.clone()), Reduction::Sum).unwrap(), &x);
        let rho = vals(geman_mcclure(d2(x.clone()), scale, None, Reduction::None).unwrap().reshape([10, 1]));
        let raw = vals(d2(x).reshape([10, 1]));
        for (r, q) in rho.iter().zip(&raw) {
            prop_assert!(*r <= scale * scale && *r <= *q + 1e-12);
        }
    }

    /// Masked points get exactly zero gradient from their direction (f64 for exactness).
    #[test]
    fn masked_chamfer_points_get_zero_gradient(seed in any::<u64>()) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let (px, py) = (random_cloud(8, &mut rng), random_cloud(8, &mut rng));
        let y = f64_tensor(py, [8, 3], &d);
        let x = f64_tensor(px, [8, 3], &d).require_grad();
        let mask_v: Vec<bool> = (0..8).map(|i| i % 3 != 0).collect();
        let mask = Tensor::<1, Bool>::from_data(TensorData::new(mask_v.clone(), [8]), &d);
        let cx = ChamferCloud::single(x.clone()).with_mask(mask);
        let cy = ChamferCloud::single(y.clone());
        let options = ChamferOptions { direction: ChamferDirection::XToY, ..Default::default() };
        let loss = chamfer_distance(&cx, &cy, Some(&nn_tensor(&x, &y)), None, &options).unwrap().loss.unwrap();
        let g = vals(x.grad(&loss.backward()).unwrap());
        for (i, &m) in mask_v.iter().enumerate() {
            let gi = &g[i * 3..i * 3 + 3];
            if m { prop_assert!(gi.iter().any(|v| *v != 0.0)); } else { prop_assert!(gi.iter().all(|v| *v == 0.0), "{gi:?}"); }
        }
    }
}

/// Closest point of `p` on triangle `(a, b, c)` in f64 (Ericson, Real-Time Collision
/// Detection §5.1.5): `(point, barycentrics)`.
fn closest_on_triangle(p: [f64; 3], a: [f64; 3], b: [f64; 3], c: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let sub = |u: [f64; 3], v: [f64; 3]| [u[0] - v[0], u[1] - v[1], u[2] - v[2]];
    let dot = |u: [f64; 3], v: [f64; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let at = |w: [f64; 3]| [0, 1, 2].map(|k| w[0] * a[k] + w[1] * b[k] + w[2] * c[k]);
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        let w = [1.0 - v, v, 0.0];
        return (at(w), w);
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w_ = d2 / (d2 - d6);
        let w = [1.0 - w_, 0.0, w_];
        return (at(w), w);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w_ = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        let w = [0.0, 1.0 - w_, w_];
        return (at(w), w);
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w_) = (vb * denom, vc * denom);
    let w = [1.0 - v - w_, v, w_];
    (at(w), w)
}

fn tri(pos: &[f64], f: [u32; 3]) -> [[f64; 3]; 3] {
    f.map(|i| {
        [
            pos[i as usize * 3],
            pos[i as usize * 3 + 1],
            pos[i as usize * 3 + 2],
        ]
    })
}

fn dist2(a: [f64; 3], b: &[f64]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum()
}

/// Brute-force closest face of `p` on a mesh: `(face, point, barycentrics)`.
fn closest_on_mesh(p: &[f64], pos: &[f64], faces: &[[u32; 3]]) -> (usize, [f64; 3], [f64; 3]) {
    let q = [p[0], p[1], p[2]];
    faces
        .iter()
        .enumerate()
        .map(|(fi, &f)| {
            let [a, b, c] = tri(pos, f);
            let (pt, w) = closest_on_triangle(q, a, b, c);
            (fi, pt, w)
        })
        .min_by(|x, y| dist2(x.1, p).total_cmp(&dist2(y.1, p)))
        .unwrap()
}

/// Gap between the closest and second-closest face distances (0 when the closest point
/// is on a shared edge or vertex, where the face choice is ambiguous but harmless; those
/// inputs are skipped only when the distances differ by less than the gap and the faces'
/// closest points differ).
fn closest_gap(p: &[f64], pos: &[f64], faces: &[[u32; 3]]) -> f64 {
    let mut d: Vec<([f64; 3], f64)> = faces
        .iter()
        .map(|&f| {
            let [a, b, c] = tri(pos, f);
            let (pt, _) = closest_on_triangle([p[0], p[1], p[2]], a, b, c);
            (pt, dist2(pt, p))
        })
        .collect();
    d.sort_by(|x, y| x.1.total_cmp(&y.1));
    // Ties where both faces give the same closest point (a shared edge/vertex) are fine.
    d.iter()
        .skip(1)
        .find(|(pt, _)| dist2(*pt, &d[0].0) > 1e-16)
        .map_or(f64::INFINITY, |(_, v)| v - d[0].1)
}

/// The closest feature of the mesh to `p`: the vertices with nonzero barycentric weight at
/// the closest point (a face, an edge or a vertex), sorted — the same feature whichever of
/// the faces sharing it was reported.
fn closest_feature(p: &[f64], pos: &[f64], faces: &[[u32; 3]]) -> Vec<u32> {
    let (fi, _, w) = closest_on_mesh(p, pos, faces);
    let mut v: Vec<u32> = (0..3)
        .filter(|&k| w[k] > 0.0)
        .map(|k| faces[fi][k])
        .collect();
    v.sort_unstable();
    v
}

/// True when the closest feature of every query in `queries` is unchanged by moving any
/// single coordinate of `moved` by ±`delta` (`moved` is the query array itself or the
/// mesh positions). The squared distance is smooth (a polynomial in the coordinates, over
/// a rational barycentric map) while the feature is fixed, so the finite-difference steps,
/// all below `delta`, never straddle a region boundary, where it is only C¹.
fn closest_feature_stable(
    queries: &[f64],
    pos: &[f64],
    faces: &[[u32; 3]],
    move_queries: bool,
    delta: f64,
) -> bool {
    let base: Vec<Vec<u32>> = queries
        .chunks_exact(3)
        .map(|p| closest_feature(p, pos, faces))
        .collect();
    let n = if move_queries {
        queries.len()
    } else {
        pos.len()
    };
    (0..n).all(|i| {
        [delta, -delta].iter().all(|&s| {
            let (mut q, mut x) = (queries.to_vec(), pos.to_vec());
            if move_queries {
                q[i] += s
            } else {
                x[i] += s
            }
            q.chunks_exact(3)
                .zip(&base)
                .all(|(p, b)| closest_feature(p, &x, faces) == *b)
        })
    })
}
