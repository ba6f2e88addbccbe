//! Head-model properties on a small constructed template and on the real FLAME template.

mod common;

use burn::tensor::{Device, Tensor};
use glam::{Mat3, Quat, Vec3};
use hc_geom::tensor::tensor_to_f64;
use hc_optim::OptimError;
use hc_optim::head::{FlameConfig, FlameModel, HeadModel, HeadParams, rodrigues};

fn device() -> Device {
    Device::flex()
}

fn params(model: &FlameModel, pose: &[f32], trans: [f32; 3], dev: &Device) -> HeadParams {
    let mut p = HeadParams::zeros(1, model.dims(), dev);
    p.pose = Tensor::<1>::from_floats(pose, dev).reshape([1, 15]);
    p.translation = Tensor::<1>::from_floats(trans, dev).reshape([1, 3]);
    p
}

fn verts(model: &FlameModel, p: &HeadParams) -> Vec<[f64; 3]> {
    let v = tensor_to_f64(model.vertices(p).unwrap()).unwrap();
    v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
}

fn small() -> common::Synthetic {
    let (p, f) = common::small_template(8, 12);
    common::synthetic(&p, &f, 6, 4, 7, 1)
}

fn build(s: &common::Synthetic, dev: &Device) -> FlameModel {
    let cfg = FlameConfig {
        first_expression: 6,
        ..Default::default()
    };
    FlameModel::from_arrays(s.arrays.clone(), cfg, dev).unwrap()
}

/// Zero parameters reproduce the template bit for bit (f32 template values).
fn check_zero_is_template(s: &common::Synthetic, model: &FlameModel, dev: &Device) {
    let v = verts(model, &HeadParams::zeros(2, model.dims(), dev));
    assert_eq!(v.len(), 2 * s.positions.len());
    for (i, p) in v.iter().enumerate() {
        let t = s.positions[i % s.positions.len()];
        assert_eq!(*p, [t.x as f64, t.y as f64, t.z as f64], "vertex {i}");
    }
}

/// A jaw rotation leaves every vertex without jaw weight exactly fixed and moves the
/// others (the synthetic pose correctives live on each joint's support).
fn check_jaw_local(s: &common::Synthetic, model: &FlameModel, dev: &Device) {
    let mut pose = [0.0f32; 15];
    pose[6] = 0.3;
    let v = verts(model, &params(model, &pose, [0.0; 3], dev));
    let (mut fixed, mut moved) = (0, 0);
    for (i, p) in v.iter().enumerate() {
        let t = s.positions[i];
        let t = [t.x as f64, t.y as f64, t.z as f64];
        if s.weights[i][2] == 0.0 {
            assert_eq!(*p, t, "vertex {i} has no jaw weight but moved");
            fixed += 1;
        } else if p != &t {
            moved += 1;
        }
    }
    assert!(fixed > 0 && moved > 0, "fixed {fixed}, moved {moved}");
}

/// A global rotation (no correctives: root pose does not enter P) is rigid: all pairwise
/// distances are kept.
fn check_global_rigid(model: &FlameModel, dev: &Device) {
    let mut pose = [0.0f32; 15];
    pose[..3].copy_from_slice(&[0.4, -0.7, 0.2]);
    let a = verts(model, &HeadParams::zeros(1, model.dims(), dev));
    let b = verts(model, &params(model, &pose, [0.0; 3], dev));
    let d = |p: &[f64; 3], q: &[f64; 3]| {
        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
    };
    let step = (a.len() / 50).max(1);
    let mut worst = 0.0f64;
    let mut max_move = 0.0f64;
    for i in (0..a.len()).step_by(step) {
        max_move = max_move.max(d(&a[i], &b[i]));
        for j in (0..a.len()).step_by(step) {
            worst = worst.max((d(&a[i], &a[j]) - d(&b[i], &b[j])).abs());
        }
    }
    assert!(max_move > 1e-3, "global rotation did not move the head");
    assert!(worst < 1e-6, "distance changed by {worst}");
}

#[test]
fn zero_parameters_give_the_template_exactly() {
    let dev = device();
    let s = small();
    check_zero_is_template(&s, &build(&s, &dev), &dev);
}

#[test]
fn jaw_rotation_moves_only_jaw_weighted_vertices() {
    let dev = device();
    let s = small();
    check_jaw_local(&s, &build(&s, &dev), &dev);
}

#[test]
fn global_rotation_is_rigid() {
    let dev = device();
    check_global_rigid(&build(&small(), &dev), &dev);
}

#[test]
fn translation_is_equivariant() {
    let dev = device();
    let s = small();
    let model = build(&s, &dev);
    let pose: Vec<f32> = (0..15).map(|k| 0.05 * (k as f32 - 7.0)).collect();
    let t = [0.01f32, -0.02, 0.03];
    let mut p = params(&model, &pose, [0.0; 3], &dev);
    p.shape = Tensor::<1>::from_floats([0.5f32, -1.0, 0.2, 0.0, 1.0, 0.3], &dev).reshape([1, 6]);
    let a = verts(&model, &p);
    p.translation = Tensor::<1>::from_floats(t, &dev).reshape([1, 3]);
    let b = verts(&model, &p);
    for (x, y) in a.iter().zip(&b) {
        for c in 0..3 {
            assert!((y[c] - x[c] - t[c] as f64).abs() < 1e-6);
        }
    }
    // The shape parameters did something.
    assert!(
        a.iter()
            .zip(&s.positions)
            .any(|(x, q)| (x[0] - q.x as f64).abs() > 1e-4)
    );
}

#[test]
fn shape_blend_is_linear_in_the_basis() {
    // With zero pose, v = T + S·β + E·ψ: check against the arrays directly.
    let dev = device();
    let s = small();
    let model = build(&s, &dev);
    let beta = [0.3f32, -0.2, 1.0, 0.0, 0.5, -1.5];
    let psi = [0.7f32, 0.1, -0.4, 2.0];
    let mut p = HeadParams::zeros(1, model.dims(), &dev);
    p.shape = Tensor::<1>::from_floats(beta, &dev).reshape([1, 6]);
    p.expression = Tensor::<1>::from_floats(psi, &dev).reshape([1, 4]);
    let v = verts(&model, &p);
    let sd = &s.arrays.shapedirs;
    let coef: Vec<f64> = beta.iter().chain(&psi).map(|&x| x as f64).collect();
    for (i, x) in v.iter().enumerate() {
        for c in 0..3 {
            let want =
                s.arrays.v_template[[i, c]] + (0..10).map(|j| sd[[i, c, j]] * coef[j]).sum::<f64>();
            assert!((x[c] - want).abs() < 1e-6, "vertex {i}: {} vs {want}", x[c]);
        }
    }
}

#[test]
fn rodrigues_matches_glam_and_is_orthonormal() {
    let dev = device();
    let axes = [
        [0.0f32, 0.0, 0.0],
        [1e-4, -2e-4, 5e-5],
        [0.01, 0.02, -0.01],
        [0.3, -0.5, 0.2],
        [0.0, 0.0, 3.1],
        [-1.2, 2.0, 0.7],
    ];
    let flat: Vec<f32> = axes.iter().flatten().copied().collect();
    let r = rodrigues(Tensor::<1>::from_floats(flat.as_slice(), &dev).reshape([axes.len(), 3]));
    let r = tensor_to_f64(r).unwrap();
    for (n, a) in axes.iter().enumerate() {
        let v = Vec3::from_array(*a);
        let m = if v.length() == 0.0 {
            Mat3::IDENTITY
        } else {
            Mat3::from_quat(Quat::from_axis_angle(v.normalize(), v.length()))
        };
        let got = &r[9 * n..9 * n + 9];
        for row in 0..3 {
            for col in 0..3 {
                let want = m.col(col)[row] as f64;
                assert!(
                    (got[3 * row + col] - want).abs() < 2e-6,
                    "{a:?} [{row}][{col}]: {} vs {want}",
                    got[3 * row + col]
                );
            }
            for row2 in 0..3 {
                let dot: f64 = (0..3).map(|c| got[3 * row + c] * got[3 * row2 + c]).sum();
                let want = if row == row2 { 1.0 } else { 0.0 };
                assert!((dot - want).abs() < 1e-6, "not orthonormal: {a:?}");
            }
        }
    }
    assert_eq!(&r[..9], &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
}

#[test]
fn landmarks_are_barycentric_combinations() {
    let dev = device();
    let s = small();
    let model = build(&s, &dev);
    let mut pose = [0.0f32; 15];
    pose[6] = 0.2;
    let p = params(&model, &pose, [0.0, 0.1, 0.0], &dev);
    let v = verts(&model, &p);
    let l = tensor_to_f64(model.landmarks(&p).unwrap()).unwrap();
    let emb = model.landmark_embedding().unwrap();
    assert_eq!(l.len(), 3 * emb.len());
    for (k, (&f, b)) in emb.faces().iter().zip(emb.barycentrics()).enumerate() {
        let face = s.faces[f as usize];
        for c in 0..3 {
            let want: f64 = (0..3).map(|j| b[j] * v[face[j] as usize][c]).sum();
            assert!((l[3 * k + c] - want).abs() < 1e-6);
        }
    }
}

#[test]
fn posed_joints_follow_the_chain() {
    // The jaw joint stays where it is under a jaw rotation; a neck rotation moves it
    // around the neck joint (distance to the neck joint preserved).
    let dev = device();
    let s = small();
    let model = build(&s, &dev);
    let joints = |pose: &[f32]| {
        tensor_to_f64(
            model
                .forward(&params(&model, pose, [0.0; 3], &dev))
                .unwrap()
                .joints,
        )
        .unwrap()
    };
    let rest = joints(&[0.0; 15]);
    for k in 0..5 {
        for c in 0..3 {
            assert!((rest[3 * k + c] - s.joints[k][c] as f64).abs() < 1e-6);
        }
    }
    let mut pose = [0.0f32; 15];
    pose[6] = 0.5;
    let jaw = joints(&pose);
    assert!((0..3).all(|c| (jaw[6 + c] - rest[6 + c]).abs() < 1e-6));
    let mut pose = [0.0f32; 15];
    pose[3] = 0.5;
    let neck = joints(&pose);
    let dist = |j: &[f64], a: usize, b: usize| {
        (0..3)
            .map(|c| (j[3 * a + c] - j[3 * b + c]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    assert!((dist(&neck, 1, 2) - dist(&rest, 1, 2)).abs() < 1e-6);
    assert!((0..3).any(|c| (neck[6 + c] - rest[6 + c]).abs() > 1e-4));
}

#[test]
fn posedirs_layouts_are_equivalent() {
    let dev = device();
    let s = small();
    let nv = s.positions.len();
    let a = build(&s, &dev);
    // [36, 3V] (smplx's pre-flattened form) and [3V, 36].
    let flat = s
        .arrays
        .posedirs
        .clone()
        .into_shape_with_order(ndarray::IxDyn(&[3 * nv, 36]))
        .unwrap();
    let mut b_arrays = s.arrays.clone();
    b_arrays.posedirs = flat.t().to_owned().into_dyn();
    let mut c_arrays = s.arrays.clone();
    c_arrays.posedirs = flat;
    let cfg = FlameConfig {
        first_expression: 6,
        ..Default::default()
    };
    let b = FlameModel::from_arrays(b_arrays, cfg, &dev).unwrap();
    let c = FlameModel::from_arrays(c_arrays, cfg, &dev).unwrap();
    let pose: Vec<f32> = (0..15).map(|k| 0.07 * k as f32).collect();
    let va = verts(&a, &params(&a, &pose, [0.0; 3], &dev));
    assert_eq!(va, verts(&b, &params(&b, &pose, [0.0; 3], &dev)));
    assert_eq!(va, verts(&c, &params(&c, &pose, [0.0; 3], &dev)));
}

#[test]
fn config_truncates_components() {
    let dev = device();
    let s = small();
    let cfg = FlameConfig {
        first_expression: 6,
        num_shape: Some(2),
        num_expression: Some(3),
    };
    let m = FlameModel::from_arrays(s.arrays.clone(), cfg, &dev).unwrap();
    assert_eq!(
        (m.dims().shape, m.dims().expression, m.dims().joints),
        (2, 3, 5)
    );
    let too_many = FlameConfig {
        first_expression: 6,
        num_shape: None,
        num_expression: Some(5),
    };
    let err = FlameModel::from_arrays(s.arrays.clone(), too_many, &dev).unwrap_err();
    assert!(
        matches!(err, OptimError::BadValue { ref key, .. } if key == "shapedirs"),
        "{err}"
    );
}

#[test]
fn bad_arrays_are_typed_errors_naming_the_key() {
    let dev = device();
    let s = small();
    let cfg = FlameConfig {
        first_expression: 6,
        ..Default::default()
    };
    let mut a = s.arrays.clone();
    a.weights = ndarray::ArrayD::zeros(ndarray::IxDyn(&[3, 5]));
    let e = FlameModel::from_arrays(a, cfg, &dev).unwrap_err();
    assert!(
        matches!(e, OptimError::BadShape { ref key, .. } if key == "weights"),
        "{e}"
    );
    let mut a = s.arrays.clone();
    a.kintree_table[[0, 2]] = 3; // jaw's parent after it
    let e = FlameModel::from_arrays(a, cfg, &dev).unwrap_err();
    assert!(matches!(e, OptimError::BadKinematicTree { .. }), "{e}");
    let mut a = s.arrays.clone();
    a.kintree_table[[0, 3]] = -1; // second root
    assert!(matches!(
        FlameModel::from_arrays(a, cfg, &dev).unwrap_err(),
        OptimError::BadKinematicTree { .. }
    ));
    let mut a = s.arrays.clone();
    a.weights[[0, 0]] += 0.5;
    let e = FlameModel::from_arrays(a, cfg, &dev).unwrap_err();
    assert!(
        matches!(e, OptimError::BadValue { ref key, .. } if key == "weights"),
        "{e}"
    );
    let mut a = s.arrays.clone();
    a.f[[0, 1]] = 1_000_000;
    let e = FlameModel::from_arrays(a, cfg, &dev).unwrap_err();
    assert!(
        e.to_string().contains("FLAME arrays") && e.to_string().contains("`f`"),
        "{e}"
    );
    let mut a = s.arrays.clone();
    a.lmk_bary_coords = None;
    let e = FlameModel::from_arrays(a, cfg, &dev).unwrap_err();
    assert!(
        matches!(e, OptimError::MissingKey { ref key, .. } if key == "lmk_bary_coords"),
        "{e}"
    );
    // Parameters of the wrong width.
    let m = build(&s, &dev);
    let mut p = HeadParams::zeros(1, m.dims(), &dev);
    p.pose = Tensor::zeros([1, 12], &dev);
    assert!(matches!(
        m.vertices(&p).unwrap_err(),
        OptimError::BadParams(_)
    ));
}

#[test]
fn flame_template_properties() {
    let Some(dir) = hc_geom::testdata::flame_dir_or_skip(
        env!("CARGO_MANIFEST_DIR"),
        "flame_template_properties",
    ) else {
        return;
    };
    let (pos, faces, uvs) = common::load_obj(&dir.join("flame_uv_mod.obj"));
    assert_eq!(pos.len(), 5023);
    let s = common::synthetic(&pos, &faces, 4, 3, 68, 2);
    let dev = device();
    let cfg = FlameConfig {
        first_expression: 4,
        ..Default::default()
    };
    let model = FlameModel::from_arrays(s.arrays.clone(), cfg, &dev)
        .unwrap()
        .with_corner_uvs(uvs)
        .unwrap();
    assert_eq!(model.template().mesh.num_faces(), 9976);
    assert!(model.template().mesh.corner_uvs().is_some());
    check_zero_is_template(&s, &model, &dev);
    check_jaw_local(&s, &model, &dev);
    check_global_rigid(&model, &dev);
}
