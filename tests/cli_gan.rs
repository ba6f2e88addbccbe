//! End-to-end tests of `headcraft train` and `headcraft generate`: a tiny run on a tiny
//! generated dataset, and bad input (missing folder, wrong map sizes) exiting non-zero with a
//! one-line reason that names the file.

mod common;
use common::{assert_clean_failure, headcraft, s, write_maps};

#[test]
fn train_then_generate_a_tiny_run() {
    let tmp = tempfile::tempdir().unwrap();
    let data = tmp.path().join("maps");
    write_maps(&data, 8, 8);
    let run = tmp.path().join("run");
    let tiny = [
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
        "--sample-every",
        "2",
    ];
    let mut args = vec![
        "train",
        "--data",
        s(&data),
        "--out",
        s(&run),
        "--resolution",
        "8",
        "--kimg",
        "0.012",
        "--json",
    ];
    args.extend(tiny);
    let out = headcraft(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["steps"], 3);
    assert_eq!(summary["resolution"], 8);
    // The device is named in the summary and recorded in the run.
    assert_eq!(summary["device"], "cpu (flex)");
    let config: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("config.json")).unwrap()).unwrap();
    assert_eq!(config["device"], "cpu (flex)");
    assert!(run.join("config.json").exists() && run.join("latest.json").exists());
    assert!(run.join("samples").join("step-00000002.png").exists());

    // Resume to a longer run.
    let mut more = vec![
        "train",
        "--data",
        s(&data),
        "--out",
        s(&run),
        "--kimg",
        "0.02",
        "--resume",
        "--json",
    ];
    more.extend(tiny);
    let out = headcraft(&more);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["steps"], 5);

    let gen_dir = tmp.path().join("gen");
    let out = headcraft(&[
        "generate",
        "--run",
        s(&run),
        "--count",
        "3",
        "--truncation",
        "0.7",
        "--out",
        s(&gen_dir),
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(summary["count"], 3);
    let a = hc_geom::io::read_npy_f32(gen_dir.join("map-00002.npy")).unwrap();
    assert_eq!(a.shape(), &[1, 8, 8]);
    assert!(a.iter().all(|v| v.is_finite()));
    assert!(gen_dir.join("map-00002.png").exists());
    assert!(gen_dir.join("preview.png").exists());
}

#[test]
fn train_rejects_a_missing_folder() {
    let tmp = tempfile::tempdir().unwrap();
    let missing = tmp.path().join("no-such-maps");
    let run = tmp.path().join("run");
    let out = headcraft(&["train", "--data", s(&missing), "--out", s(&run)]);
    assert_clean_failure(&out, "no-such-maps");
    assert!(!run.exists(), "nothing written on bad input");
}

#[test]
fn train_rejects_maps_of_different_or_unusable_sizes() {
    let tmp = tempfile::tempdir().unwrap();
    // Mixed sizes: the odd one out is named.
    let mixed = tmp.path().join("mixed");
    write_maps(&mixed, 2, 8);
    let odd = ndarray::ArrayD::<f32>::zeros(vec![1, 16, 16]);
    hc_geom::io::write_npy(mixed.join("z-odd.npy"), &odd).unwrap();
    let run = tmp.path().join("run");
    let out = headcraft(&["train", "--data", s(&mixed), "--out", s(&run)]);
    assert_clean_failure(&out, "z-odd.npy");
    // Not a power of two.
    let npot = tmp.path().join("npot");
    write_maps(&npot, 2, 12);
    let out = headcraft(&["train", "--data", s(&npot), "--out", s(&run)]);
    assert_clean_failure(&out, "m000.npy");
    // A resolution other than the requested one.
    let good = tmp.path().join("good");
    write_maps(&good, 2, 8);
    let out = headcraft(&[
        "train",
        "--data",
        s(&good),
        "--out",
        s(&run),
        "--resolution",
        "16",
    ]);
    assert_clean_failure(&out, "good");
    assert!(!run.exists(), "nothing written on bad input");
    // Generating from a folder that is not a run.
    let out = headcraft(&[
        "generate",
        "--run",
        s(&good),
        "--out",
        s(&tmp.path().join("gen")),
    ]);
    assert_clean_failure(&out, "config.json");
}
