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
        let out_path = dir.path().join(format!("adaptive-{scale}.obj"));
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

    // An existing output file is refused by name and left as it was.
    let before = std::fs::read(&out_path).unwrap();
    let again = headcraft(&[
        "mesh",
        "subdivide",
        input.to_str().unwrap(),
        "--levels",
        "1",
        "--out",
        out_path.to_str().unwrap(),
    ]);
    assert_clean_failure(&again, &out_path);
    assert_eq!(std::fs::read(&out_path).unwrap(), before);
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
        "--frames",
        "3",
        "--inversion-steps",
        "4",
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
        let mean = |stage: &str, way: &str| e[stage]["truth"][way]["mean"].as_f64().unwrap();
        let (e0, e1) = (mean("initial", "accuracy"), mean("stage1", "accuracy"));
        assert!(
            e1 < e0,
            "stage 1 must approach the ground truth: {e0} -> {e1}"
        );
        assert!(mean("stage2", "accuracy").is_finite());
        assert!(mean("stage2", "completeness").is_finite());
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
    assert!(links >= 2 * 4 + 2 + 2 * 2 + 1 + 1 + 3 + 4, "{links} links");
    let sample = hc_geom::uv::read_map(
        out.join("samples/map-00000.npy"),
        hc_geom::uv::WORKING_UNITS,
    )
    .unwrap();
    assert_eq!(sample.shape(), [6, 16, 16]);
    assert!(
        s.get("stages_pending").is_none(),
        "every stage runs: {}",
        s["stages_run"]
    );
    let stages = s["stages_run"].to_string();
    assert!(stages.contains("animation") && stages.contains("inversion"));

    // Animation: frames of one topology, a strip of one front view per frame.
    assert_eq!(s["animation"]["frames"], 3);
    let frames: Vec<_> = (0..3)
        .map(|t| hc_geom::io::read_mesh(out.join(format!("animation/frame-{t:04}.ply"))).unwrap())
        .collect();
    assert_eq!(
        frames[0].num_vertices() as u64,
        s["animation"]["dense_vertices"].as_u64().unwrap()
    );
    for f in &frames[1..] {
        assert_eq!(f.faces(), frames[0].faces());
        assert_eq!(f.num_vertices(), frames[0].num_vertices());
    }
    assert_ne!(
        frames[0].positions(),
        frames[1].positions(),
        "the head must move"
    );
    let strip = hc_geom::io::read_png(out.join("animation/strip.png")).unwrap();
    let side = headcraft::demo::ANIMATION_FRAME_SIZE;
    assert_eq!((strip.width, strip.height), (3 * side, side));

    // Inversion: the UV route's completed map and finite errors; the 3D route's head.
    let uv = &s["inversion"]["uv"];
    assert_eq!(uv["shape"], serde_json::json!([6, 16, 16]));
    for k in [
        "error_observed",
        "error_unobserved",
        "error_all",
        "mean_map_observed",
        "mean_map_unobserved",
        "mean_map_all",
    ] {
        assert!(uv[k].as_f64().unwrap().is_finite(), "{k}: {uv}");
    }
    let f = uv["observed_fraction"].as_f64().unwrap();
    assert!((0.1..0.5).contains(&f), "observed fraction {f}");
    let completed =
        hc_geom::uv::read_map(out.join("inversion/uv/map.npy"), hc_geom::uv::WORKING_UNITS)
            .unwrap();
    assert_eq!(completed.shape(), [6, 16, 16]);
    assert!(completed.data().iter().all(|v| v.is_finite()));
    let pts = &s["inversion"]["points"];
    for k in [
        "observed_start_mm",
        "observed_mm",
        "truth_bare_mm",
        "truth_mm",
    ] {
        let v = pts[k].as_f64().unwrap();
        assert!(v.is_finite() && v >= 0.0, "{k}: {pts}");
    }
    let head = hc_geom::io::read_mesh(out.join("inversion/points/mesh.obj")).unwrap();
    let template =
        hc_geom::io::read_mesh(out.join("inversion/points_inputs/template.obj")).unwrap();
    assert_eq!(head.faces(), template.faces());

    report_screenshot_shows_the_figures(&out);
}

/// The report in a headless Chromium (`HEADCRAFT_CHROMIUM`, else `/usr/bin/chromium`):
/// the screenshot must show the figures — many non-white pixels in many colours, which a
/// page of broken images (alt text and frames on white) does not have. Skipped with a
/// message when no browser is found, unless `HEADCRAFT_REQUIRE_BROWSER=1`.
fn report_screenshot_shows_the_figures(out: &Path) {
    let browser = std::env::var_os("HEADCRAFT_CHROMIUM")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| "/usr/bin/chromium".into());
    if !browser.is_file() {
        assert_ne!(
            std::env::var("HEADCRAFT_REQUIRE_BROWSER").as_deref(),
            Ok("1"),
            "HEADCRAFT_REQUIRE_BROWSER=1 but no browser at {}",
            browser.display()
        );
        eprintln!(
            "skipping the report screenshot: no Chromium at {} (set HEADCRAFT_CHROMIUM)",
            browser.display()
        );
        return;
    }
    let profile = tempfile::tempdir().unwrap();
    let png = out.join("report-screenshot.png");
    let index = out.canonicalize().unwrap().join("index.html");
    let run = std::process::Command::new(&browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg("--window-size=1280,4000")
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("file://{}", index.display()))
        .output()
        .unwrap();
    assert!(
        run.status.success() && png.is_file(),
        "{} failed: {}",
        browser.display(),
        String::from_utf8_lossy(&run.stderr)
    );
    let (filled, colours) = screenshot_content(&hc_geom::io::read_png(&png).unwrap());
    assert!(
        // Measured on a tiny demo: 10 % and 10,413 colours; with every src= broken by
        // hand, 3.6 % (alt text, frames, tables) and 552 colours.
        filled > 0.06 && colours > 2000,
        "the screenshot shows no figures: {:.1}% non-white pixels, {colours} colours",
        100.0 * filled
    );
}

/// Fraction of pixels that are not (near) white, and the number of distinct RGB colours.
fn screenshot_content(im: &hc_geom::io::Image) -> (f64, usize) {
    let c = im.channels as usize;
    let n = (im.width * im.height) as usize;
    let mut colours = std::collections::HashSet::new();
    let mut filled = 0usize;
    for px in im.data.chunks(c) {
        let rgb = if c >= 3 {
            [px[0], px[1], px[2]]
        } else {
            [px[0]; 3]
        };
        if rgb.iter().any(|&v| v < 245) {
            filled += 1;
        }
        colours.insert(rgb);
    }
    (filled as f64 / n as f64, colours.len())
}
