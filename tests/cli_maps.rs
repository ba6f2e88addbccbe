//! One PNG map encoding through every command that reads maps: 16-bit samples `s` are
//! `s/65535·40 − 20` working units in the training dataset (`train`'s `normalization.json`),
//! in `invert --map` (against the `--data` mean map) and in `sample --nearest` (against a
//! `--map` given in mesh units). Constant maps make every expected number a closed form.

mod common;
use common::{assert_clean_failure, headcraft, s};

use std::path::Path;
use std::process::Output;

/// The 16-bit samples of the training maps: map `i`, channel `k`, constant over 8×8.
const DATA: [[u16; 3]; 4] = [
    [30000, 36000, 40000],
    [31000, 35000, 42000],
    [29000, 37000, 41000],
    [32000, 34000, 43000],
];
/// The target / query map's samples.
const TARGET: [u16; 3] = [33000, 30500, 44000];
const RES: usize = 8;

/// The official decoding, written out independently of the library.
fn working(s: u16) -> f64 {
    f64::from(s) / 65535.0 * 40.0 - 20.0
}

fn write_constant_png(path: &Path, samples: [u16; 3]) {
    let data: Vec<u16> = (0..RES * RES).flat_map(|_| samples).collect();
    let image = hc_geom::io::Image::new(RES as u32, RES as u32, 3, 16, data).unwrap();
    hc_geom::io::write_png(path, &image).unwrap();
}

fn ok(out: &Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn close(got: f64, want: f64, what: &str) {
    assert!(
        (got - want).abs() <= 1e-4 * want.abs().max(1e-3),
        "{what}: {got} vs {want} (v/65535 units would give about {})",
        want / 40.0
    );
}

#[test]
fn png_maps_read_in_working_units_by_train_invert_and_sample() {
    let tmp = tempfile::tempdir().unwrap();
    let tmp = tmp.path();
    let data = tmp.join("maps");
    std::fs::create_dir_all(&data).unwrap();
    for (i, m) in DATA.iter().enumerate() {
        write_constant_png(&data.join(format!("m{i}.png")), *m);
    }
    let target = tmp.join("target.png");
    write_constant_png(&target, TARGET);

    // Training: the dataset's per-channel statistics in working units.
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
        "--json",
    ]));
    let norm: serde_json::Value =
        serde_json::from_slice(&std::fs::read(run.join("normalization.json")).unwrap()).unwrap();
    let mean: Vec<f64> = (0..3)
        .map(|k| DATA.iter().map(|m| working(m[k])).sum::<f64>() / 4.0)
        .collect();
    for k in 0..3 {
        let std = (DATA
            .iter()
            .map(|m| (working(m[k]) - mean[k]).powi(2))
            .sum::<f64>()
            / 4.0)
            .sqrt();
        close(norm["mean"][k].as_f64().unwrap(), mean[k], "dataset mean");
        close(norm["std"][k].as_f64().unwrap(), std, "dataset std");
    }

    // invert --map: the target against the data's per-texel mean map, both read as PNGs.
    let out = tmp.join("inv");
    let sum = ok(&headcraft(&[
        "invert",
        "--run",
        s(&run),
        "--map",
        s(&target),
        "--data",
        s(&data),
        "--out",
        s(&out),
        "--steps",
        "2",
        "--w-avg-samples",
        "50",
        "--json",
    ]));
    let want = (0..3)
        .map(|k| (mean[k] - working(TARGET[k])).powi(2))
        .sum::<f64>()
        / 3.0;
    close(
        sum["error_mean_map"].as_f64().unwrap(),
        want,
        "invert mean-map error",
    );

    // sample --nearest: the query (mesh units, 120 working units each) against the PNG
    // training maps over the scalp half (8 rows × 4 columns × 3 channels).
    let dir = tmp.join("samples");
    let v = ok(&headcraft(&[
        "sample",
        "--map",
        s(&target),
        "--nearest",
        s(&data),
        "--out",
        s(&dir),
        "--coarse",
        "--levels",
        "1",
        "--views",
        "0",
        "--json",
    ]));
    let dist = |m: &[u16; 3]| {
        ((RES * RES / 2) as f64
            * (0..3)
                .map(|k| (working(m[k]) - working(TARGET[k])).powi(2))
                .sum::<f64>())
        .sqrt()
    };
    let (best, d) = DATA
        .iter()
        .enumerate()
        .map(|(i, m)| (i, dist(m)))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    let near = &v["heads"][0]["nearest"];
    assert!(
        near["file"]
            .as_str()
            .unwrap()
            .ends_with(&format!("m{best}.png")),
        "{near}"
    );
    close(
        near["distance"].as_f64().unwrap(),
        d,
        "sample nearest distance",
    );

    // Statistics that do not fit the run fail cleanly, naming the file, in every command
    // that de-normalises: none (`mean[c % 0]` once), too few channels (wrapped silently
    // once), a zero std.
    let stats = run.join("normalization.json");
    for bad in [
        r#"{"mean": [], "std": []}"#,
        r#"{"mean": [0.0, 0.0], "std": [1.0, 1.0]}"#,
        r#"{"mean": [0.0, 0.0, 0.0], "std": [1.0, 0.0, 1.0]}"#,
    ] {
        std::fs::write(&stats, bad).unwrap();
        let gen_out = tmp.join("gen");
        let generate = headcraft(&["generate", "--run", s(&run), "--out", s(&gen_out)]);
        assert_clean_failure(&generate, "normalization.json");
        let invert = headcraft(&[
            "invert",
            "--run",
            s(&run),
            "--map",
            s(&target),
            "--out",
            s(&out),
            "--steps",
            "1",
        ]);
        assert_clean_failure(&invert, "normalization.json");
        // A new folder: `samples/` holds the heads above, and sample refuses it.
        let sample_out = tmp.join("samples-bad-stats");
        let sample = headcraft(&[
            "sample",
            "--run",
            s(&run),
            "--count",
            "1",
            "--out",
            s(&sample_out),
            "--coarse",
            "--levels",
            "1",
            "--views",
            "0",
        ]);
        assert_clean_failure(&sample, "normalization.json");
        assert!(!sample_out.exists(), "a failed sample writes nothing");
    }
}
