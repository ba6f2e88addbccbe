//! End-to-end tests of `headcraft sample` and `headcraft animate`: a tiny generator run,
//! a hair map baked on the procedural head, and bad input exiting with a one-line reason.

mod common;
use common::{headcraft, s};

use std::path::Path;
use std::process::Output;

use glam::Vec3;
use hc_geom::mesh::per_vertex_normals;
use hc_geom::subdiv::SubdivisionParams;
use hc_geom::uv::{
    BakeOptions, UvLayout, WORKING_UNITS, bake_vertex_values, to_training_sample, write_map,
};
use hc_optim::detail::DenseTemplate;
use hc_optim::head::{ProceduralConfig, ProceduralHead};
use hc_optim::synth::displacement::{DetailSpec, HairStyle, displacement_heights};

fn ok(out: &Output) -> serde_json::Value {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "failed: {stderr}");
    serde_json::from_slice(&out.stdout).expect("--json prints one JSON object")
}

fn assert_clean_failure(out: &Output, names: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "must fail: {stderr}");
    assert_ne!(out.status.code(), Some(101), "panicked: {stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(names), "must name {names}: {stderr}");
}

/// A `[6, 64, 64]` training sample (working units) of a long-hair displacement on the
/// coarse procedural head, baked through its custom layout: what `headcraft register`
/// writes for a synthetic scan.
fn hair_map(path: &Path) {
    let head = ProceduralHead::build(ProceduralConfig::coarse()).unwrap();
    let layout = UvLayout::from_mesh(&head.template.mesh).unwrap();
    let dense = DenseTemplate::build(
        &head.template.mesh,
        &layout,
        &head.template.regions,
        &SubdivisionParams::Uniform { levels: 2 },
        120.0,
    )
    .unwrap();
    let spec = DetailSpec {
        hair: HairStyle::Long,
        beard: 0.5,
        fine_detail: 1.0,
        seed: 7,
    };
    let h = displacement_heights(dense.mesh.positions(), &spec);
    let n = per_vertex_normals(&dense.mesh);
    let values: Vec<f32> = h
        .iter()
        .zip(&n)
        .flat_map(|(h, n)| (*n * *h * 120.0).to_array())
        .collect();
    let baked = bake_vertex_values(
        dense.mesh.num_vertices(),
        dense.mesh.faces(),
        &dense.layout,
        &values,
        3,
        &BakeOptions::square(256, 8),
    )
    .unwrap();
    write_map(
        path,
        &to_training_sample(&baked.map, 64).unwrap(),
        WORKING_UNITS,
    )
    .unwrap();
    let _ = Vec3::ZERO;
}

const SMALL: [&str; 7] = ["--coarse", "--levels", "1", "--views", "3", "--size", "64"];

#[test]
fn a_hair_map_samples_and_animates_on_the_procedural_head() {
    let tmp = tempfile::tempdir().unwrap();
    let map = tmp.path().join("hair.npy");
    hair_map(&map);
    let out = tmp.path().join("heads");
    let mut args = vec![
        "sample",
        "--map",
        s(&map),
        "--out",
        s(&out),
        "--random-identity",
        "--json",
    ];
    args.extend(SMALL);
    let v = ok(&headcraft(&args));
    let h = &v["heads"][0];
    // Zero statistics: the random head is the template's.
    let stats = tmp.path().join("stats.json");
    std::fs::write(
        &stats,
        r#"{"shape_std": 0, "expression_std": 0, "expression_factor": 3, "jaw_mean": 0, "jaw_std": 0}"#,
    )
    .unwrap();
    let flat = tmp.path().join("flat");
    let mut a2 = vec![
        "sample",
        "--map",
        s(&map),
        "--out",
        s(&flat),
        "--random-identity",
        "--statistics",
        s(&stats),
    ];
    a2.extend(SMALL);
    assert!(headcraft(&a2).status.success());
    let p: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(flat.join("sample-00000/params.json")).unwrap(),
    )
    .unwrap();
    assert!(
        p["shape"]
            .as_array()
            .unwrap()
            .iter()
            .all(|x| x.as_f64() == Some(0.0)),
        "{p}"
    );
    let p: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("sample-00000/params.json")).unwrap(),
    )
    .unwrap();
    assert!(
        p["shape"]
            .as_array()
            .unwrap()
            .iter()
            .any(|x| x.as_f64() != Some(0.0)),
        "{p}"
    );
    let (before, after) = (
        h["seam_jump_before_mm"].as_f64().unwrap(),
        h["seam_jump_after_mm"].as_f64().unwrap(),
    );
    println!("hair map: seam jump {before:.3} → {after:.3} mm");
    assert!(after < before, "{before} → {after}");
    for f in [
        "head.ply",
        "template.ply",
        "map.npy",
        "preview.png",
        "depth.png",
        "params.json",
    ] {
        assert!(out.join("sample-00000").join(f).is_file(), "{f}");
    }
    // The heads' files are where the summary says (the folder was staged and renamed).
    assert_eq!(h["dir"].as_str(), out.join("sample-00000").to_str());
    for f in h["files"].as_array().unwrap() {
        assert!(Path::new(f.as_str().unwrap()).is_file(), "{f}");
    }
    // A second run into the now non-empty folder is refused and changes nothing in it.
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let head_before = std::fs::read(out.join("sample-00000/head.ply")).unwrap();
    let mut again = vec!["sample", "--map", s(&map), "--out", s(&out)];
    again.extend(SMALL);
    assert_clean_failure(&headcraft(&again), "not empty");
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(
        std::fs::read(out.join("sample-00000/head.ply")).unwrap(),
        head_before
    );
    let preview = hc_geom::io::read_png(out.join("sample-00000/preview.png")).unwrap();
    assert_eq!(
        (preview.width, preview.height, preview.channels),
        (192, 64, 3)
    );
    // The head covers part of each view, not all of it.
    let bg = preview
        .data
        .chunks(3)
        .filter(|p| p.iter().all(|&c| c == 255))
        .count();
    let total = (preview.width * preview.height) as usize;
    assert!(bg > total / 4 && bg < total * 9 / 10, "{bg} of {total}");

    let anim = tmp.path().join("anim");
    let mut args = vec![
        "animate",
        "--map",
        s(&map),
        "--out",
        s(&anim),
        "--frames",
        "4",
        "--gif",
        "--json",
    ];
    args.extend(SMALL);
    let v = ok(&headcraft(&args));
    assert_eq!(v["frames"], 4);
    for f in [
        "frame-0000.ply",
        "frame-0003.ply",
        "strip.png",
        "animation.gif",
        "expressions.npy",
    ] {
        assert!(anim.join(f).is_file(), "{f}");
    }
    let f0 = hc_geom::io::read_mesh(anim.join("frame-0000.ply")).unwrap();
    let f1 = hc_geom::io::read_mesh(anim.join("frame-0001.ply")).unwrap();
    let moved = f0
        .positions()
        .iter()
        .zip(f1.positions())
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    assert!(moved > 1e-3, "the expression must move the head: {moved}");

    // A zero map without post-processing gives the dense template back exactly.
    let zero = tmp.path().join("zero.npy");
    write_map(
        &zero,
        &hc_geom::uv::UvMap::zeros(3, 16, 16).unwrap(),
        WORKING_UNITS,
    )
    .unwrap();
    let z = tmp.path().join("zero");
    let mut args = vec![
        "sample",
        "--map",
        s(&zero),
        "--out",
        s(&z),
        "--no-presmooth",
        "--seam-iterations",
        "0",
        "--json",
    ];
    args.extend(SMALL);
    ok(&headcraft(&args));
    let a = hc_geom::io::read_mesh(z.join("sample-00000/head.ply")).unwrap();
    let b = hc_geom::io::read_mesh(z.join("sample-00000/template.ply")).unwrap();
    assert_eq!(a.positions(), b.positions());
}

/// `n` `[6, 8, 8]` smooth maps as `.npy` in `dir`.
fn write_maps(dir: &Path, n: usize) {
    std::fs::create_dir_all(dir).unwrap();
    for i in 0..n {
        let a = ndarray::ArrayD::from_shape_fn(vec![6, 8, 8], |ix| {
            let (c, y, x) = (ix[0] as f32, ix[1] as f32, ix[2] as f32);
            0.3 * (c + 1.0) * (0.5 * x + i as f32).sin() * (0.3 * y).cos()
        });
        hc_geom::io::write_npy(dir.join(format!("m{i:03}.npy")), &a).unwrap();
    }
}

#[test]
fn a_tiny_run_samples_interpolates_and_finds_nearest_maps() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("maps");
    write_maps(&data, 8);
    let run = tmp.path().join("run");
    let out = headcraft(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(&run),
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
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dir = tmp.path().join("samples");
    let mut args = vec![
        "sample",
        "--run",
        s(&run),
        "--count",
        "2",
        "--truncation",
        "0.7",
        "--out",
        s(&dir),
        "--interpolate",
        "3",
        "--nearest",
        s(&data),
        "--json",
    ];
    args.extend(SMALL);
    let v = ok(&headcraft(&args));
    assert_eq!(v["heads"].as_array().unwrap().len(), 2);
    assert_eq!(v["interpolations"].as_array().unwrap().len(), 6);
    let near = v["heads"][0]["nearest"]["file"].as_str().unwrap();
    assert!(near.contains("m0"), "{near}");
    assert!(dir.join("summary.json").is_file());
    // The ends of the W interpolation are samples 0 and 1 (same latents, same noise).
    let a = hc_geom::io::read_mesh(dir.join("interp-w-00/head.ply")).unwrap();
    let b = hc_geom::io::read_mesh(dir.join("sample-00000/head.ply")).unwrap();
    let d = a
        .positions()
        .iter()
        .zip(b.positions())
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    assert!(d < 1e-6, "{d}");

    // A run that records its template: sample uses it (and its regions.json beside it).
    let head = ProceduralHead::build(ProceduralConfig::coarse()).unwrap();
    hc_geom::io::write_obj(run.join("head.obj"), &head.template.mesh).unwrap();
    head.template
        .regions
        .save_json(run.join("regions.json"))
        .unwrap();
    std::fs::write(run.join("template.json"), r#"{"template": "head.obj"}"#).unwrap();
    let rec = tmp.path().join("recorded");
    let v = ok(&headcraft(&[
        "sample",
        "--run",
        s(&run),
        "--count",
        "1",
        "--truncation",
        "0.7",
        "--out",
        s(&rec),
        "--levels",
        "1",
        "--views",
        "1",
        "--size",
        "32",
        "--json",
    ]));
    assert!(v["template"].as_str().unwrap().ends_with("head.obj"), "{v}");
    assert!(v["heads"][0].get("missing_regions").is_none(), "{v}");
    let a = hc_geom::io::read_mesh(rec.join("sample-00000/head.ply")).unwrap();
    let b = hc_geom::io::read_mesh(dir.join("sample-00000/head.ply")).unwrap();
    let d = a
        .positions()
        .iter()
        .zip(b.positions())
        .map(|(a, b)| (*a - *b).length())
        .fold(0.0f32, f32::max);
    assert!(
        d < 1e-5,
        "the recorded template is the coarse procedural head: {d}"
    );

    // A template file has no parametric model to animate.
    let anim = tmp.path().join("anim");
    assert_clean_failure(
        &headcraft(&[
            "animate",
            "--run",
            s(&run),
            "--out",
            s(&anim),
            "--levels",
            "1",
        ]),
        "head.obj",
    );
    std::fs::remove_file(run.join("template.json")).unwrap();

    // Same generator through animate, on the procedural head.
    let mut args = vec![
        "animate",
        "--run",
        s(&run),
        "--out",
        s(&anim),
        "--frames",
        "2",
        "--json",
    ];
    args.extend(SMALL);
    ok(&headcraft(&args));
    assert!(anim.join("strip.png").is_file());
}

#[test]
fn bad_input_fails_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("no-run");
    let out = tmp.path().join("out");
    assert_clean_failure(
        &headcraft(&["sample", "--run", s(&missing), "--out", s(&out), "--coarse"]),
        "no-run",
    );
    let two = tmp.path().join("two.npy");
    write_map(
        &two,
        &hc_geom::uv::UvMap::zeros(2, 4, 4).unwrap(),
        WORKING_UNITS,
    )
    .unwrap();
    assert_clean_failure(
        &headcraft(&[
            "sample",
            "--map",
            s(&two),
            "--out",
            s(&out),
            "--coarse",
            "--levels",
            "1",
        ]),
        "two.npy",
    );
    let bad = tmp.path().join("expr.npy");
    hc_geom::io::write_npy(&bad, &ndarray::ArrayD::<f32>::zeros(vec![3, 40])).unwrap();
    let zero = tmp.path().join("zero.npy");
    write_map(
        &zero,
        &hc_geom::uv::UvMap::zeros(3, 8, 8).unwrap(),
        WORKING_UNITS,
    )
    .unwrap();
    assert_clean_failure(
        &headcraft(&[
            "animate",
            "--map",
            s(&zero),
            "--out",
            s(&out),
            "--expressions",
            s(&bad),
            "--coarse",
            "--levels",
            "1",
        ]),
        "expr.npy",
    );
    assert!(!out.exists(), "nothing half-written");
}
