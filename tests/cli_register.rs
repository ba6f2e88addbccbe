//! `headcraft register` end to end on a constructed NPHM-layout dataset: good scans are
//! registered (closer to the ground truth after each stage, frozen regions untouched, no
//! folded faces), a corrupt scan fails alone, finished scans are skipped on `--resume`,
//! and shards split the dataset.

mod common;
use common::headcraft;

use std::path::Path;

use hc_geom::TriMesh;
use hc_geom::io::{PlyEncoding, write_ply};
use hc_geom::mesh::VertexRegions;
use hc_geom::mesh::primitives::icosphere;

/// A 0.1 m sphere with a 15 mm cap bulge, on a rotated icosphere (another tessellation
/// than the template's).
fn bumpy(levels: u32) -> TriMesh {
    let q = glam::Quat::from_euler(glam::EulerRot::XYZ, 0.3, 0.5, 0.7);
    icosphere(levels)
        .map_positions(|p| {
            let n = (q * p).normalize();
            n * (0.1 + 0.015 * n.z.max(0.0).powi(2))
        })
        .unwrap()
}

/// `root/<subject>/<expression>/` with scan, coarse head, ground truth; returns the
/// regions file of the coarse head.
fn dataset(root: &Path) -> std::path::PathBuf {
    let coarse = icosphere(2).map_positions(|p| p.normalize() * 0.1).unwrap();
    for (subject, expression) in [("s0", "e0"), ("s0", "e1"), ("s2", "e0")] {
        let dir = root.join(subject).join(expression);
        std::fs::create_dir_all(&dir).unwrap();
        let enc = PlyEncoding::BinaryLittleEndian;
        write_ply(dir.join("flame.ply"), &coarse, enc).unwrap();
        write_ply(dir.join("scan.ply"), &bumpy(5), enc).unwrap();
        write_ply(dir.join("gt_dense.ply"), &bumpy(6), enc).unwrap();
    }
    // s1/e0: a truncated scan.
    let bad = root.join("s1").join("e0");
    std::fs::create_dir_all(&bad).unwrap();
    write_ply(
        bad.join("flame.ply"),
        &coarse,
        PlyEncoding::BinaryLittleEndian,
    )
    .unwrap();
    let bytes = std::fs::read(root.join("s0/e0/scan.ply")).unwrap();
    std::fs::write(bad.join("scan.ply"), &bytes[..bytes.len() / 3]).unwrap();

    let mut regions = VertexRegions::default();
    let upper = |z: f32| -> Vec<u32> {
        (0..coarse.num_vertices() as u32)
            .filter(|&i| coarse.positions()[i as usize].z > z)
            .collect()
    };
    regions.insert("scalp", upper(0.0));
    let bottom: Vec<u32> = (0..coarse.num_vertices() as u32)
        .filter(|&i| coarse.positions()[i as usize].z < -0.08)
        .collect();
    regions.insert("left_ear", bottom);
    let path = root.join("regions.json");
    regions.save_json(&path).unwrap();
    path
}

fn summary(out: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

#[test]
fn registers_a_dataset_a_bad_scan_fails_alone_and_resume_skips_finished_scans() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let out = dir.path().join("out");
    let regions = dataset(&data);
    let base = [
        "register",
        "--data",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--regions",
        regions.to_str().unwrap(),
        "--stage1-regions",
        "scalp",
        "--stage2-frozen",
        "left_ear",
        "--stage1-iterations",
        "80",
        "--stage2-iterations",
        "40",
    ];
    let run = headcraft(&base);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(!run.status.success(), "one scan is corrupt");
    assert_ne!(run.status.code(), Some(101), "panicked: {stderr}");
    assert!(
        stderr.contains("s1/e0") && stderr.contains("scan.ply"),
        "{stderr}"
    );

    let s = summary(&out);
    let scans = s["scans"].as_array().unwrap();
    assert_eq!(scans.len(), 4);
    for scan in scans {
        let id = format!("{}/{}", scan["subject"], scan["expression"]).replace('"', "");
        if id == "s1/e0" {
            assert_eq!(scan["status"], "failed");
            assert!(scan["message"].as_str().unwrap().contains("scan.ply"));
            assert!(!out.join("s1/e0").exists(), "no partial output");
            continue;
        }
        assert_eq!(scan["status"], "ok", "{scan}");
        let e = &scan["error_mm"];
        let truth =
            |stage: &str, way: &str, stat: &str| e[stage]["truth"][way][stat].as_f64().unwrap();
        let (e0, e1, e2) = (
            truth("initial", "accuracy", "mean"),
            truth("stage1", "accuracy", "mean"),
            truth("stage2", "accuracy", "mean"),
        );
        assert!(e1 < 0.8 * e0 && e2 < e1, "{id}: {e0} -> {e1} -> {e2}");
        let (c0, c2) = (
            truth("initial", "completeness", "mean"),
            truth("stage2", "completeness", "mean"),
        );
        assert!(c2 < 0.8 * c0, "{id}: completeness {c0} -> {c2}");
        assert!(truth("stage2", "accuracy", "median") <= truth("stage2", "accuracy", "p90"));
        let angle = |stage: &str| e[stage]["truth"]["normal_angle_deg"].as_f64().unwrap();
        assert!(angle("stage2") < angle("initial"), "{id}: normals {e}");
        // The scan itself: covered everywhere (a closed template), closer after stage 2.
        let scan_median = |stage: &str| e[stage]["scan"]["stats"]["median"].as_f64().unwrap();
        assert!(scan_median("stage2") < scan_median("initial"), "{id}: {e}");
        assert!(e["stage2"]["scan"]["covered_fraction"].as_f64().unwrap() > 0.99);
        // A clean scan passes the preparation untouched.
        let c = &scan["scan_cleanup"];
        assert_eq!(c["input_vertices"], c["output_vertices"], "{c}");
        assert_eq!(c["input_faces"], c["output_faces"], "{c}");
        assert_eq!(scan["max_frozen_offset"].as_f64().unwrap(), 0.0);
        // The fold-over repair runs after each stage and leaves no face turned over.
        assert_eq!(scan["flipped_face_fraction"].as_f64().unwrap(), 0.0, "{id}");
        for stage in ["stage1_unfold", "stage2_unfold"] {
            let u = &scan[stage];
            assert_eq!(u["flipped_after"], 0, "{id}: {u}");
            assert!(u["rounds"].as_u64().unwrap() <= 8, "{id}: {u}");
        }
        // The fixed schedule runs every iteration and records its pace.
        for (stage, budget) in [("stage1_run", 80), ("stage2_run", 40)] {
            let r = &scan[stage];
            assert_eq!(r["iterations"], budget, "{id}: {r}");
            assert_eq!(r["converged"], false, "{id}: {r}");
            assert!(r["ms_per_iteration"].as_f64().unwrap() > 0.0, "{id}: {r}");
        }
        assert!(
            scan.get("stage1_checks").is_none(),
            "{id}: no rule, no checks"
        );
        for file in headcraft::pipeline::register::SCAN_OUTPUTS {
            assert!(out.join(&id).join(file).is_file(), "{id}: missing {file}");
        }
    }
    let leftovers: Vec<_> = walk(&out)
        .into_iter()
        .filter(|p| p.to_string_lossy().contains(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    assert!(s["scans_per_hour"].as_f64().unwrap() > 0.0, "{s}");
    let printed = String::from_utf8_lossy(&run.stdout);
    assert!(
        printed.contains("stage 1: 80 iterations") && printed.contains("scans per hour"),
        "{printed}"
    );

    // Without --resume a finished output folder is refused; with it, finished scans are
    // skipped and the bad one is tried again.
    let again = headcraft(&base);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
    let mut resume = base.to_vec();
    resume.push("--resume");
    let resumed = headcraft(&resume);
    assert!(!resumed.status.success(), "the corrupt scan still fails");
    let s = summary(&out);
    let statuses: Vec<&str> = s["scans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x["status"].as_str().unwrap())
        .collect();
    assert_eq!(statuses, ["skipped", "skipped", "failed", "skipped"]);
}

#[test]
fn shards_split_the_dataset_and_bad_arguments_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let out = dir.path().join("out");
    dataset(&data);
    let run = headcraft(&[
        "register",
        "--data",
        data.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--shard",
        "1/2",
        "--stage1-iterations",
        "2",
        "--stages",
        "stage1-only",
        "--json",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let ids: Vec<String> = s["scans"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| format!("{}/{}", x["subject"], x["expression"]).replace('"', ""))
        .collect();
    assert_eq!(ids, ["s0/e1", "s2/e0"]);
    assert!(out.join("summary-1-of-2.json").is_file());
    assert!(out.join("s0/e1/registered.ply").is_file());
    assert!(!out.join("s0/e0").exists());

    let out2 = dir.path().join("out2");
    for args in [
        vec!["--shard", "2/2"],
        vec!["--shard", "x"],
        vec!["--input-scale", "0"],
        vec!["--regions", "/no/such/regions.json"],
    ] {
        let mut a = vec![
            "register",
            "--data",
            data.to_str().unwrap(),
            "--out",
            out2.to_str().unwrap(),
        ];
        a.extend(args.iter());
        let r = headcraft(&a);
        assert!(!r.status.success(), "{args:?}");
        assert_ne!(r.status.code(), Some(101), "{args:?} panicked");
    }
    let missing = headcraft(&["register", "--data", "/no/such/data", "--out", "/tmp/x"]);
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/no/such/data"));
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        out.push(e.path());
        if e.path().is_dir() {
            out.extend(walk(&e.path()));
        }
    }
    out
}

/// The official route on the real FLAME topology: the stage masks are UV images in the
/// standard layout, the offset map is baked in the custom layout. Skipped without
/// `../shared/data/flame`.
#[test]
fn flame_uv_masks_freeze_the_face_and_the_map_is_baked_in_the_custom_layout() {
    let Some(flame) =
        hc_geom::testdata::flame_dir_or_skip(env!("CARGO_MANIFEST_DIR"), "flame_uv_masks")
    else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let leaf = dir.path().join("data/s/e");
    std::fs::create_dir_all(&leaf).unwrap();
    // NPHM scale (4 × FLAME metres); the scan: the head with its scalp pushed out by 2 cm.
    let head = hc_geom::io::read_mesh(flame.join("sample_flame.ply")).unwrap();
    std::fs::copy(flame.join("sample_flame.ply"), leaf.join("flame.ply")).unwrap();
    let regions =
        VertexRegions::load_json(flame.join("flame_regions.json"), head.num_vertices()).unwrap();
    let scalp = regions.mask(&["scalp"], head.num_vertices()).unwrap();
    let normals = hc_geom::mesh::per_vertex_normals(&head);
    let pushed: Vec<glam::Vec3> = head
        .positions()
        .iter()
        .zip(&normals)
        .zip(&scalp)
        .map(|((p, n), s)| if *s { *p + *n * 0.02 } else { *p })
        .collect();
    let scan = hc_geom::subdiv::butterfly_uniform(&head.with_positions(pushed).unwrap(), 1)
        .unwrap()
        .mesh;
    write_ply(
        leaf.join("scan.ply"),
        &scan,
        PlyEncoding::BinaryLittleEndian,
    )
    .unwrap();
    let out = dir.path().join("out");
    let path = |f: &str| flame.join(f).to_string_lossy().into_owned();
    let run = headcraft(&[
        "register",
        "--data",
        dir.path().join("data").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--input-scale",
        "4",
        "--mask-layout",
        &path("flame_triangle_uvs.npy"),
        "--stage1-mask",
        &path("flame_uv_mask_stage1_allowed_no_face.png"),
        "--stage2-mask",
        &path("flame_uv_mask_stage2_allowed_no_face.png"),
        "--layout",
        &path("flame_uv_mod.obj"),
        "--map-resolution",
        "256",
        "--stage1-iterations",
        "3",
        "--stage2-iterations",
        "2",
        "--json",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let s: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let scan = &s["scans"][0];
    let v = scan["dense_vertices"].as_u64().unwrap() as f64;
    let free = &scan["free_vertices"];
    let (f1, f2) = (free[0].as_f64().unwrap() / v, free[1].as_f64().unwrap() / v);
    eprintln!("dense {v} vertices; free in stage 1 {f1:.3}, in stage 2 {f2:.3}");
    // Stage 1 moves the hair region only; stage 2 all but ears, eyeballs, nostrils, mouth.
    assert!((0.2..0.8).contains(&f1) && f2 > f1 && f2 < 1.0, "{f1} {f2}");
    assert_eq!(scan["max_frozen_offset"].as_f64().unwrap(), 0.0);
    let map =
        hc_geom::uv::read_map(out.join("s/e/offset_map.npy"), hc_geom::uv::WORKING_UNITS).unwrap();
    assert_eq!(map.shape(), [3, 256, 256]);
}

/// An ASCII PLY of `positions` and `faces` written as given (faces may repeat a vertex,
/// which no `TriMesh` holds).
fn write_raw_ply(path: &Path, positions: &[glam::Vec3], faces: &[[u32; 3]]) {
    let mut t = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
         property float z\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        positions.len(),
        faces.len()
    );
    for p in positions {
        t += &format!("{} {} {}\n", p.x, p.y, p.z);
    }
    for f in faces {
        t += &format!("3 {} {} {}\n", f[0], f[1], f[2]);
    }
    std::fs::write(path, t).unwrap();
}

/// A messy scan (62 isolated vertices, a floater, a face repeating a vertex, a fin on an
/// edge) is cleaned and registered, and `result.json` counts what was removed; with
/// `--no-scan-cleanup` the same scan cannot be read as a mesh. A point cloud without
/// normals registers with estimated ones.
#[test]
fn messy_scans_are_cleaned_before_registration() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let coarse = icosphere(2).map_positions(|p| p.normalize() * 0.1).unwrap();
    let clean = bumpy(4);
    let (mut p, mut f) = (clean.positions().to_vec(), clean.faces().to_vec());
    p.extend((0..62).map(|k| glam::Vec3::new(0.3 + k as f32 * 1e-3, 0.3, 0.3)));
    let floater = icosphere(0);
    let base = p.len() as u32;
    p.extend(
        floater
            .positions()
            .iter()
            .map(|q| *q * 0.0005 + glam::Vec3::X * 0.2),
    );
    f.extend(floater.faces().iter().map(|t| t.map(|i| i + base)));
    f.push([0, 0, 1]);
    let [a, b, c] = f[5];
    p.push((p[a as usize] + p[b as usize]) * 0.5 * 1.01);
    f.push([a, b, p.len() as u32 - 1]);
    let _ = c;
    for (subject, scan) in [("messy", true), ("cloud", false)] {
        let d = data.join(subject).join("e0");
        std::fs::create_dir_all(&d).unwrap();
        write_ply(
            d.join("flame.ply"),
            &coarse,
            PlyEncoding::BinaryLittleEndian,
        )
        .unwrap();
        if scan {
            write_raw_ply(&d.join("scan.ply"), &p, &f);
        } else {
            write_raw_ply(&d.join("scan.ply"), clean.positions(), &[]);
        }
    }
    let run = |out: &Path, extra: &[&str]| {
        let mut a = vec![
            "register",
            "--data",
            data.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--stage1-iterations",
            "20",
            "--stage2-iterations",
            "10",
            "--json",
        ];
        a.extend(extra);
        headcraft(&a)
    };
    let out = dir.path().join("out");
    let r = run(&out, &[]);
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let result = |id: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(out.join(id).join("result.json")).unwrap();
        serde_json::from_str(&text).unwrap()
    };
    let messy = result("messy/e0");
    let c = &messy["scan_cleanup"];
    assert_eq!(c["isolated_vertices"], 62, "{c}");
    assert_eq!(c["repeated_index_faces"], 1, "{c}");
    assert_eq!(c["non_manifold_faces"], 1, "{c}");
    assert_eq!(c["small_components"], 1, "{c}");
    assert_eq!(c["small_component_faces"], 20, "{c}");
    assert_eq!(c["output_vertices"], clean.num_vertices(), "{c}");
    assert_eq!(c["output_faces"], clean.num_faces(), "{c}");
    assert!(
        messy["error_mm"]["stage2"]["scan"]["stats"]["median"]
            .as_f64()
            .unwrap()
            < 5.0
    );
    assert!(
        messy["error_mm"]["initial"].get("truth").is_none(),
        "no ground truth"
    );
    let cloud = result("cloud/e0");
    assert_eq!(cloud["scan_cleanup"]["estimated_normals"], true);
    assert_eq!(cloud["status"], "ok");

    let raw = run(&dir.path().join("raw"), &["--no-scan-cleanup"]);
    assert!(!raw.status.success());
    assert_ne!(raw.status.code(), Some(101));
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("raw/summary.json")).unwrap(),
    )
    .unwrap();
    for scan in s["scans"].as_array().unwrap() {
        assert_eq!(scan["status"], "failed", "{scan}");
        assert!(scan.get("scan_cleanup").is_none());
        assert!(
            scan["message"].as_str().unwrap().contains("scan.ply"),
            "{scan}"
        );
    }
}

/// Coarse-to-fine with tracked searches in both stages: stage 1 runs on the level two
/// passes before the dense template (as `result.json` records), and the registration is
/// as close to the truth as the paper's schedule on the same budget (within 0.1 mm both
/// ways; its errors are recorded for every stage).
#[test]
fn coarse_to_fine_registers_stage1_on_a_coarser_level() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let regions = dataset(&data);
    let mut errors = Vec::new();
    for (name, extra) in [
        ("fixed", &[][..]),
        (
            "staged",
            &["--coarse-to-fine", "2", "--search", "tracked"][..],
        ),
    ] {
        let out = dir.path().join(name);
        let mut args = vec![
            "register",
            "--data",
            data.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--shard",
            "0/3",
            "--regions",
            regions.to_str().unwrap(),
            "--stage1-regions",
            "scalp",
            "--stage2-frozen",
            "left_ear",
            "--stage1-iterations",
            "80",
            "--stage2-iterations",
            "40",
        ];
        args.extend_from_slice(extra);
        let run = headcraft(&args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(run.status.success(), "{name}: {stderr}");
        let result: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("s0/e0/result.json")).unwrap())
                .unwrap();
        let v1 = result["stage1_run"]["vertices"].as_u64().unwrap();
        let v2 = result["stage2_run"]["vertices"].as_u64().unwrap();
        assert_eq!(v2, result["dense_vertices"].as_u64().unwrap());
        if name == "fixed" {
            assert_eq!(v1, v2);
        } else {
            assert!(v1 * 4 < v2, "stage 1 on {v1} of {v2} vertices");
        }
        let truth = &result["error_mm"]["stage2"]["truth"];
        errors.push([
            truth["accuracy"]["mean"].as_f64().unwrap(),
            truth["completeness"]["mean"].as_f64().unwrap(),
        ]);
    }
    for direction in 0..2 {
        let (fixed, staged) = (errors[0][direction], errors[1][direction]);
        assert!(
            staged < fixed + 0.1,
            "direction {direction}: coarse-to-fine {staged:.3} mm vs fixed {fixed:.3} mm"
        );
    }
}

/// The schedule flags: tolerances need `--schedule converged` and are range-checked,
/// each error naming its flag, before any scan is read.
#[test]
fn schedule_flags_are_checked_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let base = [
        "register",
        "--data",
        "/no/such/data",
        "--out",
        out.to_str().unwrap(),
    ];
    let cases: [(&[&str], &str); 6] = [
        (&["--converge-rel-tol", "1e-3"], "--schedule"),
        // HeadCraft's subdivision has 3 passes: stage 1 can start at most 2 before the end.
        (&["--coarse-to-fine", "3"], "--coarse-to-fine"),
        (
            &["--schedule", "fixed", "--converge-window", "5"],
            "--converge-window",
        ),
        (
            &["--schedule", "converged", "--converge-window", "0"],
            "--converge-window",
        ),
        (
            &["--schedule", "converged", "--converge-rel-tol=-1"],
            "--converge-rel-tol",
        ),
        (
            &["--schedule", "converged", "--converge-offset-tol", "nan"],
            "--converge-offset-tol",
        ),
    ];
    for (extra, flag) in cases {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        let run = headcraft(&args);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{extra:?}");
        assert_ne!(run.status.code(), Some(101), "panicked: {stderr}");
        assert!(stderr.contains(flag), "{extra:?}: {stderr}");
        assert!(!out.exists(), "{extra:?}: nothing written");
    }
}

/// A scan as real ones come: the ICT head with shoulders (an ellipsoid around the base of the
/// neck), 62 isolated vertices and a fin on an edge. Registered from its fitted coarse head,
/// it stays as accurate as the same scan without them, turns no face over, and puts no
/// frozen inner part (eyeballs, the mouth's inside) in front of the skin that was not there
/// in the template already.
#[test]
fn a_scan_with_shoulders_and_debris_registers_like_the_clean_one() {
    use hc_geom::io::{read_mesh, read_mesh_soup};
    use hc_geom::spatial::MeshIndex;
    use hc_geom::subdiv::SubdivisionParams;
    use hc_optim::head::HeadModelSpec;
    use headcraft::pipeline::dataset::Shard;
    use headcraft::pipeline::progress::Quiet;
    use headcraft::pipeline::register::{
        dense_template, register_dataset, synthetic_dataset_options,
    };
    use headcraft::pipeline::synth::{CoarseHeads, SynthOptions, write_dataset};

    let tmp = tempfile::tempdir().unwrap();
    let clean = tmp.path().join("clean");
    let options = SynthOptions {
        count: 1,
        out: clean.clone(),
        seed: 11,
        expressions: 1,
        pixel_mm: 3.0,
        noise_mm: 0.2,
        dense_levels: 0,
        model: HeadModelSpec::Ict,
        coarse: CoarseHeads::Fitted { iterations: 60 },
    };
    let device = burn::tensor::Device::flex();
    write_dataset(&options, &device, &Quiet).unwrap();
    let leaf = Path::new("subject_000/neutral");

    // The hostile copy: the same folder, the scan with shoulders and debris.
    let hostile = tmp.path().join("hostile");
    copy_tree(&clean, &hostile);
    let scan = read_mesh_soup(clean.join(leaf).join("scan.ply")).unwrap();
    let (mut p, mut f) = (scan.positions, scan.faces);
    let neck_base = p.iter().map(|q| q.y).fold(f32::INFINITY, f32::min);
    let torso = icosphere(4);
    let base = p.len() as u32;
    // Shoulders 44 cm wide whose top rises 2 cm above the neck's cut.
    let centre = glam::Vec3::new(0.0, neck_base - 0.11, 0.0);
    p.extend(
        torso
            .positions()
            .iter()
            .map(|q| centre + *q * glam::Vec3::new(0.22, 0.13, 0.12)),
    );
    f.extend(torso.faces().iter().map(|t| t.map(|i| i + base)));
    p.extend((0..62).map(|k| glam::Vec3::new(0.4 + k as f32 * 1e-3, 0.4, 0.4)));
    let [a, b, _] = f[7];
    p.push((p[a as usize] + p[b as usize]) * 0.5 + glam::Vec3::splat(1e-3));
    f.push([a, b, p.len() as u32 - 1]);
    write_raw_ply(&hostile.join(leaf).join("scan.ply"), &p, &f);

    let register_options = |data: &Path| {
        synthetic_dataset_options(
            data,
            [120, 60],
            SubdivisionParams::Adaptive {
                max_edge: 0.8,
                iterations: 1,
            },
            256,
            32,
        )
    };
    let register = |data: &Path| {
        let out = data.with_extension("out");
        let options = register_options(data);
        let device = burn::tensor::Device::flex().autodiff();
        let summary =
            register_dataset(data, &out, Shard::ALL, false, &options, &device, &Quiet).unwrap();
        let scan = summary.scans[0].clone();
        assert_eq!(scan.status, "ok", "{:?}", scan.message);
        (scan, out.join(leaf))
    };
    let (clean_report, clean_out) = register(&clean);
    let (report, out) = register(&hostile);
    let cleanup = report.scan_cleanup.as_ref().unwrap();
    assert_eq!(cleanup.isolated_vertices, 62, "{cleanup:?}");
    let error = |r: &headcraft::pipeline::register::ScanReport| {
        r.error_mm.as_ref().unwrap().stage2.unwrap().truth.unwrap()
    };
    let (e, e_clean) = (error(&report), error(&clean_report));
    eprintln!(
        "accuracy / completeness, mm: clean {:.3} / {:.3}, hostile {:.3} / {:.3}",
        e_clean.accuracy.mean, e_clean.completeness.mean, e.accuracy.mean, e.completeness.mean
    );
    assert!(
        e.accuracy.mean <= e_clean.accuracy.mean * 1.1 + 0.1,
        "shoulders pulled the head: {:.3} against {:.3} mm",
        e.accuracy.mean,
        e_clean.accuracy.mean
    );
    assert!(e.completeness.mean <= e_clean.completeness.mean * 1.1 + 0.1);
    assert_eq!(report.flipped_face_fraction, Some(0.0));

    // Frozen inner parts pushed out in front of the skin: inner vertices behind their
    // closest outer-skin face in the template (or within 0.5 mm of it) that lie more than
    // 0.5 mm on its outer side in the registration. The shoulders must add none.
    let pushed_out = |dir: &Path, data: &Path| -> (usize, usize) {
        let template = read_mesh(dir.join("template_dense.ply")).unwrap();
        let registered = read_mesh(dir.join("registered.ply")).unwrap();
        let n = template.num_vertices();
        // The inner regions carried through the registration's own subdivision.
        let coarse = read_mesh(data.join(leaf).join("flame.ply")).unwrap();
        let dense = dense_template(&coarse, &register_options(data)).unwrap();
        let regions =
            VertexRegions::load_json(data.join("regions.json"), coarse.num_vertices()).unwrap();
        let inner = dense
            .subdivision
            .operator
            .carry_regions(&regions)
            .unwrap()
            .mask(&["left_eyeball", "right_eyeball", "inner_mouth"], n)
            .unwrap();
        let in_front = |mesh: &TriMesh| -> Vec<bool> {
            let skin_faces: Vec<[u32; 3]> = mesh
                .faces()
                .iter()
                .copied()
                .filter(|t| t.iter().all(|&v| !inner[v as usize]))
                .collect();
            let skin = TriMesh::new(mesh.positions().to_vec(), skin_faces, None).unwrap();
            let index = MeshIndex::build(&skin).unwrap();
            let normals = hc_geom::mesh::face_normals(&skin);
            (0..n)
                .map(|v| {
                    let q = mesh.positions()[v];
                    let hit = index.closest_point(q);
                    inner[v] && (q - hit.point).dot(normals[hit.face as usize]) > 5e-4
                })
                .collect()
        };
        let (before, after) = (in_front(&template), in_front(&registered));
        let count = before
            .iter()
            .zip(&after)
            .filter(|(b, a)| !**b && **a)
            .count();
        (count, inner.iter().filter(|&&i| i).count())
    };
    let ((pushed, inner), (pushed_clean, _)) =
        (pushed_out(&out, &hostile), pushed_out(&clean_out, &clean));
    eprintln!(
        "inner vertices pushed in front of the skin: {pushed} of {inner} (clean scan: {pushed_clean})"
    );
    assert!(
        pushed <= pushed_clean + inner / 1000,
        "the shoulders pushed {pushed} inner vertices in front of the skin ({pushed_clean} without)"
    );
}

/// Copy the folder `from` into the new folder `to`, files and subfolders.
fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_tree(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}
