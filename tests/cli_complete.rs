//! End-to-end tests of `headcraft complete`: a frontal depth frame of the coarse procedural
//! head completed through hc-invert's trained fixture on both routes (outputs, scores
//! against `--truth`), and bad input exiting non-zero with a one-line reason naming the file
//! or flag, leaving no output folder behind.

mod common;
use common::{assert_clean_failure, headcraft, s};

use std::path::{Path, PathBuf};

use glam::Vec3;
use hc_geom::depth::{DepthCamera, DepthFrame, write_camera, write_depth_png};
use hc_optim::head::procedural::{ProceduralConfig, ProceduralHead};

fn fixture_run() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/hc-invert/tests/data/blobs16")
}

fn head() -> hc_geom::TriMesh {
    ProceduralHead::build(ProceduralConfig::coarse())
        .unwrap()
        .template
        .mesh
}

/// The head's frontal depth frame as synth writes it: `depth.png` + `camera.json` in `dir`.
fn frontal_frame(dir: &Path, mesh: &hc_geom::TriMesh) -> (PathBuf, PathBuf) {
    let (camera, frame) = hc_optim::synth::depth_view(mesh, Vec3::Z).unwrap();
    let (d, c) = (dir.join("depth.png"), dir.join("camera.json"));
    write_depth_png(&d, &frame, &camera).unwrap();
    write_camera(&c, &camera).unwrap();
    (d, c)
}

#[test]
fn complete_a_frontal_depth_frame_on_both_routes() {
    let tmp = tempfile::tempdir().unwrap();
    let tmp = tmp.path();
    let mesh = head();
    let (depth, camera) = frontal_frame(tmp, &mesh);
    let truth = tmp.join("truth.ply");
    hc_geom::io::write_mesh(&truth, &mesh).unwrap();
    let run = fixture_run();
    for route in ["paper", "points"] {
        let out = tmp.join(format!("out-{route}"));
        let result = headcraft(&[
            "complete",
            "--run",
            s(&run),
            "--depth",
            s(&depth),
            "--camera",
            s(&camera),
            "--route",
            route,
            "--coarse",
            "--truth",
            s(&truth),
            "--out",
            s(&out),
            "--steps",
            "20",
            "--register-iterations",
            "20",
            "--fit-iterations",
            "20",
            "--w-avg-samples",
            "200",
            "--json",
        ]);
        assert!(
            result.status.success(),
            "{route}: {}",
            String::from_utf8_lossy(&result.stderr)
        );
        let sum: serde_json::Value = serde_json::from_slice(&result.stdout).unwrap();
        assert_eq!(sum["route"], route);
        assert!(sum["observed_points"].as_u64().unwrap() > 1000);
        assert_eq!(sum["fitted_here"], true);
        for f in [
            "completed.ply",
            "fitted.ply",
            "observation.ply",
            "map.npy",
            "map_preview.png",
            "render_observation.png",
            "render_completion.png",
            "render_truth.png",
            "summary.json",
        ] {
            assert!(out.join(f).is_file(), "{route}: {f} missing");
        }
        assert_eq!(out.join("partial_map.npy").is_file(), route == "paper");
        let map = hc_geom::io::read_npy_f32(out.join("map.npy")).unwrap();
        assert_eq!(map.shape(), &[3, 16, 16]);
        // The frontal frame sees the face, not the back: both regions are scored, both ways.
        let scores = &sum["scores"];
        for who in ["completion", "bare_head", "mean_map"] {
            for region in ["seen", "unseen"] {
                for way in ["accuracy", "completeness"] {
                    let d = &scores[who][region][way];
                    assert!(
                        d["mean"].as_f64().unwrap().is_finite(),
                        "{who} {region} {way}"
                    );
                    assert!(d["count"].as_u64().unwrap() > 0);
                }
            }
        }
        if route == "paper" {
            let f = sum["free_vertex_fraction"].as_f64().unwrap();
            assert!(f > 0.05 && f < 0.8, "free fraction {f}");
        }
        // No staging folder is left beside the output.
        assert!(
            std::fs::read_dir(tmp).unwrap().all(|e| !e
                .unwrap()
                .file_name()
                .to_string_lossy()
                .contains("partial"))
        );
    }
}

#[test]
fn complete_refuses_bad_input_with_one_line_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let tmp = tmp.path();
    let run = fixture_run();
    let out = tmp.join("out");
    let (depth, camera) = frontal_frame(tmp, &head());
    let base = |extra: &[&str]| -> std::process::Output {
        let mut a = vec!["complete", "--run", s(&run), "--out", s(&out), "--coarse"];
        a.extend_from_slice(extra);
        headcraft(&a)
    };
    // No observation at all.
    assert_clean_failure(&base(&[]), "--depth");
    // A depth frame without its camera: clap refuses it, naming the flag.
    let r = base(&["--depth", s(&depth)]);
    assert_eq!(r.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&r.stderr).contains("--camera"));
    // Camera files with invalid intrinsics or pose.
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&camera).unwrap()).unwrap();
    for (field, value, says) in [
        ("fx", serde_json::json!(-1.0), "fx"),
        ("depth_scale", serde_json::json!(0.0), "depth_scale"),
        ("cy", serde_json::json!(null), "not a depth camera"),
    ] {
        let mut v = good.clone();
        v[field] = value;
        let bad = tmp.join("bad_camera.json");
        std::fs::write(&bad, v.to_string()).unwrap();
        let r = base(&["--depth", s(&depth), "--camera", s(&bad)]);
        assert_clean_failure(&r, "bad_camera.json");
        assert!(String::from_utf8_lossy(&r.stderr).contains(says), "{field}");
    }
    // A frame of another size than the camera's, and one without any measurement.
    let cam: DepthCamera = serde_json::from_value(good.clone()).unwrap();
    let small = tmp.join("small.png");
    hc_geom::io::write_png(
        &small,
        &hc_geom::io::Image::new(
            cam.width / 2,
            cam.height,
            1,
            16,
            vec![9; (cam.width / 2 * cam.height) as usize],
        )
        .unwrap(),
    )
    .unwrap();
    assert_clean_failure(
        &base(&["--depth", s(&small), "--camera", s(&camera)]),
        "small.png",
    );
    let zero = tmp.join("zero.png");
    let blank = DepthFrame {
        width: cam.width,
        height: cam.height,
        depth: vec![0.0; (cam.width * cam.height) as usize],
    };
    write_depth_png(&zero, &blank, &cam).unwrap();
    let r = base(&["--depth", s(&zero), "--camera", s(&camera)]);
    assert_clean_failure(&r, "zero.png");
    assert!(String::from_utf8_lossy(&r.stderr).contains("no measurement"));
    // A camera that sees something, but nothing of the (given) fitted head.
    let far = hc_geom::mesh::primitives::icosphere(3)
        .map_positions(|p| p * 0.1 + Vec3::splat(10.0))
        .unwrap();
    let (far_cam, far_frame) = hc_optim::synth::depth_view(&far, Vec3::Z).unwrap();
    let (fd, fc) = (tmp.join("far.png"), tmp.join("far.json"));
    write_depth_png(&fd, &far_frame, &far_cam).unwrap();
    write_camera(&fc, &far_cam).unwrap();
    let fitted = tmp.join("fitted.ply");
    hc_geom::io::write_mesh(&fitted, &head()).unwrap();
    let r = base(&[
        "--depth",
        s(&fd),
        "--camera",
        s(&fc),
        "--fitted",
        s(&fitted),
        "--steps",
        "2",
        "--w-avg-samples",
        "10",
    ]);
    assert_clean_failure(&r, "covers no template vertex");
    // A fitted head of another topology.
    let wrong = tmp.join("wrong.ply");
    hc_geom::io::write_mesh(&wrong, &far).unwrap();
    assert_clean_failure(
        &base(&[
            "--depth",
            s(&depth),
            "--camera",
            s(&camera),
            "--fitted",
            s(&wrong),
        ]),
        "wrong.ply",
    );
    // Flags out of range.
    assert_clean_failure(
        &base(&["--depth", s(&depth), "--camera", s(&camera), "--steps", "0"]),
        "--steps",
    );
    assert_clean_failure(
        &base(&[
            "--depth",
            s(&depth),
            "--camera",
            s(&camera),
            "--coverage",
            "0",
        ]),
        "--coverage",
    );
    // Points files: missing, too few points.
    assert_clean_failure(&base(&["--points", s(&tmp.join("none.ply"))]), "none.ply");
    assert!(!out.exists(), "a failed run left {}", out.display());
    // An existing output folder is refused and left alone.
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("mine.txt"), "keep").unwrap();
    assert_clean_failure(
        &base(&["--depth", s(&depth), "--camera", s(&camera)]),
        "already exists",
    );
    assert_eq!(
        std::fs::read_to_string(out.join("mine.txt")).unwrap(),
        "keep"
    );
}
