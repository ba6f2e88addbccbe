//! The checker itself must be able to fail: it accepts correct gradients of known functions
//! and rejects a function whose backward is deliberately wrong.

use burn::tensor::Tensor;
use hc_geom::backend::cpu_f64_autodiff;
use hc_geom::gradcheck::{GradCheckOptions, check_directional, check_gradient, f64_tensor};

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
