//! The GPU path against the CPU one, on the same inputs (built with `--features wgpu`).
//!
//! Every loss and its gradient, the vertex normals, the UV sampler, one registration
//! iteration, one StyleGAN2 training step (D with R1, G with path-length regularisation,
//! EMA) and two inversion steps run on `cpu` and on `wgpu`; values and gradients agree
//! within f32 tolerances stated per check (relative to the largest magnitude). Then `register`,
//! `train` and `invert` run through the CLI with `--device wgpu`.
//!
//! Without a wgpu adapter every test skips with a message, unless `HEADCRAFT_REQUIRE_GPU=1`
//! (CI sets it where Mesa's software Vulkan is installed), which makes a missing adapter fail.

mod common;
use common::write_maps;

use std::path::Path;

use burn::module::Module;
use burn::tensor::{DType, Device, Tensor};
use glam::{Vec2, Vec3};
use hc_geom::TriMesh;
use hc_geom::backend::{DeviceSpec, open};
use hc_geom::diff::{FaceIndices, UniformLaplacian, vertex_normals};
use hc_geom::loss::{
    ChamferCloud, ChamferOptions, ChamferTarget, FacePairs, MeshEdges, MovingSurface, Reduction,
    edge_length_loss, edge_loss_headcraft, laplacian_loss_headcraft, laplacian_loss_uniform,
    normal_consistency_loss,
};
use hc_geom::mesh::primitives::icosphere;
use hc_geom::tensor::{floats_to_tensor, points_to_tensor, tensor_to_f64};
use hc_geom::uv::sample_bilinear;

/// The CPU and GPU devices (autodiff), or `None` (after saying why) when no adapter exists
/// and the GPU is not required.
fn devices() -> Option<(Device, Device)> {
    let gpu = match open(DeviceSpec::from_flag_or_env(Some("wgpu")).unwrap()) {
        Ok(d) => d,
        Err(e) if std::env::var("HEADCRAFT_REQUIRE_GPU").as_deref() == Ok("1") => {
            panic!("HEADCRAFT_REQUIRE_GPU=1 but {e}")
        }
        Err(e) => {
            eprintln!("skipped: {e}");
            return None;
        }
    };
    eprintln!("GPU: {}", gpu.description);
    Some((Device::flex().autodiff(), gpu.device.autodiff()))
}

/// `max |a − b| / max |a|`: the error relative to the quantity's scale.
fn max_rel(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "different lengths");
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-30);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs() / scale)
        .fold(0.0, f64::max)
}

/// `max |a − b|`.
fn max_abs(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn assert_close(what: &str, cpu: &[f64], gpu: &[f64], tol: f64) {
    assert!(
        cpu.iter().chain(gpu).all(|v| v.is_finite()),
        "{what}: non-finite values"
    );
    let d = max_rel(cpu, gpu);
    eprintln!(
        "{what:48} max rel diff {d:.2e} (tolerance {tol:.0e}), max abs diff {:.2e}",
        max_abs(cpu, gpu)
    );
    assert!(
        d <= tol,
        "{what}: cpu and wgpu differ by {d:.3e} > {tol:.0e}"
    );
}

fn mesh() -> TriMesh {
    icosphere(3)
        .map_positions(|p| p * (1.0 + 0.1 * (3.0 * p.x).sin()))
        .unwrap()
}

fn input(dev: &Device) -> Tensor<2> {
    points_to_tensor(mesh().positions(), dev, DType::F32).require_grad()
}

/// A scalar function of the vertices `[V, 3]` (on their device).
type Kernel = fn(&Tensor<2>) -> Tensor<1>;

/// `kernel`'s value and its gradient w.r.t. the vertices, on `dev`.
fn value_and_grad(kernel: Kernel, dev: &Device) -> (Vec<f64>, Vec<f64>) {
    let x = input(dev);
    let y = kernel(&x);
    let value = tensor_to_f64(y.clone().detach()).unwrap();
    let g = x.grad(&y.backward()).unwrap();
    (value, tensor_to_f64(g).unwrap())
}

fn chamfer(x: &Tensor<2>) -> Tensor<1> {
    let dev = &x.device();
    let scan: Vec<Vec3> = icosphere(4).positions().iter().map(|p| *p * 1.05).collect();
    let target = ChamferTarget::new(&scan, Some(&scan), dev).unwrap();
    let m = mesh();
    let fi = FaceIndices::new(m.num_vertices(), m.faces(), dev).unwrap();
    let n = vertex_normals(&x.clone().detach(), &fi, 1e-12);
    let cloud = ChamferCloud::single(x.clone()).with_normals(n);
    target
        .chamfer(&cloud, &ChamferOptions::headcraft(0.5, 1.0))
        .unwrap()
        .loss
        .unwrap()
}

fn point_to_surface(x: &Tensor<2>) -> Tensor<1> {
    let dev = &x.device();
    let samples: Vec<Vec3> = icosphere(2).positions().iter().map(|p| *p * 1.1).collect();
    let surface = MovingSurface::new(&mesh(), dev).unwrap();
    surface
        .distances(&samples, x, None, Reduction::Mean)
        .unwrap()
        .distance
}

fn edge_headcraft(x: &Tensor<2>) -> Tensor<1> {
    let dev = &x.device();
    let m = mesh();
    let fi = FaceIndices::new(m.num_vertices(), m.faces(), dev).unwrap();
    edge_loss_headcraft(x, &fi, Reduction::Mean).unwrap()
}

fn edge_length(x: &Tensor<2>) -> Tensor<1> {
    let dev = &x.device();
    let m = mesh();
    let edges = MeshEdges::new(m.num_vertices(), m.faces(), dev).unwrap();
    edge_length_loss(x, &edges, 0.05, None, Reduction::Mean, 1e-12).unwrap()
}

fn laplacian_headcraft(x: &Tensor<2>) -> Tensor<1> {
    let dev = &x.device();
    let m = mesh();
    let lap = UniformLaplacian::new(m.num_vertices(), m.faces(), dev).unwrap();
    laplacian_loss_headcraft(x, &lap, 1e-12).unwrap()
}

fn laplacian_uniform(x: &Tensor<2>) -> Tensor<1> {
    let dev = &x.device();
    let m = mesh();
    let lap = UniformLaplacian::new(m.num_vertices(), m.faces(), dev).unwrap();
    laplacian_loss_uniform(x, &lap, Reduction::Mean, 1e-12).unwrap()
}

fn normal_consistency(x: &Tensor<2>) -> Tensor<1> {
    let dev = &x.device();
    let m = mesh();
    let pairs = FacePairs::new(m.num_vertices(), m.faces(), dev).unwrap();
    normal_consistency_loss(x, &pairs, Reduction::Mean, 1e-12).unwrap()
}

fn normals(x: &Tensor<2>) -> Tensor<1> {
    let dev = &x.device();
    let m = mesh();
    let fi = FaceIndices::new(m.num_vertices(), m.faces(), dev).unwrap();
    let w = points_to_tensor(
        &vec![Vec3::new(0.3, -0.7, 0.2); m.num_vertices()],
        dev,
        DType::F32,
    );
    (vertex_normals(x, &fi, 1e-12) * w).sum()
}

#[test]
fn every_loss_and_its_gradient_match_the_cpu() {
    let Some((cpu, gpu)) = devices() else { return };
    let kernels: [(&str, Kernel); 8] = [
        (
            "chamfer (pruned by distance and normals, both ways)",
            chamfer,
        ),
        ("point to moving surface", point_to_surface),
        ("edge_loss_headcraft", edge_headcraft),
        ("edge_length_loss", edge_length),
        ("laplacian_loss_headcraft", laplacian_headcraft),
        ("laplacian_loss_uniform", laplacian_uniform),
        ("normal_consistency_loss", normal_consistency),
        ("vertex_normals", normals),
    ];
    for (name, k) in kernels {
        let (vc, gc) = value_and_grad(k, &cpu);
        let (vg, gg) = value_and_grad(k, &gpu);
        // f32 on both sides; sums of ~2K terms in another order.
        assert_close(&format!("{name}: value"), &vc, &vg, 1e-5);
        assert_close(&format!("{name}: gradient"), &gc, &gg, 1e-4);
    }
}

#[test]
fn the_uv_sampler_and_its_gradients_match_the_cpu() {
    let Some((cpu, gpu)) = devices() else { return };
    let run = |dev: &Device| {
        let (h, w) = (32, 48);
        let values: Vec<f64> = (0..3 * h * w)
            .map(|i| ((i * 7919) % 101) as f64 / 101.0)
            .collect();
        let map = floats_to_tensor(values, [1, 3, h, w], dev, DType::F32).require_grad();
        let uvs: Vec<Vec2> = (0..200)
            .map(|i| Vec2::new((i as f32 * 0.618).fract(), (i as f32 * 0.377).fract()))
            .collect();
        let uv = floats_to_tensor(
            uvs.iter().flat_map(|u| [u.x as f64, u.y as f64]).collect(),
            [uvs.len(), 2],
            dev,
            DType::F32,
        )
        .require_grad();
        let y = sample_bilinear(map.clone(), uv.clone())
            .unwrap()
            .powi_scalar(2)
            .sum();
        let value = tensor_to_f64(y.clone().detach()).unwrap();
        let grads = y.backward();
        let g_map = tensor_to_f64(map.grad(&grads).unwrap()).unwrap();
        let g_uv = tensor_to_f64(uv.grad(&grads).unwrap()).unwrap();
        (value, g_map, g_uv)
    };
    let (vc, mc, uc) = run(&cpu);
    let (vg, mg, ug) = run(&gpu);
    assert_close("sample_bilinear: value", &vc, &vg, 1e-5);
    assert_close("sample_bilinear: gradient w.r.t. the map", &mc, &mg, 1e-5);
    assert_close("sample_bilinear: gradient w.r.t. the UVs", &uc, &ug, 1e-4);
}

#[test]
fn one_registration_iteration_matches_the_cpu() {
    use hc_optim::register::{Registration, RegistrationConfig, Scan};
    let Some((cpu, gpu)) = devices() else { return };
    let template = icosphere(3).map_positions(|p| p.normalize() * 0.1).unwrap();
    let scan = Scan::from_mesh(
        icosphere(4)
            .map_positions(|p| p.normalize() * (0.1 + 0.01 * p.z.max(0.0)))
            .unwrap(),
    )
    .unwrap();
    let all = vec![true; template.num_vertices()];
    let config = RegistrationConfig::default();
    let run = |dev: &Device| {
        let reg = Registration::new(&template, &scan, &all, &all, &config, dev).unwrap();
        let mut stage = reg.stage1().unwrap();
        let records: Vec<f64> = (0..2).map(|_| stage.step().unwrap().total).collect();
        let offsets: Vec<f64> = stage
            .offsets()
            .unwrap()
            .iter()
            .flat_map(|v| v.to_array().map(f64::from))
            .collect();
        (records, offsets)
    };
    let (lc, oc) = run(&cpu);
    let (lg, og) = run(&gpu);
    assert_close(
        "registration stage 1: losses of 2 iterations",
        &lc,
        &lg,
        1e-5,
    );
    assert_close(
        "registration stage 1: offsets after 2 iterations",
        &oc,
        &og,
        1e-3,
    );
}

/// 8², 3 channels, z = w = 16, two mapping layers, 8 feature maps: the fewest layer shapes
/// that still hold every kind of layer (a software adapter compiles and tunes kernels per
/// shape, which dominates these tests' time).
fn tiny_generator() -> hc_gan::GeneratorConfig {
    tiny_generator_with(3)
}

fn tiny_generator_with(channels: usize) -> hc_gan::GeneratorConfig {
    hc_gan::GeneratorConfig::new()
        .with_z_dim(16)
        .with_w_dim(16)
        .with_mapping_layers(2)
        .with_resolution(8)
        .with_channels(channels)
        .with_channel_base(64)
        .with_channel_max(8)
}

/// Every parameter of a module, flattened, for comparing weights across devices.
fn weights<M: Module>(m: &M) -> Vec<f64> {
    use burn::module::{ModuleVisitor, Param};
    #[derive(Default)]
    struct All(Vec<f64>);
    impl ModuleVisitor for All {
        fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
            self.0.extend(tensor_to_f64(p.val()).unwrap());
        }
    }
    let mut all = All::default();
    m.visit(&mut all);
    all.0
}

/// The networks alone, before any step: G's maps (constant and random noise, with and
/// without autodiff) and D's logits, for one-channel maps (headcraft's displacement maps)
/// and three-channel ones, so that a training-step mismatch can be placed.
#[test]
fn the_generator_and_discriminator_forwards_match_the_cpu() {
    use hc_gan::layers::NoiseMode;
    use hc_gan::{Discriminator, Generator};
    use rand::SeedableRng;
    let Some((cpu, gpu)) = devices() else { return };
    let mut checks = Vec::new();
    for channels in [1, 3] {
        let config = tiny_generator_with(channels);
        let r = config.resolution;
        let run = |dev: &Device| {
            let g = Generator::new(&config, 2, dev).unwrap();
            let z: Vec<f64> = (0..2 * 16)
                .map(|i| ((i * 13) % 7) as f64 / 3.5 - 1.0)
                .collect();
            let z = floats_to_tensor(z, [2, 16], dev, DType::F32);
            let mut outs = Vec::new();
            for noise in [NoiseMode::Const, NoiseMode::Random] {
                let mut rng = rand::rngs::StdRng::seed_from_u64(4);
                let maps = g.forward(z.clone(), 1.0, noise, &mut rng);
                outs.push(tensor_to_f64(maps).unwrap());
                let mut rng = rand::rngs::StdRng::seed_from_u64(4);
                let maps = g.valid().forward(z.clone().inner(), 1.0, noise, &mut rng);
                outs.push(tensor_to_f64(Tensor::from_inner(maps)).unwrap());
            }
            let d_config = hc_gan::train::TrainConfig::for_generator(config.clone()).discriminator;
            let d = Discriminator::new(&d_config, 3, dev).unwrap();
            let img: Vec<f64> = (0..2 * channels * r * r)
                .map(|i| ((i * 7) % 11) as f64 / 5.5 - 1.0)
                .collect();
            let img = floats_to_tensor(img, [2, channels, r, r], dev, DType::F32);
            outs.push(tensor_to_f64(d.forward(img).unwrap()).unwrap());
            outs
        };
        let (c, g) = (run(&cpu), run(&gpu));
        let names = [
            "G forward, constant noise",
            "G forward, constant noise, no autodiff",
            "G forward, random noise",
            "G forward, random noise, no autodiff",
            "D forward",
        ];
        for (name, (c, g)) in names.iter().zip(c.into_iter().zip(g)) {
            checks.push((format!("{channels} channel(s): {name}"), c, g));
        }
    }
    for (what, c, g) in &checks {
        eprintln!(
            "{what:48} max rel diff {:.2e}, max abs diff {:.2e}",
            max_rel(c, g),
            max_abs(c, g)
        );
    }
    for (what, c, g) in &checks {
        assert_close(what, c, g, 1e-4);
    }
}

#[test]
fn one_training_step_with_r1_and_path_length_matches_the_cpu() {
    use hc_gan::rng::normal_tensor;
    use hc_gan::train::{TrainConfig, Trainer};
    use rand::SeedableRng;
    let Some((cpu, gpu)) = devices() else { return };
    let g = tiny_generator();
    let r = g.resolution;
    // R1 and path-length regularisation both on the first step.
    let config = TrainConfig::for_generator(g)
        .with_batch(2)
        .with_r1_interval(1)
        .with_pl_interval(1)
        .with_seed(5);
    // The losses and weights after the D step, after the G step and the EMA samples.
    let run = |dev: &Device| {
        let mut t = Trainer::new(config.clone(), dev).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        let reals: Tensor<4> = normal_tensor(&mut rng, [2, 3, r, r], dev);
        let (d_loss, r1) = t.d_step(reals, true).unwrap();
        let d = weights(&t.d);
        let (g_loss, pl) = t.g_step(true).unwrap();
        let g = weights(&t.g);
        let losses = vec![d_loss, r1.unwrap(), g_loss, pl.unwrap()];
        let sample = hc_gan::rng::to_f64_vec(t.sample(2, 1.0, 3)).unwrap();
        (losses, d, g, sample)
    };
    let (lc, dc, gc, sc) = run(&cpu);
    let (lg, dg, gg, sg) = run(&gpu);
    // Every figure first, then the verdict, so that one run shows where the devices part.
    // The D weights differ most: Adam's first step moves a weight by about `lr · g / |g|`,
    // so a gradient at f32 rounding level (zero on one device, not on the other) moves its
    // weight by up to `lr` on one side only.
    let checks = [
        ("train step: D loss (with R1)", &lc[0..1], &lg[0..1]),
        ("train step: R1", &lc[1..2], &lg[1..2]),
        ("train step: D weights after the D step", &dc, &dg),
        ("train step: G loss", &lc[2..3], &lg[2..3]),
        ("train step: path length", &lc[3..4], &lg[3..4]),
        ("train step: G weights after the G step", &gc, &gg),
        ("train step: EMA samples after the step", &sc, &sg),
    ];
    for (what, c, g) in checks {
        eprintln!(
            "{what:48} max rel diff {:.2e}, max abs diff {:.2e}",
            max_rel(c, g),
            max_abs(c, g)
        );
    }
    for (what, c, g) in checks {
        assert_close(what, c, g, 1e-3);
    }
}

#[test]
fn two_inversion_steps_match_the_cpu() {
    use hc_gan::Generator;
    use hc_invert::{MapTarget, ProjectConfig, project};
    let Some((cpu, gpu)) = devices() else { return };
    let config = tiny_generator();
    let run = |dev: &Device| {
        let g = Generator::new(&config, 2, dev).unwrap();
        let target: Vec<f64> = (0..3 * 8 * 8)
            .map(|i| ((i * 31) % 17) as f64 / 17.0 - 0.5)
            .collect();
        let target = floats_to_tensor(target, [1, 3, 8, 8], dev, DType::F32);
        let cfg = ProjectConfig {
            steps: 2,
            w_avg_samples: 64,
            ..ProjectConfig::default()
        };
        let p = project(&g, MapTarget::new(target, None).unwrap(), &cfg, dev).unwrap();
        let losses: Vec<f64> = p.history.iter().map(|r| r.total).collect();
        (losses, p.map)
    };
    let (lc, mc) = run(&cpu);
    let (lg, mg) = run(&gpu);
    assert_close("inversion: losses of 2 steps", &lc, &lg, 1e-3);
    assert_close("inversion: the map after 2 steps", &mc, &mg, 1e-3);
}

/// `headcraft synth` → `register` → `train` → `invert` with `--device wgpu`, each summary
/// naming the GPU and the run's `config.json` recording it.
#[test]
fn register_train_and_invert_run_on_the_gpu_through_the_cli() {
    if devices().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    let data = root.join("data");
    let run = |args: &[&str]| -> serde_json::Value {
        let out = common::headcraft(args);
        assert!(
            out.status.success(),
            "headcraft {args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).expect("--json summary")
    };
    let on_gpu = |summary: &serde_json::Value, what: &str| {
        let device = summary["device"].as_str().unwrap_or_default();
        assert!(device.starts_with("wgpu"), "{what} ran on `{device}`");
    };
    let p = |path: &Path| path.to_str().unwrap().to_string();
    let s = run(&[
        "synth",
        "--count",
        "1",
        "--expressions",
        "1",
        "--coarse",
        "--dense-levels",
        "1",
        "--oracle-coarse",
        "--seed",
        "3",
        "--out",
        &p(&data),
        "--device",
        "wgpu",
        "--json",
    ]);
    on_gpu(&s, "synth");
    let s = run(&[
        "register",
        "--data",
        &p(&data),
        "--out",
        &p(&root.join("reg")),
        "--input-scale",
        "1",
        "--stage1-iterations",
        "3",
        "--stage2-iterations",
        "2",
        "--device",
        "wgpu",
        "--json",
    ]);
    on_gpu(&s, "register");
    assert_eq!(s["scans"][0]["status"], "ok", "{s}");
    let maps = root.join("maps");
    write_maps(&maps, 4, 8);
    let gan = root.join("gan");
    let s = run(&[
        "train",
        "--data",
        &p(&maps),
        "--out",
        &p(&gan),
        "--resolution",
        "8",
        "--kimg",
        "0.008",
        "--latent",
        "8",
        "--mapping-layers",
        "1",
        "--channel-base",
        "32",
        "--channel-max",
        "4",
        "--batch",
        "4",
        "--sample-every",
        "0",
        "--device",
        "wgpu",
        "--json",
    ]);
    on_gpu(&s, "train");
    let config: serde_json::Value =
        serde_json::from_slice(&std::fs::read(gan.join("config.json")).unwrap()).unwrap();
    assert!(
        config["device"]
            .as_str()
            .unwrap_or_default()
            .starts_with("wgpu"),
        "config.json: {config}"
    );
    let s = run(&[
        "invert",
        "--run",
        &p(&gan),
        "--map",
        &p(&maps.join("m000.npy")),
        "--steps",
        "2",
        "--out",
        &p(&root.join("inv")),
        "--device",
        "wgpu",
        "--json",
    ]);
    on_gpu(&s, "invert");
}
