//! End-to-end tests of the `headcraft` binary: good input works, bad input exits non-zero
//! with a one-line reason naming the file, and nothing panics (exit code 101).

mod common;
use common::headcraft;

use std::path::Path;
use std::process::Output;

use hc_geom::io::{PlyEncoding, write_obj, write_ply};
use hc_geom::mesh::primitives::icosphere;

fn assert_clean_failure(out: &Output, names: &Path) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "must fail: {stderr}");
    assert_ne!(out.status.code(), Some(101), "panicked: {stderr}");
    assert_eq!(
        stderr.trim().lines().count(),
        1,
        "one-line reason expected: {stderr}"
    );
    let name = names.file_name().unwrap().to_string_lossy();
    assert!(
        stderr.contains(name.as_ref()),
        "message must name {name}: {stderr}"
    );
}

#[test]
fn mesh_info_reports_a_closed_manifold_sphere() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sphere.obj");
    write_obj(&path, &icosphere(2)).unwrap();
    let out = headcraft(&["mesh", "info", path.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["vertices"], 162);
    assert_eq!(info["faces"], 320);
    assert_eq!(info["edges"], 480);
    assert_eq!(info["closed"], true);
    assert_eq!(info["manifold"], true);
    assert_eq!(info["boundary_loops"], 0);
    assert_eq!(info["euler_characteristic"], 2);
}

#[test]
fn mesh_subdivide_uniform_and_adaptive() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("sphere.ply");
    write_ply(&input, &icosphere(1), PlyEncoding::BinaryBigEndian).unwrap();
    let out_path = dir.path().join("fine.obj");
    let out = headcraft(&[
        "mesh",
        "subdivide",
        input.to_str().unwrap(),
        "--levels",
        "2",
        "--out",
        out_path.to_str().unwrap(),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // 42 vertices, 120 edges, 80 faces: level 1 -> 162 / 320, level 2 -> 642 / 1280.
    assert_eq!(
        (s["vertices"].as_u64(), s["faces"].as_u64()),
        (Some(642), Some(1280))
    );
    assert_eq!(
        hc_geom::io::read_obj(&out_path).unwrap().num_vertices(),
        642
    );

    // Adaptive with a threshold above every edge leaves the mesh as it is; the scale
    // makes the same threshold split edges.
    let adaptive = |scale: &str| {
        let out = headcraft(&[
            "mesh",
            "subdivide",
            input.to_str().unwrap(),
            "--max-edge",
            "1.0",
            "--iterations",
            "1",
            "--scale",
            scale,
            "--out",
            out_path.to_str().unwrap(),
            "--json",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        s["vertices"].as_u64().unwrap()
    };
    assert_eq!(adaptive("1"), 42);
    assert_eq!(adaptive("10"), 162);
}

#[test]
fn bad_meshes_fail_cleanly_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.ply");
    write_ply(&good, &icosphere(1), PlyEncoding::BinaryLittleEndian).unwrap();
    let bytes = std::fs::read(&good).unwrap();

    let truncated = dir.path().join("truncated.ply");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let garbage = dir.path().join("garbage.obj");
    std::fs::write(&garbage, b"v 1 2\nf 1 2 3 4 5\n\xff\xfe").unwrap();
    let nan = dir.path().join("nan.obj");
    std::fs::write(&nan, "v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n").unwrap();
    let out_of_range = dir.path().join("range.obj");
    std::fs::write(&out_of_range, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n").unwrap();
    let empty = dir.path().join("empty.obj");
    std::fs::write(&empty, "").unwrap();
    let missing = dir.path().join("missing.obj");
    let unknown = dir.path().join("mesh.stl");
    std::fs::write(&unknown, "solid x").unwrap();

    for path in [
        &truncated,
        &garbage,
        &nan,
        &out_of_range,
        &empty,
        &missing,
        &unknown,
    ] {
        let out = headcraft(&["mesh", "info", path.to_str().unwrap()]);
        assert_clean_failure(&out, path);
        let sub = dir.path().join("out.ply");
        let out = headcraft(&[
            "mesh",
            "subdivide",
            path.to_str().unwrap(),
            "--levels",
            "1",
            "--out",
            sub.to_str().unwrap(),
        ]);
        assert_clean_failure(&out, path);
        assert!(!sub.exists(), "no output may be written for bad input");
    }
}

#[test]
fn bad_arguments_fail_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let input = dir.path().join("sphere.obj");
    write_obj(&input, &icosphere(0)).unwrap();
    let out_path = dir.path().join("o.obj");
    for args in [
        vec!["--levels", "0"],
        vec!["--levels", "9"],
        vec!["--max-edge", "-1", "--iterations", "2"],
        vec!["--max-edge", "NaN", "--iterations", "2"],
        vec!["--max-edge", "0.1", "--iterations", "2", "--scale", "0"],
    ] {
        let mut all = vec!["mesh", "subdivide", input.to_str().unwrap()];
        all.extend(args.iter().copied());
        all.extend(["--out", out_path.to_str().unwrap()]);
        let out = headcraft(&all);
        assert!(!out.status.success(), "{args:?} must fail");
        assert_ne!(out.status.code(), Some(101), "{args:?} panicked");
        assert!(!out_path.exists());
    }
}

/// A tiny demo end to end: every stage runs, every linked file of the report exists, and
/// the registration approaches the ground truth.
#[test]
fn demo_runs_the_pipeline_and_its_report_links_resolve() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let run = headcraft(&[
        "demo",
        "--out",
        out.to_str().unwrap(),
        "--subjects",
        "2",
        "--stage1-iterations",
        "30",
        "--stage2-iterations",
        "20",
        "--dense-levels",
        "1",
        "--gan-resolution",
        "16",
        "--gan-kimg",
        "0.016",
        "--samples",
        "2",
        "--eval-points",
        "2000",
        "--json",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    for scan in s["registration"]["scans"].as_array().unwrap() {
        assert_eq!(scan["status"], "ok");
        let e = &scan["error_mm"];
        let (e0, e1) = (
            e["initial"].as_f64().unwrap(),
            e["stage1"].as_f64().unwrap(),
        );
        assert!(
            e1 < e0,
            "stage 1 must approach the ground truth: {e0} -> {e1}"
        );
        assert!(e["stage2"].as_f64().unwrap().is_finite());
    }
    assert_eq!(s["gan"]["steps"], 4);
    for method in ["ours", "pca", "template"] {
        let m = &s["metrics"][method];
        for k in ["mmd", "cov", "nna", "jsd"] {
            assert!(m[k].as_f64().unwrap().is_finite(), "{method}.{k}: {m}");
        }
    }
    let files: Vec<&str> = s["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for f in &files {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    // Every src= / href= of the report names a file that exists.
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    let mut links = 0;
    for part in html.split(['"']).collect::<Vec<_>>().windows(2) {
        if part[0].ends_with("src=") || part[0].ends_with("href=") {
            assert!(out.join(part[1]).is_file(), "broken link {}", part[1]);
            links += 1;
        }
    }
    assert!(links >= 2 * 4 + 2 + 2 * 2 + 1, "{links} links");
    let sample = hc_geom::uv::read_map_npy(out.join("samples/map-00000.npy")).unwrap();
    assert_eq!(sample.shape(), [6, 16, 16]);
}
