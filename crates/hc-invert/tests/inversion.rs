//! Inversion on maps generated from known latents: recovery from all texels and from 30 %
//! of them by a generator trained here on a small synthetic distribution, the 3D route
//! against a partial point cloud (with and without noise optimisation), region transfer,
//! bad input.
//!
//! The recovery check trains a tiny generator (16², 3 channels) on smooth random blobs
//! with hc-gan's `Trainer`, checks it really learnt them (random-feature MMD² far below the
//! untrained generator's), then inverts maps it generates from known latents. The other
//! tests use fixed random weights (`Generator::new` with a seed): a legitimate generator of
//! maps from known latents, and cheaper.

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use glam::Vec3;
use hc_gan::dataset::{MapDataset, Normalization};
use hc_gan::metrics::{RandomFeatures, map_median_bandwidth, map_mmd2};
use hc_gan::rng::{normal_tensor, tensor_from_f64, to_f64_vec};
use hc_gan::{Generator, GeneratorConfig, NoiseMode, checkpoint};
use hc_invert::project::latent_to_ws;
use hc_invert::{
    LatentSpace, MapLayout, MapLoss, MapTarget, PointTerm, PointsConfig, PointsInverter,
    ProjectConfig, Schedule, UvTemplate, blend_regions, invert_points, project,
};
use hc_optim::head::procedural::{ProceduralConfig, ProceduralHead};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

#[path = "common/fixture.rs"]
mod fixture;

fn device() -> Device {
    Device::flex().autodiff()
}

fn generator_config(res: usize, channels: usize) -> GeneratorConfig {
    GeneratorConfig::new()
        .with_z_dim(16)
        .with_w_dim(16)
        .with_mapping_layers(2)
        .with_resolution(res)
        .with_channels(channels)
        .with_channel_base(16 * res)
        .with_channel_max(16)
}

fn generator(res: usize, channels: usize, seed: u64, d: &Device) -> Generator {
    Generator::new(&generator_config(res, channels), seed, d)
        .unwrap()
        .no_grad()
}

/// `G(mapping(z))` for `n` seeded `z` with the fixed noise: `[n][C·R·R]`.
fn generated(g: &Generator, n: usize, seed: u64, d: &Device) -> Vec<Vec<f64>> {
    let z = normal_tensor(&mut StdRng::seed_from_u64(seed), [n, g.z_dim()], d);
    let ws = g.mapping.forward_ws(z, 1.0, None);
    let img = g
        .synthesis
        .forward(ws, NoiseMode::Const, &mut StdRng::seed_from_u64(0));
    let per: usize = img.dims()[1..].iter().product();
    to_f64_vec(img)
        .unwrap()
        .chunks(per)
        .map(|c| c.to_vec())
        .collect()
}

fn mse(a: &[f64], b: &[f64], keep: impl Fn(usize) -> bool) -> f64 {
    let (mut s, mut n) = (0.0, 0);
    for i in 0..a.len() {
        if keep(i) {
            s += (a[i] - b[i]).powi(2);
            n += 1;
        }
    }
    s / n as f64
}

#[test]
fn explicit_noise_synthesis_matches_the_generator_with_const_noise() {
    let d = device();
    let g = generator(16, 3, 1, &d);
    let z = normal_tensor(&mut StdRng::seed_from_u64(2), [2, 16], &d);
    let ws = g.mapping.forward_ws(z, 1.0, None);
    let a = g
        .synthesis
        .forward(ws.clone(), NoiseMode::Const, &mut StdRng::seed_from_u64(0));
    let maps = g.synthesis.const_noise_maps();
    let b = g.synthesis.forward_with_noise(ws.clone(), &maps).unwrap();
    // One forward pass serves both: the same operations, so the same bits.
    assert_eq!(to_f64_vec(a).unwrap(), to_f64_vec(b).unwrap());
    // Any maps of the right shapes run; a missing or mis-sized one is an error, not a panic.
    let doubled: Vec<_> = maps.iter().map(|m| m.clone() * 2.0).collect();
    assert!(g.synthesis.forward_with_noise(ws.clone(), &doubled).is_ok());
    assert!(
        g.synthesis
            .forward_with_noise(ws.clone(), &maps[1..])
            .is_err()
    );
    let mut wrong = maps.clone();
    wrong[0] = Tensor::zeros([1, 1, 3, 3], &d);
    assert!(g.synthesis.forward_with_noise(ws, &wrong).is_err());
}

fn config(steps: usize, space: LatentSpace) -> ProjectConfig {
    ProjectConfig {
        steps,
        space,
        w_avg_samples: 2000,
        ..ProjectConfig::default()
    }
}

/// The committed trained generator (see `tests/common/fixture.rs`), its config checked
/// against the fixture's recipe and its weights against the recorded hash.
fn trained_generator(d: &Device) -> Generator {
    let dir = fixture::fixture_dir();
    let config = checkpoint::load_config(&dir).unwrap();
    assert_eq!(
        config,
        fixture::train_config(),
        "the fixture's config.json is not the recipe"
    );
    let latest = checkpoint::latest(&dir).unwrap().unwrap();
    assert_eq!(latest.step, fixture::STEPS);
    let g = checkpoint::load_generator(&dir, d).unwrap().0.no_grad();
    assert_eq!(
        fixture::weights_hash(&g),
        fixture::G_EMA_FNV1A,
        "g_ema.bpk does not hold the recorded weights (re-run examples/train_fixture.rs)"
    );
    g
}

/// Recovery of known latents on a trained generator (the committed fixture: 16², 3 channels,
/// trained by hc-gan's `Trainer` on smooth random blobs). First: it really is trained
/// (random-feature MMD² to held-out blobs far below the untrained generator's of the same
/// seed). Then maps it generates from two known latents are inverted from all texels and
/// from a random 30 % of them; errors are printed (`--nocapture`). Measured (W, 150
/// steps, noise optimised; MSE in normalised units): MMD² 4.4e-3 trained vs 3.0e-1
/// untrained; map 0: all texels 4.8e-3 (mean map 0.63), 30 %: observed 2.6e-3,
/// unobserved 3.6e-3 (mean map 0.62); map 1: 2.6e-3 (0.34), 3.0e-3 / 3.6e-3 (0.34); fixed
/// noise, 30 %: unobserved 5.9e-3; W+ all texels 3.5e-3.
#[test]
fn inversion_recovers_generated_maps_from_all_and_from_30_percent_of_texels() {
    let d = device();
    let (res, c) = (fixture::RES, fixture::CHANNELS);
    let g = trained_generator(&d);
    let untrained = Generator::new(
        &fixture::generator_config(),
        fixture::train_config().seed,
        &d,
    )
    .unwrap()
    .no_grad();
    let data = MapDataset::from_raw(fixture::training_maps(), c, res).unwrap();
    let nz = Normalization::load(&fixture::fixture_dir().join("normalization.json")).unwrap();
    // (serde_json's float parsing may differ from the written value in the last ulp.)
    let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
    assert!(
        close(nz.mean(), data.normalization.mean()) && close(nz.std(), data.normalization.std()),
        "the fixture's normalization.json is not that of the blobs"
    );
    let held_out: Vec<Vec<f64>> = fixture::blobs(256, 2)
        .into_iter()
        .map(|m| {
            m.iter()
                .enumerate()
                .map(|(i, v)| (v - nz.mean()[i / (res * res)]) / nz.std()[i / (res * res)])
                .collect()
        })
        .collect();
    let feats = RandomFeatures::new(c * res * res, 64, 99);
    let bw = map_median_bandwidth(&feats, &held_out);
    let pool = generated(&g, 256, 11, &d);
    let mmd_trained = map_mmd2(&feats, &pool, &held_out, bw);
    let mmd_untrained = map_mmd2(&feats, &generated(&untrained, 256, 11, &d), &held_out, bw);
    eprintln!("fixture: MMD² trained {mmd_trained:.3e}, untrained {mmd_untrained:.3e}");
    assert!(
        mmd_trained < 0.25 * mmd_untrained,
        "the fixture did not learn the blobs: {mmd_trained} vs {mmd_untrained}"
    );

    let n = c * res * res;
    let mean_map: Vec<f64> = (0..n)
        .map(|i| pool.iter().map(|m| m[i]).sum::<f64>() / pool.len() as f64)
        .collect();
    let mut rng = StdRng::seed_from_u64(5);
    let mask: Vec<f64> = (0..res * res)
        .map(|_| if rng.random::<f64>() < 0.3 { 1.0 } else { 0.0 })
        .collect();
    let m = tensor_from_f64(mask.clone(), [1, 1, res, res], &d);
    let seen = |i: usize| mask[i % (res * res)] > 0.5;
    let cfg = config(INVERT_STEPS, LatentSpace::W);

    // Known latents → target maps; invert each from all texels and from 30 % of them.
    // Measured (150 steps, six targets of seed 12345): all-texel MSE / mean map's 0.038,
    // 0.0044, 0.0053, 0.0063, 0.011, 0.0020; unobserved 0.037, 0.0046, 0.0060, 0.0073,
    // 0.011, 0.0037. Target 0 is the hard one (26×), the others 90–500×: every target must
    // beat the mean map 20× (10× unobserved), and the median 50×.
    let truths = generated(&g, 6, 12345, &d);
    let mut ratios = Vec::new();
    for (k, truth) in truths.iter().enumerate() {
        let target = || tensor_from_f64(truth.clone(), [1, c, res, res], &d);
        let full = project(&g, MapTarget::new(target(), None).unwrap(), &cfg, &d).unwrap();
        let err_full = mse(&full.map, truth, |_| true);
        let err_mean = mse(&mean_map, truth, |_| true);
        assert_eq!(full.history.len(), INVERT_STEPS);
        assert!(full.history.last().unwrap().data < full.history[0].data);

        let part = project(
            &g,
            MapTarget::new(target(), Some(m.clone())).unwrap(),
            &cfg,
            &d,
        )
        .unwrap();
        let (obs, unobs, all) = (
            mse(&part.map, truth, seen),
            mse(&part.map, truth, |i| !seen(i)),
            mse(&part.map, truth, |_| true),
        );
        let mean_unobs = mse(&mean_map, truth, |i| !seen(i));
        eprintln!(
            "map {k}: all texels: MSE {err_full:.3e} (mean map {err_mean:.3e}); \
             30 %: observed {obs:.3e}, unobserved {unobs:.3e}, all {all:.3e} \
             (mean map unobserved {mean_unobs:.3e})"
        );
        ratios.push(err_full / err_mean);
        assert!(
            err_full < 0.05 * err_mean,
            "all texels: {err_full} vs mean map {err_mean}"
        );
        assert!(
            unobs < 0.1 * mean_unobs,
            "30 %: unobserved {unobs} vs mean map {mean_unobs}"
        );
    }
    ratios.sort_by(f64::total_cmp);
    let median = 0.5 * (ratios[2] + ratios[3]);
    assert!(median < 0.02, "median all-texel ratio {median}: {ratios:?}");

    // With the generator's own noise buffers (those the targets were made with) instead of
    // optimised noise maps: the same recovery, so the residual is the optimisation's, not
    // the noise's.
    let truth = &truths[0];
    let fixed = project(
        &g,
        MapTarget::new(
            tensor_from_f64(truth.clone(), [1, c, res, res], &d),
            Some(m.clone()),
        )
        .unwrap(),
        &ProjectConfig {
            optimize_noise: false,
            ..cfg.clone()
        },
        &d,
    )
    .unwrap();
    let (obs, unobs) = (
        mse(&fixed.map, truth, seen),
        mse(&fixed.map, truth, |i| !seen(i)),
    );
    eprintln!("30 %, fixed noise: observed {obs:.3e}, unobserved {unobs:.3e}");
    assert!(unobs < 0.1 * mse(&mean_map, truth, |i| !seen(i)));

    // W+ from all texels fits the observed values too.
    let plus = project(
        &g,
        MapTarget::new(tensor_from_f64(truth.clone(), [1, c, res, res], &d), None).unwrap(),
        &config(INVERT_STEPS, LatentSpace::WPlus),
        &d,
    )
    .unwrap();
    assert_eq!(plus.ws.len(), g.num_ws());
    let err_plus = mse(&plus.map, truth, |_| true);
    let err_mean = mse(&mean_map, truth, |_| true);
    eprintln!("W+: MSE {err_plus:.3e} (mean map {err_mean:.3e})");
    assert!(err_plus < 0.05 * err_mean);
}

const INVERT_STEPS: usize = 150;

#[test]
fn projector_schedule_follows_the_stylegan2_ada_ramps() {
    let s = Schedule::default();
    assert_eq!(s.learning_rate_at(0.0), 0.0);
    assert!((s.learning_rate_at(0.025) - 0.05).abs() < 1e-12);
    assert!((s.learning_rate_at(0.5) - 0.1).abs() < 1e-12);
    // Half way down the cosine: (1 − 0.875)/0.25 = ½ → ½ − ½cos(π/2) = ½.
    assert!((s.learning_rate_at(0.875) - 0.05).abs() < 1e-12);
    assert!((s.latent_noise_at(0.0, 2.0) - 0.1).abs() < 1e-12);
    assert!((s.latent_noise_at(0.375, 2.0) - 0.025).abs() < 1e-12);
    assert_eq!(s.latent_noise_at(0.8, 2.0), 0.0);
    assert_eq!(Schedule::constant(0.01).learning_rate_at(0.0), 0.01);
}

#[test]
fn bad_targets_are_typed_errors() {
    let d = device();
    let g = generator(8, 3, 1, &d);
    let t = tensor_from_f64(vec![0.0; 3 * 16 * 16], [1, 3, 16, 16], &d);
    let e = project(
        &g,
        MapTarget::new(t, None).unwrap(),
        &config(2, LatentSpace::W),
        &d,
    );
    assert!(
        e.unwrap_err()
            .to_string()
            .contains("generator makes [3, 8, 8]")
    );
    let t = tensor_from_f64(vec![0.0; 3 * 64], [1, 3, 8, 8], &d);
    let m = tensor_from_f64(vec![1.0; 2 * 64], [1, 2, 8, 8], &d);
    assert!(MapTarget::new(t.clone(), Some(m)).is_err());
    let m = tensor_from_f64(vec![0.0; 64], [1, 1, 8, 8], &d);
    assert!(
        MapTarget::new(t.clone(), Some(m))
            .unwrap_err()
            .to_string()
            .contains("observes no texel")
    );
}

/// A NaN or negative mask weight, or a non-finite target value where observed, is refused
/// with a message naming the value; a NaN where unobserved is ignored and the loss stays
/// finite.
#[test]
fn map_target_refuses_non_finite_values_where_observed() {
    let d = device();
    let t = tensor_from_f64(vec![0.5; 3 * 64], [1, 3, 8, 8], &d);
    let err = |t: Tensor<4>, m: Option<Tensor<4>>| MapTarget::new(t, m).unwrap_err().to_string();
    let mut nan_mask = vec![1.0; 64];
    nan_mask[5] = f64::NAN;
    let e = err(t.clone(), Some(tensor_from_f64(nan_mask, [1, 1, 8, 8], &d)));
    assert!(e.contains("mask value 5 is NaN"), "{e}");
    let mut negative = vec![1.0; 64];
    negative[7] = -1.0;
    let e = err(t.clone(), Some(tensor_from_f64(negative, [1, 1, 8, 8], &d)));
    assert!(e.contains("mask value 7 is -1"), "{e}");

    // Texel 9 of channel 1 is NaN, texel 10 of channel 2 infinite.
    let mut values = vec![0.5; 3 * 64];
    values[64 + 9] = f64::NAN;
    values[128 + 10] = f64::INFINITY;
    let holes = tensor_from_f64(values, [1, 3, 8, 8], &d);
    let e = err(holes.clone(), None);
    assert!(e.contains("target value 73 is NaN"), "{e}");
    let mut mask = vec![1.0; 64];
    mask[9] = 0.0;
    let e = err(
        holes.clone(),
        Some(tensor_from_f64(mask.clone(), [1, 1, 8, 8], &d)),
    );
    assert!(e.contains("target value 138 is inf"), "{e}");
    mask[10] = 0.0;
    let target = MapTarget::new(holes, Some(tensor_from_f64(mask, [1, 1, 8, 8], &d))).unwrap();
    let loss = target.distance(
        tensor_from_f64(vec![1.5; 3 * 64], [1, 3, 8, 8], &d),
        MapLoss::L1,
    );
    let loss = to_f64_vec(loss).unwrap()[0];
    assert!((loss - 1.0).abs() < 1e-6, "{loss}");
}

/// The 3D route on the coarse procedural head (1,094 vertices, its custom UV layout) and a
/// 6-channel (training-layout) generator: ground truth = template + the map of a known
/// latent; observed = the ground-truth vertices in front (z > 0) only.
#[test]
fn points_inversion_lowers_the_observed_distance_and_completes_the_head() {
    let d = device();
    let head = ProceduralHead::build(ProceduralConfig::coarse()).unwrap();
    // In working units (120 × metres), where the default prior weight is meant.
    let mesh = head.template.mesh.map_positions(|p| p * 120.0).unwrap();
    let template = UvTemplate::from_mesh(&mesh, &d).unwrap();
    let g = generator(8, 6, 21, &d);
    let norm = Normalization::new(vec![0.0; 6], vec![0.5; 6]).unwrap();
    let layout = MapLayout::Halves;
    let z = normal_tensor(&mut StdRng::seed_from_u64(77), [1, 16], &d);
    let w = g.mapping.forward(z).reshape([1, 1, 16]);
    let img = g
        .synthesis
        .forward_with_noise(latent_to_ws(w, g.num_ws()), &g.synthesis.const_noise_maps())
        .unwrap();
    let truth = template
        .displaced(layout.to_uv_map(img, &norm).unwrap())
        .unwrap();
    let truth = hc_geom::tensor::tensor_to_points(truth).unwrap();
    let front: Vec<Vec3> = truth.iter().copied().filter(|p| p.z > 0.0).collect();
    assert!(front.len() > 100 && front.len() < truth.len() - 100);
    let cfg = PointsConfig {
        steps: 60,
        map_scale: 1.0,
        w_avg_samples: 2000,
        term: PointTerm::PointToSurface,
        ..PointsConfig::default()
    };
    let fit = invert_points(&g, &norm, layout, &template, &front, &cfg, &d).unwrap();
    let back_err = |m: &[Vec3]| -> f64 {
        let (mut s, mut n) = (0.0, 0);
        for (p, q) in m.iter().zip(&truth) {
            if q.z <= 0.0 {
                s += (*p - *q).length() as f64;
                n += 1;
            }
        }
        s / n as f64
    };
    let start = template_error(&mesh, &truth);
    eprintln!(
        "3D: observed distance {:.3e} → {:.3e}; unobserved vertex error {:.3e} (template {:.3e}) (working units)",
        fit.distance_before,
        fit.distance_after,
        back_err(fit.mesh.positions()),
        start
    );
    assert_eq!(fit.mesh.num_vertices(), mesh.num_vertices());
    assert_eq!(fit.map_dims, [3, 8, 16]);
    assert!(fit.mesh.positions().iter().all(|p| p.is_finite()));
    assert!(fit.distance_after < 0.5 * fit.distance_before);
    assert!(fit.history.last().unwrap().data < fit.history[0].data);
    // Completion: the unseen back of the head moves toward the truth too.
    assert!(back_err(fit.mesh.positions()) < 0.7 * start);
}

/// The 3D route with the noise maps optimised (stylegan2-ada projector): a generator whose
/// noise strengths are made non-zero (untrained ones are 0, which would leave the data term
/// blind to the noise); the noise maps change, stay at zero mean and unit variance after
/// every step, and the observed distance still falls.
#[test]
fn points_inversion_optimises_the_noise_maps_and_keeps_them_normalised() {
    let d = device();
    let head = ProceduralHead::build(ProceduralConfig::coarse()).unwrap();
    let mesh = head.template.mesh.map_positions(|p| p * 120.0).unwrap();
    let template = UvTemplate::from_mesh(&mesh, &d).unwrap();
    let mut g = generator(8, 6, 21, &d);
    for blk in &mut g.synthesis.blocks {
        for l in blk.conv0.iter_mut().chain(std::iter::once(&mut blk.conv1)) {
            l.noise_strength = l.noise_strength.clone().map(|t| t.ones_like() * 0.2);
        }
    }
    let norm = Normalization::new(vec![0.0; 6], vec![0.5; 6]).unwrap();
    let layout = MapLayout::Halves;
    let z = normal_tensor(&mut StdRng::seed_from_u64(77), [1, 16], &d);
    let w = g.mapping.forward(z).reshape([1, 1, 16]);
    let img = g
        .synthesis
        .forward_with_noise(latent_to_ws(w, g.num_ws()), &g.synthesis.const_noise_maps())
        .unwrap();
    let truth = template
        .displaced(layout.to_uv_map(img, &norm).unwrap())
        .unwrap();
    let truth = hc_geom::tensor::tensor_to_points(truth).unwrap();
    let front: Vec<Vec3> = truth.iter().copied().filter(|p| p.z > 0.0).collect();
    let cfg = PointsConfig {
        steps: 40,
        map_scale: 1.0,
        w_avg_samples: 2000,
        optimize_noise: true,
        ..PointsConfig::default()
    };
    let mut inv = PointsInverter::new(&g, &norm, layout, &template, &front, &cfg, &d).unwrap();
    let start = inv.noises().unwrap();
    assert_eq!(start.len(), g.synthesis.const_noise_maps().len());
    let mut changed = 0.0f64;
    for _ in 0..cfg.steps {
        inv.step().unwrap();
        for n in inv.noises().unwrap() {
            let k = n.len() as f64;
            let mean = n.iter().sum::<f64>() / k;
            let var = n.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / k;
            assert!(
                mean.abs() < 1e-4 && (var - 1.0).abs() < 1e-3,
                "mean {mean}, var {var}"
            );
        }
    }
    for (a, b) in start.iter().zip(&inv.noises().unwrap()) {
        let rms =
            (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt();
        changed = changed.max(rms);
    }
    let fit = inv.finish().unwrap();
    eprintln!(
        "3D, noise optimised: observed distance {:.3e} → {:.3e}; largest RMS noise change {changed:.3e}; \
         noise regulariser {:.3e} → {:.3e}",
        fit.distance_before,
        fit.distance_after,
        fit.history[0].noise,
        fit.history.last().unwrap().noise
    );
    assert!(fit.noise_optimized);
    assert!(changed > 1e-2, "the noise maps did not move: {changed}");
    assert!(fit.history.iter().all(|r| r.noise > 0.0));
    assert!(fit.distance_after < 0.7 * fit.distance_before);
    assert!(fit.history.last().unwrap().data < fit.history[0].data);
    assert_eq!(fit.mesh.num_vertices(), mesh.num_vertices());

    // Without the option the fixed buffers are kept and reported.
    let fixed = invert_points(
        &g,
        &norm,
        layout,
        &template,
        &front,
        &PointsConfig {
            steps: 2,
            optimize_noise: false,
            ..cfg.clone()
        },
        &d,
    )
    .unwrap();
    assert!(!fixed.noise_optimized);
    let buffers: Vec<Vec<f64>> = g
        .synthesis
        .const_noise_maps()
        .into_iter()
        .map(|t| to_f64_vec(t).unwrap())
        .collect();
    assert_eq!(fixed.noises, buffers);
    assert!(fixed.history.iter().all(|r| r.noise == 0.0));

    // Bad settings are typed errors.
    let bad = PointsConfig {
        noise_weight: -1.0,
        ..cfg.clone()
    };
    let e = invert_points(&g, &norm, layout, &template, &front, &bad, &d).unwrap_err();
    assert!(e.to_string().contains("noise weight"), "{e}");
}

/// Mean error of the plain template (no offsets) on the unobserved vertices.
fn template_error(mesh: &hc_geom::TriMesh, truth: &[Vec3]) -> f64 {
    let (mut s, mut n) = (0.0, 0);
    for (p, q) in mesh.positions().iter().zip(truth) {
        if q.z <= 0.0 {
            s += (*p - *q).length() as f64;
            n += 1;
        }
    }
    s / n as f64
}

#[test]
fn region_transfer_takes_the_region_from_one_fit_and_the_rest_from_the_other() {
    let a = vec![1.0, 2.0, 3.0, 4.0, 10.0, 20.0, 30.0, 40.0];
    let b = vec![-1.0; 8];
    let region = vec![1.0, 0.0, 0.0, 1.0];
    let m = blend_regions(&a, &b, &region).unwrap();
    assert_eq!(m, vec![1.0, -1.0, -1.0, 4.0, 10.0, -1.0, -1.0, 40.0]);
    assert!(blend_regions(&a, &b[..4], &region).is_err());
    // One weight per value (a UV mask split into the training layout's halves).
    let per_value = vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0];
    let m = blend_regions(&a, &b, &per_value).unwrap();
    assert_eq!(m, vec![-1.0, -1.0, -1.0, -1.0, 10.0, 20.0, -1.0, 40.0]);

    // Two heads from known latents; the scalp (right) half of the first, the rest of the
    // second: the transfer is close to that composite of the two ground truths.
    let d = device();
    let (res, c) = (16, 3);
    let g = generator(res, c, 3, &d);
    let maps = generated(&g, 2, 99, &d);
    let t = |k: usize| {
        MapTarget::new(tensor_from_f64(maps[k].clone(), [1, c, res, res], &d), None).unwrap()
    };
    let scalp: Vec<f64> = (0..res * res)
        .map(|i| if i % res >= res / 2 { 1.0 } else { 0.0 })
        .collect();
    let tr = hc_invert::transfer_region(&g, t(0), t(1), &scalp, &config(150, LatentSpace::W), &d)
        .unwrap();
    let composite = blend_regions(&maps[0], &maps[1], &scalp).unwrap();
    let err = mse(&tr.map, &composite, |_| true);
    let err_b = mse(&maps[1], &composite, |_| true);
    eprintln!("region transfer: MSE to the composite {err:.3e} (head B alone {err_b:.3e})");
    assert!(err < 0.1 * err_b);

    // Applied to the source template: every vertex gets the blended map's offsets.
    let head = ProceduralHead::build(ProceduralConfig::coarse()).unwrap();
    let template = UvTemplate::from_mesh(&head.template.mesh, &d).unwrap();
    let map = tensor_from_f64(tr.map.clone(), [1, c, res, res], &d);
    let v = hc_geom::tensor::tensor_to_points(template.displaced(map * 0.01).unwrap()).unwrap();
    assert_eq!(v.len(), head.template.mesh.num_vertices());
    let moved = v
        .iter()
        .zip(head.template.mesh.positions())
        .filter(|(a, b)| (**a - **b).length() > 1e-6)
        .count();
    assert!(moved > v.len() / 2, "{moved} of {} vertices moved", v.len());
}
