//! `headcraft bench table1 --profile tiny`: the protocol's structure (both map sources,
//! three methods, intervals around the values, the paired difference), the held-out set
//! kept apart from everything trained or fitted, the figures, a resume that reproduces the
//! table, and bad flags failing with one line.

mod common;
use common::{assert_clean_failure, headcraft, s};

use std::collections::BTreeSet;
use std::path::Path;

use hc_geom::io::read_mesh;
use serde_json::Value;

fn subjects(dir: &Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.path().join("neutral").is_dir())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect()
}

fn tables(out: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(out.join("table1.json")).unwrap()).unwrap()
}

#[test]
fn the_tiny_profile_writes_table_1_with_intervals_on_a_disjoint_reference() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t1");
    let run = headcraft(&[
        "bench",
        "table1",
        "--profile",
        "tiny",
        "--out",
        s(&out),
        "--json",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["disjoint"], true);
    let t = tables(&out);
    let sources: Vec<&str> = t
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t["source"].as_str().unwrap())
        .collect();
    assert_eq!(sources, ["registered", "truth"]);
    for table in t.as_array().unwrap() {
        assert_eq!(table["training_maps"], 3);
        assert_eq!(table["reference_heads"], 2);
        assert_eq!(table["resamples"], 20);
        let methods: Vec<&str> = table["rows"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["method"].as_str().unwrap())
            .collect();
        assert_eq!(methods, ["ours", "pca", "template"]);
        for row in table["rows"].as_array().unwrap() {
            assert_eq!(row["heads"], 3);
            for m in ["mmd", "cov", "nna", "jsd"] {
                let v = row[m].as_f64().unwrap();
                let i = &row["intervals"][m];
                let (lo, hi) = (i["lo"].as_f64().unwrap(), i["hi"].as_f64().unwrap());
                assert!(v.is_finite() && lo <= hi, "{m}: {v} [{lo}, {hi}]");
                assert!(v >= 0.0 && lo >= 0.0, "{m}: {v} [{lo}, {hi}]");
            }
            // COV and 1-NNA in %: within [0, 100].
            for m in ["cov", "nna"] {
                let i = &row["intervals"][m];
                assert!(i["hi"].as_f64().unwrap() <= 100.0);
            }
        }
        let d = &table["ours_vs_pca"]["mmd"];
        assert!(d["lo"].as_f64().unwrap() <= d["hi"].as_f64().unwrap());
        assert!(table["goal"]["mmd_ratio"].as_f64().unwrap() > 0.0);
    }

    // Held out: no reference subject's true head is a training one, and the maps trained on
    // (both sources) are exactly the training subjects'.
    let train = subjects(&out.join("train_data"));
    let reference = subjects(&out.join("reference_data"));
    assert_eq!(train.len(), 3);
    assert_eq!(reference.len(), 2);
    for r in &reference {
        let held = read_mesh(
            out.join("reference_data")
                .join(r)
                .join("neutral/gt_dense.ply"),
        )
        .unwrap();
        for t in &train {
            let seen =
                read_mesh(out.join("train_data").join(t).join("neutral/gt_dense.ply")).unwrap();
            assert_ne!(
                held.positions(),
                seen.positions(),
                "{r} is training subject {t}"
            );
        }
    }
    for source in ["registered", "truth"] {
        let names: BTreeSet<String> = std::fs::read_dir(out.join("maps").join(source))
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        let expected: BTreeSet<String> = train.iter().map(|t| format!("{t}_neutral.npy")).collect();
        assert_eq!(names, expected, "{source}");
    }
    for f in [
        "table1.md",
        "table1.csv",
        "summary.json",
        "figures/registered/metrics.png",
        "figures/registered/samples.png",
        "figures/registered/nearest_training.png",
        "figures/registered/nearest_training.json",
        "figures/truth/metrics.png",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(md.contains("| ours |") && md.contains("ours − pca"), "{md}");

    // The same folder is refused without --resume, and with other options; a resume keeps
    // the data, registrations and trained runs and reproduces the table.
    let again = headcraft(&["bench", "table1", "--profile", "tiny", "--out", s(&out)]);
    assert_clean_failure(&again, "--resume");
    let other = headcraft(&[
        "bench",
        "table1",
        "--profile",
        "tiny",
        "--out",
        s(&out),
        "--resume",
        "--samples",
        "4",
    ]);
    assert_clean_failure(&other, "--resume");
    let before = tables(&out);
    let resumed = headcraft(&[
        "bench",
        "table1",
        "--profile",
        "tiny",
        "--out",
        s(&out),
        "--resume",
        "--json",
    ]);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let summary: Value = serde_json::from_slice(&resumed.stdout).unwrap();
    assert!(
        summary["registration"]["scans"]
            .as_array()
            .unwrap()
            .iter()
            .all(|s| s["status"] == "skipped"),
        "a resume re-registered scans"
    );
    let after = tables(&out);
    for (a, b) in before
        .as_array()
        .unwrap()
        .iter()
        .zip(after.as_array().unwrap())
    {
        for (ra, rb) in a["rows"]
            .as_array()
            .unwrap()
            .iter()
            .zip(b["rows"].as_array().unwrap())
        {
            for m in ["mmd", "cov", "nna"] {
                assert_eq!(ra[m], rb[m], "{} {m} changed on resume", ra["method"]);
            }
        }
    }
}

#[test]
fn bad_table1_flags_fail_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t1");
    for (flags, names) in [
        (vec!["--reference-subjects", "1"], "--reference-subjects"),
        (vec!["--train-subjects", "1"], "--train-subjects"),
        (vec!["--gan-resolution", "12"], "--gan-resolution"),
        (vec!["--level", "1.5"], "--level"),
        (vec!["--gan-kimg=-1"], "--gan-kimg"),
        (vec!["--resamples", "0"], "--resamples"),
    ] {
        let mut args = vec!["bench", "table1", "--profile", "tiny", "--out", s(&out)];
        args.extend(flags);
        assert_clean_failure(&headcraft(&args), names);
        assert!(!out.exists(), "a refused run left {}", out.display());
    }
    // A folder that is not a Table-1 run is never touched.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("mine.txt"), "x").unwrap();
    let r = headcraft(&[
        "bench",
        "table1",
        "--profile",
        "tiny",
        "--out",
        s(&out),
        "--resume",
    ]);
    assert_clean_failure(&r, "holds no Table-1 run");
    assert_eq!(std::fs::read_to_string(out.join("mine.txt")).unwrap(), "x");
}
