//! End-to-end tests of `headcraft synth` and `headcraft fit`: a tiny dataset in the NPHM
//! layout, a fit on one of its scans, and bad input (missing scan, corrupt PLY, bad
//! arguments) failing cleanly with one line, a non-zero exit and no output left behind.

mod common;
use common::{assert_clean_failure, headcraft};

use std::path::Path;
use std::process::Output;

fn synth_tiny(out: &Path) -> Output {
    headcraft(&[
        "synth",
        "--count",
        "1",
        "--expressions",
        "2",
        "--out",
        out.to_str().unwrap(),
        "--seed",
        "3",
        "--pixel-mm",
        "4",
        "--dense-levels",
        "1",
        "--coarse",
        "--json",
    ])
}

#[test]
fn synth_writes_an_nphm_layout_dataset_and_fit_fits_it() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    let out = synth_tiny(&ds);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["scans"], 2);
    for f in ["dataset.json", "template.obj", "regions.json"] {
        assert!(ds.join(f).is_file(), "missing {f}");
    }
    for expr in ["neutral", "expression_01"] {
        let leaf = ds.join("subject_000").join(expr);
        for f in [
            "scan.ply",
            "flame.ply",
            "fit.json",
            "gt_flame.ply",
            "gt_dense.ply",
            "gt_displacement.npy",
            "scan_clean.npy",
            "scan_outlier.npy",
            "landmarks.npy",
            "landmarks_true.npy",
            "ground_truth.json",
            "preview.png",
            "depth_front.png",
            "camera_front.json",
            "depth_side.png",
            "camera_side.json",
        ] {
            assert!(leaf.join(f).is_file(), "missing {}", leaf.join(f).display());
        }
        // Each depth frame back-projects onto the ground-truth surface up to its
        // quantisation (half a depth unit along z, stretched along the ray by ≤ 1.12 at
        // the frame's corners), and its normals face the camera.
        let truth = hc_geom::io::read_ply(leaf.join("gt_dense.ply")).unwrap();
        let index = hc_geom::spatial::MeshIndex::build(&truth).unwrap();
        for view in ["front", "side"] {
            let (depth, camera) = (
                leaf.join(format!("depth_{view}.png")),
                leaf.join(format!("camera_{view}.json")),
            );
            let cam = hc_geom::depth::read_camera(&camera).unwrap();
            let eye = hc_geom::depth::camera_centre(&cam).unwrap();
            let cloud = hc_geom::depth::read_depth_points(&depth, &camera).unwrap();
            assert!(
                cloud.points.len() > 2000,
                "{view}: {} points",
                cloud.points.len()
            );
            let tol = 0.56 * cam.depth_scale as f32 + 1e-6;
            let normals = cloud.normals.as_ref().unwrap();
            for (p, n) in cloud.points.iter().zip(normals) {
                let d = index.closest_point(*p).dist2.sqrt();
                assert!(
                    d <= tol,
                    "{view}: {p} lies {d} m off the surface (tol {tol})"
                );
                assert!(
                    n.dot(eye - *p) > 0.0,
                    "{view}: normal {n} at {p} faces away"
                );
            }
        }
        let scan = hc_geom::io::read_ply(leaf.join("scan.ply")).unwrap();
        let flame = hc_geom::io::read_ply(leaf.join("flame.ply")).unwrap();
        assert_eq!(flame.num_vertices(), 1094);
        assert!(scan.num_vertices() > 2000 && scan.num_vertices() != flame.num_vertices());
        let png = hc_geom::io::read_png(leaf.join("preview.png")).unwrap();
        assert_eq!((png.width, png.height), (512, 256));
    }
    // No staging folder is left next to the dataset.
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, vec!["ds".to_string()]);
    // The same seed gives the same dataset.
    let again = dir.path().join("again");
    assert!(synth_tiny(&again).status.success());
    let a = std::fs::read(ds.join("subject_000/expression_01/scan.ply")).unwrap();
    let b = std::fs::read(again.join("subject_000/expression_01/scan.ply")).unwrap();
    assert_eq!(a, b, "synth is deterministic");

    let fit_dir = dir.path().join("fit");
    let scan = ds.join("subject_000/expression_01/scan.ply");
    let out = headcraft(&[
        "fit",
        "--scan",
        scan.to_str().unwrap(),
        "--out",
        fit_dir.to_str().unwrap(),
        "--coarse",
        "--landmark-iterations",
        "30",
        "--iterations",
        "40",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(s["used_landmarks"], true);
    assert!(
        s["ground_truth_errors"]["translation_mm"].as_f64().unwrap() < 5.0,
        "{s}"
    );
    for f in ["flame.ply", "fit.json", "loss.csv", "preview.png"] {
        assert!(fit_dir.join(f).is_file(), "missing {f}");
    }
    assert_eq!(
        hc_geom::io::read_ply(fit_dir.join("flame.ply"))
            .unwrap()
            .num_vertices(),
        1094
    );
}

#[test]
fn fit_fails_cleanly_on_a_missing_or_corrupt_scan() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("out");
    let missing = dir.path().join("missing_scan.ply");
    let out = headcraft(&[
        "fit",
        "--scan",
        missing.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "missing_scan.ply");
    assert!(!out_dir.exists(), "no output for a failed fit");

    let corrupt = dir.path().join("corrupt_scan.ply");
    std::fs::write(
        &corrupt,
        b"ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty float x\nproperty float y\nproperty float z\nend_header\n\x01\x02",
    )
    .unwrap();
    let out = headcraft(&[
        "fit",
        "--scan",
        corrupt.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "corrupt_scan.ply");
    assert!(!out_dir.exists(), "no output for a failed fit");

    // A bad landmark file is named too.
    let good = dir.path().join("scan.ply");
    hc_geom::io::write_ply(
        &good,
        &hc_geom::mesh::primitives::icosphere(2),
        hc_geom::io::PlyEncoding::Ascii,
    )
    .unwrap();
    let lmk = dir.path().join("bad_landmarks.npy");
    std::fs::write(&lmk, b"not an npy file").unwrap();
    let out = headcraft(&[
        "fit",
        "--scan",
        good.to_str().unwrap(),
        "--landmarks",
        lmk.to_str().unwrap(),
        "--out",
        out_dir.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "bad_landmarks.npy");
    assert!(!out_dir.exists());

    // Landmark files in no known convention, partly-NaN rows and bad embeddings.
    let npy = |name: &str, rows: usize, fill: f32| {
        let p = dir.path().join(name);
        let a = ndarray::ArrayD::from_shape_vec(vec![rows, 3], vec![fill; rows * 3]).unwrap();
        hc_geom::io::write_npy(&p, &a).unwrap();
        p
    };
    let ten = npy("ten_landmarks.npy", 10, 0.01);
    let mut partly = ndarray::ArrayD::from_shape_vec(vec![68, 3], vec![0.01f32; 204]).unwrap();
    partly[[5, 1]] = f32::NAN;
    let partly_path = dir.path().join("partly_nan.npy");
    hc_geom::io::write_npy(&partly_path, &partly).unwrap();
    let embedding = dir.path().join("embedding.json");
    std::fs::write(
        &embedding,
        r#"{"faces": [0, 99999999], "barycentrics": [[1,0,0],[1,0,0]]}"#,
    )
    .unwrap();
    let two = npy("two_landmarks.npy", 2, 0.01);
    for (landmarks, extra, needle) in [
        (&ten, None, "10 landmarks given"),
        (&partly_path, None, "partly NaN"),
        (&two, Some(&embedding), "embedding.json"),
    ] {
        let mut args = vec![
            "fit",
            "--scan",
            good.to_str().unwrap(),
            "--landmarks",
            landmarks.to_str().unwrap(),
            "--out",
            out_dir.to_str().unwrap(),
        ];
        if let Some(e) = extra {
            args.extend(["--landmark-embedding", e.to_str().unwrap()]);
        }
        let out = headcraft(&args);
        assert_clean_failure(&out, needle);
        assert!(!out_dir.exists());
    }
}

#[test]
fn synth_rejects_bad_arguments_without_writing() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    let out = headcraft(&["synth", "--count", "0", "--out", ds.to_str().unwrap()]);
    assert_clean_failure(&out, "--count");
    assert!(!ds.exists());
    let out = headcraft(&[
        "synth",
        "--count",
        "1",
        "--pixel-mm",
        "0",
        "--out",
        ds.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "--pixel-mm");
    assert!(!ds.exists());
    // A non-empty output folder is left alone.
    std::fs::create_dir_all(&ds).unwrap();
    std::fs::write(ds.join("keep.txt"), b"mine").unwrap();
    let out = headcraft(&["synth", "--count", "1", "--out", ds.to_str().unwrap()]);
    assert_clean_failure(&out, "not empty");
    assert_eq!(std::fs::read(ds.join("keep.txt")).unwrap(), b"mine");
}

#[test]
fn a_synth_dataset_feeds_the_registration() {
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    assert!(synth_tiny(&ds).status.success());
    let reg = dir.path().join("reg");
    let regions = ds.join("regions.json");
    let out = headcraft(&[
        "register",
        "--data",
        ds.to_str().unwrap(),
        "--out",
        reg.to_str().unwrap(),
        "--input-scale",
        "1",
        "--regions",
        regions.to_str().unwrap(),
        "--layout",
        ds.join("template.obj").to_str().unwrap(),
        "--map-resolution",
        "128",
        "--stage1-iterations",
        "5",
        "--stage2-iterations",
        "5",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // Every per-scan output, the UV offset map and its 6-channel training sample included.
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let scan = &s["scans"][0];
    let leaf = reg
        .join(scan["subject"].as_str().unwrap())
        .join(scan["expression"].as_str().unwrap());
    use headcraft::pipeline::register::{MAP_OUTPUTS, SCAN_OUTPUTS};
    for f in SCAN_OUTPUTS.iter().chain(MAP_OUTPUTS) {
        assert!(leaf.join(f).is_file(), "missing {f}");
    }
    let map =
        hc_geom::uv::read_map(leaf.join("offset_map.npy"), hc_geom::uv::WORKING_UNITS).unwrap();
    assert_eq!(map.shape(), [3, 128, 128]);
    let sample =
        hc_geom::uv::read_map(leaf.join("training_sample.npy"), hc_geom::uv::WORKING_UNITS)
            .unwrap();
    assert_eq!(sample.shape(), [6, 256, 256]);
    // The map reads back the registered displacements at the template's vertices.
    let template = hc_geom::io::read_mesh(leaf.join("template_dense.ply")).unwrap();
    let registered = hc_geom::io::read_mesh(leaf.join("registered.ply")).unwrap();
    let largest = template
        .positions()
        .iter()
        .zip(registered.positions())
        .map(|(t, r)| (*r - *t).length())
        .fold(0.0f32, f32::max);
    assert!(largest > 0.0 && map.data().iter().all(|x| x.is_finite()));
    assert!(map.data().iter().any(|x| x.abs() > 0.1 * largest));
}

/// A reference set (`CoarseHeads::Omitted`) ships no coarse head, and `add_coarse_head`
/// makes one of its scans ready to register: a fit (not the truth's copy) beside the scan,
/// never written over an existing one.
#[test]
fn a_reference_set_ships_no_coarse_heads_until_one_is_fitted() {
    use hc_optim::head::HeadModelSpec;
    use headcraft::pipeline::synth::{
        CoarseHeads, SynthOptions, add_coarse_head, write_dataset_with,
    };
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("reference");
    let model = HeadModelSpec::Procedural { coarse: true };
    let options = SynthOptions {
        count: 2,
        out: out.clone(),
        seed: 4,
        expressions: 1,
        pixel_mm: 4.0,
        noise_mm: 0.2,
        dense_levels: 1,
        model: model.clone(),
        coarse: CoarseHeads::Omitted,
    };
    let device = burn::tensor::Device::flex();
    let mut leaves = Vec::new();
    let summary = write_dataset_with(
        &options,
        &device,
        &headcraft::pipeline::progress::Quiet,
        &mut |w| {
            assert!(
                w.coarse.is_none(),
                "{}: a coarse head was handed out",
                w.name
            );
            leaves.push(w.leaf.to_path_buf());
            Ok(())
        },
    )
    .unwrap();
    assert_eq!(summary.scans, 2);
    for leaf in &leaves {
        assert!(leaf.join("gt_flame.ply").is_file() && leaf.join("scan.ply").is_file());
        assert!(!leaf.join("flame.ply").exists(), "{}", leaf.display());
    }
    let fit = CoarseHeads::Fitted { iterations: 20 };
    let fitted = add_coarse_head(&model, fit, &leaves[0], &device).unwrap();
    let written = hc_geom::io::read_mesh(leaves[0].join("flame.ply")).unwrap();
    let truth = hc_geom::io::read_mesh(leaves[0].join("gt_flame.ply")).unwrap();
    assert_eq!(written.num_vertices(), truth.num_vertices());
    assert!(leaves[0].join("fit.json").is_file());
    let gap = fitted
        .positions()
        .iter()
        .zip(truth.positions())
        .map(|(a, b)| a.distance(*b))
        .fold(0.0f32, f32::max);
    assert!(gap > 1e-6, "the fit is the truth itself");
    // Written as returned, and refused a second time (the file is left alone).
    for (a, b) in written.positions().iter().zip(fitted.positions()) {
        assert!(a.distance(*b) < 1e-6);
    }
    let before = std::fs::read(leaves[0].join("flame.ply")).unwrap();
    let err = add_coarse_head(&model, fit, &leaves[0], &device).unwrap_err();
    assert!(
        format!("{err:#}").contains("already has a coarse head"),
        "{err:#}"
    );
    assert_eq!(std::fs::read(leaves[0].join("flame.ply")).unwrap(), before);
    assert!(!leaves[1].join("flame.ply").exists());
    // The oracle's coarse head is the truth's copy; "omitted" has none to add.
    assert!(add_coarse_head(&model, CoarseHeads::Omitted, &leaves[1], &device).is_err());
    assert!(!leaves[1].join("flame.ply").exists());
    let oracle = add_coarse_head(&model, CoarseHeads::Truth, &leaves[1], &device).unwrap();
    assert_eq!(
        std::fs::read(leaves[1].join("flame.ply")).unwrap(),
        std::fs::read(leaves[1].join("gt_flame.ply")).unwrap()
    );
    assert_eq!(oracle.num_vertices(), truth.num_vertices());
}
