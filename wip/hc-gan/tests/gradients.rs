//! f64 gradient property tests (central differences, `hc_geom::gradcheck`). Own binary: the
//! CPU device's float dtype is a per-process setting.

use burn::module::{Param, ParamId};
use burn::tensor::{Device, Tensor};
use hc_gan::DiscriminatorConfig;
use hc_gan::discriminator::Discriminator;
use hc_gan::layers::EqualizedLinear;
use hc_gan::layers::fir::{blur, blur_input_vjp, downsample2d, upsample2d};
use hc_gan::layers::mbstd::{minibatch_stddev, minibatch_stddev_input_vjp};
use hc_gan::layers::modconv::modulated_conv2d;
use hc_gan::r1::r1_penalty;
use hc_gan::rng::{normal_tensor, to_f64_vec};
use hc_geom::gradcheck::{GradCheckOptions, check_directional, check_gradient};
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

#[test]
fn modulated_conv_with_demodulation_gradients() {
    let d = dev();
    let x = randn(1, [2, 3, 5, 5], &d);
    let w = randn(2, [4, 3, 3, 3], &d);
    let s = randn(3, [2, 3], &d) + 1.0;
    for up in [false, true] {
        for demod in [true, false] {
            let (w1, s1) = (w.clone(), s.clone());
            let r = check_gradient(
                |x| project(modulated_conv2d(x, w1.clone(), s1.clone(), demod, up), 7),
                &x,
                &opts(),
            )
            .unwrap();
            r.within(TOL).unwrap();
            let (x1, s1) = (x.clone(), s.clone());
            let r = check_gradient(
                |w| project(modulated_conv2d(x1.clone(), w, s1.clone(), demod, up), 7),
                &w,
                &opts(),
            )
            .unwrap();
            r.within(TOL).unwrap();
            let (x1, w1) = (x.clone(), w.clone());
            let r = check_gradient(
                |s| project(modulated_conv2d(x1.clone(), w1.clone(), s, demod, up), 7),
                &s,
                &opts(),
            )
            .unwrap();
            r.within(TOL).unwrap();
        }
    }
    // Shapes: same-size and 2× upsampling.
    let y = modulated_conv2d(x.clone(), w.clone(), s.clone(), true, true);
    assert_eq!(y.dims(), [2, 4, 10, 10]);
}

#[test]
fn demodulation_normalises_output_channels() {
    // With demodulation, each output channel's weights have unit norm per sample, so scaling
    // the styles of a sample leaves its output unchanged.
    let d = dev();
    let x = randn(4, [2, 3, 6, 6], &d);
    let w = randn(5, [4, 3, 3, 3], &d);
    let s = randn(6, [2, 3], &d);
    let a = modulated_conv2d(x.clone(), w.clone(), s.clone(), true, false);
    let b = modulated_conv2d(x, w, s * 3.5, true, false);
    let (a, b) = (to_f64_vec(a).unwrap(), to_f64_vec(b).unwrap());
    for (p, q) in a.iter().zip(&b) {
        assert!((p - q).abs() < 1e-9 * (1.0 + p.abs()), "{p} vs {q}");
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
}

#[test]
fn minibatch_stddev_gradient_and_hand_written_vjp() {
    let d = dev();
    let x = randn(11, [4, 4, 3, 3], &d);
    for (g, f) in [(4, 1), (2, 2)] {
        check_gradient(|x| project(minibatch_stddev(x, g, f), 12), &x, &opts())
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
    let b0 = disc.blocks[0].conv0.bias.as_ref().unwrap().val();
    let r = check_gradient(
        |b: Tensor<1>| {
            let mut m = disc.clone();
            m.blocks[0].conv0.bias = Some(Param::initialized(ParamId::new(), b));
            r1_of(&m)
        },
        &b0,
        &opts(),
    )
    .unwrap();
    r.within(1e-5).unwrap();
}
