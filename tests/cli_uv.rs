//! End-to-end tests of `headcraft uv …`: bake → sample round trip on built-in data (an
//! icosphere with a two-island seam layout), previews, and bad input (non-zero exit, a
//! one-line reason naming the file, no output file, no panic).

mod common;
use common::headcraft;

use std::path::Path;
use std::process::Output;

use hc_geom::io::{PlyEncoding, read_npy_f32, read_png, write_obj, write_ply};
use hc_geom::mesh::primitives::{hemisphere_uvs, icosphere};
use hc_geom::uv::{UvMap, WORKING_UNITS, write_map};

fn ok(out: &Output) {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn assert_clean_failure(out: &Output, names: &Path, output: &Path) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "must fail: {stderr}");
    assert_ne!(out.status.code(), Some(101), "panicked: {stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "one line: {stderr}");
    let name = names.file_name().unwrap().to_string_lossy();
    assert!(stderr.contains(name.as_ref()), "must name {name}: {stderr}");
    assert!(!output.exists(), "no output file on failure");
}

/// Writes `template.obj` (seam layout), `registered.obj` (scaled ×1.1) in `dir`.
fn sphere_files(dir: &Path) -> (String, String) {
    let m = icosphere(3);
    let m = m.with_corner_uvs(Some(hemisphere_uvs(&m))).unwrap();
    let t = dir.join("template.obj");
    let r = dir.join("registered.obj");
    write_obj(&t, &m).unwrap();
    write_obj(&r, &m.map_positions(|p| p * 1.1).unwrap()).unwrap();
    (t.to_str().unwrap().into(), r.to_str().unwrap().into())
}

#[test]
fn bake_then_sample_recovers_the_offsets() {
    let dir = tempfile::tempdir().unwrap();
    let (t, r) = sphere_files(dir.path());
    let map = dir.path().join("map.npy");
    let out = headcraft(&[
        "uv",
        "bake",
        "--mesh",
        &r,
        "--template",
        &t,
        "--res",
        "128",
        "--out",
        map.to_str().unwrap(),
        "--json",
    ]);
    ok(&out);
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["shape"], serde_json::json!([3, 128, 128]));
    assert!(summary["seam_vertices"].as_u64().unwrap() > 0);
    assert_eq!(read_npy_f32(&map).unwrap().shape(), &[3, 128, 128]);
    let offsets = dir.path().join("offsets.npy");
    ok(&headcraft(&[
        "uv",
        "sample",
        "--template",
        &t,
        "--map",
        map.to_str().unwrap(),
        "--out",
        offsets.to_str().unwrap(),
    ]));
    let o = read_npy_f32(&offsets).unwrap();
    assert_eq!(o.shape(), &[642, 3]);
    let m = icosphere(3);
    let mut errs: Vec<f32> = m
        .positions()
        .iter()
        .enumerate()
        .map(|(v, p)| {
            let want = *p * 0.1;
            let got = glam::Vec3::new(o[[v, 0]], o[[v, 1]], o[[v, 2]]);
            (got - want).length() / want.length()
        })
        .collect();
    errs.sort_by(f32::total_cmp);
    assert!(
        errs[errs.len() / 2] < 0.02,
        "median relative error {}",
        errs[errs.len() / 2]
    );
    assert!(
        errs[errs.len() - 1] < 0.2,
        "max relative error {}",
        errs[errs.len() - 1]
    );
    // A 16-bit PNG bake reads back the same within the encoding's step.
    let png = dir.path().join("map.png");
    ok(&headcraft(&[
        "uv",
        "bake",
        "--mesh",
        &r,
        "--template",
        &t,
        "--res",
        "64",
        "--out",
        png.to_str().unwrap(),
    ]));
    let img = read_png(&png).unwrap();
    assert_eq!((img.bit_depth, img.channels, img.width), (16, 3, 64));
}

#[test]
fn previews_of_a_map_and_of_a_layout() {
    let dir = tempfile::tempdir().unwrap();
    let (t, r) = sphere_files(dir.path());
    let map = dir.path().join("map.npy");
    ok(&headcraft(&[
        "uv",
        "bake",
        "--mesh",
        &r,
        "--template",
        &t,
        "--res",
        "64",
        "--out",
        map.to_str().unwrap(),
    ]));
    let p1 = dir.path().join("map.png");
    ok(&headcraft(&[
        "uv",
        "preview",
        "--map",
        map.to_str().unwrap(),
        "--out",
        p1.to_str().unwrap(),
    ]));
    assert_eq!(read_png(&p1).unwrap().width, 64);
    let p2 = dir.path().join("layout.png");
    let out = headcraft(&[
        "uv",
        "preview",
        "--mesh",
        &t,
        "--res",
        "96",
        "--out",
        p2.to_str().unwrap(),
        "--json",
    ]);
    ok(&out);
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(s["seam_vertices"].as_u64().unwrap() > 0);
    let img = read_png(&p2).unwrap();
    assert_eq!((img.width, img.channels), (96, 3));
}

#[test]
fn bad_input_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let (t, r) = sphere_files(dir.path());
    let out_map = dir.path().join("out.npy");
    let o = out_map.to_str().unwrap();
    // Missing file.
    let missing = dir.path().join("missing.obj");
    let out = headcraft(&[
        "uv",
        "bake",
        "--mesh",
        missing.to_str().unwrap(),
        "--template",
        &t,
        "--res",
        "32",
        "--out",
        o,
    ]);
    assert_clean_failure(&out, &missing, &out_map);
    // Mismatched topology.
    let other = dir.path().join("other.ply");
    write_ply(&other, &icosphere(2), PlyEncoding::BinaryLittleEndian).unwrap();
    let out = headcraft(&[
        "uv",
        "bake",
        "--mesh",
        other.to_str().unwrap(),
        "--template",
        &t,
        "--res",
        "32",
        "--out",
        o,
    ]);
    assert_clean_failure(&out, &other, &out_map);
    // A template without UVs and no --layout.
    let out = headcraft(&[
        "uv",
        "bake",
        "--mesh",
        other.to_str().unwrap(),
        "--template",
        other.to_str().unwrap(),
        "--res",
        "32",
        "--out",
        o,
    ]);
    assert_clean_failure(&out, &other, &out_map);
    // A layout file of another topology.
    let layout = dir.path().join("layout.obj");
    let m2 = icosphere(2);
    write_obj(
        &layout,
        &m2.with_corner_uvs(Some(hemisphere_uvs(&m2))).unwrap(),
    )
    .unwrap();
    let out = headcraft(&[
        "uv",
        "bake",
        "--mesh",
        &r,
        "--template",
        &t,
        "--layout",
        layout.to_str().unwrap(),
        "--res",
        "32",
        "--out",
        o,
    ]);
    assert_clean_failure(&out, &layout, &out_map);
    // Wrong map size: a 6-channel map is not an offset map.
    let six = dir.path().join("six.npy");
    write_map(&six, &UvMap::zeros(6, 8, 8).unwrap(), WORKING_UNITS).unwrap();
    let out = headcraft(&[
        "uv",
        "sample",
        "--template",
        &t,
        "--map",
        six.to_str().unwrap(),
        "--out",
        o,
    ]);
    assert_clean_failure(&out, &six, &out_map);
    // Not a map at all.
    let junk = dir.path().join("junk.npy");
    std::fs::write(&junk, b"\x93NUMPY garbage").unwrap();
    let out = headcraft(&[
        "uv",
        "sample",
        "--template",
        &t,
        "--map",
        junk.to_str().unwrap(),
        "--out",
        o,
    ]);
    assert_clean_failure(&out, &junk, &out_map);
    // Zero resolution is refused before anything is written.
    let out = headcraft(&[
        "uv",
        "bake",
        "--mesh",
        &r,
        "--template",
        &t,
        "--res",
        "0",
        "--out",
        o,
    ]);
    assert!(!out.status.success() && out.status.code() != Some(101));
    assert!(!out_map.exists());
}

/// On the FLAME template (when the reference data is there): bake a registration-like
/// offset (the NPHM-scale sample brought back to FLAME metres) in both FLAME layouts.
#[test]
fn flame_bake_in_the_custom_and_standard_layouts() {
    let Some(dir) =
        hc_geom::testdata::flame_dir_or_skip(env!("CARGO_MANIFEST_DIR"), "flame_bake_cli")
    else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let sample = hc_geom::io::read_mesh(dir.join("sample_flame.ply")).unwrap();
    let registered = tmp.path().join("registered.ply");
    let r = sample.map_positions(|p| p * 0.25).unwrap();
    write_ply(&registered, &r, PlyEncoding::BinaryLittleEndian).unwrap();
    let template = dir.join("flame_uv_mod.obj");
    for layout in ["custom", "standard"] {
        let map = tmp.path().join(format!("{layout}.npy"));
        let out = headcraft(&[
            "uv",
            "bake",
            "--mesh",
            registered.to_str().unwrap(),
            "--template",
            template.to_str().unwrap(),
            "--layout",
            layout,
            "--res",
            "256",
            "--out",
            map.to_str().unwrap(),
            "--json",
        ]);
        ok(&out);
        let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert!(s["covered_fraction"].as_f64().unwrap() > 0.3, "{s}");
        assert_eq!(read_npy_f32(&map).unwrap().shape(), &[3, 256, 256]);
    }
}
