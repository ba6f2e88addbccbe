//! Training on a small synthetic distribution, checkpoints and resume, divergence, data and
//! the PCA baseline.

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Device, Tensor};
use hc_gan::dataset::{MapDataset, mirror_x};
use hc_gan::metrics::{RandomFeatures, map_median_bandwidth, map_mmd2};
use hc_gan::pca::Pca;
use hc_gan::rng::{normal_vec, to_f64_vec};
use hc_gan::train::{Progress, TrainConfig, Trainer, sample, train_on};
use hc_gan::{GanError, GeneratorConfig, checkpoint};
use hc_geom::uv::{WORKING_UNITS, read_map};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const RES: usize = 8;

fn tiny_config(seed: u64) -> TrainConfig {
    tiny_config_at(RES, seed)
}

fn tiny_config_at(res: usize, seed: u64) -> TrainConfig {
    let g = GeneratorConfig::new()
        .with_z_dim(16)
        .with_w_dim(16)
        .with_mapping_layers(2)
        .with_resolution(res)
        .with_channels(1)
        .with_channel_base(16 * res)
        .with_channel_max(16);
    TrainConfig::for_generator(g)
        .with_batch(8)
        .with_r1_interval(4)
        .with_seed(seed)
        .with_checkpoint_every(1000)
        .with_sample_every(0)
}

/// Smooth random blobs: one Gaussian bump of random centre and width per `res`² map — a
/// low-dimensional distribution a tiny GAN can learn in a few hundred steps.
fn blobs_at(res: usize, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = StdRng::seed_from_u64(seed);
    let r = res as f64;
    (0..n)
        .map(|_| {
            let (cx, cy) = (
                rng.random_range(0.25 * r..0.75 * r),
                rng.random_range(0.25 * r..0.75 * r),
            );
            let s: f64 = rng.random_range(r / 8.0..r / 4.0);
            let mut m = vec![0.0; res * res];
            for y in 0..res {
                for x in 0..res {
                    let d2 = (x as f64 - cx).powi(2) + (y as f64 - cy).powi(2);
                    m[y * res + x] = (-d2 / (2.0 * s * s)).exp();
                }
            }
            m
        })
        .collect()
}

fn blobs(n: usize, seed: u64) -> Vec<Vec<f64>> {
    blobs_at(RES, n, seed)
}

fn generated(g: &hc_gan::Generator, n: usize, seed: u64) -> Vec<Vec<f64>> {
    let t = sample(&g.valid(), n, 1.0, seed, &Device::flex());
    let per = t.dims()[1..].iter().product();
    to_f64_vec(t)
        .unwrap()
        .chunks(per)
        .map(|c| c.to_vec())
        .collect()
}

/// MMD² learning check: 450 steps of a 16-channel generator on 16² blobs.
///
/// The kernel's bandwidth is the median heuristic on the held-out reals (5.85): squared
/// distances between the 64 features of distinct maps are ~10–40, so a bandwidth of 1 would
/// make every cross kernel value ≈ 0 and MMD² blind to the generator. The test first shows
/// that the metric sees a 0.3σ shift of the real maps. The EMA ramps up (ADA's `ema_rampup`
/// 0.05): config F's fixed 0.995 would still hold 0.995³⁰⁰ = 22 % of the initial weights
/// after 300 steps. Measured trained/untrained ratios for seeds 3–5: 0.110, 0.101, 0.047 at
/// 450 steps (seed 3: untrained 2.52e-1, trained 2.77e-2), against 0.29, 0.41, 0.20 at 300
/// steps and worse with fewer channels: hence 450 steps and 16 channels.
#[test]
fn short_run_lowers_mmd_well_below_the_untrained_generator() {
    let (res, steps) = (16usize, 450u64);
    let device = Device::flex().autodiff();
    let data = MapDataset::from_raw(blobs_at(res, 256, 1), 1, res).unwrap();
    // Held-out reals in the training data's normalisation.
    let mut held_out = blobs_at(res, 256, 2);
    for m in &mut held_out {
        let (mu, sd) = (data.normalization.mean()[0], data.normalization.std()[0]);
        m.iter_mut().for_each(|v| *v = (*v - mu) / sd);
    }
    let feats = RandomFeatures::new(res * res, 64, 99);
    let bw = map_median_bandwidth(&feats, &held_out);
    let floor = map_mmd2(&feats, &data.maps, &held_out, bw);
    // Sensitivity: the same maps shifted by 0.3 standard deviations.
    let shifted: Vec<Vec<f64>> = data
        .maps
        .iter()
        .map(|m| m.iter().map(|v| v + 0.3).collect())
        .collect();
    let shift_mmd = map_mmd2(&feats, &shifted, &held_out, bw);
    let config = tiny_config_at(res, 3)
        .with_kimg(steps as f64 * 8.0 / 1000.0)
        .with_ema_rampup(Some(0.05));
    let dir = tempfile::tempdir().unwrap();
    let untrained = Trainer::new(config.clone(), &device).unwrap();
    let untrained_maps = generated(&untrained.g_ema, 256, 5);
    let before = map_mmd2(&feats, &untrained_maps, &held_out, bw);
    let mut log = Vec::new();
    let clock = std::time::Instant::now();
    let t = train_on(
        config,
        &data,
        dir.path(),
        false,
        &device,
        &mut |p: &Progress| log.push(p.stats),
    )
    .unwrap();
    let train_s = clock.elapsed().as_secs_f64();
    let trained_maps = generated(&t.g_ema, 256, 5);
    let after = map_mmd2(&feats, &trained_maps, &held_out, bw);
    let after_raw = map_mmd2(&feats, &generated(&t.g, 256, 5), &held_out, bw);
    let clock = std::time::Instant::now();
    let pca = Pca::fit(&data.maps, 16).unwrap();
    let pca_s = clock.elapsed().as_secs_f64();
    let pca_mmd = map_mmd2(
        &feats,
        &pca.sample(&mut StdRng::seed_from_u64(6), 256),
        &held_out,
        bw,
    );
    for s in log.iter().step_by(50) {
        eprintln!("{s:?}");
    }
    let unit_bw = (
        map_mmd2(&feats, &untrained_maps, &held_out, 1.0),
        map_mmd2(&feats, &trained_maps, &held_out, 1.0),
    );
    eprintln!(
        "with bandwidth 1: untrained {:.4e}, trained {:.4e}; training {train_s:.1} s, \
         PCA fit {pca_s:.1} s",
        unit_bw.0, unit_bw.1
    );
    eprintln!(
        "bandwidth {bw:.3}; MMD² untrained {before:.4e}, trained (EMA) {after:.4e}, \
         trained (raw G) {after_raw:.4e}, PCA(16) {pca_mmd:.4e}, data-vs-data {floor:.4e}, \
         shifted-data {shift_mmd:.4e}"
    );
    assert!(
        shift_mmd > 5.0 * floor.abs().max(1e-4),
        "metric insensitive: shift {shift_mmd} vs floor {floor}"
    );
    assert!(
        after < 0.25 * before,
        "MMD² {after} not well below {before}"
    );
}

/// Every float parameter's values, in visiting order.
#[derive(Default)]
struct Values(Vec<f64>);
impl ModuleVisitor for Values {
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        self.0.extend(to_f64_vec(p.val()).unwrap());
    }
}
fn values<M: Module>(m: &M) -> Vec<f64> {
    let mut v = Values::default();
    m.visit(&mut v);
    v.0
}

#[test]
fn killed_and_resumed_run_matches_the_uninterrupted_one() {
    let device = Device::flex().autodiff();
    let data = MapDataset::from_raw(blobs(32, 7), 1, RES).unwrap();
    let steps = 6u64;
    let config = tiny_config(11)
        .with_kimg(steps as f64 * 8.0 / 1000.0)
        .with_checkpoint_every(3);
    let full_dir = tempfile::tempdir().unwrap();
    let full = train_on(
        config.clone(),
        &data,
        full_dir.path(),
        false,
        &device,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(full.step, steps);

    // "Kill" after 3 steps: a run configured for 6 that we stop at its step-3 checkpoint.
    let part_dir = tempfile::tempdir().unwrap();
    let short = config.clone().with_kimg(3.0 * 8.0 / 1000.0);
    let _ = train_on(short, &data, part_dir.path(), false, &device, &mut |_| {}).unwrap();
    // The checkpoint was written with the short config; the resumed run continues the same
    // run under the full length.
    checkpoint::save_config(part_dir.path(), &config).unwrap();
    let resumed_start = checkpoint::resume(part_dir.path(), &device).unwrap();
    assert_eq!(resumed_start.step, 3);
    let resumed = train_on(config, &data, part_dir.path(), true, &device, &mut |_| {}).unwrap();
    assert_eq!(resumed.step, steps);
    assert_eq!(values(&resumed.g), values(&full.g), "G differs");
    assert_eq!(values(&resumed.d), values(&full.d), "D differs");
    assert_eq!(values(&resumed.g_ema), values(&full.g_ema), "EMA differs");
    let losses = |d: &std::path::Path| std::fs::read_to_string(hc_gan::train::losses_path(d));
    let full_losses = losses(full_dir.path()).unwrap();
    assert_eq!(
        full_losses.lines().count() as u64,
        steps + 1,
        "a header and a row a step"
    );
    assert_eq!(losses(part_dir.path()).unwrap(), full_losses);
}

#[test]
fn sampling_in_batches_gives_the_maps_of_one_batch() {
    let device = Device::flex();
    let g = hc_gan::Generator::new(&tiny_config(3).generator, 3, &device).unwrap();
    let whole = to_f64_vec(sample(&g, 7, 0.8, 4, &device)).unwrap();
    for batch in [1, 3, 7, 10] {
        let mut got = Vec::new();
        let mut firsts = Vec::new();
        hc_gan::train::sample_batched(&g, 7, 0.8, 4, batch, &device, &mut |first, maps| {
            firsts.push(first);
            got.extend(to_f64_vec(maps)?);
            Ok(())
        })
        .unwrap();
        assert_eq!(firsts, (0..7).step_by(batch).collect::<Vec<_>>());
        assert!(got == whole, "batch {batch} changed the maps");
    }
    let err = hc_gan::train::sample_batched(&g, 7, 0.8, 4, 0, &device, &mut |_, _| Ok(()));
    assert!(matches!(err, Err(GanError::Config(_))));
}

#[test]
fn divergence_stops_with_an_error_and_keeps_the_last_checkpoint() {
    let device = Device::flex().autodiff();
    let mut data = MapDataset::from_raw(blobs(16, 8), 1, RES).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let config = tiny_config(12).with_kimg(0.016).with_checkpoint_every(1);
    let t = train_on(
        config.clone(),
        &data,
        dir.path(),
        false,
        &device,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(t.step, 2);
    // Poison the data: the next step's losses are NaN.
    data.maps.iter_mut().for_each(|m| m[0] = f64::NAN);
    let longer = config.with_kimg(0.032);
    checkpoint::save_config(dir.path(), &longer).unwrap();
    let err = train_on(longer, &data, dir.path(), true, &device, &mut |_| {})
        .err()
        .unwrap();
    assert!(matches!(err, GanError::Diverged { step: 2, .. }), "{err}");
    assert_eq!(checkpoint::latest(dir.path()).unwrap().unwrap().step, 2);
    // The kept checkpoint loads.
    checkpoint::resume(dir.path(), &device).unwrap();
}

/// A value of cubecl's `CUBECL_WGPU_DEFAULT_DEVICE` that names no adapter: with it, starting
/// the wgpu runtime on the default adapter (burn's `Device::default()` in a build with the GPU
/// backend) fails at once, while making such a device value and running on any other device
/// stay fine. In a build without the GPU backend the variable has no effect.
const NO_DEFAULT_GPU: &str = "no-default-gpu-for-a-cpu-run";

/// Training, a checkpoint, resuming (weights and both optimisers' states) and steps after
/// it, and loading the generator and discriminator for use, on the CPU device given, never
/// start the GPU runtime. Runs itself again as a child process with [`NO_DEFAULT_GPU`] set,
/// since cubecl reads the variable when it starts a runtime.
#[test]
fn a_cpu_run_and_its_resume_never_start_the_gpu_runtime() {
    const NAME: &str = "a_cpu_run_and_its_resume_never_start_the_gpu_runtime";
    const VAR: &str = "CUBECL_WGPU_DEFAULT_DEVICE";
    if std::env::var(VAR).as_deref() != Ok(NO_DEFAULT_GPU) {
        let child = std::process::Command::new(std::env::current_exe().unwrap())
            .args(["--exact", NAME, "--test-threads=1"])
            .env(VAR, NO_DEFAULT_GPU)
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&child.stdout);
        assert!(
            child.status.success(),
            "under {VAR}={NO_DEFAULT_GPU}:\n{stdout}\n{}",
            String::from_utf8_lossy(&child.stderr)
        );
        // The child ran the body (a filter matching nothing would pass as well).
        assert!(stdout.contains("1 passed"), "{stdout}");
        return;
    }
    let device = Device::flex().autodiff();
    let data = MapDataset::from_raw(blobs(16, 9), 1, RES).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let config = tiny_config(13).with_kimg(0.016).with_checkpoint_every(1);
    let t = train_on(
        config.clone(),
        &data,
        dir.path(),
        false,
        &device,
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(t.step, 2);
    let longer = config.with_kimg(0.032);
    checkpoint::save_config(dir.path(), &longer).unwrap();
    let t = train_on(longer, &data, dir.path(), true, &device, &mut |_| {}).unwrap();
    assert_eq!(t.step, 4);
    let (g, _) = checkpoint::load_generator(dir.path(), &device).unwrap();
    checkpoint::load_discriminator(dir.path(), &device).unwrap();
    let maps = to_f64_vec(sample(&g.valid(), 2, 1.0, 0, &Device::flex())).unwrap();
    assert!(maps.iter().all(|v| v.is_finite()));
}

#[test]
fn generate_writes_denormalised_maps() {
    let device = Device::flex().autodiff();
    let raw: Vec<Vec<f64>> = blobs(16, 9)
        .into_iter()
        .map(|m| m.into_iter().map(|v| 5.0 + 0.1 * v).collect())
        .collect();
    let data = MapDataset::from_raw(raw, 1, RES).unwrap();
    let dir = tempfile::tempdir().unwrap();
    train_on(
        tiny_config(13).with_kimg(0.008),
        &data,
        dir.path(),
        false,
        &device,
        &mut |_| {},
    )
    .unwrap();
    let (maps, c, r) = hc_gan::train::generate(dir.path(), 4, 0.7, 1, &Device::flex()).unwrap();
    assert_eq!((maps.len(), c, r), (4, 1, RES));
    // Denormalised to the data's scale: around 5, not around 0.
    let mean: f64 = maps.iter().flatten().sum::<f64>() / (4 * RES * RES) as f64;
    assert!((mean - 5.0).abs() < 1.0, "mean {mean}");
    let out = tempfile::tempdir().unwrap();
    let files = hc_gan::train::write_maps(&maps, c, r, out.path()).unwrap();
    assert_eq!(files.len(), 9, "4 maps, 4 previews, 1 grid");
    let m = read_map(&files[0], WORKING_UNITS).unwrap();
    let (c2, h2, v) = (m.channels(), m.height(), m.to_f64());
    assert_eq!((c2, h2), (1, RES));
    assert!((v[3] - maps[0][3]).abs() < 1e-5);
}

#[test]
fn dataset_reads_npy_and_png16_and_normalises() {
    let dir = tempfile::tempdir().unwrap();
    let a =
        ndarray::Array3::<f32>::from_shape_fn((2, 4, 4), |(c, y, x)| (c * 16 + y * 4 + x) as f32);
    ndarray_npy::write_npy(dir.path().join("a.npy"), &a).unwrap();
    let b = a.mapv(|v| v * 2.0);
    ndarray_npy::write_npy(dir.path().join("b.npy"), &b).unwrap();
    let ds = MapDataset::load(dir.path()).unwrap();
    assert_eq!((ds.len(), ds.channels, ds.resolution), (2, 2, 4));
    // Normalised: each channel has zero mean and unit variance over the dataset.
    for c in 0..2 {
        let vals: Vec<f64> = ds
            .maps
            .iter()
            .flat_map(|m| m[c * 16..(c + 1) * 16].to_vec())
            .collect();
        let mean = vals.iter().sum::<f64>() / vals.len() as f64;
        let var = vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vals.len() as f64;
        assert!(mean.abs() < 1e-12 && (var - 1.0).abs() < 1e-12);
    }
    // Round trip to raw values.
    let mut m = ds.maps[1].clone();
    ds.normalization.denormalize(&mut m, 16).unwrap();
    assert!((m[5] - 10.0).abs() < 1e-9);

    let pdir = tempfile::tempdir().unwrap();
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(4, 4, |x, y| {
        image::Luma([(y * 4 + x) as u16 * 1000])
    });
    img.save(pdir.path().join("m.png")).unwrap();
    let m = read_map(pdir.path().join("m.png"), WORKING_UNITS).unwrap();
    let (c, h, w, v) = (m.channels(), m.height(), m.width(), m.to_f64());
    assert_eq!((c, h, w), (1, 4, 4));
    // The official encoding: working units `s/65535·40 − 20` (f32 storage).
    assert!(
        (v[6] - (6000.0 / 65535.0 * 40.0 - 20.0)).abs() < 1e-5,
        "{}",
        v[6]
    );
    // The dataset reads the PNG in the same units.
    let ds = MapDataset::load(pdir.path()).unwrap();
    let mut raw = ds.maps[0].clone();
    ds.normalization.denormalize(&mut raw, 16).unwrap();
    assert!((raw[6] - v[6]).abs() < 1e-9);
    // Errors name the file.
    std::fs::write(pdir.path().join("bad.npy"), b"nope").unwrap();
    let e = read_map(pdir.path().join("bad.npy"), WORKING_UNITS).unwrap_err();
    assert!(e.to_string().contains("bad.npy"));
}

#[test]
fn mirroring_flips_x_and_negates_raw_x_offsets() {
    let mut rng = StdRng::seed_from_u64(3);
    let raw: Vec<Vec<f64>> = (0..4)
        .map(|_| {
            normal_vec(&mut rng, 2 * 16)
                .iter()
                .map(|v| v + 3.0)
                .collect()
        })
        .collect();
    let ds = MapDataset::from_raw(raw.clone(), 2, 4).unwrap();
    let m = mirror_x(&ds.maps[0], 2, 4, &[0], &ds.normalization);
    let mut back = m.clone();
    ds.normalization.denormalize(&mut back, 16).unwrap();
    for y in 0..4 {
        for x in 0..4 {
            // Channel 0 (an x offset): mirrored and negated in raw units.
            assert!((back[y * 4 + x] + raw[0][y * 4 + 3 - x]).abs() < 1e-9);
            // Channel 1: only mirrored.
            assert!((back[16 + y * 4 + x] - raw[0][16 + y * 4 + 3 - x]).abs() < 1e-9);
        }
    }
    // An involution.
    let mm = mirror_x(&m, 2, 4, &[0], &ds.normalization);
    for (a, b) in mm.iter().zip(&ds.maps[0]) {
        assert!((a - b).abs() < 1e-9);
    }
}

#[test]
fn pca_recovers_a_low_dimensional_gaussian() {
    // Data in a 2-D subspace of R^10 with variances 4 and 1.
    let mut rng = StdRng::seed_from_u64(4);
    let u: Vec<f64> = (0..10)
        .map(|i| if i < 5 { 1.0 } else { 0.0 } / 5f64.sqrt())
        .collect();
    let v: Vec<f64> = (0..10)
        .map(|i| if i >= 5 { 1.0 } else { 0.0 } / 5f64.sqrt())
        .collect();
    let maps: Vec<Vec<f64>> = (0..400)
        .map(|_| {
            let (a, b) = (
                2.0 * hc_gan::rng::standard_normal(&mut rng),
                hc_gan::rng::standard_normal(&mut rng),
            );
            (0..10).map(|i| 1.0 + a * u[i] + b * v[i]).collect()
        })
        .collect();
    let pca = Pca::fit(&maps, 5).unwrap();
    assert_eq!(
        pca.components.len(),
        2,
        "only two directions carry variance"
    );
    assert!((pca.variances[0] - 4.0).abs() < 0.7, "{:?}", pca.variances);
    assert!((pca.variances[1] - 1.0).abs() < 0.2, "{:?}", pca.variances);
    let dot: f64 = pca.components[0].iter().zip(&u).map(|(a, b)| a * b).sum();
    assert!(dot.abs() > 0.99);
    // Samples stay in the affine subspace.
    for s in pca.sample(&mut rng, 5) {
        let r: Vec<f64> = s.iter().map(|x| x - 1.0).collect();
        let (pa, pb): (f64, f64) = (
            r.iter().zip(&u).map(|(a, b)| a * b).sum(),
            r.iter().zip(&v).map(|(a, b)| a * b).sum(),
        );
        let resid: f64 = r
            .iter()
            .enumerate()
            .map(|(i, x)| (x - pa * u[i] - pb * v[i]).powi(2))
            .sum();
        assert!(resid < 1e-18);
    }
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("pca.json");
    pca.save(&p).unwrap();
    // serde_json's default float parsing may land one ulp off the written value.
    let back = Pca::load(&p).unwrap();
    for (a, b) in back.variances.iter().zip(&pca.variances) {
        assert!((a - b).abs() <= 2.0 * f64::EPSILON * b.abs(), "{a} vs {b}");
    }
    assert_eq!(back.components.len(), pca.components.len());
}

/// Every float parameter's values by module path.
#[derive(Default)]
struct ByPath {
    path: Vec<String>,
    values: Vec<(String, Vec<f64>)>,
}
impl ModuleVisitor for ByPath {
    fn enter_module(&mut self, name: &str, _: &str) {
        self.path.push(name.to_string());
    }
    fn exit_module(&mut self, _: &str, _: &str) {
        self.path.pop();
    }
    fn visit_float<const D: usize>(&mut self, p: &Param<Tensor<D>>) {
        self.values
            .push((self.path.join("."), to_f64_vec(p.val()).unwrap()));
    }
}

/// Gradients reach every trainable parameter of G (mapping, styles, weights, biases, noise
/// strengths, the constant input) in a G step with path-length regularisation; only the
/// buffers (`w_avg`, fixed noise) stay.
#[test]
fn a_generator_step_updates_every_trainable_parameter() {
    let device = Device::flex().autodiff();
    let mut t = Trainer::new(tiny_config(21), &device).unwrap();
    let mut before = ByPath::default();
    t.g.visit(&mut before);
    let (_, pl) = t.g_step(true).unwrap();
    assert!(pl.is_some_and(|p| p.is_finite() && p > 0.0), "{pl:?}");
    let mut after = ByPath::default();
    t.g.visit(&mut after);
    assert_eq!(before.values.len(), after.values.len());
    let mut trainable = 0;
    for ((path, a), (_, b)) in before.values.iter().zip(&after.values) {
        let changed = a.iter().zip(b).any(|(x, y)| x != y);
        if path.ends_with("w_avg") || path.ends_with("noise_const") {
            assert!(!changed, "buffer {path} changed");
        } else {
            assert!(changed, "{path} received no update");
            trainable += 1;
        }
    }
    assert!(trainable > 20, "{trainable} trainable tensors");
}

/// EMA ramp-up (ADA's rule in steps): half-life at most `rampup ×` the images seen, capped by
/// the configured decay; without ramp-up the decay is fixed.
#[test]
fn ema_decay_ramps_up_to_the_configured_decay() {
    let fixed = tiny_config(1);
    assert_eq!(fixed.ema_decay_at(0), 0.995);
    let ramp = tiny_config(1).with_ema_rampup(Some(0.05));
    // After s steps the half-life is 0.05·s steps: β^(0.05·s) = ½.
    for s in [0u64, 9, 99] {
        let b = ramp.ema_decay_at(s);
        let half_life = 0.05 * (s + 1) as f64;
        assert!((b.powf(half_life) - 0.5).abs() < 1e-12, "step {s}: {b}");
    }
    assert_eq!(ramp.ema_decay_at(100_000), 0.995);
}
