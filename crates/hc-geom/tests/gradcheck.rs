//! The checker itself must be able to fail: it accepts correct gradients of known functions
//! and rejects a function whose backward is deliberately wrong.

use burn::tensor::Tensor;
use hc_geom::backend::cpu_f64_autodiff;
use hc_geom::gradcheck::{
    Difference, GradCheckOptions, check_directional, check_gradient, f64_tensor,
};

#[test]
fn accepts_the_gradient_of_a_smooth_function() {
    let dev = cpu_f64_autodiff().unwrap();
    let x = f64_tensor(vec![0.3, -1.2, 2.0, 0.7, 1.1, -0.4], [2, 3], &dev);
    // f(x) = Σ sin(x)·x² + (Σ x)³
    let f = |x: Tensor<2>| {
        let a = (x.clone().sin() * x.clone().powi_scalar(2)).sum();
        a + x.sum().powi_scalar(3)
    };
    let report = check_gradient(f, &x, &GradCheckOptions::default()).unwrap();
    report.within(1e-7).unwrap();
    assert_eq!(report.coords.len(), 6);
    let dir = check_directional(f, &x, 4, &GradCheckOptions::default()).unwrap();
    dir.within(1e-7).unwrap();
}

#[test]
fn rejects_a_wrong_gradient() {
    let dev = cpu_f64_autodiff().unwrap();
    let x = f64_tensor(vec![0.5, 1.5, -2.0], [3], &dev);
    // The value is Σx², but detach() hides half of it from autodiff: gradient x instead of 2x.
    let f = |x: Tensor<1>| (x.clone() * x.detach()).sum();
    let report = check_gradient(f, &x, &GradCheckOptions::default()).unwrap();
    assert!(report.within(1e-3).is_err(), "{report:?}");
    assert!((report.max_rel_error - 0.5).abs() < 1e-6);
}

#[test]
fn subset_of_coordinates_is_seeded() {
    let dev = cpu_f64_autodiff().unwrap();
    let x = f64_tensor((0..50).map(|i| i as f64 * 0.1).collect(), [50], &dev);
    let opts = GradCheckOptions {
        max_coords: Some(7),
        seed: 3,
        ..Default::default()
    };
    let a = check_gradient(|x: Tensor<1>| x.exp().sum(), &x, &opts).unwrap();
    let b = check_gradient(|x: Tensor<1>| x.exp().sum(), &x, &opts).unwrap();
    assert_eq!(a.coords, b.coords);
    assert_eq!(a.coords.len(), 7);
    a.within(1e-6).unwrap();
}

#[test]
fn refuses_f32_input() {
    let dev = cpu_f64_autodiff().unwrap();
    let x = Tensor::<1>::from_data(
        burn::tensor::TensorData::new(vec![1.0f32, 2.0], [2]),
        (&dev, burn::tensor::DType::F32),
    );
    assert!(check_gradient(|x: Tensor<1>| x.sum(), &x, &GradCheckOptions::default()).is_err());
}

/// `f(x) = Σ sqrt(x² + δ²)` at `x = 2δ`: smooth, but its curvature scale is δ. A central
/// difference with a step of δ/4 is off by ~1e-2 relative; Ridders' extrapolation from the
/// same first step reaches 1e-9.
#[test]
fn ridders_is_exact_near_a_kink_where_one_central_difference_is_not() {
    let dev = cpu_f64_autodiff().unwrap();
    let delta = 1e-3;
    let x = f64_tensor(vec![2.0 * delta, -3.0 * delta], [2], &dev);
    let f = move |x: Tensor<1>| (x.clone() * x).add_scalar(delta * delta).sqrt().sum();
    let central = GradCheckOptions {
        eps: delta / 4.0,
        ..Default::default()
    };
    let ridders = GradCheckOptions {
        difference: Difference::RIDDERS,
        ..central.clone()
    };
    let c = check_gradient(f, &x, &central).unwrap();
    assert!(c.max_rel_error > 1e-3, "{c:?}");
    let r = check_gradient(f, &x, &ridders).unwrap();
    r.within(1e-9).unwrap();
    check_directional(f, &x, 3, &ridders)
        .unwrap()
        .within(1e-9)
        .unwrap();
}

#[test]
fn scale_floor_compares_tiny_components_against_the_gradient_scale() {
    let dev = cpu_f64_autodiff().unwrap();
    let x = f64_tensor(vec![1.0, 1e-9], [2], &dev);
    // ∂/∂x₁ = 2e-9 is wrong by a factor 2 (detach), tiny beside ∂/∂x₀ = 1.
    let f = |x: Tensor<1>| {
        let [a, b] = [x.clone().slice(0..1), x.slice(1..2)];
        a.sum() + (b.clone() * b.detach()).sum()
    };
    let strict = check_gradient(f, &x, &GradCheckOptions::default()).unwrap();
    assert!(strict.within(1e-3).is_err());
    let scaled = GradCheckOptions {
        scale_floor: 1e-6,
        ..Default::default()
    };
    check_gradient(f, &x, &scaled)
        .unwrap()
        .within(1e-3)
        .unwrap();
}

#[test]
fn ridders_rejects_bad_parameters() {
    let dev = cpu_f64_autodiff().unwrap();
    let x = f64_tensor(vec![1.0], [1], &dev);
    let bad = GradCheckOptions {
        difference: Difference::Ridders {
            levels: 4,
            shrink: 1.0,
        },
        ..Default::default()
    };
    assert!(check_gradient(|x: Tensor<1>| x.sum(), &x, &bad).is_err());
}
