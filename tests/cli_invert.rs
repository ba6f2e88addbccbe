//! End-to-end tests of `headcraft invert`: a tiny 6-channel (training-layout) run, then the
//! map route (complete and masked targets) and the points route on the coarse procedural
//! head, and bad input exiting non-zero with a one-line reason that names the file.

mod common;
use common::{assert_clean_failure, headcraft, s};

use std::path::Path;
use std::process::Output;

use glam::Vec3;
use hc_optim::head::procedural::{ProceduralConfig, ProceduralHead};

fn ok(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `n` six-channel 8² maps of smooth bumps (metre-sized offsets, a few mm).
fn write_maps(dir: &Path, n: usize) {
    std::fs::create_dir_all(dir).unwrap();
    for i in 0..n {
        let c = 2.0 + (i as f32 * 0.37) % 4.0;
        let a = ndarray::ArrayD::from_shape_fn(vec![6, 8, 8], |ix| {
            let (k, y, x) = (ix[0] as f32, ix[1] as f32, ix[2] as f32);
            0.004 * (1.0 + 0.1 * k) * (-((x - c).powi(2) + (y - c).powi(2)) / 6.0).exp()
        });
        hc_geom::io::write_npy(dir.join(format!("m{i:03}.npy")), &a).unwrap();
    }
}

fn train(tmp: &Path) -> std::path::PathBuf {
    let data = tmp.join("maps");
    write_maps(&data, 8);
    let run = tmp.join("run");
    ok(&headcraft(&[
        "train",
        "--data",
        s(&data),
        "--out",
        s(&run),
        "--resolution",
        "8",
        "--kimg",
        "0.012",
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
        "--json",
    ]));
    run
}

#[test]
fn invert_a_map_and_a_point_cloud_with_a_tiny_run() {
    let tmp = tempfile::tempdir().unwrap();
    let tmp = tmp.path();
    let run = train(tmp);
    let gen_dir = tmp.join("gen");
    ok(&headcraft(&[
        "generate",
        "--run",
        s(&run),
        "--count",
        "2",
        "--out",
        s(&gen_dir),
        "--json",
    ]));
    let target = gen_dir.join("map-00000.npy");
    let head = ProceduralHead::build(ProceduralConfig::coarse()).unwrap();
    let template = tmp.join("template.obj");
    hc_geom::io::write_obj(&template, &head.template.mesh).unwrap();
    let common = [
        "--steps",
        "40",
        "--w-avg-samples",
        "500",
        "--map-scale",
        "1",
        "--json",
    ];

    // Complete target: error_all and error_mean_map (per-texel mean of the data).
    let out_full = tmp.join("inv-full");
    let data = tmp.join("maps");
    let mut args = vec![
        "invert",
        "--run",
        s(&run),
        "--map",
        s(&target),
        "--template",
        s(&template),
        "--data",
        s(&data),
        "--out",
        s(&out_full),
    ];
    args.extend(common);
    let sum = ok(&headcraft(&args));
    let (all, mean) = (
        sum["error_all"].as_f64().unwrap(),
        sum["error_mean_map"].as_f64().unwrap(),
    );
    assert!(all.is_finite() && mean.is_finite());
    assert_eq!(sum["error_observed"].as_f64().unwrap(), all);
    assert_eq!(sum["noise_optimized"], true);
    for f in [
        "map.npy",
        "latent.npy",
        "preview.png",
        "loss.csv",
        "summary.json",
        "mesh.obj",
        "render.png",
        "uv_map.npy",
        "uv_map.png",
    ] {
        assert!(out_full.join(f).is_file(), "{f} missing");
    }
    let map = hc_geom::io::read_npy_f32(out_full.join("map.npy")).unwrap();
    assert_eq!(map.shape(), &[6, 8, 8]);
    let uv = hc_geom::io::read_npy_f32(out_full.join("uv_map.npy")).unwrap();
    assert_eq!(uv.shape(), &[3, 8, 16]);
    let loss = std::fs::read_to_string(out_full.join("loss.csv")).unwrap();
    assert_eq!(loss.lines().count(), 41);
    assert!(loss.starts_with("step,total,data,noise,learning_rate\n"));
    let mesh = hc_geom::io::read_mesh(out_full.join("mesh.obj")).unwrap();
    assert_eq!(mesh.num_vertices(), head.template.mesh.num_vertices());

    // 30 % of the texels: the observed error, and the hidden one since the map holds them.
    let mask = tmp.join("mask.npy");
    let m = ndarray::ArrayD::from_shape_fn(vec![8, 8], |ix| {
        ((ix[0] * 8 + ix[1]) % 10 < 3) as u8 as f32
    });
    hc_geom::io::write_npy(&mask, &m).unwrap();
    let out_part = tmp.join("inv-part");
    let mut args = vec![
        "invert",
        "--run",
        s(&run),
        "--map",
        s(&target),
        "--mask",
        s(&mask),
        "--out",
        s(&out_part),
        "--w-plus",
    ];
    args.extend(common);
    let sum = ok(&headcraft(&args));
    assert!(sum["error_observed"].as_f64().unwrap().is_finite());
    assert!(sum.get("error_all").is_none());
    let hidden = &sum["error_hidden"];
    assert_eq!(hidden["values"].as_u64(), Some(6 * 43));
    assert!(hidden["completed"].as_f64().unwrap().is_finite());
    assert!(hidden["mean_map"].as_f64().unwrap().is_finite());
    let frac = sum["observed_fraction"].as_f64().unwrap();
    assert!((frac - 0.3).abs() < 0.05, "{frac}");
    assert_eq!(sum["space"], "wplus");

    // Points: the front of the head pushed out by 3 mm.
    let pts: Vec<Vec3> = head
        .template
        .mesh
        .positions()
        .iter()
        .filter(|p| p.z > 0.0)
        .map(|p| *p + Vec3::Z * 0.003)
        .collect();
    let cloud = tmp.join("cloud.ply");
    hc_geom::io::write_point_cloud(
        &cloud,
        &hc_geom::io::PointCloud {
            points: pts,
            normals: None,
        },
    )
    .unwrap();
    let out_pts = tmp.join("inv-points");
    // Map units are metres here (--map-scale 1): squared distances ~1e-6, so a prior
    // weight to match.
    let mut args = vec![
        "invert",
        "--run",
        s(&run),
        "--points",
        s(&cloud),
        "--template",
        s(&template),
        "--out",
        s(&out_pts),
        "--prior",
        "1e-8",
        "--optimize-noise",
        "--w-plus",
    ];
    args.extend(common);
    let sum = ok(&headcraft(&args));
    assert_eq!(sum["noise_optimized"], true);
    assert_eq!(sum["space"], "wplus");
    let latent = hc_geom::io::read_npy_f32(out_pts.join("latent.npy")).unwrap();
    assert!(
        latent.shape()[0] > 1 && latent.shape()[1] == 8,
        "{:?}",
        latent.shape()
    );
    let loss = std::fs::read_to_string(out_pts.join("loss.csv")).unwrap();
    assert!(loss.starts_with("step,total,data,prior,noise,learning_rate\n"));
    let (after, before) = (
        sum["error_observed"].as_f64().unwrap(),
        sum["error_observed_start"].as_f64().unwrap(),
    );
    assert!(after < before, "{after} vs {before}");
    for f in [
        "map.npy",
        "mesh.obj",
        "render.png",
        "uv_map.png",
        "loss.csv",
        "summary.json",
        "latent.npy",
    ] {
        assert!(out_pts.join(f).is_file(), "{f} missing");
    }
    let map = hc_geom::io::read_npy_f32(out_pts.join("map.npy")).unwrap();
    assert_eq!(map.shape(), &[6, 8, 8]);

    // Region transfer: the right half of the UV square (the second three channels of the
    // training layout) from a second head, the rest from the source.
    let region = tmp.join("region.npy");
    let m = ndarray::ArrayD::from_shape_fn(vec![8, 16], |ix| (ix[1] >= 8) as u8 as f32);
    hc_geom::io::write_npy(&region, &m).unwrap();
    let out_reg = tmp.join("inv-region");
    let other = gen_dir.join("map-00001.npy");
    let mut args = vec![
        "invert",
        "--run",
        s(&run),
        "--map",
        s(&target),
        "--region-map",
        s(&other),
        "--region",
        s(&region),
        "--template",
        s(&template),
        "--out",
        s(&out_reg),
    ];
    args.extend(common);
    let sum = ok(&headcraft(&args));
    assert_eq!(sum["route"], "region");
    assert_eq!(sum["region_fraction"].as_f64().unwrap(), 0.5);
    assert!(sum["error_region_observed"].as_f64().unwrap().is_finite());
    for f in [
        "map.npy",
        "fit_source.npy",
        "fit_region.npy",
        "latent_source.npy",
        "latent_region.npy",
        "preview.png",
        "loss.csv",
        "mesh.obj",
        "summary.json",
    ] {
        assert!(out_reg.join(f).is_file(), "{f} missing");
    }
    let read = |f: &str| hc_geom::io::read_npy_f32(out_reg.join(f)).unwrap();
    let (blend, src, reg) = (
        read("map.npy"),
        read("fit_source.npy"),
        read("fit_region.npy"),
    );
    assert_eq!(blend.shape(), &[6, 8, 8]);
    for ((ix, b), (s_, r_)) in blend.indexed_iter().zip(src.iter().zip(reg.iter())) {
        let want = if ix[0] >= 3 { r_ } else { s_ };
        assert_eq!(b, want, "{ix:?}");
    }
    let loss = std::fs::read_to_string(out_reg.join("loss.csv")).unwrap();
    assert_eq!(loss.lines().count(), 81);

    // Bad input, each naming the culprit.
    let bad_region = tmp.join("bad_region.npy");
    hc_geom::io::write_npy(&bad_region, &ndarray::ArrayD::<f32>::zeros(vec![8, 12])).unwrap();
    assert_clean_failure(
        &headcraft(&[
            "invert",
            "--run",
            s(&run),
            "--map",
            s(&target),
            "--region-map",
            s(&target),
            "--region",
            s(&bad_region),
            "--out",
            s(&tmp.join("o")),
        ]),
        "bad_region.npy",
    );
    let bad = tmp.join("bad.npy");
    hc_geom::io::write_npy(&bad, &ndarray::ArrayD::<f32>::zeros(vec![6, 16, 16])).unwrap();
    let o = tmp.join("o");
    assert_clean_failure(
        &headcraft(&["invert", "--run", s(&run), "--map", s(&bad), "--out", s(&o)]),
        "bad.npy",
    );
    let bad_mask = tmp.join("bad_mask.npy");
    hc_geom::io::write_npy(&bad_mask, &ndarray::ArrayD::<f32>::zeros(vec![8, 4])).unwrap();
    assert_clean_failure(
        &headcraft(&[
            "invert",
            "--run",
            s(&run),
            "--map",
            s(&target),
            "--mask",
            s(&bad_mask),
            "--out",
            s(&o),
        ]),
        "bad_mask.npy",
    );
    let no_uv = tmp.join("no_uv.ply");
    hc_geom::io::write_mesh(&no_uv, &head.template.mesh.with_corner_uvs(None).unwrap()).unwrap();
    assert_clean_failure(
        &headcraft(&[
            "invert",
            "--run",
            s(&run),
            "--points",
            s(&cloud),
            "--template",
            s(&no_uv),
            "--out",
            s(&o),
        ]),
        "no_uv.ply",
    );
}

#[test]
fn invert_without_a_run_or_a_target_fails_cleanly() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("no-run");
    let map = tmp.path().join("m.npy");
    hc_geom::io::write_npy(&map, &ndarray::ArrayD::<f32>::zeros(vec![1, 8, 8])).unwrap();
    let o = tmp.path().join("o");
    assert_clean_failure(
        &headcraft(&[
            "invert",
            "--run",
            s(&missing),
            "--map",
            s(&map),
            "--out",
            s(&o),
        ]),
        "no-run",
    );
    assert_clean_failure(
        &headcraft(&["invert", "--run", s(&missing), "--out", s(&o)]),
        "--map",
    );
}

/// The map route on hc-invert's trained fixture (16², 3 channels, trained on smooth blobs):
/// a generated map, inverted from all texels, has `error_all` far below `error_mean_map`
/// (the per-channel means of the run's `normalization.json`).
#[test]
fn invert_recovers_a_map_of_the_trained_fixture() {
    let run = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/hc-invert/tests/data/blobs16");
    let tmp = tempfile::tempdir().unwrap();
    let gen_dir = tmp.path().join("gen");
    ok(&headcraft(&[
        "generate",
        "--run",
        s(&run),
        "--count",
        "1",
        "--seed",
        "4",
        "--out",
        s(&gen_dir),
        "--json",
    ]));
    let out = tmp.path().join("inv");
    let sum = ok(&headcraft(&[
        "invert",
        "--run",
        s(&run),
        "--map",
        s(&gen_dir.join("map-00000.npy")),
        "--out",
        s(&out),
        "--steps",
        "150",
        "--w-avg-samples",
        "2000",
        "--json",
    ]));
    let (all, mean) = (
        sum["error_all"].as_f64().unwrap(),
        sum["error_mean_map"].as_f64().unwrap(),
    );
    eprintln!("fixture via the CLI: error_all {all:.3e}, error_mean_map {mean:.3e}");
    assert!(all < 0.05 * mean, "{all} vs mean map {mean}");
    assert_eq!(sum["noise_optimized"], true);
}
