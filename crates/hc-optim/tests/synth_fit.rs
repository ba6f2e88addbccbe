//! Synthetic scans (their ground truth reproduces them up to the added noise; they do
//! not share the template's topology), landmark alignment and the head-model fit
//! (recovers the parameters of a model-generated scan).

use burn::tensor::Device;
use glam::{Mat3, Quat, Vec3};
use hc_geom::mesh::Topology;
use hc_geom::spatial::{MeshIndex, PointIndex};
use hc_optim::align::umeyama;
use hc_optim::fit::{FitConfig, ScanLandmarks, fit_head};
use hc_optim::head::{HeadModel, ProceduralConfig, ProceduralModel};
use hc_optim::synth::{
    DetailSpec, HairStyle, ParamValues, ScannerConfig, SubjectSpec, SynthConfig, Synthesizer,
    random_expression, random_identity,
};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

fn device() -> Device {
    Device::flex()
}

fn quick_config(noise: f32) -> SynthConfig {
    SynthConfig {
        dense_levels: 1,
        scanner: ScannerConfig {
            pixel: 0.003,
            noise_std: noise,
            ..Default::default()
        },
        landmark_noise: 0.001,
    }
}

fn subject(model: &ProceduralModel, seed: u64, hair: HairStyle, neutral: bool) -> SubjectSpec {
    let dims = model.dims();
    let (expression, pose, translation) =
        random_expression(dims, &model.prior(), seed + 1, neutral);
    SubjectSpec {
        params: ParamValues {
            shape: random_identity(dims, &model.prior(), seed),
            expression,
            pose,
            translation,
        },
        detail: DetailSpec {
            hair,
            beard: 1.0,
            fine_detail: 1.0,
            seed,
        },
    }
}

#[test]
fn synthetic_scans_match_their_ground_truth_up_to_the_noise() {
    let dev = device();
    let model = ProceduralModel::new(ProceduralConfig::default(), &dev).unwrap();
    let sigma = 0.0003;
    let cfg = quick_config(sigma);
    let synth = Synthesizer::new(&model, &dev, cfg).unwrap();
    for (k, hair) in [HairStyle::Long, HairStyle::Bun, HairStyle::Curly]
        .into_iter()
        .enumerate()
    {
        let spec = subject(&model, 10 + k as u64, hair, k == 0);
        let s = synth.synthesize(&spec, 5 + k as u64).unwrap();
        let scan = &s.scan.mesh;
        let n_out = s.scan.outlier.iter().filter(|&&o| o).count();
        // A different triangulation: other counts, and its vertices are not the dense head's.
        assert_ne!(scan.num_vertices(), s.displaced.num_vertices());
        let dense_index = PointIndex::build(s.displaced.positions()).unwrap();
        let coincide = s
            .scan
            .clean
            .iter()
            .filter(|p| dense_index.nearest(**p).dist2 < 1e-12)
            .count();
        assert!(
            coincide * 100 < scan.num_vertices(),
            "{coincide} scan vertices sit on dense vertices"
        );
        let t = Topology::of(scan.num_vertices(), scan.faces());
        assert!(t.boundary_loops > 0, "a scan has holes");
        // Ground truth reproduces the scan up to the noise.
        let gt = MeshIndex::build(&s.displaced).unwrap();
        let (mut n, mut sum2, mut max, mut clean_max) = (0usize, 0.0f64, 0.0f32, 0.0f32);
        let mut out_d = Vec::new();
        for (i, (p, c)) in scan.positions().iter().zip(&s.scan.clean).enumerate() {
            if s.scan.outlier[i] {
                out_d.push(gt.closest_point(*p).dist2.sqrt());
                continue;
            }
            clean_max = clean_max.max(gt.closest_point(*c).dist2.sqrt());
            let noise = (*p - *c).length();
            sum2 += (noise as f64).powi(2);
            max = max.max(gt.closest_point(*p).dist2.sqrt());
            n += 1;
        }
        let std = (sum2 / n as f64).sqrt();
        out_d.sort_by(f32::total_cmp);
        let out_median = out_d.get(out_d.len() / 2).copied().unwrap_or(0.0);
        let max_disp = s
            .displacement
            .iter()
            .map(|d| d.length())
            .fold(0.0, f32::max);
        eprintln!(
            "{hair:?}: scan {} vertices / {} faces ({} outliers, {} holes), dense GT {} vertices, \
             max displacement {:.1} mm; noise std {:.3} mm (set {:.3}), max scan→GT {:.3} mm, \
             clean→GT {:.2e} m, outliers {:.1} mm off (median)",
            scan.num_vertices(),
            scan.num_faces(),
            n_out,
            t.boundary_loops,
            s.displaced.num_vertices(),
            max_disp * 1e3,
            std * 1e3,
            sigma * 1e3,
            max * 1e3,
            clean_max,
            out_median * 1e3
        );
        assert!(
            clean_max < 1e-5,
            "noise-free scan points lie on the ground truth"
        );
        assert!((std / sigma as f64 - 1.0).abs() < 0.1, "noise std {std}");
        assert!(
            max < 6.0 * sigma,
            "scan vertex {max} m off the ground truth"
        );
        assert!(n_out > 0 && out_median > 0.004);
        assert!(
            max_disp > 0.012,
            "{hair:?} hair is at least 12 mm high somewhere"
        );
        // The coarse ground truth is the model at the parameters.
        let v =
            hc_geom::tensor::tensor_to_f64(model.vertices(&spec.params.to_params(&dev)).unwrap())
                .unwrap();
        let p0 = s.coarse.positions()[0];
        assert!((Vec3::new(v[0] as f32, v[1] as f32, v[2] as f32) - p0).length() < 1e-6);
        assert_eq!(s.landmarks.len(), 68);
    }
}

fn angle_deg(a: Mat3, b: Mat3) -> f32 {
    let (_, ang) = Quat::from_mat3(&(a.transpose() * b)).to_axis_angle();
    let d = ang.to_degrees().abs();
    d.min(360.0 - d)
}

#[test]
fn umeyama_recovers_a_similarity_from_noisy_head_landmarks() {
    let dev = device();
    let model = ProceduralModel::new(ProceduralConfig::coarse(), &dev).unwrap();
    let zero = ParamValues::zeros(model.dims()).to_params(&dev);
    let l = hc_geom::tensor::tensor_to_f64(model.landmarks(&zero).unwrap()).unwrap();
    let src: Vec<Vec3> = l
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
        .collect();
    let mut rng = StdRng::seed_from_u64(8);
    let sigma = 0.0002f32;
    let (mut worst_rot, mut worst_scale) = (0.0f32, 0.0f32);
    for _ in 0..20 {
        let axis = Vec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
        .normalize();
        let rot = Mat3::from_quat(Quat::from_axis_angle(axis, rng.random_range(-3.0..3.0)));
        let scale = rng.random_range(0.8f32..4.0);
        let t = Vec3::new(0.1, -0.3, 1.5);
        let dst: Vec<Vec3> = src
            .iter()
            .map(|p| {
                let n = Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                scale * (rot * *p) + t + n * (sigma * 3f32.sqrt())
            })
            .collect();
        let sim = umeyama(&src, &dst, true).unwrap();
        worst_rot = worst_rot.max(angle_deg(sim.rotation, rot));
        worst_scale = worst_scale.max((sim.scale / scale - 1.0).abs());
    }
    eprintln!(
        "Umeyama on 68 head landmarks, noise {:.1} mm per axis: worst rotation error {:.4}°, worst scale error {:.4}%",
        sigma * 1e3,
        worst_rot,
        worst_scale * 100.0
    );
    assert!(worst_rot < 0.1 && worst_scale < 1e-3);
}

#[test]
fn fit_recovers_the_parameters_of_a_model_generated_scan() {
    let dev = device();
    let model = ProceduralModel::new(ProceduralConfig::default(), &dev).unwrap();
    let synth = Synthesizer::new(&model, &dev, quick_config(0.0002)).unwrap();
    let mut spec = subject(&model, 3, HairStyle::Bald, false);
    spec.detail.beard = 0.0;
    spec.detail.fine_detail = 0.0;
    spec.params.pose[3..6].fill(0.0); // neck: not fitted (redundant with the global joint)
    let s = synth.synthesize(&spec, 1).unwrap();
    let cfg = FitConfig {
        landmark_iterations: 60,
        surface_iterations: 140,
        max_scan_samples: 4000,
        ..Default::default()
    };
    let fit = fit_head(
        &model,
        &s.scan.mesh,
        Some(&ScanLandmarks::all_of(&model, &s.landmarks).unwrap()),
        &cfg,
        &dev,
        |_| {},
    )
    .unwrap();
    let rms = |a: &[f64], b: &[f64]| {
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
    };
    let gt = &spec.params;
    let f = &fit.params;
    let shape_err = rms(&f.shape, &gt.shape);
    let expr_err = rms(&f.expression, &gt.expression);
    let jaw_err = (f.pose[6] - gt.pose[6]).abs();
    let rot = |p: &[f64]| {
        Mat3::from_quat(Quat::from_scaled_axis(Vec3::new(
            p[0] as f32,
            p[1] as f32,
            p[2] as f32,
        )))
    };
    let rot_err = angle_deg(rot(&f.pose), rot(&gt.pose));
    let t_err = (0..3)
        .map(|i| (f.translation[i] - gt.translation[i]).powi(2))
        .sum::<f64>()
        .sqrt();
    let v_err = (fit
        .mesh
        .positions()
        .iter()
        .zip(s.coarse.positions())
        .map(|(a, b)| (*a - *b).length_squared() as f64)
        .sum::<f64>()
        / s.coarse.num_vertices() as f64)
        .sqrt();
    let (first, last) = (fit.history[0].total, fit.history.last().unwrap().total);
    eprintln!(
        "fit: loss {first:.3} -> {last:.3}; identity RMS error {shape_err:.3} σ (GT RMS {:.3}), \
         expression RMS error {expr_err:.3} (GT RMS {:.3}), jaw {:.4} rad (GT {:.3}), \
         global rotation {rot_err:.3}°, translation {:.3} mm, vertex RMS {:.3} mm",
        rms(&gt.shape, &vec![0.0; gt.shape.len()]),
        rms(&gt.expression, &vec![0.0; gt.expression.len()]),
        jaw_err,
        gt.pose[6],
        t_err * 1e3,
        v_err * 1e3
    );
    assert!(last < first);
    assert!(v_err < 0.0015, "vertex RMS {v_err}");
    assert!(
        shape_err < 0.3 && expr_err < 0.3,
        "parameters not recovered"
    );
    assert!(jaw_err < 0.03 && rot_err < 1.0 && t_err < 0.002);
}

#[test]
fn fit_rejects_mismatched_landmarks() {
    let dev = device();
    let model = ProceduralModel::new(ProceduralConfig::coarse(), &dev).unwrap();
    let e = ScanLandmarks::all_of(&model, &[Vec3::ZERO; 5])
        .unwrap_err()
        .to_string();
    assert!(e.contains("5 landmarks given"), "{e}");
    let missing = [None, Some(Vec3::X), None, Some(Vec3::Y), None];
    let e = ScanLandmarks::for_model(&model, &missing, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("5 landmarks given"), "{e}");
}

#[test]
fn fit_on_flame_topology_with_a_synthetic_basis() {
    let Some(dir) = hc_geom::testdata::flame_dir_or_skip(
        env!("CARGO_MANIFEST_DIR"),
        "fit_on_flame_topology_with_a_synthetic_basis",
    ) else {
        return;
    };
    let dev = device();
    let mesh = hc_geom::io::read_obj(dir.join("flame_uv_mod.obj")).unwrap();
    let model = ProceduralModel::on_template(
        hc_optim::head::HeadTemplate {
            mesh,
            regions: Default::default(),
        },
        &hc_optim::head::SyntheticBasisConfig::default(),
        &dev,
    )
    .unwrap();
    let mut cfg = quick_config(0.0002);
    cfg.dense_levels = 0;
    let synth = Synthesizer::new(&model, &dev, cfg).unwrap();
    let mut spec = subject(&model, 21, HairStyle::Bald, false);
    spec.detail.beard = 0.0;
    spec.detail.fine_detail = 0.0;
    let s = synth.synthesize(&spec, 2).unwrap();
    let fit_cfg = FitConfig {
        landmark_iterations: 50,
        max_scan_samples: 4000,
        // FLAME has parts no scanner sees (eyeball backs, the mouth's inside): only the
        // scan → model direction is meaningful for them.
        model_to_scan_weight: 0.0,
        surface_iterations: 150,
        ..Default::default()
    };
    let fit = fit_head(
        &model,
        &s.scan.mesh,
        Some(&ScanLandmarks::all_of(&model, &s.landmarks).unwrap()),
        &fit_cfg,
        &dev,
        |_| {},
    )
    .unwrap();
    // Vertices a scanner saw (FLAME's eyeball backs and mouth inside are unobservable).
    let seen = PointIndex::build(&s.scan.clean).unwrap();
    let (mut n, mut sum) = (0usize, 0.0f64);
    for (a, b) in fit.mesh.positions().iter().zip(s.coarse.positions()) {
        if seen.nearest(*b).dist2 < 0.003f32.powi(2) {
            sum += (*a - *b).length_squared() as f64;
            n += 1;
        }
    }
    let v_err = (sum / n.max(1) as f64).sqrt();
    let rms = |a: &[f64], b: &[f64]| {
        (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
    };
    eprintln!(
        "FLAME topology: scan {} vertices, loss {:.3} -> {:.3}; identity RMS error {:.3}, expression {:.3}, vertex RMS {:.3} mm over {} seen vertices",
        s.scan.mesh.num_vertices(),
        fit.history[0].total,
        fit.history.last().unwrap().total,
        rms(&fit.params.shape, &spec.params.shape),
        rms(&fit.params.expression, &spec.params.expression),
        v_err * 1e3,
        n
    );
    assert!(v_err < 0.0006, "vertex RMS {v_err}");
    let shape_err = rms(&fit.params.shape, &spec.params.shape);
    assert!(shape_err < 0.1, "identity RMS error {shape_err}");
}

#[test]
fn fit_without_landmarks_and_on_a_point_cloud() {
    let dev = device();
    let model = ProceduralModel::new(ProceduralConfig::coarse(), &dev).unwrap();
    let synth = Synthesizer::new(&model, &dev, quick_config(0.0002)).unwrap();
    let mut spec = subject(&model, 7, HairStyle::Bald, true);
    spec.detail.beard = 0.0;
    spec.detail.fine_detail = 0.0;
    let s = synth.synthesize(&spec, 4).unwrap();
    let cloud = hc_geom::TriMesh::new(s.scan.mesh.positions().to_vec(), Vec::new(), None).unwrap();
    for (name, scan) in [("mesh", &s.scan.mesh), ("point cloud", &cloud)] {
        let cfg = FitConfig {
            landmark_iterations: 0,
            surface_iterations: 120,
            max_scan_samples: 3000,
            ..Default::default()
        };
        let fit = fit_head(&model, scan, None, &cfg, &dev, |_| {}).unwrap();
        let v_err = (fit
            .mesh
            .positions()
            .iter()
            .zip(s.coarse.positions())
            .map(|(a, b)| (*a - *b).length_squared() as f64)
            .sum::<f64>()
            / s.coarse.num_vertices() as f64)
            .sqrt();
        eprintln!("no landmarks, {name}: vertex RMS {:.3} mm", v_err * 1e3);
        assert!(v_err < 0.002, "{name}: vertex RMS {v_err}");
    }
}
