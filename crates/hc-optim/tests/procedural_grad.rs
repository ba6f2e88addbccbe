//! f64 gradients of the procedural head w.r.t. every parameter group equal central
//! differences (proptest over random parameters; own test binary: the f64 device setting
//! is per process). The LBS graph itself is also covered on synthetic FLAME arrays in
//! `head_model_grad.rs`; this checks the procedural model's own data (affine joint
//! regressor with negative weights, zero pose correctives, rigid eyeballs) and landmarks.

use std::sync::OnceLock;

use burn::tensor::{Device, Tensor};
use hc_geom::backend::cpu_f64_autodiff;
use hc_geom::gradcheck::{GradCheckOptions, check_gradient, f64_tensor};
use hc_optim::head::{HeadModel, HeadParams, ProceduralConfig, ProceduralHead, ProceduralModel};
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const TOL: f64 = 1e-6;

fn head() -> &'static ProceduralHead {
    static HEAD: OnceLock<ProceduralHead> = OnceLock::new();
    HEAD.get_or_init(|| {
        ProceduralHead::build(ProceduralConfig {
            rings: 10,
            segments: 12,
            eyeball_level: 0,
            num_shape: 5,
            num_expression: 4,
        })
        .unwrap()
    })
}

struct Setup {
    dev: Device,
    model: ProceduralModel,
    weights: Tensor<3>,
    lmk_weights: Tensor<3>,
    base: HeadParams,
}

fn setup(seed: u64) -> Setup {
    let dev = cpu_f64_autodiff().unwrap();
    let model = ProceduralModel::from_head(head().clone(), &dev).unwrap();
    let nv = model.template().mesh.num_vertices();
    let mut rng = StdRng::seed_from_u64(seed);
    let mut rand =
        |n: usize, a: f64| -> Vec<f64> { (0..n).map(|_| rng.random_range(-a..a)).collect() };
    let weights = f64_tensor(rand(nv * 3, 1.0), [1, nv, 3], &dev);
    let lmk_weights = f64_tensor(rand(68 * 3, 1.0), [1, 68, 3], &dev);
    let base = HeadParams {
        shape: f64_tensor(rand(5, 2.0), [1, 5], &dev),
        expression: f64_tensor(rand(4, 2.0), [1, 4], &dev),
        pose: f64_tensor(rand(15, 0.4), [1, 15], &dev),
        translation: f64_tensor(rand(3, 0.05), [1, 3], &dev),
    };
    Setup {
        dev,
        model,
        weights,
        lmk_weights,
        base,
    }
}

/// Σ w ⊙ v + Σ w' ⊙ landmarks: every vertex and landmark enters the checked scalar.
fn objective(s: &Setup, p: &HeadParams) -> Tensor<1> {
    let v = s.model.vertices(p).unwrap();
    let l = s.model.landmarks(p).unwrap();
    (v * s.weights.clone()).sum() + (l * s.lmk_weights.clone()).sum()
}

/// ε = 1e-5: the objective is linear in β, ψ and t (no truncation error) and smooth in θ;
/// a larger step lowers the rounding error of the central differences (~1e-16·|f|/ε).
/// Gradient entries below 1e-3 (components whose random weights nearly cancel on this
/// coarse mesh, |f| ≈ 1) are held to an absolute error of 1e-9 instead of a relative one:
/// their central differences carry ~1e-10 of rounding.
fn opts() -> GradCheckOptions {
    GradCheckOptions {
        eps: 1e-5,
        rel_floor: 1e-3,
        ..Default::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 4,
        // Fixed so CI checks the same inputs every run (as in hc-geom's gradient tests).
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x4843_6865_6164),
        ..ProptestConfig::default()
    })]

    #[test]
    fn procedural_gradients_match_finite_differences(seed in any::<u64>()) {
        let s = setup(seed);
        let groups: [(&str, Tensor<2>); 4] = [
            ("shape", s.base.shape.clone()),
            ("expression", s.base.expression.clone()),
            ("pose", s.base.pose.clone()),
            ("translation", s.base.translation.clone()),
        ];
        for (name, x0) in groups {
            let r = check_gradient(
                |x| {
                    let mut p = s.base.clone();
                    match name {
                        "shape" => p.shape = x,
                        "expression" => p.expression = x,
                        "pose" => p.pose = x,
                        _ => p.translation = x,
                    }
                    objective(&s, &p)
                },
                &x0,
                &opts(),
            )
            .unwrap();
            prop_assert!(r.within(TOL).is_ok(), "{name}: {}", r.within(TOL).unwrap_err());
        }
    }
}

#[test]
fn gradient_at_zero_pose_uses_the_series_branch() {
    let s = setup(1);
    let zero = Tensor::zeros([1, 15], &s.dev);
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
    r.within(TOL).unwrap();
}
