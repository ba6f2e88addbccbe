//! The fuzz campaign's regression inputs (`docs/fuzzing.md`) through the `headcraft`
//! binary: each command fails with exit code 1 and a one-line error naming the file, never
//! a panic (101) or an abort.

mod common;

use std::path::{Path, PathBuf};

use common::{assert_clean_failure, headcraft, s};

fn regressions(dir: &str) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} holds no inputs", dir.display());
    files
}

fn assert_exit_1(out: &std::process::Output, must_name: &str) {
    assert_clean_failure(out, must_name);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn register_refuses_configs_out_of_bounds_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    for file in regressions("tests/fuzz-regressions/register_toml") {
        let out_dir = tmp.path().join("out");
        let out = headcraft(&[
            "register",
            "--data",
            s(tmp.path()),
            "--out",
            s(&out_dir),
            "--config",
            s(&file),
        ]);
        let name = file.file_name().unwrap().to_str().unwrap();
        assert_exit_1(&out, name);
        assert!(!out_dir.exists(), "{name}: nothing is written");
    }
}

#[test]
fn generate_refuses_run_configs_that_would_size_networks_beyond_memory() {
    let tmp = tempfile::tempdir().unwrap();
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/hc-invert/tests/data/blobs16");
    for file in regressions("crates/hc-gan/tests/fuzz-regressions/run_config") {
        let run = tmp.path().join("run");
        let ckpt = run.join("checkpoints/step-00001500");
        std::fs::create_dir_all(&ckpt).unwrap();
        std::fs::copy(&file, run.join("config.json")).unwrap();
        std::fs::copy(fixture.join("latest.json"), run.join("latest.json")).unwrap();
        std::fs::copy(
            fixture.join("checkpoints/step-00001500/g_ema.bpk"),
            ckpt.join("g_ema.bpk"),
        )
        .unwrap();
        let maps = tmp.path().join("maps");
        let out = headcraft(&[
            "generate",
            "--run",
            s(&run),
            "--out",
            s(&maps),
            "--count",
            "1",
        ]);
        assert_exit_1(&out, "config.json");
        assert!(!maps.exists(), "{}: nothing is written", file.display());
        std::fs::remove_dir_all(&run).unwrap();
    }
}
