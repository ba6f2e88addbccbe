//! Inversion on maps generated from known latents: recovery from all texels and from 30 %
//! of them, the 3D route against a partial point cloud, region transfer, bad input.
//!
//! The generator has fixed random weights (`Generator::new` with a seed; its noise strengths
//! are 0 as initialised, so the optimised noise maps cannot mask a wrong latent): a legitimate generator of maps from known latents, and seconds cheaper than
//! training one; the recovery check is "maps generated from known latents, inversion
//! recovers them, far better than the mean map does".

use burn::module::Module;
use burn::tensor::Device;
use glam::Vec3;
use hc_gan::dataset::Normalization;
use hc_gan::rng::{normal_tensor, tensor_from_f64, to_f64_vec};
use hc_gan::{Generator, GeneratorConfig, NoiseMode};
use hc_invert::project::latent_to_ws;
use hc_invert::synthesis::{const_noise_maps, synthesize};
use hc_invert::{
    LatentSpace, MapLayout, MapTarget, PointTerm, PointsConfig, ProjectConfig, Schedule,
    UvTemplate, blend_regions, invert_points, project,
};
use hc_optim::head::procedural::{ProceduralConfig, ProceduralHead};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn device() -> Device {
    Device::flex().autodiff()
}

fn generator(res: usize, channels: usize, seed: u64, d: &Device) -> Generator {
    let c = GeneratorConfig::new()
        .with_z_dim(16)
        .with_w_dim(16)
        .with_mapping_layers(2)
        .with_resolution(res)
        .with_channels(channels)
        .with_channel_base(16 * res)
        .with_channel_max(16);
    Generator::new(&c, seed, d).unwrap().no_grad()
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
    let b = synthesize(&g.synthesis, ws, &const_noise_maps(&g.synthesis)).unwrap();
    let (a, b) = (to_f64_vec(a).unwrap(), to_f64_vec(b).unwrap());
    let diff = a
        .iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-6, "max diff {diff}");
}

fn config(steps: usize, space: LatentSpace) -> ProjectConfig {
    ProjectConfig {
        steps,
        space,
        w_avg_samples: 2000,
        ..ProjectConfig::default()
    }
}

/// Measured (16², 3 channels, 200 steps, W, noise optimised, seed 3): all texels MSE 5.2e-8
/// (mean map 0.69); 30 % of texels: observed 7.3e-8, unobserved 6.9e-8 (mean map 0.72);
/// W+ at 100 steps 1.4e-2.
#[test]
fn inversion_recovers_generated_maps_from_all_and_from_30_percent_of_texels() {
    let d = device();
    let (res, c) = (16, 3);
    let g = generator(res, c, 3, &d);
    let pool = generated(&g, 256, 11, &d);
    let n = c * res * res;
    let mean_map: Vec<f64> = (0..n)
        .map(|i| pool.iter().map(|m| m[i]).sum::<f64>() / pool.len() as f64)
        .collect();
    let truth = &generated(&g, 1, 12345, &d)[0];
    let target = || tensor_from_f64(truth.clone(), [1, c, res, res], &d);
    let cfg = config(200, LatentSpace::W);

    let full = project(&g, MapTarget::new(target(), None).unwrap(), &cfg, &d).unwrap();
    let err_full = mse(&full.map, truth, |_| true);
    let err_mean = mse(&mean_map, truth, |_| true);
    eprintln!("full: MSE {err_full:.3e}, mean map {err_mean:.3e}");
    assert_eq!(full.history.len(), 200);
    assert!(full.history.last().unwrap().data < full.history[0].data);
    assert!(
        err_full < 1e-3 * err_mean,
        "{err_full} vs mean map {err_mean}"
    );

    let mut rng = StdRng::seed_from_u64(5);
    let mask: Vec<f64> = (0..res * res)
        .map(|_| if rng.random::<f64>() < 0.3 { 1.0 } else { 0.0 })
        .collect();
    let m = tensor_from_f64(mask.clone(), [1, 1, res, res], &d);
    let part = project(&g, MapTarget::new(target(), Some(m)).unwrap(), &cfg, &d).unwrap();
    let seen = |i: usize| mask[i % (res * res)] > 0.5;
    let (obs, unobs) = (
        mse(&part.map, truth, seen),
        mse(&part.map, truth, |i| !seen(i)),
    );
    let mean_unobs = mse(&mean_map, truth, |i| !seen(i));
    eprintln!(
        "30%: observed {obs:.3e}, unobserved {unobs:.3e}, mean map unobserved {mean_unobs:.3e}"
    );
    assert!(
        unobs < 1e-2 * mean_unobs,
        "{unobs} vs mean map {mean_unobs}"
    );

    // W+ from all texels fits the observed values too.
    let plus = project(
        &g,
        MapTarget::new(target(), None).unwrap(),
        &config(100, LatentSpace::WPlus),
        &d,
    )
    .unwrap();
    assert_eq!(plus.ws.len(), g.num_ws());
    let err_plus = mse(&plus.map, truth, |_| true);
    eprintln!("W+ (100 steps): MSE {err_plus:.3e}");
    assert!(err_plus < 0.1 * err_mean);
}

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
        MapTarget::new(t, Some(m))
            .unwrap_err()
            .to_string()
            .contains("observes no texel")
    );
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
    let norm = Normalization {
        mean: vec![0.0; 6],
        std: vec![0.5; 6],
    };
    let layout = MapLayout::Halves;
    let z = normal_tensor(&mut StdRng::seed_from_u64(77), [1, 16], &d);
    let w = g.mapping.forward(z).reshape([1, 1, 16]);
    let img = synthesize(
        &g.synthesis,
        latent_to_ws(w, g.num_ws()),
        &const_noise_maps(&g.synthesis),
    )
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
