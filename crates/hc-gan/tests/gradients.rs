//! f64 gradient property tests (central differences, `hc_geom::gradcheck`). Own binary: the
//! CPU device's float dtype is a per-process setting.

use burn::module::{Param, ParamId};
use burn::tensor::ops::{ConvOptions, ConvTransposeOptions};
use burn::tensor::{Device, Tensor};
use hc_gan::discriminator::Discriminator;
use hc_gan::layers::EqualizedLinear;
use hc_gan::layers::NoiseMode;
use hc_gan::layers::conv as dense;
use hc_gan::layers::depthwise_fir::depthwise_fir2d;
use hc_gan::layers::fir::{blur, blur_input_vjp, downsample2d, upsample2d, upsample2d_adjoint};
use hc_gan::layers::mbstd::{minibatch_stddev, minibatch_stddev_input_vjp};
use hc_gan::layers::modconv::{ModconvForm, modulated_conv2d};
use hc_gan::layers::modconv_vjp::modulated_conv2d_vjp;
use hc_gan::layers::scaled_lrelu::scaled_leaky_relu;
use hc_gan::pl::{path_jacobian_transpose, path_length_penalty};
use hc_gan::r1::r1_penalty;
use hc_gan::rng::tensor_from_f64;
use hc_gan::rng::{normal_tensor, to_f64_vec};
use hc_gan::synthesis::SynthesisNetwork;
use hc_gan::{DiscriminatorConfig, Generator, GeneratorConfig};
use hc_geom::gradcheck::{Difference, GradCheckOptions, check_directional, check_gradient};
use proptest::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;

fn dev() -> Device {
    hc_geom::backend::cpu_f64_autodiff().unwrap()
}

fn randn<const D: usize>(seed: u64, shape: [usize; D], device: &Device) -> Tensor<D> {
    normal_tensor(&mut StdRng::seed_from_u64(seed), shape, device)
}

/// `⟨y, r⟩` for a fixed random `r`: a scalar whose gradient is the full VJP of `y`.
fn project<const D: usize>(y: Tensor<D>, seed: u64) -> Tensor<1> {
    let r = randn(seed, y.dims(), &y.device());
    (y * r).sum()
}

const TOL: f64 = 1e-6;

fn opts() -> GradCheckOptions {
    GradCheckOptions::default()
}

/// Step for the modulated convolution checks. Measured (all 12 input/mode combinations,
/// worst coordinate): with ε = 1e-6 the error is FD roundoff, not truncation — it scales
/// as 1/ε (1.7e-7, 2.0e-8, 1.5e-9, 1.9e-10 abs for ε = 1e-7…1e-4 on the weight gradient
/// without demodulation, which is *linear* in the weight, so its truncation error is 0) and
/// reached 4.8e-6 relative on a 1.8e-3 weight-gradient coordinate (f ≈ 9, a ~6-ulp
/// evaluation error over the conv sums). With ε = 1e-5 the worst relative error is 1.2e-7,
/// and Richardson extrapolation (ε = 1e-4, 2e-4) agrees with autodiff to 1.6e-8: the
/// gradients are right and 1e-5 keeps both error sources ≥ 8× below the 1e-6 tolerance.
const MODCONV_EPS: f64 = 1e-5;

/// Gradients of both forms w.r.t. input, weight and styles, with and without upsampling
/// and demodulation, on random shapes and values. Components below 1e-3 of the gradient's
/// largest are compared in absolute terms at that scale (`scale_floor`): finite-difference
/// rounding (~1e-11·|f|) is the same for every coordinate, so a near-zero component cannot
/// be checked to 1e-6 relative.
fn check_modconv_gradients(seed: u64, shape: [usize; 4], o: usize, form: ModconvForm) {
    let d = dev();
    let opts = || GradCheckOptions {
        eps: MODCONV_EPS,
        scale_floor: 1e-3,
        ..GradCheckOptions::default()
    };
    let [b, i, _, _] = shape;
    let x = randn(seed, shape, &d);
    let w = randn(seed + 1, [o, i, 3, 3], &d);
    let s = randn(seed + 2, [b, i], &d) + 1.0;
    for up in [false, true] {
        for demod in [true, false] {
            let mc = move |x, w, s| modulated_conv2d(x, w, s, demod, up, form);
            let (w1, s1) = (w.clone(), s.clone());
            let r =
                check_gradient(|x| project(mc(x, w1.clone(), s1.clone()), 7), &x, &opts()).unwrap();
            r.within(TOL).unwrap();
            let (x1, s1) = (x.clone(), s.clone());
            let r =
                check_gradient(|w| project(mc(x1.clone(), w, s1.clone()), 7), &w, &opts()).unwrap();
            r.within(TOL).unwrap();
            let (x1, w1) = (x.clone(), w.clone());
            let r =
                check_gradient(|s| project(mc(x1.clone(), w1.clone(), s), 7), &s, &opts()).unwrap();
            r.within(TOL).unwrap();
        }
    }
}

#[test]
fn modulated_conv_with_demodulation_gradients() {
    for form in [ModconvForm::Fused, ModconvForm::Unfused] {
        check_modconv_gradients(1, [2, 3, 5, 5], 4, form);
    }
    // Shapes: same-size and 2× upsampling.
    let d = dev();
    let x = randn(1, [2, 3, 5, 5], &d);
    let w = randn(2, [4, 3, 3, 3], &d);
    let s = randn(3, [2, 3], &d) + 1.0;
    let y = modulated_conv2d(x, w, s, true, true, ModconvForm::Unfused);
    assert_eq!(y.dims(), [2, 4, 10, 10]);
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 4,
        // Fixed so CI checks the same inputs every run.
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x4d43_6f6e_76),
        ..ProptestConfig::default()
    })]
    #[test]
    /// `i ≥ 2`: with one input channel, demodulation makes the output independent of the
    /// style (`∂y/∂s = 0` exactly) and both estimates are pure rounding.
    fn unfused_modulated_conv_gradients(
        seed in 0u64..1000, b in 1usize..3, i in 2usize..5, o in 1usize..4, h in 3usize..6
    ) {
        check_modconv_gradients(seed, [b, i, h, h + 1], o, ModconvForm::Unfused);
    }

    /// The two forms are one function: values and all three gradients agree in f64.
    #[test]
    fn fused_and_unfused_modulated_conv_agree(
        seed in 0u64..1000, b in 1usize..4, i in 1usize..5, o in 1usize..5, k in prop_oneof![Just(1usize), Just(3)]
    ) {
        let d = dev();
        let x = randn(seed, [b, i, 6, 5], &d);
        let w = randn(seed + 1, [o, i, k, k], &d);
        let s = randn(seed + 2, [b, i], &d) + 1.0;
        for (up, demod) in [(false, true), (true, true), (false, false), (true, false)] {
            if up && k == 1 {
                continue;
            }
            let run = |form| {
                let (xg, wg, sg) = (
                    x.clone().require_grad(),
                    w.clone().require_grad(),
                    s.clone().require_grad(),
                );
                let y = modulated_conv2d(xg.clone(), wg.clone(), sg.clone(), demod, up, form);
                let r = randn(seed + 3, y.dims(), &d);
                let grads = (y.clone() * r).sum().backward();
                [
                    to_f64_vec(y).unwrap(),
                    to_f64_vec(xg.grad(&grads).unwrap()).unwrap(),
                    to_f64_vec(wg.grad(&grads).unwrap()).unwrap(),
                    to_f64_vec(sg.grad(&grads).unwrap()).unwrap(),
                ]
            };
            let (a, u) = (run(ModconvForm::Fused), run(ModconvForm::Unfused));
            for (what, (p, q)) in ["y", "dx", "dw", "ds"].iter().zip(a.iter().zip(&u)) {
                prop_assert_eq!(p.len(), q.len());
                let scale = p.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                for (p, q) in p.iter().zip(q) {
                    prop_assert!((p - q).abs() < 1e-12 * scale, "{} up {} demod {}: {} vs {}", what, up, demod, p, q);
                }
            }
        }
    }
}

#[test]
fn demodulation_normalises_output_channels() {
    // With demodulation, each output channel's weights have unit norm per sample, so scaling
    // the styles of a sample leaves its output unchanged.
    let d = dev();
    let x = randn(4, [2, 3, 6, 6], &d);
    let w = randn(5, [4, 3, 3, 3], &d);
    let s = randn(6, [2, 3], &d);
    for form in [ModconvForm::Fused, ModconvForm::Unfused] {
        let a = modulated_conv2d(x.clone(), w.clone(), s.clone(), true, false, form);
        let b = modulated_conv2d(x.clone(), w.clone(), s.clone() * 3.5, true, false, form);
        let (a, b) = (to_f64_vec(a).unwrap(), to_f64_vec(b).unwrap());
        for (p, q) in a.iter().zip(&b) {
            assert!((p - q).abs() < 1e-9 * (1.0 + p.abs()), "{p} vs {q}");
        }
    }
}

#[test]
fn fir_resampling_gradients_and_adjoint() {
    let d = dev();
    let x = randn(8, [1, 2, 6, 6], &d);
    for f in [
        (|x| upsample2d(x)) as fn(Tensor<4>) -> Tensor<4>,
        |x| downsample2d(x),
        |x| blur(x, (2, 1), 4.0),
        |x| blur(x, (1, 1), 1.0),
    ] {
        check_gradient(|x| project(f(x), 9), &x, &opts())
            .unwrap()
            .within(TOL)
            .unwrap();
    }
    assert_eq!(upsample2d(x.clone()).dims(), [1, 2, 12, 12]);
    assert_eq!(downsample2d(x.clone()).dims(), [1, 2, 3, 3]);
    // The FIR filter sums to one: upsampling a constant gives the same constant inside.
    let c = Tensor::<4>::ones([1, 1, 8, 8], &d);
    let u = to_f64_vec(upsample2d(c).narrow(2, 2, 12).narrow(3, 2, 12)).unwrap();
    assert!(u.iter().all(|v| (v - 1.0).abs() < 1e-12));
    // The hand-written blur VJP is the adjoint: ⟨blur(x), y⟩ = ⟨x, blurᵀ(y)⟩.
    for pad in [(2, 2), (1, 1), (2, 1)] {
        let bx = blur(x.clone(), pad, 1.0);
        let y = randn(10, bx.dims(), &d);
        let lhs = to_f64_vec((bx * y.clone()).sum()).unwrap()[0];
        let rhs = to_f64_vec((x.clone() * blur_input_vjp(y, pad, 1.0)).sum()).unwrap()[0];
        assert!((lhs - rhs).abs() < 1e-10, "{lhs} vs {rhs}");
    }
    // Likewise the upsampling's adjoint: ⟨up(x), y⟩ = ⟨x, upᵀ(y)⟩.
    let ux = upsample2d(x.clone());
    let y = randn(10, ux.dims(), &d);
    let lhs = to_f64_vec((ux * y.clone()).sum()).unwrap()[0];
    let rhs = to_f64_vec((x.clone() * upsample2d_adjoint(y)).sum()).unwrap()[0];
    assert!((lhs - rhs).abs() < 1e-10, "{lhs} vs {rhs}");
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 12,
        // Fixed so CI checks the same inputs every run.
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x4446_4952),
        ..ProptestConfig::default()
    })]

    /// The depthwise filter's own input gradient (the flipped-kernel correlation) against
    /// central differences, and its values and gradient against burn's grouped `conv2d` — on
    /// random, asymmetric kernels (a missing flip would show), every padding the op takes
    /// (`p < K`) and non-square inputs.
    #[test]
    fn depthwise_fir_gradients(
        seed in 0u64..1000, b in 1usize..3, c in 1usize..4, h in 4usize..8, w in 4usize..8,
        k in 2usize..5, p0 in 0usize..5, p1 in 0usize..5,
    ) {
        let (p0, p1) = (p0 % k, p1 % k);
        let d = dev();
        let x = randn(seed, [b, c, h, w], &d);
        let kernel = randn(seed + 1, [c, 1, k, k], &d);
        let kc = kernel.clone();
        // The objective is linear in x: central differences have no truncation error, so a
        // large step keeps their rounding (~1e-16·|f|/ε) far below the tolerance.
        let linear = GradCheckOptions { eps: 1e-2, ..opts() };
        let f = |x| project(depthwise_fir2d(x, kc.clone(), p0, p1), seed + 2);
        let r = check_gradient(f, &x, &linear).unwrap();
        prop_assert!(r.within(TOL).is_ok(), "{}", r.within(TOL).unwrap_err());
        let options = burn::tensor::ops::ConvOptions::new_with_padding(
            [1, 1], [(p0, p1), (p0, p1)], [1, 1], c,
        );
        let run = |f: &dyn Fn(Tensor<4>) -> Tensor<4>| {
            let xg = x.clone().require_grad();
            let y = f(xg.clone());
            let grads = project(y.clone(), seed + 2).backward();
            (to_f64_vec(y).unwrap(), to_f64_vec(xg.grad(&grads).unwrap()).unwrap())
        };
        let ours = run(&|x| depthwise_fir2d(x, kernel.clone(), p0, p1));
        let burns = run(&|x| burn::tensor::module::conv2d(x, kernel.clone(), None, options.clone()));
        for (a, e) in ours.0.iter().zip(&burns.0).chain(ours.1.iter().zip(&burns.1)) {
            prop_assert!((a - e).abs() < 1e-12 * (1.0 + e.abs()), "{a} vs {e}");
        }
        prop_assert_eq!(ours.0.len(), burns.0.len());
        prop_assert_eq!(ours.1.len(), burns.1.len());
    }

    /// The fused activation `clamp(g · lrelu(x), ±c)`: its gradient against central
    /// differences, and values and gradient against burn's composition (leaky ReLU, gain,
    /// clamp) — with and without a clamp that clips some of the values.
    #[test]
    fn scaled_leaky_relu_gradients(
        seed in 0u64..1000, n in 1usize..4, c in 1usize..5, h in 1usize..6,
        gain in 0.5f64..2.0, clamp in proptest::option::of(0.5f64..2.0),
    ) {
        let d = dev();
        let x = randn(seed, [n, c, h, 3], &d);
        // Piecewise linear: central differences are exact unless a kink lies within ε (the
        // seeds are fixed and none does); components below 1e-3 of the largest are
        // compared at that scale (their rounding, ~1e-16·|f|/ε, is absolute).
        let linear = GradCheckOptions { eps: 1e-4, scale_floor: 1e-3, ..opts() };
        let f = |x| project(scaled_leaky_relu(x, gain, clamp), seed + 1);
        let r = check_gradient(f, &x, &linear).unwrap();
        prop_assert!(r.within(TOL).is_ok(), "{}", r.within(TOL).unwrap_err());
        let run = |f: &dyn Fn(Tensor<4>) -> Tensor<4>| {
            let xg = x.clone().require_grad();
            let y = f(xg.clone());
            let grads = project(y.clone(), seed + 1).backward();
            (to_f64_vec(y).unwrap(), to_f64_vec(xg.grad(&grads).unwrap()).unwrap())
        };
        let ours = run(&|x| scaled_leaky_relu(x, gain, clamp));
        let burns = run(&|x| {
            let y = burn::tensor::activation::leaky_relu(x, 0.2) * gain;
            match clamp { Some(c) => y.clamp(-c, c), None => y }
        });
        prop_assert_eq!(&ours.0, &burns.0);
        prop_assert_eq!(&ours.1, &burns.1);
    }

    /// The dense convolution and transposed convolution, whose weight gradient is our im2col
    /// gemm: gradients w.r.t. input and weight against central differences, and values and
    /// both gradients against burn's `conv2d` / `conv_transpose2d` — random shapes
    /// (non-square, batches, k = 1…3), strides 1…2 and paddings 0…k−1.
    #[test]
    fn dense_conv_gradients(
        seed in 0u64..1000, b in 1usize..3, i in 1usize..4, o in 1usize..4,
        h in 3usize..7, w in 3usize..7, k in 1usize..4, stride in 1usize..3, p in 0usize..3,
        transpose in proptest::bool::ANY,
    ) {
        let p = p % k;
        let d = dev();
        let x = randn(seed, [b, i, h, w], &d);
        let weight_shape = if transpose { [i, o, k, k] } else { [o, i, k, k] };
        let weight = randn(seed + 1, weight_shape, &d);
        let ours = move |x, wt| if transpose {
            dense::conv_transpose2d(x, wt, stride, p)
        } else {
            dense::conv2d(x, wt, stride, p)
        };
        let burns = move |x, wt| if transpose {
            let options = ConvTransposeOptions::new([stride; 2], [p; 2], [0; 2], [1; 2], 1);
            burn::tensor::module::conv_transpose2d(x, wt, None, options)
        } else {
            let options = ConvOptions::new([stride; 2], [p; 2], [1; 2], 1);
            burn::tensor::module::conv2d(x, wt, None, options)
        };
        // Bilinear in (x, weight): central differences have no truncation error.
        let linear = GradCheckOptions { eps: 1e-2, ..opts() };
        let wc = weight.clone();
        let r = check_gradient(|x| project(ours(x, wc.clone()), seed + 2), &x, &linear).unwrap();
        prop_assert!(r.within(TOL).is_ok(), "x: {}", r.within(TOL).unwrap_err());
        let xc = x.clone();
        let r = check_gradient(|wt| project(ours(xc.clone(), wt), seed + 2), &weight, &linear)
            .unwrap();
        prop_assert!(r.within(TOL).is_ok(), "weight: {}", r.within(TOL).unwrap_err());
        let run = |f: &dyn Fn(Tensor<4>, Tensor<4>) -> Tensor<4>| {
            let (xg, wg) = (x.clone().require_grad(), weight.clone().require_grad());
            let y = f(xg.clone(), wg.clone());
            let grads = project(y.clone(), seed + 2).backward();
            [y, xg.grad(&grads).unwrap(), wg.grad(&grads).unwrap()]
                .map(|t| to_f64_vec(t).unwrap())
        };
        let (a, e) = (run(&ours), run(&burns));
        for (a, e) in a.iter().zip(&e) {
            prop_assert_eq!(a.len(), e.len());
            for (a, e) in a.iter().zip(e) {
                prop_assert!((a - e).abs() < 1e-12 * (1.0 + e.abs()), "{a} vs {e}");
            }
        }
    }
}

/// The hand-written VJPs of the modulated convolution (w.r.t. input and styles, all four
/// modes, 3×3 and 1×1) equal autodiff's.
#[test]
fn hand_written_modulated_conv_vjp_equals_autodiff() {
    let d = dev();
    let x = randn(30, [2, 3, 5, 5], &d);
    let s = randn(31, [2, 3], &d) + 1.0;
    for k in [3, 1] {
        let w = randn(32, [4, 3, k, k], &d);
        for (up, demod) in [(false, true), (true, true), (false, false), (true, false)] {
            if up && k == 1 {
                continue;
            }
            let (xg, sg) = (x.clone().require_grad(), s.clone().require_grad());
            let y = modulated_conv2d(
                xg.clone(),
                w.clone(),
                sg.clone(),
                demod,
                up,
                ModconvForm::Fused,
            );
            let r = randn(33, y.dims(), &d);
            let grads = (y * r.clone()).sum().backward();
            let (dx, ds) = modulated_conv2d_vjp(&x, &w, &s, demod, up, r);
            let (a, h) = (
                to_f64_vec(xg.grad(&grads).unwrap()).unwrap(),
                to_f64_vec(dx).unwrap(),
            );
            assert_eq!(a.len(), h.len());
            for (p, q) in a.iter().zip(&h) {
                assert!(
                    (p - q).abs() < 1e-11 * (1.0 + p.abs()),
                    "dx k {k} up {up} demod {demod}: {p} vs {q}"
                );
            }
            let (a, h) = (
                to_f64_vec(sg.grad(&grads).unwrap()).unwrap(),
                to_f64_vec(ds).unwrap(),
            );
            for (p, q) in a.iter().zip(&h) {
                assert!(
                    (p - q).abs() < 1e-11 * (1.0 + p.abs()),
                    "ds k {k} up {up} demod {demod}: {p} vs {q}"
                );
            }
        }
    }
}

#[test]
fn minibatch_stddev_gradient_and_hand_written_vjp() {
    let d = dev();
    let x = randn(11, [4, 4, 3, 3], &d);
    // Ridders' extrapolation from ε = 1e-3: one central difference at 1e-6 rounds to
    // ~1.5e-9 absolute here (f ≈ 10), 1e-5 relative on a 7.6e-5 component.
    let ridders = GradCheckOptions {
        eps: 1e-3,
        difference: Difference::RIDDERS,
        ..opts()
    };
    for (g, f) in [(4, 1), (2, 2)] {
        check_gradient(|x| project(minibatch_stddev(x, g, f), 12), &x, &ridders)
            .unwrap()
            .within(TOL)
            .unwrap();
        // Hand-written VJP equals autodiff's.
        let xg = x.clone().require_grad();
        let y = minibatch_stddev(xg.clone(), g, f);
        let r = randn(12, y.dims(), &d);
        let grads = (y * r.clone()).sum().backward();
        let auto = to_f64_vec(xg.grad(&grads).unwrap()).unwrap();
        let hand = to_f64_vec(minibatch_stddev_input_vjp(&x, r, g, f)).unwrap();
        for (a, h) in auto.iter().zip(&hand) {
            assert!((a - h).abs() < 1e-12, "{a} vs {h}");
        }
    }
}

#[test]
fn equalized_linear_gradients() {
    let d = dev();
    let mut rng = StdRng::seed_from_u64(13);
    let layer = EqualizedLinear::new(5, 4, true, 0.5, 0.01, true, &mut rng, &d);
    let x = randn(14, [3, 5], &d);
    check_gradient(|x| project(layer.forward(x), 15), &x, &opts())
        .unwrap()
        .within(TOL)
        .unwrap();
    let w0 = layer.weight.val();
    let r = check_gradient(
        |w| {
            let mut l = layer.clone();
            l.weight = Param::initialized(ParamId::new(), w);
            project(l.forward(x.clone()), 15)
        },
        &w0,
        &opts(),
    )
    .unwrap();
    r.within(TOL).unwrap();
    // Equalised lr: the effective weight is W · lr_mul / √fan_in.
    assert!((layer.weight_gain - 0.01 / 5f64.sqrt()).abs() < 1e-15);
}

fn tiny_d(d: &Device) -> Discriminator {
    let cfg = DiscriminatorConfig::new()
        .with_resolution(8)
        .with_channels(2)
        .with_channel_base(32)
        .with_channel_max(4)
        .with_mbstd_group_size(2);
    Discriminator::new(&cfg, 3, d).unwrap()
}

#[test]
fn hand_written_input_gradient_equals_autodiff() {
    let d = dev();
    let disc = tiny_d(&d);
    let x = randn(16, [4, 2, 8, 8], &d);
    let xg = x.clone().require_grad();
    let (logits, tape) = disc.forward_with_tape(xg.clone()).unwrap();
    let grads = logits.sum().backward();
    let auto = to_f64_vec(xg.grad(&grads).unwrap()).unwrap();
    let hand = to_f64_vec(disc.input_gradient(&tape)).unwrap();
    let scale = auto.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for (a, h) in auto.iter().zip(&hand) {
        assert!((a - h).abs() <= 1e-12 * scale, "{a} vs {h}");
    }
}

#[test]
fn r1_theta_gradient_matches_finite_differences() {
    let d = dev();
    let disc = tiny_d(&d);
    let x = randn(17, [4, 2, 8, 8], &d);
    let gamma = 4.0;
    let r1_of = |disc: &Discriminator| {
        let (_, tape) = disc.forward_with_tape(x.clone()).unwrap();
        r1_penalty(disc, &tape, gamma)
    };
    type Set4 = fn(&mut Discriminator, Tensor<4>);
    let conv_setters: [(&str, Set4); 5] = [
        ("fromrgb", |m, t| {
            m.blocks[0].fromrgb.as_mut().unwrap().weight = Param::initialized(ParamId::new(), t)
        }),
        ("conv0", |m, t| {
            m.blocks[0].conv0.weight = Param::initialized(ParamId::new(), t)
        }),
        ("conv1", |m, t| {
            m.blocks[0].conv1.weight = Param::initialized(ParamId::new(), t)
        }),
        ("skip", |m, t| {
            m.blocks[0].skip.weight = Param::initialized(ParamId::new(), t)
        }),
        ("conv", |m, t| {
            m.conv.weight = Param::initialized(ParamId::new(), t)
        }),
    ];
    for (name, set) in conv_setters {
        let w0 = match name {
            "fromrgb" => disc.blocks[0].fromrgb.as_ref().unwrap().weight.val(),
            "conv0" => disc.blocks[0].conv0.weight.val(),
            "conv1" => disc.blocks[0].conv1.weight.val(),
            "skip" => disc.blocks[0].skip.weight.val(),
            _ => disc.conv.weight.val(),
        };
        let f = |w: Tensor<4>| {
            let mut m = disc.clone();
            set(&mut m, w);
            r1_of(&m)
        };
        let r = check_directional(f, &w0, 4, &opts()).unwrap();
        r.within(1e-5).map_err(|e| format!("{name}: {e}")).unwrap();
    }
    let fc0 = disc.fc.weight.val();
    let r = check_directional(
        |w: Tensor<2>| {
            let mut m = disc.clone();
            m.fc.weight = Param::initialized(ParamId::new(), w);
            r1_of(&m)
        },
        &fc0,
        4,
        &opts(),
    )
    .unwrap();
    r.within(1e-5).unwrap();
    // conv0's bias reaches R1 only through the minibatch-stddev VJP (the leaky-ReLU masks
    // are piecewise constant), so its gradients are tiny: 4.2e-9 … 4.8e-7 against R1 ≈ 0.34.
    // Central differences cannot resolve those to 1e-5 relative: their roundoff is
    // ~ε_mach·|R1|/ε (measured abs error 1.9e-11 at ε = 1e-6, 3.8e-12 at ε = 1e-5, growing
    // again to 6.9e-10 at 1e-3 from truncation), so coordinate 0 read 1.9e-3 relative with
    // the default floor of 1e-8. Checked at ε = 1e-5 with the relative-error floor set so
    // that the allowed absolute error is 10× that roundoff bound (7.4e-11 here: 1.8% of the
    // smallest coordinate, 1.5e-4 of the largest).
    let b0 = disc.blocks[0].conv0.bias.as_ref().unwrap().val();
    let bias_r1 = |b: Tensor<1>| {
        let mut m = disc.clone();
        m.blocks[0].conv0.bias = Some(Param::initialized(ParamId::new(), b));
        r1_of(&m)
    };
    let eps = 1e-5;
    let tol = 1e-5;
    let r1_value = to_f64_vec(bias_r1(b0.clone())).unwrap()[0].abs();
    let roundoff = f64::EPSILON * r1_value / eps;
    let bias_opts = GradCheckOptions {
        eps,
        rel_floor: 10.0 * roundoff / tol,
        ..GradCheckOptions::default()
    };
    let r = check_gradient(bias_r1, &b0, &bias_opts).unwrap();
    r.within(tol).unwrap();
}

fn tiny_g(d: &Device, seed: u64) -> Generator {
    let cfg = GeneratorConfig::new()
        .with_z_dim(4)
        .with_w_dim(4)
        .with_mapping_layers(1)
        .with_resolution(8)
        .with_channels(2)
        .with_channel_base(32)
        .with_channel_max(4);
    let mut g = Generator::new(&cfg, seed, d).unwrap();
    // Non-zero noise strengths (they start at 0) so the noise path is exercised too.
    for blk in &mut g.synthesis.blocks {
        for layer in blk.conv0.iter_mut().chain([&mut blk.conv1]) {
            layer.noise_strength =
                Param::initialized(ParamId::new(), tensor_from_f64(vec![0.3], [1], d));
        }
    }
    g
}

/// The exact path-length penalty at `ws` with a fixed running mean `a` (decay 0).
fn pl_of(s: &SynthesisNetwork, ws: Tensor<3>, y: &Tensor<4>, a: f64) -> Tensor<1> {
    let mut rng = StdRng::seed_from_u64(0);
    path_length_penalty(s, ws, y.clone(), NoiseMode::Random, &mut rng, a, 0.0)
        .unwrap()
        .penalty
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 3,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5047_414e),
        ..ProptestConfig::default()
    })]

    /// `J_wᵀ y` (first-order autodiff w.r.t. ws) against central differences.
    #[test]
    fn synthesis_gradient_wrt_ws_matches_finite_differences(seed in any::<u64>()) {
        let d = dev();
        let g = tiny_g(&d, seed);
        let ws = randn(seed ^ 1, [2, g.num_ws(), 4], &d);
        let y = randn(seed ^ 2, [2, 2, 8, 8], &d) / 8.0;
        let rng = StdRng::seed_from_u64(0);
        let f = |ws: Tensor<3>| {
            (g.synthesis.forward(ws, NoiseMode::Random, &mut rng.clone()) * y.clone()).sum()
        };
        let r = check_gradient(f, &ws, &opts()).unwrap();
        prop_assert!(r.within(TOL).is_ok(), "{}", r.within(TOL).unwrap_err());
        // The hand-written J_wsᵀ y equals autodiff's first-order gradient.
        let jt = path_jacobian_transpose(&g.synthesis, ws.clone(), y.clone(), NoiseMode::Random, &mut rng.clone());
        let jt = to_f64_vec(jt).unwrap();
        let scale = r.analytic.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (k, a) in r.coords.iter().zip(&r.analytic) {
            prop_assert!((jt[*k] - a).abs() <= 1e-12 * scale, "{} vs {a}", jt[*k]);
        }
    }

    /// The path-length penalty's θ-gradient (backward through the hand-written J_wsᵀ y)
    /// against central differences in θ, for the synthesis weights (plain, upsampling and
    /// toRGB modulated convolutions), an affine (style) layer, the constant input, and ws
    /// itself (the route to the mapping network).
    #[test]
    fn path_length_theta_gradient_matches_finite_differences(seed in any::<u64>()) {
        let d = dev();
        let g = tiny_g(&d, seed);
        let ws = randn(seed ^ 3, [2, g.num_ws(), 4], &d);
        let y = randn(seed ^ 4, [2, 2, 8, 8], &d) / 8.0;
        let a = 0.05;
        let s0 = g.synthesis.clone();
        type Set4 = fn(&mut SynthesisNetwork, Tensor<4>);
        let setters: [(&str, Set4); 3] = [
            ("conv0 (up)", |s, t| s.blocks[1].conv0.as_mut().unwrap().weight = Param::initialized(ParamId::new(), t)),
            ("conv1", |s, t| s.blocks[1].conv1.weight = Param::initialized(ParamId::new(), t)),
            ("torgb", |s, t| s.blocks[1].torgb.weight = Param::initialized(ParamId::new(), t)),
        ];
        for (i, (name, set)) in setters.into_iter().enumerate() {
            let w0 = match i {
                0 => s0.blocks[1].conv0.as_ref().unwrap().weight.val(),
                1 => s0.blocks[1].conv1.weight.val(),
                _ => s0.blocks[1].torgb.weight.val(),
            };
            let f = |w: Tensor<4>| {
                let mut s = s0.clone();
                set(&mut s, w);
                pl_of(&s, ws.clone(), &y, a)
            };
            let r = check_directional(f, &w0, 3, &opts()).unwrap();
            prop_assert!(r.within(PL_TOL).is_ok(), "{name}: {}", r.within(PL_TOL).unwrap_err());
        }
        let aff0 = s0.blocks[0].conv1.affine.weight.val();
        let r = check_directional(
            |w: Tensor<2>| {
                let mut s = s0.clone();
                s.blocks[0].conv1.affine.weight = Param::initialized(ParamId::new(), w);
                pl_of(&s, ws.clone(), &y, a)
            },
            &aff0,
            3,
            &opts(),
        )
        .unwrap();
        prop_assert!(r.within(PL_TOL).is_ok(), "affine: {}", r.within(PL_TOL).unwrap_err());
        let c0 = s0.blocks[0].const_input.as_ref().unwrap().val();
        let r = check_directional(
            |c: Tensor<3>| {
                let mut s = s0.clone();
                s.blocks[0].const_input = Some(Param::initialized(ParamId::new(), c));
                pl_of(&s, ws.clone(), &y, a)
            },
            &c0,
            3,
            &opts(),
        )
        .unwrap();
        prop_assert!(r.within(PL_TOL).is_ok(), "const: {}", r.within(PL_TOL).unwrap_err());
        let r = check_directional(|ws: Tensor<3>| pl_of(&s0, ws, &y, a), &ws, 3, &opts()).unwrap();
        prop_assert!(r.within(PL_TOL).is_ok(), "ws: {}", r.within(PL_TOL).unwrap_err());
    }
}

/// Tolerance of the path-length θ-gradient checks.
const PL_TOL: f64 = 1e-6;
