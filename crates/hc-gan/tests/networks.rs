//! Forward-pass properties of mapping, synthesis and discriminator on tiny configs (f32).

use burn::tensor::{Device, Tensor};
use hc_gan::mapping::normalize_2nd_moment;
use hc_gan::rng::{normal_tensor, to_f64_vec};
use hc_gan::{Discriminator, DiscriminatorConfig, Generator, GeneratorConfig, NoiseMode};
use rand::SeedableRng;
use rand::rngs::StdRng;

fn tiny(res: usize, channels: usize) -> GeneratorConfig {
    GeneratorConfig::new()
        .with_z_dim(8)
        .with_w_dim(8)
        .with_mapping_layers(2)
        .with_resolution(res)
        .with_channels(channels)
        .with_channel_base(64)
        .with_channel_max(8)
}

fn rng(s: u64) -> StdRng {
    StdRng::seed_from_u64(s)
}

fn max_abs_diff(a: Tensor<4>, b: Tensor<4>) -> f64 {
    let (a, b) = (to_f64_vec(a).unwrap(), to_f64_vec(b).unwrap());
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn any_power_of_two_resolution_gives_c_channel_maps() {
    let device = Device::flex();
    for (res, c) in [(4, 6), (8, 6), (16, 1)] {
        let g = Generator::new(&tiny(res, c), 1, &device).unwrap();
        assert_eq!(g.num_ws(), 2 * (res.trailing_zeros() as usize - 1));
        let z = normal_tensor(&mut rng(2), [3, 8], &device);
        let img = g.forward(z, 1.0, NoiseMode::Random, &mut rng(3));
        assert_eq!(img.dims(), [3, c, res, res]);
        assert!(to_f64_vec(img).unwrap().iter().all(|v| v.is_finite()));
        let dcfg = DiscriminatorConfig::matching(&tiny(res, c)).with_mbstd_group_size(3);
        let d = Discriminator::new(&dcfg, 4, &device).unwrap();
        let x = normal_tensor(&mut rng(5), [3, c, res, res], &device);
        assert_eq!(d.forward(x).unwrap().dims(), [3, 1]);
    }
}

#[test]
fn latent_normalisation_is_scale_invariant() {
    let device = Device::flex();
    let z = normal_tensor(&mut rng(6), [4, 8], &device);
    let a = normalize_2nd_moment(z.clone());
    let b = normalize_2nd_moment(z * 7.0);
    let (a, b) = (to_f64_vec(a).unwrap(), to_f64_vec(b).unwrap());
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-5);
    }
    // Unit second moment per row.
    for row in a.chunks(8) {
        let m: f64 = row.iter().map(|v| v * v).sum::<f64>() / 8.0;
        assert!((m - 1.0).abs() < 1e-5);
    }
}

#[test]
fn truncation_to_zero_maps_every_latent_to_w_avg() {
    let device = Device::flex();
    let mut g = Generator::new(&tiny(8, 2), 1, &device).unwrap();
    // Track w_avg from a batch, so it is non-trivial.
    let w = g
        .mapping
        .forward(normal_tensor(&mut rng(7), [16, 8], &device));
    g.mapping = g.mapping.clone().update_w_avg(&w);
    let expected: Vec<f64> = {
        let m = to_f64_vec(w.mean_dim(0)).unwrap();
        m.iter().map(|v| v * (1.0 - 0.995)).collect()
    };
    let got = to_f64_vec(g.mapping.w_avg.val()).unwrap();
    for (a, b) in expected.iter().zip(&got) {
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }
    let z1 = normal_tensor(&mut rng(8), [2, 8], &device);
    let z2 = normal_tensor(&mut rng(9), [2, 8], &device);
    let a = g.forward(z1.clone(), 0.0, NoiseMode::Const, &mut rng(1));
    let b = g.forward(z2, 0.0, NoiseMode::Const, &mut rng(1));
    assert!(max_abs_diff(a.clone(), b) < 1e-5);
    // ψ = 1 is no truncation: different latents differ.
    let c = g.forward(z1, 1.0, NoiseMode::Const, &mut rng(1));
    assert!(max_abs_diff(a, c) > 1e-4);
}

#[test]
fn noise_modes_behave() {
    let device = Device::flex();
    let mut g = Generator::new(&tiny(8, 1), 1, &device).unwrap();
    // Give the noise a strength so that it matters.
    for blk in g.synthesis.blocks.iter_mut() {
        blk.conv1.noise_strength = blk.conv1.noise_strength.clone().map(|t| t + 0.5);
    }
    let z = normal_tensor(&mut rng(10), [2, 8], &device);
    let c1 = g.forward(z.clone(), 1.0, NoiseMode::Const, &mut rng(1));
    let c2 = g.forward(z.clone(), 1.0, NoiseMode::Const, &mut rng(2));
    assert!(max_abs_diff(c1.clone(), c2) < 1e-6);
    let r1 = g.forward(z.clone(), 1.0, NoiseMode::Random, &mut rng(1));
    let r2 = g.forward(z.clone(), 1.0, NoiseMode::Random, &mut rng(2));
    assert!(max_abs_diff(r1, r2) > 1e-4);
    let n1 = g.forward(z, 1.0, NoiseMode::None, &mut rng(1));
    assert!(max_abs_diff(n1, c1) > 1e-4);
}

#[test]
fn style_mixing_swaps_the_tail_of_ws() {
    let device = Device::flex();
    let g = Generator::new(&tiny(16, 1), 1, &device).unwrap();
    let z = normal_tensor(&mut rng(11), [2, 8], &device);
    let z2 = normal_tensor(&mut rng(12), [2, 8], &device);
    let (ws, w) = g.mixed_ws(z.clone(), z2.clone(), 0.0, &mut rng(1));
    let n = g.num_ws();
    let w_b = hc_gan::mapping::broadcast(w, n);
    let d: f64 = to_f64_vec((ws - w_b.clone()).abs().sum()).unwrap()[0];
    assert_eq!(d, 0.0);
    let (ws, _) = g.mixed_ws(z, z2.clone(), 1.0, &mut rng(1));
    let w2 = hc_gan::mapping::broadcast(g.mapping.forward(z2), n);
    // Every row is either the first or the second latent's w, first at index 0, second last.
    let first = to_f64_vec(
        (ws.clone().narrow(1, 0, 1) - w_b.narrow(1, 0, 1))
            .abs()
            .sum(),
    )
    .unwrap()[0];
    let last = to_f64_vec(
        (ws.narrow(1, n - 1, 1) - w2.narrow(1, n - 1, 1))
            .abs()
            .sum(),
    )
    .unwrap()[0];
    assert_eq!(first, 0.0);
    assert_eq!(last, 0.0);
}

#[test]
fn activations_are_clamped() {
    let device = Device::flex();
    let cfg = tiny(8, 1).with_conv_clamp(Some(0.05));
    let g = Generator::new(&cfg, 1, &device).unwrap();
    let z = normal_tensor(&mut rng(13), [2, 8], &device);
    // With a tiny clamp the output (sum of two clamped toRGB contributions, one upsampled
    // with a filter of unit DC gain and max tap sum ≤ 1) stays within a small bound.
    let img = g.forward(z, 1.0, NoiseMode::None, &mut rng(1));
    let m = to_f64_vec(img)
        .unwrap()
        .iter()
        .fold(0.0f64, |a, v| a.max(v.abs()));
    assert!(m <= 0.05 * 2.0 + 1e-6, "max |img| = {m}");
}
