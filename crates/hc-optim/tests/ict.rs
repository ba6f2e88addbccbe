//! The ICT Face Model as the built-in head: the embedded subset loads and evaluates, its
//! regions partition the template, its UV layout keeps the frozen parts off the skin's
//! texels, bad archives are one-line errors, the full model on disk agrees with the
//! subset, and a model-generated scan is fitted back to sub-millimetre accuracy.

use std::collections::HashSet;

use burn::tensor::Device;
use glam::{Vec2, Vec3};
use hc_geom::io::{NpzValue, write_npz};
use hc_geom::tensor::tensor_to_f64;
use hc_optim::fit::{FitConfig, ScanLandmarks, fit_head};
use hc_optim::head::ict::{IctPart, IctTemplate};
use hc_optim::head::{
    ExpressionPrior, HeadModel, HeadModelSpec, HeadParams, IctArrays, IctConfig, IctModel,
};
use hc_optim::synth::{
    DetailSpec, HairStyle, ParamValues, ScannerConfig, SubjectSpec, SynthConfig, Synthesizer,
};
use ndarray::ArrayD;

fn device() -> Device {
    Device::flex()
}

fn points(v: &[f64]) -> Vec<Vec3> {
    v.chunks_exact(3)
        .map(|c| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32))
        .collect()
}

#[test]
fn embedded_model_evaluates_to_its_template_in_metres() {
    let dev = device();
    let model = IctModel::embedded(IctConfig::default(), &dev).unwrap();
    let dims = model.dims();
    assert_eq!((dims.shape, dims.expression, dims.joints), (50, 53, 1));
    let t = model.template();
    let v =
        points(&tensor_to_f64(model.vertices(&HeadParams::zeros(1, dims, &dev)).unwrap()).unwrap());
    assert_eq!(v.len(), t.mesh.num_vertices());
    let worst = v
        .iter()
        .zip(t.mesh.positions())
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-6, "zero parameters move a vertex by {worst} m");
    // A human head in metres: ~34 cm from the neck's base to the crown, ~25 cm wide.
    let bb = t.mesh.bounding_box().unwrap().size();
    assert!(
        (0.30..0.40).contains(&bb.y) && (0.20..0.30).contains(&bb.x),
        "{bb:?}"
    );
    assert_eq!(model.expression_names().len(), 53);
    assert_eq!(model.expression_index("jawOpen"), Some(26));
    assert_eq!(model.prior().expression, ExpressionPrior::Blendshapes);
    // jawOpen lowers the chin (landmark 8) by centimetres and leaves the crown alone.
    let mut p = ParamValues::zeros(dims);
    p.expression[26] = 1.0;
    let open = points(&tensor_to_f64(model.landmarks(&p.to_params(&dev)).unwrap()).unwrap());
    let rest = points(
        &tensor_to_f64(model.landmarks(&HeadParams::zeros(1, dims, &dev)).unwrap()).unwrap(),
    );
    assert!(
        rest[8].y - open[8].y > 0.01,
        "chin {:?} -> {:?}",
        rest[8],
        open[8]
    );
    assert!((rest[27] - open[27]).length() < 1e-3);
    assert_eq!(
        "ict".parse::<HeadModelSpec>().unwrap(),
        HeadModelSpec::default()
    );
}

#[test]
fn regions_partition_the_template_with_flame_names() {
    let arrays = IctArrays::embedded().unwrap();
    let cut = IctTemplate::build(&arrays).unwrap();
    let model = IctModel::embedded(IctConfig::default(), &device()).unwrap();
    let t = model.template();
    let nv = t.mesh.num_vertices();
    let primary = [
        "scalp",
        "face",
        "left_ear",
        "right_ear",
        "neck",
        "left_eyeball",
        "right_eyeball",
        "inner_mouth",
    ];
    let mut seen = vec![0u8; nv];
    for name in primary {
        let r = t.regions.require(name).unwrap();
        assert!(!r.is_empty(), "{name} is empty");
        for &v in r {
            seen[v as usize] += 1;
        }
    }
    assert!(
        seen.iter().all(|&n| n == 1),
        "primary regions overlap or miss vertices"
    );
    for name in [
        "boundary",
        "backside",
        "lips",
        "mouth",
        "nose",
        "forehead",
        "eye_region",
        "left_eye_region",
        "right_eye_region",
        "face_free_parts",
        "face_without_lips",
        "face_without_mouth",
    ] {
        assert!(
            !t.regions.require(name).unwrap().is_empty(),
            "{name} is empty"
        );
    }
    // Every vertex of an eye or mouth part is frozen with its part; no skin vertex that
    // the face touches is.
    let on = |part: IctPart| -> HashSet<u32> {
        cut.mesh
            .faces()
            .iter()
            .zip(&cut.face_part)
            .filter(|(_, p)| **p == part)
            .flat_map(|(f, _)| *f)
            .collect()
    };
    let set = |n: &str| -> HashSet<u32> { t.regions.require(n).unwrap().iter().copied().collect() };
    assert!(on(IctPart::LeftEye).is_subset(&set("left_eyeball")));
    assert!(on(IctPart::RightEye).is_subset(&set("right_eyeball")));
    assert!(on(IctPart::InnerMouth).is_subset(&set("inner_mouth")));
    let face_part = on(IctPart::Face);
    for n in ["left_eyeball", "right_eyeball", "inner_mouth"] {
        assert!(set(n).is_disjoint(&face_part), "{n} freezes face vertices");
    }
    // Left is +x; the two sides mirror each other.
    let mean_x = |n: &str| {
        set(n)
            .iter()
            .map(|&v| t.mesh.positions()[v as usize].x)
            .sum::<f32>()
    };
    assert!(mean_x("left_ear") > 0.0 && mean_x("right_ear") < 0.0);
    assert_eq!(set("left_ear").len(), set("right_ear").len());
    assert_eq!(set("left_eyeball").len(), set("right_eyeball").len());
    // The boundary is the neck's open rim, at the bottom.
    let lowest = t
        .mesh
        .positions()
        .iter()
        .map(|p| p.y)
        .fold(f32::MAX, f32::min);
    assert!(
        set("boundary")
            .iter()
            .all(|&v| t.mesh.positions()[v as usize].y < lowest + 0.06)
    );
    // Landmarks sit on their named regions: nose tip, a lip corner, an eye corner.
    let lm = |i: usize| {
        let e = model.landmark_embedding().unwrap();
        let f = t.mesh.faces()[e.faces()[i] as usize];
        let b = e.barycentrics()[i];
        (0..3).find(|&c| b[c] == 1.0).map(|c| f[c]).unwrap()
    };
    assert!(set("nose").contains(&lm(30)));
    assert!(set("lips").contains(&lm(48)));
    assert!(set("left_eye_region").contains(&lm(45)));
}

/// Barycentric containment of `p` in the UV triangle `t` (closed).
fn covers(t: &[Vec2; 3], p: Vec2) -> bool {
    let d = |a: Vec2, b: Vec2, c: Vec2| (b - a).perp_dot(c - a);
    let area = d(t[0], t[1], t[2]);
    if area.abs() < 1e-12 {
        return false;
    }
    let w = [d(t[1], t[2], p), d(t[2], t[0], p), d(t[0], t[1], p)];
    w.iter().all(|x| x * area.signum() >= -1e-7)
}

#[test]
fn uv_layout_puts_face_left_scalp_right_and_parts_off_the_skin() {
    let arrays = IctArrays::embedded().unwrap();
    let cut = IctTemplate::build(&arrays).unwrap();
    let uvs = cut.mesh.corner_uvs().unwrap();
    assert!(cut.face_part[..cut.skin_faces].iter().all(|p| p.is_skin()));
    assert!(cut.face_part[cut.skin_faces..].iter().all(|p| !p.is_skin()));
    for (t, part) in uvs.iter().zip(&cut.face_part) {
        for uv in t {
            assert!(
                (0.0..=1.0).contains(&uv.x) && (0.0..=1.0).contains(&uv.y),
                "{uv:?}"
            );
        }
        let u = (t[0].x + t[1].x + t[2].x) / 3.0;
        match part {
            IctPart::Face => assert!(u < 0.5, "a face triangle at u = {u}"),
            IctPart::BackHead => assert!(u > 0.5, "a scalp triangle at u = {u}"),
            _ => {}
        }
    }
    // Sample every part triangle's centroid and corners: no skin triangle covers them.
    let skin = &uvs[..cut.skin_faces];
    let probes: Vec<Vec2> = uvs[cut.skin_faces..]
        .iter()
        .flat_map(|t| [t[0], t[1], t[2], (t[0] + t[1] + t[2]) / 3.0])
        .step_by(7)
        .collect();
    let hits = probes
        .iter()
        .filter(|p| skin.iter().any(|t| covers(t, **p)))
        .count();
    assert_eq!(
        hits,
        0,
        "{hits} of {} part UVs lie on skin texels",
        probes.len()
    );
    // The frozen parts use several distinct squares (one per ICT material).
    let squares: HashSet<[i32; 2]> = uvs[cut.skin_faces..]
        .iter()
        .map(|t| [(t[0].x * 16.0) as i32, (t[0].y * 16.0) as i32])
        .collect();
    assert!(squares.len() >= 6, "{} squares", squares.len());
}

fn npz_with(path: &std::path::Path, arrays: &[(&str, NpzValue)]) {
    write_npz(path, arrays).unwrap();
}

#[test]
fn bad_archives_and_folders_are_one_line_errors_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    // A folder without the archive.
    let e = IctArrays::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("ict_facekit.npz") && !e.contains('\n'), "{e}");
    // Missing arrays.
    let p = dir.path().join("partial.npz");
    npz_with(&p, &[("neutral", NpzValue::F32(ArrayD::zeros(vec![4, 3])))]);
    let e = IctArrays::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("partial.npz") && e.contains("missing array"),
        "{e}"
    );
    // A mis-shaped one: every other key present, `neutral` with 2 columns.
    let full = [
        "neutral",
        "face_vertices",
        "face_uvs",
        "uv",
        "face_material",
        "material_names",
        "identity_deltas",
        "expression_deltas",
        "expression_names",
        "landmarks68",
    ];
    let p = dir.path().join("shape.npz");
    let arrays: Vec<(&str, NpzValue)> = full
        .iter()
        .map(|&k| (k, NpzValue::F32(ArrayD::zeros(vec![4, 2]))))
        .collect();
    npz_with(&p, &arrays);
    let e = IctArrays::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("shape.npz") && e.contains("`neutral`") && !e.contains('\n'),
        "{e}"
    );
    // Not an archive at all.
    let p = dir.path().join("ict_facekit.npz");
    std::fs::write(&p, b"not a zip").unwrap();
    let e = IctArrays::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("ict_facekit.npz"), "{e}");
    assert!("ict-facekit:".parse::<HeadModelSpec>().is_err());
    assert!("icts".parse::<HeadModelSpec>().is_err());
}

#[test]
fn the_full_model_on_disk_agrees_with_the_embedded_subset() {
    let Some(dir) = hc_geom::testdata::ict_dir_or_skip(env!("CARGO_MANIFEST_DIR"), "full ICT")
    else {
        return;
    };
    let dev = device();
    let full = IctModel::load(&dir, IctConfig::default(), &dev).unwrap();
    let embedded = IctModel::embedded(IctConfig::default(), &dev).unwrap();
    assert_eq!(full.dims().shape, 100);
    assert_eq!(
        full.template().mesh.faces(),
        embedded.template().mesh.faces()
    );
    // The first 50 identity modes agree to the int16 quantisation (0.2 µm).
    let mut p = ParamValues::zeros(embedded.dims());
    p.shape
        .iter_mut()
        .enumerate()
        .for_each(|(k, x)| *x = if k % 2 == 0 { 1.0 } else { -1.0 });
    p.expression[10] = 1.0;
    let a = points(&tensor_to_f64(embedded.vertices(&p.to_params(&dev)).unwrap()).unwrap());
    let mut q = ParamValues::zeros(full.dims());
    q.shape[..50].copy_from_slice(&p.shape);
    q.expression = p.expression.clone();
    let b = points(&tensor_to_f64(full.vertices(&q.to_params(&dev)).unwrap()).unwrap());
    let worst = a
        .iter()
        .zip(&b)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f32, f32::max);
    assert!(worst < 1e-5, "embedded and full models differ by {worst} m");
}

#[test]
fn a_bald_model_scan_is_fitted_back_to_half_a_millimetre_on_the_face() {
    let dev = device();
    let model = IctModel::embedded(IctConfig::default(), &dev).unwrap();
    let dims = model.dims();
    let mut truth = ParamValues::zeros(dims);
    for (k, x) in truth.shape.iter_mut().enumerate().take(20) {
        *x = 0.9 * ((k as f64 * 2.3).sin());
    }
    truth.expression[model.expression_index("mouthSmile_L").unwrap()] = 0.5;
    truth.expression[model.expression_index("mouthSmile_R").unwrap()] = 0.5;
    truth.pose = vec![0.05, -0.08, 0.02];
    truth.translation = vec![0.004, -0.006, 0.01];
    let synth = Synthesizer::new(
        &model,
        &dev,
        SynthConfig {
            dense_levels: 0,
            scanner: ScannerConfig {
                pixel: 0.0015,
                noise_std: 0.0,
                ..Default::default()
            },
            landmark_noise: 0.0005,
        },
    )
    .unwrap();
    let spec = SubjectSpec {
        params: truth.clone(),
        detail: DetailSpec {
            hair: HairStyle::Bald,
            beard: 0.0,
            fine_detail: 0.0,
            seed: 0,
        },
    };
    let sample = synth.synthesize(&spec, 3).unwrap();
    // Bald and beardless: the whole head is skin the model can reach.
    let config = FitConfig::default();
    let fit = fit_head(
        &model,
        &sample.scan.mesh,
        Some(&ScanLandmarks::all_of(&model, &sample.landmarks).unwrap()),
        &config,
        &dev,
        |_| {},
    )
    .unwrap();
    let face = model.template().regions.require("face").unwrap();
    let (got, want) = (fit.mesh.positions(), sample.coarse.positions());
    let rms = (face
        .iter()
        .map(|&v| got[v as usize].distance_squared(want[v as usize]) as f64)
        .sum::<f64>()
        / face.len() as f64)
        .sqrt();
    // The goal is 0.5 mm; measured 0.37 mm with the blendshape weights bounded to [0, 1]
    // (0.64 mm unbounded, where identity and negative weights trade off).
    eprintln!("ICT fit: face vertex RMS {:.3} mm", rms * 1e3);
    assert!(rms < 0.5e-3, "face vertex RMS {:.3} mm", rms * 1e3);
    assert!(
        fit.params
            .expression
            .iter()
            .all(|w| (0.0..=1.0).contains(w)),
        "blendshape weights outside [0, 1]: {:?}",
        fit.params.expression
    );
    // The pose: the global joint's axis-angle and the translation (with landmarks the fit
    // runs in the scan's frame up to scale 1, so they compare directly).
    let angle = {
        let q = |a: &[f64]| {
            let v = glam::DVec3::new(a[0], a[1], a[2]);
            glam::DQuat::from_scaled_axis(v)
        };
        q(&fit.params.pose[..3]).angle_between(q(&truth.pose[..3]))
    };
    let shift = glam::DVec3::from_slice(&fit.params.translation)
        .distance(glam::DVec3::from_slice(&truth.translation));
    eprintln!(
        "ICT fit: rotation {:.3}°, translation {:.3} mm",
        angle.to_degrees(),
        shift * 1e3
    );
    assert!(
        angle.to_degrees() < 0.5,
        "rotation off by {}°",
        angle.to_degrees()
    );
    assert!(shift < 0.5e-3, "translation off by {} mm", shift * 1e3);
    let smile = model.expression_index("mouthSmile_L").unwrap();
    assert!(
        (fit.params.expression[smile] - 0.5).abs() < 0.25,
        "{:?}",
        fit.params.expression[smile]
    );
}
