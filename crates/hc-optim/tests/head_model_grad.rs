//! f64 gradients of the head model w.r.t. every parameter group against central
//! differences (own test binary: the f64 device setting is per process).

mod common;

use burn::tensor::{Device, Tensor};
use hc_geom::backend::cpu_f64_autodiff;
use hc_geom::gradcheck::{GradCheckOptions, check_gradient, f64_tensor};
use hc_optim::head::{FlameConfig, FlameModel, HeadModel, HeadParams, rodrigues};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const TOL: f64 = 1e-6;

struct Setup {
    dev: Device,
    model: FlameModel,
    /// Random weights of the scalar test functional Σ w ⊙ v, `[B, V, 3]`.
    weights: Tensor<3>,
    base: HeadParams,
}

fn setup(batch: usize) -> Setup {
    let dev = cpu_f64_autodiff().unwrap();
    let (p, f) = common::small_template(5, 8);
    let s = common::synthetic(&p, &f, 3, 2, 4, 7);
    let cfg = FlameConfig {
        first_expression: 3,
        ..Default::default()
    };
    let model = FlameModel::from_arrays(s.arrays, cfg, &dev).unwrap();
    let nv = p.len();
    let mut rng = StdRng::seed_from_u64(3);
    let mut rand =
        |n: usize, a: f64| -> Vec<f64> { (0..n).map(|_| rng.random_range(-a..a)).collect() };
    let weights = f64_tensor(rand(batch * nv * 3, 1.0), [batch, nv, 3], &dev);
    let base = HeadParams {
        shape: f64_tensor(rand(batch * 3, 1.0), [batch, 3], &dev),
        expression: f64_tensor(rand(batch * 2, 1.0), [batch, 2], &dev),
        pose: f64_tensor(rand(batch * 15, 0.5), [batch, 15], &dev),
        translation: f64_tensor(rand(batch * 3, 0.05), [batch, 3], &dev),
    };
    Setup {
        dev,
        model,
        weights,
        base,
    }
}

fn objective(s: &Setup, p: &HeadParams) -> Tensor<1> {
    (s.model.vertices(p).unwrap() * s.weights.clone()).sum()
}

fn opts() -> GradCheckOptions {
    GradCheckOptions {
        eps: 1e-6,
        ..Default::default()
    }
}

#[test]
fn gradient_wrt_shape_and_expression() {
    let s = setup(2);
    let r = check_gradient(
        |x| {
            objective(
                &s,
                &HeadParams {
                    shape: x,
                    ..s.base.clone()
                },
            )
        },
        &s.base.shape,
        &opts(),
    )
    .unwrap();
    r.within(TOL).unwrap();
    let r = check_gradient(
        |x| {
            objective(
                &s,
                &HeadParams {
                    expression: x,
                    ..s.base.clone()
                },
            )
        },
        &s.base.expression,
        &opts(),
    )
    .unwrap();
    r.within(TOL).unwrap();
}

#[test]
fn gradient_wrt_pose_random_and_zero() {
    let s = setup(2);
    let r = check_gradient(
        |x| {
            objective(
                &s,
                &HeadParams {
                    pose: x,
                    ..s.base.clone()
                },
            )
        },
        &s.base.pose,
        &opts(),
    )
    .unwrap();
    r.within(TOL).unwrap();
    // θ = 0 exactly: the series branch of Rodrigues.
    let zero = Tensor::zeros([2, 15], &s.dev);
    let r = check_gradient(
        |x| {
            objective(
                &s,
                &HeadParams {
                    pose: x,
                    ..s.base.clone()
                },
            )
        },
        &zero,
        &opts(),
    )
    .unwrap();
    assert!(r.analytic.iter().all(|g| g.is_finite()));
    assert!(
        r.analytic.iter().any(|g| g.abs() > 1e-3),
        "zero-pose gradient vanished"
    );
    r.within(TOL).unwrap();
}

#[test]
fn gradient_wrt_translation_and_landmarks() {
    let s = setup(1);
    let r = check_gradient(
        |x| {
            objective(
                &s,
                &HeadParams {
                    translation: x,
                    ..s.base.clone()
                },
            )
        },
        &s.base.translation,
        &opts(),
    )
    .unwrap();
    r.within(TOL).unwrap();
    // Landmarks w.r.t. pose (gather + barycentric sum on top of LBS).
    let lw = f64_tensor(
        (0..12).map(|i| (i as f64 * 0.37).sin()).collect(),
        [1, 4, 3],
        &s.dev,
    );
    let r = check_gradient(
        |x| {
            (s.model
                .landmarks(&HeadParams {
                    pose: x,
                    ..s.base.clone()
                })
                .unwrap()
                * lw.clone())
            .sum()
        },
        &s.base.pose,
        &opts(),
    )
    .unwrap();
    r.within(TOL).unwrap();
}

#[test]
fn rodrigues_gradient_near_the_series_switch() {
    let s = setup(1);
    // Angles on both sides of the Taylor/exact switch (t² = 1e-3) and at zero.
    let x = f64_tensor(
        vec![
            0.0, 0.0, 0.0, 0.018, -0.018, 0.0, 0.02, 0.01, -0.01, 1.0, 2.0, -0.5,
        ],
        [4, 3],
        &s.dev,
    );
    let w = f64_tensor(
        (0..36).map(|i| (i as f64 * 0.91).cos()).collect(),
        [4, 3, 3],
        &s.dev,
    );
    let r = check_gradient(|x| (rodrigues(x) * w.clone()).sum(), &x, &opts()).unwrap();
    r.within(TOL).unwrap();
}
