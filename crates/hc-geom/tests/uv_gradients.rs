//! f64 property tests of the differentiable UV sampler: gradients w.r.t. the map and the
//! UV coordinates equal central differences; a constant map samples to the constant with
//! zero UV gradient; the graph agrees with the CPU twin.
//!
//! Every device in this binary comes from `cpu_f64_autodiff()` (device settings are per
//! process and fixed by the first tensor).

use burn::tensor::{Device, Tensor};
use glam::Vec2;
use hc_geom::backend::cpu_f64_autodiff;
use hc_geom::gradcheck::{GradCheckOptions, check_gradient, f64_tensor};
use hc_geom::uv::{UvMap, sample_bilinear, sample_bilinear_cpu, uv_to_pixel};
use proptest::prelude::*;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const TOL: f64 = 1e-6;

fn dev() -> Device {
    cpu_f64_autodiff().unwrap()
}

/// `n` UVs in `[−0.2, 1.2]²` (so the clamped border is exercised) whose texel positions
/// stay 1e-3 away from the integer lines where the bilinear gradient jumps.
fn uvs_off_kinks(n: usize, w: usize, h: usize, rng: &mut StdRng) -> Vec<f64> {
    let mut out = Vec::with_capacity(2 * n);
    while out.len() < 2 * n {
        let uv = Vec2::new(rng.random_range(-0.2..1.2), rng.random_range(-0.2..1.2));
        let p = uv_to_pixel(uv, w, h);
        let near = |t: f32| (t - t.round()).abs() < 1e-3;
        if !near(p.x) && !near(p.y) {
            out.extend([uv.x as f64, uv.y as f64]);
        }
    }
    out
}

fn random(n: usize, rng: &mut StdRng) -> Vec<f64> {
    (0..n).map(|_| rng.random_range(-1.0..1.0)).collect()
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 8,
        failure_persistence: None,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5556_5361_6d70),
        ..ProptestConfig::default()
    })]

    #[test]
    fn sampler_gradients_match_finite_differences(
        b in 1usize..3, c in 1usize..4, h in 2usize..6, w in 2usize..7, n in 1usize..6,
        seed in 0u64..1000,
    ) {
        let d = dev();
        let mut rng = StdRng::seed_from_u64(seed);
        let map_vals = random(b * c * h * w, &mut rng);
        let uv_vals = uvs_off_kinks(n, w, h, &mut rng);
        let weights = f64_tensor(random(b * n * c, &mut rng), [b, n, c], &d);
        let map = f64_tensor(map_vals.clone(), [b, c, h, w], &d);
        let uv = f64_tensor(uv_vals.clone(), [n, 2], &d);
        let (wm, uvc) = (weights.clone(), uv.clone());
        let by_map = check_gradient(
            move |m: Tensor<4>| (sample_bilinear(m, uvc.clone()).unwrap() * wm.clone()).sum(),
            &map,
            &GradCheckOptions::default(),
        ).unwrap();
        prop_assert!(by_map.within(TOL).is_ok(), "map: {:?}", by_map.within(TOL));
        let (wu, mapc) = (weights, map);
        let by_uv = check_gradient(
            move |u: Tensor<2>| (sample_bilinear(mapc.clone(), u).unwrap() * wu.clone()).sum(),
            &uv,
            &GradCheckOptions::default(),
        ).unwrap();
        prop_assert!(by_uv.within(TOL).is_ok(), "uv: {:?}", by_uv.within(TOL));
    }
}

#[test]
fn constant_map_samples_to_the_constant_with_zero_uv_gradient() {
    let d = dev();
    let (b, c, h, w, n) = (2, 3, 4, 5, 7);
    let mut rng = StdRng::seed_from_u64(7);
    let consts = [0.25, -1.5, 3.0];
    let vals: Vec<f64> = (0..b * c * h * w)
        .map(|i| consts[(i / (h * w)) % c])
        .collect();
    let map = f64_tensor(vals, [b, c, h, w], &d);
    let uv = f64_tensor(random(2 * n, &mut rng), [n, 2], &d).require_grad();
    let out = sample_bilinear(map, uv.clone()).unwrap();
    let got = out.clone().into_data().try_into_vec_as::<f64>().unwrap();
    for (i, g) in got.iter().enumerate() {
        assert!((g - consts[i % c]).abs() < 1e-12, "{g}");
    }
    let grads = (out * f64_tensor(random(b * n * c, &mut rng), [b, n, c], &d))
        .sum()
        .backward();
    let g = uv
        .grad(&grads)
        .unwrap()
        .into_data()
        .try_into_vec_as::<f64>()
        .unwrap();
    assert!(g.iter().all(|x| x.abs() < 1e-12), "{g:?}");
}

#[test]
fn graph_sampler_matches_the_cpu_twin_and_reproduces_texels() {
    let d = dev();
    let (c, h, w) = (2, 4, 6);
    let mut rng = StdRng::seed_from_u64(3);
    let vals = random(c * h * w, &mut rng);
    let map = UvMap::new(c, h, w, vals.iter().map(|&v| v as f32).collect()).unwrap();
    let mut uvs: Vec<Vec2> = (0..20)
        .map(|_| Vec2::new(rng.random_range(-0.3..1.3), rng.random_range(-0.3..1.3)))
        .collect();
    // Texel centres sample exactly their texel.
    uvs.push(Vec2::new(2.5 / 6.0, 1.0 - 1.5 / 4.0));
    let cpu = sample_bilinear_cpu(&map, &uvs);
    assert!((cpu[40] - map.at(0, 1, 2)).abs() < 1e-6);
    assert!((cpu[41] - map.at(1, 1, 2)).abs() < 1e-6);
    let uv_flat: Vec<f64> = uvs.iter().flat_map(|u| [u.x as f64, u.y as f64]).collect();
    let graph = sample_bilinear(
        f64_tensor(vals, [1, c, h, w], &d),
        f64_tensor(uv_flat, [uvs.len(), 2], &d),
    )
    .unwrap()
    .into_data()
    .try_into_vec_as::<f64>()
    .unwrap();
    for (a, b) in graph.iter().zip(&cpu) {
        assert!((a - *b as f64).abs() < 1e-5, "{a} vs {b}");
    }
    assert!(
        sample_bilinear(
            f64_tensor(vec![0.0; 4], [1, 1, 2, 2], &d),
            f64_tensor(vec![0.0; 3], [1, 3], &d)
        )
        .is_err()
    );
}
