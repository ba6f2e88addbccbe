//! f64 gradient property tests of the inversion objectives (central differences,
//! `hc_geom::gradcheck`). Own binary: the CPU device's float dtype is a per-process setting.

use burn::module::Module;
use burn::tensor::{Device, Tensor};
use glam::{Vec2, Vec3};
use hc_gan::dataset::Normalization;
use hc_gan::rng::normal_tensor;
use hc_gan::{Generator, GeneratorConfig};
use hc_geom::TriMesh;
use hc_geom::gradcheck::{Difference, GradCheckOptions, check_gradient};
use hc_invert::MapLayout;
use hc_invert::layout::join_halves;
use hc_invert::noise::noise_regularizer;
use hc_invert::points::{HeadGenerator, PointTarget, WPrior, points_objective};
use hc_invert::project::{MapLoss, MapTarget, map_objective};
use hc_invert::{PointTerm, UvTemplate};
use proptest::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;

fn dev() -> Device {
    hc_geom::backend::cpu_f64_autodiff().unwrap()
}

fn randn<const D: usize>(seed: u64, shape: [usize; D], device: &Device) -> Tensor<D> {
    normal_tensor(&mut StdRng::seed_from_u64(seed), shape, device)
}

/// A tiny generator: 8², `channels` channels, z = w = 4 (6 synthesis inputs).
fn tiny(channels: usize, seed: u64, d: &Device) -> Generator {
    let c = GeneratorConfig::new()
        .with_z_dim(4)
        .with_w_dim(4)
        .with_mapping_layers(1)
        .with_resolution(8)
        .with_channels(channels)
        .with_channel_base(32)
        .with_channel_max(4);
    let mut g = Generator::new(&c, seed, d).unwrap();
    // Untrained noise strengths are 0: give them weight so the noise path is exercised.
    for blk in &mut g.synthesis.blocks {
        for l in blk.conv0.iter_mut().chain(std::iter::once(&mut blk.conv1)) {
            l.noise_strength = l.noise_strength.clone().map(|t| t.ones_like() * 0.3);
        }
    }
    g.no_grad()
}

const TOL: f64 = 1e-6;

fn opts() -> GradCheckOptions {
    GradCheckOptions {
        eps: 1e-5,
        ..GradCheckOptions::default()
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 3,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x494e_5654),
        ..ProptestConfig::default()
    })]

    /// The full UV objective (masked L1 or L2 + 1e2 · noise regulariser) w.r.t. a W+ latent
    /// and w.r.t. one noise map.
    #[test]
    fn map_objective_gradients(seed in 0u64..1000, l1 in any::<bool>()) {
        let d = dev();
        let g = tiny(2, seed, &d);
        let net = &g.synthesis;
        let target = MapTarget::new(
            randn(seed + 1, [1, 2, 8, 8], &d),
            Some(randn(seed + 2, [1, 1, 8, 8], &d).greater_elem(0.0).float()),
        ).unwrap();
        let noises: Vec<Tensor<4>> = net.noise_layers()
            .iter()
            .enumerate()
            .map(|(k, l)| randn(seed + 10 + k as u64, [1, 1, l.resolution, l.resolution], &d))
            .collect();
        let loss = if l1 { MapLoss::L1 } else { MapLoss::L2 };
        let latent = randn(seed + 3, [1, net.num_ws, 4], &d);
        let f = |x: Tensor<3>| map_objective(net, x, &noises, &target, loss, 1e2).unwrap().total;
        check_gradient(f, &latent, &opts()).unwrap().within(TOL).unwrap();
        // One `w` broadcast to every input (W space).
        let w = randn(seed + 4, [1, 1, 4], &d);
        let f = |x: Tensor<3>| map_objective(net, x, &noises, &target, loss, 1e2).unwrap().total;
        check_gradient(f, &w, &opts()).unwrap().within(TOL).unwrap();
        // W.r.t. the last (8²) noise map.
        let last = noises.len() - 1;
        let f = |n: Tensor<4>| {
            let mut all = noises.clone();
            all[last] = n;
            map_objective(net, w.clone(), &all, &target, loss, 1e2).unwrap().total
        };
        check_gradient(f, &noises[last], &opts()).unwrap().within(TOL).unwrap();
    }

    /// The noise regulariser alone on a 16² map (two pyramid levels).
    #[test]
    fn noise_regularizer_gradient(seed in 0u64..1000) {
        let d = dev();
        let n = randn(seed, [1, 1, 16, 16], &d);
        let f = |x: Tensor<4>| noise_regularizer(&[x]).unwrap();
        // FD roundoff on components far below the gradient's scale (seen: 2.7e-12 abs on
        // a 1.1e-6 entry) is compared in absolute terms at that scale.
        let o = GradCheckOptions { scale_floor: 1e-3, ..GradCheckOptions::default() };
        check_gradient(f, &n, &o).unwrap().within(TOL).unwrap();
    }

    /// Joining the halves of a training sample and de-normalising are linear maps: their
    /// VJP against a random cotangent.
    #[test]
    fn layout_gradients(seed in 0u64..1000) {
        let d = dev();
        let norm = Normalization::new(vec![0.5, -1.0, 2.0, 0.1, 0.2, 0.3], vec![2.0, 0.5, 1.5, 1.0, 3.0, 0.7]).unwrap();
        let x = randn(seed, [1, 6, 4, 4], &d);
        let r = randn(seed + 1, [1, 3, 4, 8], &d);
        let f = |x: Tensor<4>| (MapLayout::Halves.to_uv_map(x, &norm).unwrap() * r.clone()).sum();
        check_gradient(f, &x, &GradCheckOptions::default()).unwrap().within(TOL).unwrap();
        let f = |x: Tensor<4>| (join_halves(x).unwrap() * r.clone()).sum();
        check_gradient(f, &x, &GradCheckOptions::default()).unwrap().within(TOL).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 3,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x5455_5654),
        ..ProptestConfig::default()
    })]

    /// Template offsets (sampler at every UV copy, seam copies averaged by scatter-add)
    /// against a random cotangent, w.r.t. the map.
    #[test]
    fn template_offsets_gradient(seed in 0u64..1000, n in 4usize..7) {
        let d = dev();
        let template = UvTemplate::from_mesh(&grid_template(n), &d).unwrap();
        let map = randn(seed, [1, 3, 5, 7], &d);
        let r = randn(seed + 1, [n * n, 3], &d);
        let f = |m: Tensor<4>| (template.offsets(m).unwrap() * r.clone()).sum();
        check_gradient(f, &map, &GradCheckOptions::default()).unwrap().within(TOL).unwrap();
    }
}

/// A small open grid in the plane z = 0 with UVs = (x, y), a seam down the middle
/// (the right half's UVs are shifted), `n × n` vertices.
fn grid_template(n: usize) -> TriMesh {
    let mut pos = Vec::new();
    for j in 0..n {
        for i in 0..n {
            pos.push(Vec3::new(
                i as f32 / (n - 1) as f32,
                j as f32 / (n - 1) as f32,
                0.0,
            ));
        }
    }
    let (mut faces, mut uvs) = (Vec::new(), Vec::new());
    let uv = |p: Vec3, right: bool| {
        let u = 0.05 + 0.4 * p.x + if right { 0.5 } else { 0.0 };
        Vec2::new(u.min(0.99), 0.05 + 0.9 * p.y)
    };
    for j in 0..n - 1 {
        for i in 0..n - 1 {
            let a = (j * n + i) as u32;
            let right = i >= (n - 1) / 2;
            for f in [
                [a, a + 1, a + n as u32 + 1],
                [a, a + n as u32 + 1, a + n as u32],
            ] {
                uvs.push(f.map(|v| uv(pos[v as usize], right)));
                faces.push(f);
            }
        }
    }
    TriMesh::new(pos, faces, Some(uvs)).unwrap()
}

/// The whole 3D objective (generator → de-normalise → halves → sampler at the template's
/// UV copies → one-directional Chamfer / point-to-surface + W prior, + the noise
/// regulariser when the noise is optimised) w.r.t. w, and w.r.t. a noise map. The
/// discrete choices are recomputed in every evaluation; with ε = 1e-6 they do not change.
#[test]
fn points_objective_gradient_wrt_w() {
    let d = dev();
    let g = tiny(6, 7, &d);
    let norm = Normalization::new(vec![0.0; 6], vec![0.05; 6]).unwrap();
    let mesh = grid_template(6);
    let template = UvTemplate::from_mesh(&mesh, &d).unwrap();
    let head = HeadGenerator {
        net: &g.synthesis,
        norm: &norm,
        layout: MapLayout::Halves,
        template: &template,
        map_scale: 1.0,
    };
    let mut rng = StdRng::seed_from_u64(3);
    let points: Vec<Vec3> = (0..30)
        .map(|_| {
            use rand::Rng;
            Vec3::new(
                rng.random_range(0.1..0.9),
                rng.random_range(0.1..0.9),
                rng.random_range(-0.05..0.05),
            )
        })
        .collect();
    let w = randn(5, [1, 1, 4], &d);
    let prior = WPrior {
        w_avg: randn(6, [1, 1, 4], &d),
        w_std: 1.3,
        weight: 0.1,
    };
    let fixed = g.synthesis.const_noise_maps();
    // Optimised noise maps (N(0, 1) draws) with the projector's regulariser, weight 1e2.
    let drawn: Vec<Tensor<4>> = g
        .synthesis
        .noise_layers()
        .iter()
        .enumerate()
        .map(|(k, l)| randn(40 + k as u64, [1, 1, l.resolution, l.resolution], &d))
        .collect();
    for (term, noises, noise_weight) in [
        (PointTerm::PointToSurface, &fixed, 0.0),
        (
            PointTerm::Chamfer {
                max_dist2: Some(0.5),
            },
            &fixed,
            0.0,
        ),
        (PointTerm::PointToSurface, &drawn, 1e2),
        (
            PointTerm::Chamfer {
                max_dist2: Some(0.5),
            },
            &drawn,
            1e2,
        ),
    ] {
        let target = PointTarget::new(&points, term, &template, &d).unwrap();
        let f = |x: Tensor<3>| {
            points_objective(&head, &target, x, noises, &prior, noise_weight)
                .unwrap()
                .total
        };
        // The closest points on the surface are found in f32 (the BVH), so f(x ± ε) carries
        // f32 noise: the point-to-surface error scales as 1/ε below ε ≈ 1e-3 (measured
        // with these weights: 8.2e-5 at 1e-5, 9.1e-6 at 1e-4), and with the drawn noise
        // maps and their regulariser the central difference's truncation error grows above
        // it (2.5e-5 at 1e-3, 1.4e-4 at 3e-3). Ridders' extrapolation from ε = 3e-3 removes
        // the truncation and keeps the step large: 5.1e-7 (fixed noise) and 2.6e-7 (drawn).
        // The Chamfer term (exact nearest vertices, no f32 solve) passes central at every ε
        // from 1e-5 to 3e-3 (≤ 8e-8).
        let o = match term {
            PointTerm::PointToSurface => GradCheckOptions {
                eps: 3e-3,
                difference: Difference::RIDDERS,
                ..GradCheckOptions::default()
            },
            PointTerm::Chamfer { .. } => GradCheckOptions {
                eps: 1e-6,
                ..GradCheckOptions::default()
            },
        };
        check_gradient(f, &w, &o).unwrap().within(TOL).unwrap();
        // W.r.t. the last (8²) noise map, which the data term sees through the noise
        // strength and the regulariser sees directly. With the Chamfer term only: the noise
        // path is the same graph for both terms, and the point-to-surface term's f32 closest
        // points put ~5e-7 of noise into f(x ± ε) at every usable ε (measured: 2.3e-6
        // relative with Ridders from 1e-2, 4.8e-6 central at 1e-3).
        if noise_weight > 0.0 && matches!(term, PointTerm::Chamfer { .. }) {
            let last = noises.len() - 1;
            let f = |n: Tensor<4>| {
                let mut all = noises.clone();
                all[last] = n;
                points_objective(&head, &target, w.clone(), &all, &prior, noise_weight)
                    .unwrap()
                    .total
            };
            check_gradient(f, &noises[last], &o)
                .unwrap()
                .within(TOL)
                .unwrap();
        }
    }
}
