//! f32 properties of the losses and operators: known answers on constructed meshes,
//! invariances, agreement with the CPU-side geometry, pruning monotonicity.

use burn::tensor::{Bool, Device, Int, Tensor, TensorData};
use glam::Vec3;
use hc_geom::TriMesh;
use hc_geom::backend::cpu_autodiff;
use hc_geom::diff::{
    CotanLaplacian, FaceIndices, UniformLaplacian, face_normals, laplacian_smooth,
    mass_matrix_barycentric, vertex_normals,
};
use hc_geom::loss::{
    ChamferCloud, ChamferDirection, ChamferOptions, FacePairs, MeshEdges, Reduction,
    chamfer_distance, edge_length_loss, edge_loss_headcraft, laplacian_loss_cotan,
    laplacian_loss_headcraft, laplacian_loss_uniform, normal_consistency_loss,
    samples_to_moving_surface_distance,
};
use hc_geom::tensor::{points_to_tensor, tensor_to_f32, tensor_to_points};
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn dev() -> Device {
    cpu_autodiff()
}

fn t2(points: &[Vec3], d: &Device) -> Tensor<2> {
    points_to_tensor(points, d, burn::tensor::DType::F32)
}

fn scalar(t: Tensor<1>) -> f32 {
    tensor_to_f32(t).unwrap()[0]
}

fn cloud(n: usize, rng: &mut StdRng) -> Vec<Vec3> {
    (0..n)
        .map(|_| {
            Vec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
        })
        .collect()
}

fn brute_nn(a: &[Vec3], b: &[Vec3]) -> Vec<i64> {
    a.iter()
        .map(|p| {
            b.iter()
                .enumerate()
                .min_by(|x, y| {
                    p.distance_squared(*x.1)
                        .total_cmp(&p.distance_squared(*y.1))
                })
                .unwrap()
                .0 as i64
        })
        .collect()
}

fn nn(a: &[Vec3], b: &[Vec3], d: &Device) -> Tensor<2, Int> {
    let v = brute_nn(a, b);
    let n = v.len();
    Tensor::from_data(TensorData::new(v, [1, n]), d)
}

fn chamfer(a: &[Vec3], b: &[Vec3], o: &ChamferOptions, d: &Device) -> f32 {
    let out = chamfer_distance(
        &ChamferCloud::single(t2(a, d)),
        &ChamferCloud::single(t2(b, d)),
        Some(&nn(a, b, d)),
        Some(&nn(b, a, d)),
        o,
    )
    .unwrap();
    scalar(out.loss.unwrap())
}

/// A `k × k` grid over the unit square, z = `height(x, y)`, optionally jittered in xy.
fn grid(k: usize, jitter: f32, seed: u64, height: impl Fn(f32, f32) -> f32) -> TriMesh {
    let mut rng = StdRng::seed_from_u64(seed);
    let h = 1.0 / (k - 1) as f32;
    let mut pos = Vec::new();
    for r in 0..k {
        for c in 0..k {
            let interior = r > 0 && c > 0 && r < k - 1 && c < k - 1;
            let j = if interior { jitter } else { 0.0 };
            let x = c as f32 * h + rng.random_range(-j..=j) * h;
            let y = r as f32 * h + rng.random_range(-j..=j) * h;
            pos.push(Vec3::new(x, y, height(x, y)));
        }
    }
    let mut faces = Vec::new();
    for r in 0..k - 1 {
        for c in 0..k - 1 {
            let i = (r * k + c) as u32;
            let (a, b, dd, e) = (i, i + 1, i + k as u32, i + k as u32 + 1);
            faces.push([a, b, e]);
            faces.push([a, e, dd]);
        }
    }
    TriMesh::new(pos, faces, None).unwrap()
}

fn interior_vertices(k: usize) -> Vec<usize> {
    (0..k * k)
        .filter(|&i| {
            let (r, c) = (i / k, i % k);
            r > 0 && c > 0 && r < k - 1 && c < k - 1
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn chamfer_is_zero_on_identical_sets_and_symmetric(seed in any::<u64>(), squared in any::<bool>()) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let (a, b) = (cloud(40, &mut rng), cloud(25, &mut rng));
        let o = ChamferOptions { squared, ..Default::default() };
        prop_assert!(chamfer(&a, &a, &o, &d).abs() < 1e-6);
        let (ab, ba) = (chamfer(&a, &b, &o, &d), chamfer(&b, &a, &o, &d));
        prop_assert!(ab > 0.0);
        prop_assert!((ab - ba).abs() <= 1e-5 * ab, "{ab} vs {ba}");
        // One direction each adds up to both.
        let xy = chamfer(&a, &b, &ChamferOptions { direction: ChamferDirection::XToY, ..o.clone() }, &d);
        let yx = chamfer(&a, &b, &ChamferOptions { direction: ChamferDirection::YToX, ..o.clone() }, &d);
        prop_assert!((xy + yx - ab).abs() <= 1e-5 * ab);
    }

    #[test]
    fn chamfer_is_translation_invariant_and_matches_brute_force(seed in any::<u64>()) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let (a, b) = (cloud(30, &mut rng), cloud(35, &mut rng));
        let t = Vec3::new(0.7, -2.0, 1.3);
        let o = ChamferOptions::default();
        let base = chamfer(&a, &b, &o, &d);
        let moved: (Vec<Vec3>, Vec<Vec3>) = (a.iter().map(|p| *p + t).collect(), b.iter().map(|p| *p + t).collect());
        prop_assert!((chamfer(&moved.0, &moved.1, &o, &d) - base).abs() <= 1e-4 * base);
        let mean_nn = |p: &[Vec3], q: &[Vec3]| p.iter().map(|x| q.iter().map(|y| x.distance_squared(*y)).fold(f32::INFINITY, f32::min)).sum::<f32>() / p.len() as f32;
        let expect = mean_nn(&a, &b) + mean_nn(&b, &a);
        prop_assert!((base - expect).abs() <= 1e-5 * expect, "{base} vs {expect}");
    }

    /// Pruning only removes non-negative terms, so with `Sum` it never increases the loss.
    #[test]
    fn pruning_never_increases_the_summed_loss(seed in any::<u64>(), thr in 0.01f64..2.0, nthr in 0.05f64..1.0) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let (a, b) = (cloud(30, &mut rng), cloud(30, &mut rng));
        let (na, nb) = (cloud(30, &mut rng), cloud(30, &mut rng));
        let run = |o: &ChamferOptions| {
            let cx = ChamferCloud::single(t2(&a, &d)).with_normals(t2(&na, &d));
            let cy = ChamferCloud::single(t2(&b, &d)).with_normals(t2(&nb, &d));
            scalar(chamfer_distance(&cx, &cy, Some(&nn(&a, &b, &d)), Some(&nn(&b, &a, &d)), o).unwrap().loss.unwrap())
        };
        let sum = ChamferOptions { reduction: Reduction::Sum, ..Default::default() };
        let full = run(&sum);
        let by_dist = run(&ChamferOptions { max_dist2: Some(thr), ..sum.clone() });
        let by_both = run(&ChamferOptions { max_dist2: Some(thr), max_normal_deviation: Some(nthr), ..sum.clone() });
        prop_assert!(by_dist <= full * (1.0 + 1e-6));
        prop_assert!(by_both <= by_dist * (1.0 + 1e-6) + 1e-12);
    }

    /// A batch of clouds with different lengths equals the mean of the clouds computed one
    /// at a time (padding ignored).
    #[test]
    fn batched_chamfer_equals_the_mean_of_single_clouds(seed in any::<u64>()) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let (lx, ly) = ([12usize, 7], [9usize, 15]);
        let xs: Vec<Vec<Vec3>> = lx.iter().map(|&n| cloud(n, &mut rng)).collect();
        let ys: Vec<Vec<Vec3>> = ly.iter().map(|&n| cloud(n, &mut rng)).collect();
        let pad = |cs: &[Vec<Vec3>], n: usize| -> Tensor<3> {
            let flat: Vec<Vec3> = cs.iter().flat_map(|c| c.iter().copied().chain(std::iter::repeat_n(Vec3::splat(9.0), n - c.len()))).collect();
            t2(&flat, &d).reshape([cs.len(), n, 3])
        };
        let padded_nn = |a: &[Vec<Vec3>], an: usize, b: &[Vec<Vec3>]| -> Tensor<2, Int> {
            let v: Vec<i64> = a.iter().zip(b).flat_map(|(p, q)| { let mut r = brute_nn(p, q); r.resize(an, 0); r }).collect();
            Tensor::from_data(TensorData::new(v, [a.len(), an]), &d)
        };
        let cx = ChamferCloud::batch(pad(&xs, 12), Some(lx.to_vec()));
        let cy = ChamferCloud::batch(pad(&ys, 15), Some(ly.to_vec()));
        let o = ChamferOptions::default();
        let batched = scalar(chamfer_distance(&cx, &cy, Some(&padded_nn(&xs, 12, &ys)), Some(&padded_nn(&ys, 15, &xs)), &o).unwrap().loss.unwrap());
        let single = (chamfer(&xs[0], &ys[0], &o, &d) + chamfer(&xs[1], &ys[1], &o, &d)) / 2.0;
        prop_assert!((batched - single).abs() <= 1e-5 * single, "{batched} vs {single}");
    }

    /// The cotangent Laplacian has linear precision: on a planar jittered grid it maps any
    /// linear field to zero at every interior vertex (the uniform one does not).
    #[test]
    fn cotan_laplacian_of_a_linear_field_is_zero_in_the_interior(seed in any::<u64>()) {
        let d = dev();
        let k = 6;
        let m = grid(k, 0.3, seed, |x, y| 0.4 * x - 0.7 * y);
        let lap = CotanLaplacian::new(m.num_vertices(), m.faces(), 1e-12, &d).unwrap();
        let x = t2(m.positions(), &d);
        let field: Vec<Vec3> = m.positions().iter().map(|p| Vec3::new(2.0 * p.x - p.y + 0.3, p.z, -p.x + 4.0 * p.y)).collect();
        let lf = tensor_to_points(lap.laplace_beltrami(&x, &t2(&field, &d)).unwrap()).unwrap();
        let lx = tensor_to_points(lap.laplace_beltrami(&x, &x).unwrap()).unwrap();
        for i in interior_vertices(k) {
            prop_assert!(lf[i].length() < 2e-3, "vertex {i}: {:?}", lf[i]);
            prop_assert!(lx[i].length() < 2e-3, "vertex {i}: {:?}", lx[i]);
        }
    }
}

#[test]
fn uniform_laplacian_of_a_linear_field_is_zero_in_the_interior_of_a_regular_grid() {
    let d = dev();
    let k = 5;
    let m = grid(k, 0.0, 0, |x, y| 0.5 * x + 0.25 * y);
    let lap = UniformLaplacian::new(m.num_vertices(), m.faces(), &d).unwrap();
    let out = tensor_to_points(lap.apply(&t2(m.positions(), &d)).unwrap()).unwrap();
    for i in interior_vertices(k) {
        assert!(out[i].length() < 1e-6, "vertex {i}: {:?}", out[i]);
    }
    // Boundary vertices of a regular grid are pulled inwards: nonzero.
    assert!(out[0].length() > 1e-2);
}

#[test]
fn uniform_laplacian_known_answer_and_isolated_vertex() {
    let d = dev();
    // A fan of 4 triangles around vertex 0 at the origin, plus an isolated vertex 5.
    let pos = vec![
        Vec3::ZERO,
        Vec3::X,
        Vec3::Y,
        -Vec3::X,
        -Vec3::Y * 3.0,
        Vec3::splat(7.0),
    ];
    let faces = [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]];
    let lap = UniformLaplacian::new(6, &faces, &d).unwrap();
    assert_eq!(lap.degrees(), &[4, 3, 3, 3, 3, 0]);
    let out = tensor_to_points(lap.apply(&t2(&pos, &d)).unwrap()).unwrap();
    assert!(
        (out[0] - Vec3::new(0.0, -0.5, 0.0)).length() < 1e-6,
        "{:?}",
        out[0]
    );
    // vertex 1: neighbours 0, 2, 4 → mean (0, -2/3, 0) − (1, 0, 0)
    assert!(
        (out[1] - Vec3::new(-1.0, -2.0 / 3.0, 0.0)).length() < 1e-6,
        "{:?}",
        out[1]
    );
    assert_eq!(out[5], Vec3::ZERO);
    // HeadCraft's reduction: ‖L D‖_F / V; PyTorch3D's: mean of per-vertex norms.
    let x = t2(&pos, &d);
    let hc = scalar(laplacian_loss_headcraft(&x, &lap, 0.0).unwrap());
    let fro: f32 = out.iter().map(|v| v.length_squared()).sum::<f32>().sqrt() / 6.0;
    assert!((hc - fro).abs() < 1e-6);
    let p3d = scalar(laplacian_loss_uniform(&x, &lap, Reduction::Mean, 0.0).unwrap());
    let mean: f32 = out.iter().map(|v| v.length()).sum::<f32>() / 6.0;
    assert!((p3d - mean).abs() < 1e-6);
    assert!(UniformLaplacian::new(3, &faces, &d).is_err());
}

#[test]
fn laplacian_losses_vanish_on_constant_offsets_and_are_translation_invariant_on_positions() {
    let d = dev();
    let m = grid(5, 0.2, 3, |x, y| (3.0 * x).sin() * 0.2 + y * y * 0.1);
    let v = m.num_vertices();
    let uni = UniformLaplacian::new(v, m.faces(), &d).unwrap();
    let cot = CotanLaplacian::new(v, m.faces(), 1e-12, &d).unwrap();
    let x = t2(m.positions(), &d);
    let constant = t2(&vec![Vec3::new(0.3, -0.2, 0.5); v], &d);
    assert!(scalar(laplacian_loss_headcraft(&constant, &uni, 0.0).unwrap()) < 1e-6);
    assert!(
        scalar(laplacian_loss_cotan(&x, &constant, &cot, Reduction::Mean, 0.0).unwrap()) < 1e-4
    );
    let shifted = x.clone().add_scalar(2.5);
    let a = scalar(laplacian_loss_cotan(&x, &x, &cot, Reduction::Mean, 0.0).unwrap());
    let b = scalar(laplacian_loss_cotan(&shifted, &shifted, &cot, Reduction::Mean, 0.0).unwrap());
    assert!(a > 0.0 && (a - b).abs() < 1e-3 * a, "{a} vs {b}");
}

#[test]
fn cotan_laplacian_of_a_sphere_points_inwards_with_twice_the_mean_curvature() {
    let d = dev();
    // A UV sphere of radius 2: Δx = −2H n with H = 1/r, so ‖Δx‖ ≈ 2/r = 1 away from the poles.
    let (nu, nv, r) = (48usize, 24usize, 2.0f32);
    let mut pos = vec![Vec3::new(0.0, 0.0, r)];
    for i in 1..nv {
        let th = std::f32::consts::PI * i as f32 / nv as f32;
        for j in 0..nu {
            let ph = std::f32::consts::TAU * j as f32 / nu as f32;
            pos.push(r * Vec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
        }
    }
    pos.push(Vec3::new(0.0, 0.0, -r));
    let last = pos.len() as u32 - 1;
    let ring = |i: usize, j: usize| (1 + (i - 1) * nu + j % nu) as u32;
    let mut faces = Vec::new();
    for j in 0..nu {
        faces.push([0, ring(1, j), ring(1, j + 1)]);
        faces.push([last, ring(nv - 1, j + 1), ring(nv - 1, j)]);
    }
    for i in 1..nv - 1 {
        for j in 0..nu {
            faces.push([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)]);
            faces.push([ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)]);
        }
    }
    let lap = CotanLaplacian::new(pos.len(), &faces, 1e-12, &d).unwrap();
    let x = t2(&pos, &d);
    let out = tensor_to_points(lap.laplace_beltrami(&x, &x).unwrap()).unwrap();
    let mass = tensor_to_f32(lap.mass(&x).unwrap()).unwrap();
    let total: f32 = mass.iter().sum();
    assert!(
        (total - 4.0 * std::f32::consts::PI * r * r).abs() < 0.02 * total,
        "{total}"
    );
    for (i, p) in pos.iter().enumerate().skip(nu * 4).take(nu * 10) {
        let n = *p / r;
        assert!(out[i].dot(n) < 0.0, "vertex {i} not inwards");
        assert!(
            (out[i].length() - 2.0 / r).abs() < 0.05,
            "vertex {i}: {}",
            out[i].length()
        );
    }
    // Normal consistency on a smooth closed surface is small but positive; normals point out.
    let pairs = FacePairs::new(pos.len(), &faces, &d).unwrap();
    assert_eq!(pairs.num_pairs(), faces.len() * 3 / 2);
    let nc = scalar(normal_consistency_loss(&x, &pairs, Reduction::Mean, 0.0).unwrap());
    assert!(nc > 0.0 && nc < 0.02, "{nc}");
    let fi = FaceIndices::new(pos.len(), &faces, &d).unwrap();
    let vn = tensor_to_points(vertex_normals(&x, &fi, 0.0)).unwrap();
    assert!(vn.iter().zip(&pos).all(|(n, p)| n.dot(*p / r) > 0.99));
}

#[test]
fn normals_and_mass_match_the_cpu_geometry() {
    let d = dev();
    let m = grid(6, 0.3, 11, |x, y| {
        (2.0 * x).sin() * 0.3 + (3.0 * y).cos() * 0.2
    });
    let fi = FaceIndices::new(m.num_vertices(), m.faces(), &d).unwrap();
    let x = t2(m.positions(), &d);
    let fn_gpu = tensor_to_points(face_normals(&x, &fi, 0.0)).unwrap();
    let vn_gpu = tensor_to_points(vertex_normals(&x, &fi, 0.0)).unwrap();
    for (a, b) in fn_gpu.iter().zip(hc_geom::mesh::face_normals(&m)) {
        assert!((*a - b).length() < 1e-5);
    }
    for (a, b) in vn_gpu.iter().zip(hc_geom::mesh::per_vertex_normals(&m)) {
        assert!((*a - b).length() < 1e-5);
    }
    let mass = tensor_to_f32(mass_matrix_barycentric(&x, &fi, 0.0)).unwrap();
    let area: f32 = hc_geom::mesh::face_areas(&m).iter().sum();
    assert!((mass.iter().sum::<f32>() - area).abs() < 1e-5 * area);
}

#[test]
fn edge_losses_known_answers() {
    let d = dev();
    // Two triangles sharing edge 1–2 (a unit square split on its diagonal).
    let pos = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::new(1.0, 1.0, 0.0)];
    let faces = [[0, 1, 2], [1, 3, 2]];
    let fi = FaceIndices::new(4, &faces, &d).unwrap();
    let x = t2(&pos, &d);
    // Face 0: 1 + 2 + 1 = 4; face 1: 1 + 1 + 2 = 4 → mean 4.
    assert!((scalar(edge_loss_headcraft(&x, &fi, Reduction::Mean).unwrap()) - 4.0).abs() < 1e-6);
    // Constant offsets (a translation) cost nothing.
    let c = t2(&[Vec3::splat(0.3); 4], &d);
    assert_eq!(
        scalar(edge_loss_headcraft(&c, &fi, Reduction::Sum).unwrap()),
        0.0
    );
    let edges = MeshEdges::new(4, &faces, &d).unwrap();
    assert_eq!(edges.num_edges(), 5);
    // Squared lengths 1, 1, 2, 1, 1 → mean 6/5; deviation from length 1: only the diagonal.
    assert!(
        (scalar(edge_length_loss(&x, &edges, 0.0, None, Reduction::Mean, 0.0).unwrap()) - 1.2)
            .abs()
            < 1e-6
    );
    let dev1 = scalar(edge_length_loss(&x, &edges, 1.0, None, Reduction::Sum, 0.0).unwrap());
    assert!((dev1 - (2f32.sqrt() - 1.0).powi(2)).abs() < 1e-6);
    assert!(edge_length_loss(&x, &edges, -1.0, None, Reduction::Sum, 0.0).is_err());
}

#[test]
fn normal_consistency_known_answer_for_a_right_angle_fold() {
    let d = dev();
    // Two faces sharing edge 0–1, one in the xy-plane, one in the xz-plane: cos = 0.
    let pos = vec![Vec3::ZERO, Vec3::X, Vec3::Y, Vec3::Z];
    let faces = [[0, 1, 2], [1, 0, 3]];
    let pairs = FacePairs::new(4, &faces, &d).unwrap();
    let l = scalar(normal_consistency_loss(&t2(&pos, &d), &pairs, Reduction::Mean, 0.0).unwrap());
    assert!((l - 1.0).abs() < 1e-6, "{l}");
    // Flat: zero.
    let flat = vec![Vec3::ZERO, Vec3::X, Vec3::Y, -Vec3::Y];
    let l = scalar(normal_consistency_loss(&t2(&flat, &d), &pairs, Reduction::Mean, 0.0).unwrap());
    assert!(l.abs() < 1e-6, "{l}");
}

#[test]
fn smoothing_with_unit_step_moves_vertices_to_neighbour_centroids() {
    let d = dev();
    let m = grid(5, 0.2, 5, |x, y| 0.3 * x + 0.1 * y);
    let lap = UniformLaplacian::new(m.num_vertices(), m.faces(), &d).unwrap();
    let x = t2(m.positions(), &d);
    let s = tensor_to_points(laplacian_smooth(&x, &lap, 1.0, 1).unwrap()).unwrap();
    let rings = hc_geom::mesh::vertex_one_rings(m.num_vertices(), m.faces());
    for (i, ring) in rings.iter().enumerate() {
        let c = ring
            .iter()
            .map(|&j| m.positions()[j as usize])
            .sum::<Vec3>()
            / ring.len() as f32;
        assert!((s[i] - c).length() < 1e-5);
        // A planar mesh stays in its plane.
        assert!((s[i].z - (0.3 * s[i].x + 0.1 * s[i].y)).abs() < 1e-5);
    }
    assert!(laplacian_smooth(&x, &lap, 0.0, 1).is_err());
}

#[test]
fn samples_on_the_moving_surface_have_zero_distance_and_masked_weights_drop_terms() {
    let d = dev();
    let m = grid(4, 0.1, 2, |x, y| x * y);
    let fi = FaceIndices::new(m.num_vertices(), m.faces(), &d).unwrap();
    // Samples at known barycentrics of known faces lie on the surface.
    let (ids, bary): (Vec<i64>, Vec<[f32; 3]>) = (0..m.num_faces())
        .map(|f| (f as i64, [0.2, 0.3, 0.5]))
        .unzip();
    let samples: Vec<Vec3> = m
        .faces()
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| m.positions()[i as usize]);
            0.2 * a + 0.3 * b + 0.5 * c
        })
        .collect();
    let n = samples.len();
    let s = t2(&samples, &d);
    let ids_t = Tensor::<1, Int>::from_data(TensorData::new(ids, [n]), &d);
    let bary_t = Tensor::<2>::from_data(TensorData::new(bary.concat(), [n, 3]), &d);
    let x = t2(m.positions(), &d);
    let per = tensor_to_f32(
        samples_to_moving_surface_distance(&s, &x, &fi, &ids_t, &bary_t, None, Reduction::None)
            .unwrap(),
    )
    .unwrap();
    assert!(per.iter().all(|v| v.abs() < 1e-10));
    // Lift the samples by 0.1 along z: the distance is 0.01 each.
    let up = s.add(Tensor::<2>::from_data(
        TensorData::new([0.0f32, 0.0, 0.1].repeat(n), [n, 3]),
        &d,
    ));
    let mean = scalar(
        samples_to_moving_surface_distance(&up, &x, &fi, &ids_t, &bary_t, None, Reduction::Mean)
            .unwrap(),
    );
    assert!((mean - 0.01).abs() < 1e-6);
}

#[test]
fn chamfer_masks_pruning_and_errors() {
    let d = dev();
    let a = vec![Vec3::ZERO, Vec3::X, Vec3::new(10.0, 0.0, 0.0)];
    let b = vec![Vec3::new(0.0, 0.1, 0.0), Vec3::new(1.0, 0.2, 0.0)];
    // Pruning the far outlier (squared distance 81.04) leaves the mean over kept pairs.
    let o = ChamferOptions {
        direction: ChamferDirection::XToY,
        max_dist2: Some(1.0),
        ..Default::default()
    };
    let l = chamfer(&a, &b, &o, &d);
    assert!((l - (0.01 + 0.04) / 2.0).abs() < 1e-6, "{l}");
    // A mask removing the outlier gives the same.
    let mask = Tensor::<1, Bool>::from_data(TensorData::new(vec![true, true, false], [3]), &d);
    let cx = ChamferCloud::single(t2(&a, &d)).with_mask(mask);
    let o2 = ChamferOptions {
        direction: ChamferDirection::XToY,
        ..Default::default()
    };
    let out = chamfer_distance(
        &cx,
        &ChamferCloud::single(t2(&b, &d)),
        Some(&nn(&a, &b, &d)),
        None,
        &o2,
    )
    .unwrap();
    assert!((scalar(out.loss.unwrap()) - l).abs() < 1e-6);
    // Reduction::None exposes per-point terms and weights.
    let none = ChamferOptions {
        reduction: Reduction::None,
        ..o2.clone()
    };
    let out = chamfer_distance(
        &ChamferCloud::single(t2(&a, &d)),
        &ChamferCloud::single(t2(&b, &d)),
        Some(&nn(&a, &b, &d)),
        None,
        &none,
    )
    .unwrap();
    assert!(out.loss.is_none() && out.y_to_x.is_none());
    let side = out.x_to_y.unwrap();
    let per = tensor_to_f32(side.distance).unwrap();
    assert!((per[2] - 81.04).abs() < 1e-3, "{per:?}");
    // Errors: out-of-range indices, missing indices, normals required.
    let bad = Tensor::<2, Int>::from_data(TensorData::new(vec![0i64, 1, 2], [1, 3]), &d);
    assert!(
        chamfer_distance(
            &ChamferCloud::single(t2(&a, &d)),
            &ChamferCloud::single(t2(&b, &d)),
            Some(&bad),
            None,
            &o2
        )
        .is_err()
    );
    assert!(
        chamfer_distance(
            &ChamferCloud::single(t2(&a, &d)),
            &ChamferCloud::single(t2(&b, &d)),
            None,
            None,
            &o2
        )
        .is_err()
    );
    let needs_normals = ChamferOptions {
        normal_term: true,
        ..o2
    };
    assert!(
        chamfer_distance(
            &ChamferCloud::single(t2(&a, &d)),
            &ChamferCloud::single(t2(&b, &d)),
            Some(&nn(&a, &b, &d)),
            None,
            &needs_normals
        )
        .is_err()
    );
}

/// Real FLAME topology: the operators run on the template and keep their invariants.
#[test]
fn flame_template_operators() {
    let Some(dir) = hc_geom::testdata::flame_dir_or_skip(
        env!("CARGO_MANIFEST_DIR"),
        "flame_template_operators",
    ) else {
        return;
    };
    let flame = hc_geom::io::read_obj(dir.join("flame_uv_mod.obj")).unwrap();
    let pos: Vec<Vec3> = flame.positions().to_vec();
    let faces: Vec<[u32; 3]> = flame.faces().to_vec();
    assert_eq!(pos.len(), 5023);
    let d = dev();
    let v = pos.len();
    let uni = UniformLaplacian::new(v, &faces, &d).unwrap();
    let fi = FaceIndices::new(v, &faces, &d).unwrap();
    let x = t2(&pos, &d);
    // Translation offsets cost nothing in the edge and Laplacian terms; random ones do.
    let c = t2(&vec![Vec3::new(1e-3, -2e-3, 5e-4); v], &d);
    assert!(scalar(edge_loss_headcraft(&c, &fi, Reduction::Mean).unwrap()) < 1e-12);
    assert!(scalar(laplacian_loss_headcraft(&c, &uni, 0.0).unwrap()) < 1e-7);
    let vn = tensor_to_points(vertex_normals(&x, &fi, 0.0)).unwrap();
    for (a, b) in vn.iter().zip(hc_geom::mesh::per_vertex_normals(
        &TriMesh::new(pos.clone(), faces.clone(), None).unwrap(),
    )) {
        assert!((*a - b).length() < 1e-4);
    }
}

/// The square-root guards: at `D = 0` (HeadCraft's initialisation) and at coincident
/// Chamfer points the gradients are finite (zero), not NaN.
#[test]
fn gradients_are_finite_at_zero() {
    let d = dev();
    let m = grid(4, 0.2, 8, |x, y| x * y);
    let v = m.num_vertices();
    let lap = UniformLaplacian::new(v, m.faces(), &d).unwrap();
    let zero = t2(&vec![Vec3::ZERO; v], &d).require_grad();
    let l = laplacian_loss_headcraft(&zero, &lap, 1e-12).unwrap()
        + laplacian_loss_uniform(&zero, &lap, Reduction::Mean, 1e-12).unwrap();
    let g = tensor_to_f32(zero.grad(&l.backward()).unwrap()).unwrap();
    assert!(g.iter().all(|v| v.is_finite() && *v == 0.0), "{g:?}");
    let x = t2(m.positions(), &d).require_grad();
    let o = ChamferOptions {
        squared: false,
        ..Default::default()
    };
    let same = nn(m.positions(), m.positions(), &d);
    let out = chamfer_distance(
        &ChamferCloud::single(x.clone()),
        &ChamferCloud::single(t2(m.positions(), &d)),
        Some(&same),
        Some(&same),
        &o,
    )
    .unwrap();
    let g = tensor_to_f32(x.grad(&out.loss.unwrap().backward()).unwrap()).unwrap();
    assert!(g.iter().all(|v| v.is_finite()), "{g:?}");
}

/// The warm-started Chamfer of an optimisation loop (previous correspondences bound the
/// searches, cut off at the pruning distance) gives bitwise the loss and the gradient of the
/// cold one, iteration after iteration, with pruning by distance and by normals, while the
/// moving cloud drifts (so pairs cross the cutoff both ways).
#[test]
fn chamfer_warm_equals_cold_over_iterations() {
    use hc_geom::loss::ChamferTarget;
    let d = dev();
    let mut rng = StdRng::seed_from_u64(33);
    let (mut a, b) = (cloud(400, &mut rng), cloud(300, &mut rng));
    let (na, nb) = (cloud(400, &mut rng), cloud(300, &mut rng));
    let target = ChamferTarget::new(&b, Some(&nb), &d).unwrap();
    let mut warm = (None, None);
    for (step, max_dist2) in [0.02, 0.02, 0.05, 0.01, 0.02, 1e9].into_iter().enumerate() {
        let options = ChamferOptions::headcraft(max_dist2, 0.6);
        let run = |warm: Option<&mut hc_geom::loss::Correspondences>| {
            let x = t2(&a, &d).require_grad();
            let cloud = ChamferCloud::single(x.clone()).with_normals(t2(&na, &d));
            let out = match warm {
                Some(w) => target.chamfer_warm(&cloud, &a, &options, w),
                None => target.chamfer_at(&cloud, &a, &options),
            }
            .unwrap();
            let loss = out.loss.unwrap();
            let value = scalar(loss.clone());
            let grad = tensor_to_f32(x.grad(&loss.backward()).unwrap()).unwrap();
            (value, grad)
        };
        let (cold, cold_grad) = run(None);
        let (hot, hot_grad) = run(Some(&mut warm));
        assert_eq!(
            cold.to_bits(),
            hot.to_bits(),
            "step {step}: {cold} vs {hot}"
        );
        assert_eq!(cold_grad, hot_grad, "step {step}");
        assert!(warm.0.as_ref().is_some_and(|w| w.len() == a.len()));
        assert!(warm.1.as_ref().is_some_and(|w| w.len() == b.len()));
        // Drift by up to 0.05 per axis.
        for p in &mut a {
            *p += Vec3::new(
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
                rng.random_range(-0.05..0.05),
            );
        }
    }
    // Without pruning the warm correspondences are the exact nearest neighbours.
    let (fwd, bwd) = target
        .correspondences_warm(&a, ChamferDirection::Both, &warm, None)
        .unwrap();
    let to_i64 = |v: Vec<u32>| v.into_iter().map(i64::from).collect::<Vec<_>>();
    assert_eq!(to_i64(fwd.unwrap()), brute_nn(&a, &b));
    assert_eq!(to_i64(bwd.unwrap()), brute_nn(&b, &a));
}

/// The search-backed entry points agree with brute-force correspondences.
#[test]
fn chamfer_target_and_surfaces_match_brute_force() {
    use hc_geom::loss::{ChamferTarget, FixedSurface, MovingSurface};
    let d = dev();
    let mut rng = StdRng::seed_from_u64(21);
    let (a, b) = (cloud(300, &mut rng), cloud(250, &mut rng));
    let target = ChamferTarget::new(&b, None, &d).unwrap();
    let o = ChamferOptions::default();
    // Two calls on one target (the index is kept) with different moving clouds.
    for moving in [a.clone(), a.iter().map(|p| *p * 0.5).collect::<Vec<_>>()] {
        let got = scalar(
            target
                .chamfer(&ChamferCloud::single(t2(&moving, &d)), &o)
                .unwrap()
                .loss
                .unwrap(),
        );
        let want = chamfer(&moving, &b, &o, &d);
        assert!((got - want).abs() <= 1e-6 * want, "{got} vs {want}");
    }
    let (fwd, bwd) = target.correspondences(&a, ChamferDirection::XToY).unwrap();
    assert!(bwd.is_none());
    assert_eq!(
        fwd.unwrap()
            .iter()
            .map(|&i| i64::from(i))
            .collect::<Vec<_>>(),
        brute_nn(&a, &b)
    );
    assert!(ChamferTarget::new(&[], None, &d).is_err());

    // Points to a fixed mesh: distance to the closest face, checked against all faces.
    let m = grid(5, 0.2, 4, |x, y| 0.3 * (x * 4.0).sin() * y);
    let surf = FixedSurface::new(&m).unwrap();
    let pts: Vec<Vec3> = (0..40)
        .map(|_| {
            Vec3::new(
                rng.random_range(-0.2..1.2),
                rng.random_range(-0.2..1.2),
                rng.random_range(-0.5..0.5),
            )
        })
        .collect();
    let out = surf
        .distances(&t2(&pts, &d), None, Reduction::None)
        .unwrap();
    let per = tensor_to_f32(out.distance).unwrap();
    for (i, p) in pts.iter().enumerate() {
        let best = (0..m.num_faces())
            .map(|f| {
                let [a, b, c] = m.triangle(f);
                hc_geom::spatial::point_triangle_dist2(*p, a, b, c)
            })
            .fold(f32::INFINITY, f32::min);
        assert!(
            (per[i] - best).abs() <= 1e-5 * best.max(1e-3),
            "point {i}: {} vs {best}",
            per[i]
        );
        let [a, b, c] = m.triangle(out.faces[i] as usize);
        let w = out.bary[i];
        assert!(
            ((w[0] * a + w[1] * b + w[2] * c).distance_squared(*p) - best).abs()
                <= 1e-5 * best.max(1e-3)
        );
    }
    // Fixed samples to a moving mesh: same numbers with the roles swapped.
    let moving = MovingSurface::new(&m, &d).unwrap();
    let out2 = moving
        .distances(&pts, &t2(m.positions(), &d), None, Reduction::None)
        .unwrap();
    let per2 = tensor_to_f32(out2.distance).unwrap();
    for (x, y) in per.iter().zip(&per2) {
        assert!((x - y).abs() <= 1e-5 * x.max(1e-3));
    }
}
