//! Fitting from any landmark convention and from no landmarks at all, on the built-in ICT
//! head: a scan rotated up to 90° about any axis and shifted by half its size is found by
//! the ICP pose search; 51 landmarks, landmarks with missing rows and landmarks through an
//! explicit embedding fit like the full 68.

use burn::tensor::Device;
use glam::{Mat3, Quat, Vec3};
use hc_geom::TriMesh;
use hc_geom::io::{NpzValue, write_npz};
use hc_geom::tensor::tensor_to_f64;
use hc_optim::fit::{
    FitConfig, HeadFit, RigidInitConfig, ScanLandmarks, fit_head, rigid_initialisation,
    rotation_angle_between,
};
use hc_optim::head::{HeadModel, HeadParams, IctConfig, IctModel, read_landmark_embedding};
use hc_optim::synth::{
    DetailSpec, HairStyle, ParamValues, ScannerConfig, SubjectSpec, SynthConfig, Synthesizer,
    SyntheticScan,
};
use ndarray::ArrayD;

fn device() -> Device {
    Device::flex()
}

/// A bald, beardless scan of a non-average ICT head with a smile.
fn subject(model: &IctModel, dev: &Device) -> SyntheticScan {
    let mut truth = ParamValues::zeros(model.dims());
    for (k, x) in truth.shape.iter_mut().enumerate().take(12) {
        *x = 0.8 * (k as f64 * 1.7).cos();
    }
    truth.expression[model.expression_index("mouthSmile_L").unwrap()] = 0.4;
    let synth = Synthesizer::new(
        model,
        dev,
        SynthConfig {
            dense_levels: 0,
            scanner: ScannerConfig {
                pixel: 0.002,
                noise_std: 0.0,
                ..Default::default()
            },
            landmark_noise: 0.0005,
        },
    )
    .unwrap();
    let spec = SubjectSpec {
        params: truth,
        detail: DetailSpec {
            hair: HairStyle::Bald,
            beard: 0.0,
            fine_detail: 0.0,
            seed: 0,
        },
    };
    synth.synthesize(&spec, 5).unwrap()
}

fn quick() -> FitConfig {
    FitConfig {
        landmark_iterations: 60,
        surface_iterations: 120,
        max_scan_samples: 4000,
        ..Default::default()
    }
}

/// RMS distance (m) over the face region between two meshes on the model's topology.
fn face_rms(model: &IctModel, a: &TriMesh, b: &TriMesh) -> f64 {
    let face = model.template().regions.require("face").unwrap();
    (face
        .iter()
        .map(|&v| a.positions()[v as usize].distance_squared(b.positions()[v as usize]) as f64)
        .sum::<f64>()
        / face.len() as f64)
        .sqrt()
}

fn fit(model: &IctModel, scan: &TriMesh, l: Option<&ScanLandmarks>, dev: &Device) -> HeadFit {
    fit_head(model, scan, l, &quick(), dev, |_| {}).unwrap()
}

#[test]
fn scans_rotated_up_to_90_degrees_and_shifted_are_found_without_landmarks() {
    let dev = device();
    let model = IctModel::embedded(IctConfig::default(), &dev).unwrap();
    let s = subject(&model, &dev);
    let rest = tensor_to_f64(
        model
            .vertices(&HeadParams::zeros(1, model.dims(), &dev))
            .unwrap(),
    )
    .unwrap();
    let rest = model
        .template()
        .mesh
        .with_positions(
            rest.chunks_exact(3)
                .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
                .collect(),
        )
        .unwrap();
    let (lo, hi) = s
        .scan
        .mesh
        .positions()
        .iter()
        .fold((Vec3::MAX, Vec3::MIN), |(lo, hi), p| {
            (lo.min(*p), hi.max(*p))
        });
    let half = 0.5 * (hi - lo);
    let outer = model.template().outer_surface(rest.positions()).unwrap();
    let cases = [
        (Vec3::X, 90f32),
        (Vec3::Y, 90.0),
        (Vec3::Z, -90.0),
        (Vec3::new(1.0, 1.0, 0.3).normalize(), 75.0),
        (Vec3::new(-0.4, 1.0, -0.8).normalize(), 60.0),
    ];
    let mut worst = (0.0f32, 0.0f32);
    for (k, (axis, deg)) in cases.iter().enumerate() {
        let q = Mat3::from_quat(Quat::from_axis_angle(*axis, deg.to_radians()));
        let t = half * Vec3::new(1.0, -1.0, 0.5) * [1.0, -1.0, 0.7, 0.4, -0.6][k];
        let moved: Vec<Vec3> = s.scan.mesh.positions().iter().map(|p| q * *p + t).collect();
        let init = rigid_initialisation(&outer, &moved, &RigidInitConfig::default()).unwrap();
        let angle = rotation_angle_between(init.motion.rotation, q).to_degrees();
        // The rest surface's centroid lands where the truth's does, up to identity.
        let c = rest.positions().iter().copied().sum::<Vec3>() / rest.num_vertices() as f32;
        let shift = (init.motion.apply(c) - (q * c + t)).length();
        eprintln!(
            "{deg}° about {axis:?}: pose error {angle:.2}°, {:.2} mm; residual {:.2} mm",
            shift * 1e3,
            init.residual * 1e3
        );
        assert!(
            angle < 3.0 && shift < 0.005,
            "{deg}° about {axis:?}: {angle}°, {shift} m"
        );
        worst = (worst.0.max(angle), worst.1.max(shift));
        if k == 3 {
            // The whole fit from there reaches the truth.
            let scan = s.scan.mesh.with_positions(moved.clone()).unwrap();
            let f = fit(&model, &scan, None, &dev);
            let truth = s
                .coarse
                .with_positions(s.coarse.positions().iter().map(|p| q * *p + t).collect())
                .unwrap();
            let rms = face_rms(&model, &f.mesh, &truth);
            let f0 = fit(&model, &s.scan.mesh, None, &dev);
            let rms0 = face_rms(&model, &f0.mesh, &s.coarse);
            eprintln!(
                "unrotated, without landmarks: face RMS {:.3} mm",
                rms0 * 1e3
            );
            eprintln!("rotated, without landmarks: face RMS {:.3} mm", rms * 1e3);
            // Surface terms alone reach ~2 mm on the face (landmarks: ~0.55 mm); the
            // rotation and shift must cost nothing on top.
            assert!(rms < 2.5e-3, "face RMS {rms}");
            assert!(
                (rms - rms0).abs() < 0.3e-3,
                "rotated {rms} vs unrotated {rms0}"
            );
        }
    }
    eprintln!("worst pose error {:.2}°, {:.2} mm", worst.0, worst.1 * 1e3);
}

#[test]
fn partial_and_embedded_landmarks_fit_like_all_68() {
    let dev = device();
    let model = IctModel::embedded(IctConfig::default(), &dev).unwrap();
    let s = subject(&model, &dev);
    let all = ScanLandmarks::all_of(&model, &s.landmarks).unwrap();
    let reference = fit(&model, &s.scan.mesh, Some(&all), &dev);
    let truth_rms = face_rms(&model, &reference.mesh, &s.coarse);
    eprintln!("68 landmarks: face RMS to truth {:.3} mm", truth_rms * 1e3);
    assert!(truth_rms < 1.5e-3, "{truth_rms}");

    // 51: iBUG without the jaw contour.
    let inner: Vec<Option<Vec3>> = s.landmarks[17..].iter().copied().map(Some).collect();
    let l51 = ScanLandmarks::for_model(&model, &inner, None).unwrap();
    assert_eq!(l51.points().len(), 51);
    // 68 with 15 missing rows.
    let holes: Vec<Option<Vec3>> = s
        .landmarks
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (i % 5 != 2 && i < 75)
                .then_some(*p)
                .filter(|_| i % 9 != 0 || i > 60)
        })
        .collect();
    let missing = holes.iter().filter(|p| p.is_none()).count();
    let lholes = ScanLandmarks::for_model(&model, &holes, None).unwrap();
    assert_eq!(lholes.points().len(), 68 - missing);
    assert_eq!(lholes.given(), 68);
    // All 68 in reverse order through an embedding file (FLAME's .npz keys).
    let own = model.landmark_embedding().unwrap();
    let rev: Vec<usize> = (0..68).rev().collect();
    let dir = tempfile::tempdir().unwrap();
    let npz = dir.path().join("embedding.npz");
    let faces: Vec<i64> = rev.iter().map(|&i| i64::from(own.faces()[i])).collect();
    let bary: Vec<f64> = rev.iter().flat_map(|&i| own.barycentrics()[i]).collect();
    write_npz(
        &npz,
        &[
            (
                "lmk_faces_idx",
                NpzValue::I64(ArrayD::from_shape_vec(vec![68], faces).unwrap()),
            ),
            (
                "lmk_bary_coords",
                NpzValue::F64(ArrayD::from_shape_vec(vec![68, 3], bary).unwrap()),
            ),
        ],
    )
    .unwrap();
    let embedding = read_landmark_embedding(&npz, model.template().mesh.faces()).unwrap();
    let reversed: Vec<Option<Vec3>> = rev.iter().map(|&i| Some(s.landmarks[i])).collect();
    let lrev = ScanLandmarks::for_model(&model, &reversed, Some(embedding)).unwrap();

    for (name, l, tol) in [
        ("51 landmarks", &l51, 0.5e-3),
        (&*format!("68 with {missing} missing"), &lholes, 0.5e-3),
        ("68 through a reversed embedding", &lrev, 0.1e-3),
    ] {
        let f = fit(&model, &s.scan.mesh, Some(l), &dev);
        let d = face_rms(&model, &f.mesh, &reference.mesh);
        let t = face_rms(&model, &f.mesh, &s.coarse);
        eprintln!(
            "{name}: face RMS to the 68-landmark fit {:.3} mm, to truth {:.3} mm",
            d * 1e3,
            t * 1e3
        );
        assert!(d < tol, "{name}: {d} m from the 68-landmark fit");
    }
}
