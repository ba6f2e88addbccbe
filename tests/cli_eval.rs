//! End-to-end tests of `headcraft eval` and `headcraft baseline`: mesh folders (flat and
//! NPHM layout) compared into tables, JSON and figures; baselines written; bad input
//! failing cleanly with one line, a non-zero exit and no output left behind.

mod common;
use common::{assert_clean_failure, headcraft, s};

use std::path::Path;

use glam::Vec3;
use hc_geom::io::{PlyEncoding, write_obj, write_ply};
use hc_geom::mesh::primitives::icosphere;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

/// `n` ellipsoids (semi-axes in `[lo, hi]`) as OBJ files in `dir`.
fn write_ellipsoids(dir: &Path, n: usize, lo: f32, hi: f32, seed: u64) {
    std::fs::create_dir_all(dir).unwrap();
    let sphere = icosphere(2);
    let mut rng = StdRng::seed_from_u64(seed);
    for i in 0..n {
        let s = Vec3::new(
            rng.random_range(lo..hi),
            rng.random_range(lo..hi),
            rng.random_range(lo..hi),
        );
        write_obj(
            dir.join(format!("m{i:02}.obj")),
            &sphere.map_positions(|p| p * s).unwrap(),
        )
        .unwrap();
    }
}

#[test]
fn eval_writes_the_table_json_and_figures_and_ranks_a_close_method_first() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The reference as an NPHM layout (`<subject>/<expression>/scan.ply`).
    let sphere = icosphere(2);
    let mut rng = StdRng::seed_from_u64(1);
    for i in 0..8 {
        let k = rng.random_range(0.7f32..1.3);
        let f = d.join(format!("real/subject_{i:03}/neutral"));
        std::fs::create_dir_all(&f).unwrap();
        let m = sphere
            .map_positions(|p| p * Vec3::new(k, 1.0, 2.0 - k))
            .unwrap();
        write_ply(f.join("scan.ply"), &m, PlyEncoding::BinaryLittleEndian).unwrap();
    }
    // A dataset root also holds loose meshes (synth's template.obj): the layout wins.
    write_obj(d.join("real/template.obj"), &sphere).unwrap();
    write_ellipsoids(&d.join("ours"), 8, 0.8, 1.2, 2);
    write_ellipsoids(&d.join("template"), 8, 1.6, 1.8, 3);
    write_ellipsoids(&d.join("train"), 5, 0.8, 1.2, 4);
    let out = d.join("eval");
    let run = headcraft(&[
        "eval",
        "--real",
        s(&d.join("real")),
        "--method",
        &format!("ours={}", s(&d.join("ours"))),
        "--method",
        &format!("template={}", s(&d.join("template"))),
        "--train",
        s(&d.join("train")),
        "--count",
        "6",
        "--points",
        "400",
        "--jsd-resolution",
        "32",
        "--out",
        s(&out),
        "--json",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["reference_count"], 6);
    for f in [
        "table.csv",
        "table.md",
        "metrics.json",
        "result.json",
        "metrics.png",
        "nearest_training.png",
        "nearest_training.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    let get = |m: &str, k: &str| metrics[m][k].as_f64().unwrap();
    println!("{metrics}");
    assert!(get("ours", "mmd") < get("template", "mmd"));
    assert!(get("ours", "cov") >= get("template", "cov"));
    assert!(get("template", "nna") > 90.0);
    for m in ["ours", "template"] {
        assert!((0.0..=100.0).contains(&get(m, "cov")));
        assert!((0.0..=1.0).contains(&get(m, "jsd")));
    }
    let csv = std::fs::read_to_string(out.join("table.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3);
    assert!(csv.starts_with("method,count,mmd,cov,nna,jsd"));
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(md.contains("| ours | 6 |") && md.contains("**"), "{md}");
    let nearest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("nearest_training.json")).unwrap())
            .unwrap();
    assert_eq!(nearest["pairs"].as_array().unwrap().len(), 6);
    // A non-empty --out is refused.
    let again = headcraft(&[
        "eval",
        "--real",
        s(&d.join("real")),
        "--method",
        &format!("ours={}", s(&d.join("ours"))),
        "--points",
        "400",
        "--out",
        s(&out),
    ]);
    assert_clean_failure(&again, "not empty");
}

#[test]
fn eval_rejects_bad_input_without_leaving_output() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_ellipsoids(&d.join("real"), 3, 0.8, 1.2, 5);
    write_ellipsoids(&d.join("ours"), 3, 0.8, 1.2, 6);
    let out = d.join("out");
    let ours = format!("ours={}", s(&d.join("ours")));
    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec![
                "--real".into(),
                s(&d.join("nope")).into(),
                "--method".into(),
                ours.clone(),
            ],
            "nope",
        ),
        (
            vec![
                "--real".into(),
                s(&d.join("real")).into(),
                "--method".into(),
                "ours".into(),
            ],
            "NAME=DIR",
        ),
        (
            vec![
                "--real".into(),
                s(&d.join("real")).into(),
                "--method".into(),
                ours.clone(),
                "--count".into(),
                "5".into(),
            ],
            "fewer than the 5",
        ),
        (
            vec![
                "--real".into(),
                s(&d.join("real")).into(),
                "--method".into(),
                ours.clone(),
                "--method".into(),
                ours.clone(),
            ],
            "twice",
        ),
    ];
    for (args, must) in cases {
        let mut full: Vec<&str> = vec!["eval", "--points", "100", "--out", s(&out)];
        full.extend(args.iter().map(|a| a.as_str()));
        assert_clean_failure(&headcraft(&full), must);
        assert!(!out.exists());
    }
    // A corrupt mesh is named.
    std::fs::write(d.join("ours/m01.obj"), "v 0 0 0\nf 1 2 3\n").unwrap();
    let run = headcraft(&[
        "eval",
        "--real",
        s(&d.join("real")),
        "--method",
        &ours,
        "--points",
        "100",
        "--out",
        s(&out),
    ]);
    assert_clean_failure(&run, "m01.obj");
    assert!(!out.exists());
    let leftovers: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn baselines_write_template_heads_and_pca_maps() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("template");
    let run = headcraft(&[
        "baseline",
        "template",
        "--count",
        "3",
        "--coarse",
        "--dense-levels",
        "0",
        "--seed",
        "2",
        "--out",
        s(&out),
        "--json",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let a = hc_geom::io::read_mesh(out.join("template_000.obj")).unwrap();
    let b = hc_geom::io::read_mesh(out.join("template_001.obj")).unwrap();
    assert_eq!(a.num_vertices(), b.num_vertices());
    assert_eq!(a.faces(), b.faces());
    assert_ne!(a.positions(), b.positions(), "identities must differ");
    assert!(out.join("template_002.obj").is_file());

    // PCA over per-vertex offsets of a layout dataset, applied to the same identities.
    let nv = a.num_vertices();
    let data = d.join("data");
    let mut rng = StdRng::seed_from_u64(8);
    for i in 0..4 {
        let f = data.join(format!("subject_{i:03}/neutral"));
        std::fs::create_dir_all(&f).unwrap();
        let amp: f32 = rng.random_range(0.001..0.01);
        let v: Vec<f32> = (0..nv * 3).map(|k| amp * ((k % 7) as f32 - 3.0)).collect();
        let arr = ndarray::ArrayD::from_shape_vec(ndarray::IxDyn(&[nv, 3]), v).unwrap();
        hc_geom::io::write_npy(f.join("gt_displacement.npy"), &arr).unwrap();
        std::fs::write(f.join("scan.ply"), "").unwrap();
    }
    let heads = d.join("pca_heads");
    let run = headcraft(&[
        "baseline",
        "pca-heads",
        "--data",
        s(&data),
        "--count",
        "3",
        "--coarse",
        "--dense-levels",
        "0",
        "--seed",
        "2",
        "--components",
        "2",
        "--out",
        s(&heads),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let p = hc_geom::io::read_mesh(heads.join("pca_000.obj")).unwrap();
    assert_eq!(p.faces(), a.faces());
    let moved = p
        .positions()
        .iter()
        .zip(a.positions())
        .map(|(x, y)| (*x - *y).length())
        .fold(0.0f32, f32::max);
    assert!(moved > 1e-4 && moved < 0.1, "{moved}");
    let bad = headcraft(&[
        "baseline",
        "pca-heads",
        "--data",
        s(&data),
        "--count",
        "2",
        "--coarse",
        "--dense-levels",
        "1",
        "--out",
        s(&d.join("pca_bad")),
    ]);
    assert_clean_failure(&bad, "gt_displacement.npy");
    assert!(!d.join("pca_bad").exists());

    // Six 2×8×8 maps: a rank-2 family plus a constant.
    let maps = d.join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    for i in 0..6 {
        let (p, q) = (i as f32 * 0.3 - 0.7, (i % 3) as f32 - 1.0);
        let v: Vec<f32> = (0..128)
            .map(|k| 0.5 + p * (k as f32 * 0.1).sin() + q * (k % 8) as f32)
            .collect();
        let a = ndarray::ArrayD::from_shape_vec(ndarray::IxDyn(&[2, 8, 8]), v).unwrap();
        hc_geom::io::write_npy(maps.join(format!("map_{i}.npy")), &a).unwrap();
    }
    let pca = d.join("pca");
    let run = headcraft(&[
        "baseline",
        "pca",
        "--maps",
        s(&maps),
        "--count",
        "4",
        "--components",
        "3",
        "--out",
        s(&pca),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let m = hc_geom::io::read_npy_f32(pca.join("pca_003.npy")).unwrap();
    assert_eq!(m.shape(), &[2, 8, 8]);
    assert!(m.iter().all(|v| v.is_finite()));
    let bad = headcraft(&[
        "baseline",
        "pca",
        "--maps",
        s(&d.join("none")),
        "--count",
        "2",
        "--out",
        s(&d.join("pca2")),
    ]);
    assert_clean_failure(&bad, "none");
    assert!(!d.join("pca2").exists());
}

/// `eval --run`: a tiny trained run's maps become heads on random identities (`ours`), the
/// PCA baseline's maps on the same identities (`pca`), and their bare templates
/// (`template`), all scored against a held-out synthetic set.
#[test]
fn eval_run_samples_heads_from_a_run_and_scores_the_three_methods() {
    let dir = tempfile::tempdir().unwrap();
    let maps = dir.path().join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    let mut rng = StdRng::seed_from_u64(5);
    for i in 0..4 {
        // 6-channel training samples in working units (small, smooth offsets).
        let (c, r) = (6usize, 8usize);
        let phase: f32 = rng.random_range(0.0..6.0);
        let v: Vec<f32> = (0..c * r * r)
            .map(|k| 0.05 * ((k % r) as f32 * 0.7 + phase).sin())
            .collect();
        let a = ndarray::ArrayD::from_shape_vec(vec![c, r, r], v).unwrap();
        hc_geom::io::write_npy(maps.join(format!("m{i}.npy")), &a).unwrap();
    }
    let run = dir.path().join("run");
    let train = headcraft(&[
        "train",
        "--data",
        s(&maps),
        "--out",
        s(&run),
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
        train.status.success(),
        "{}",
        String::from_utf8_lossy(&train.stderr)
    );
    let real = dir.path().join("real");
    let synth = headcraft(&[
        "synth",
        "--count",
        "2",
        "--expressions",
        "1",
        "--out",
        s(&real),
        "--seed",
        "11",
        "--pixel-mm",
        "4",
        "--dense-levels",
        "1",
        "--coarse",
    ]);
    assert!(
        synth.status.success(),
        "{}",
        String::from_utf8_lossy(&synth.stderr)
    );
    let out = dir.path().join("eval");
    let eval = headcraft(&[
        "eval",
        "--run",
        s(&run),
        "--pca-maps",
        s(&maps),
        "--real",
        s(&real),
        "--layout-file",
        "gt_dense.ply",
        "--count",
        "2",
        "--coarse",
        "--dense-levels",
        "1",
        "--points",
        "1000",
        "--jsd-resolution",
        "32",
        "--out",
        s(&out),
        "--json",
    ]);
    assert!(
        eval.status.success(),
        "{}",
        String::from_utf8_lossy(&eval.stderr)
    );
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    for method in ["ours", "pca", "template"] {
        for k in ["mmd", "cov", "nna", "jsd"] {
            assert!(
                metrics[method][k].as_f64().unwrap().is_finite(),
                "{method}.{k}"
            );
        }
    }
    for m in ["ours", "pca"] {
        assert!(
            out.join("heads")
                .join(m)
                .join("sample-00001/head.ply")
                .is_file()
        );
    }
}
